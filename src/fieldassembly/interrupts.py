"""Signals that always stop a computation, even while foreign code calls back into Python.

pymunk runs Chipmunk2D through cffi and calls this package's collision callbacks from inside
``Space.step``. A ``KeyboardInterrupt`` that Python's signal handler raises inside such a callback
never reaches the caller: cffi prints "Exception ignored from cffi callback" and discards it, the
step goes on with a callback cut short, and the run continues as if nothing had been asked. A
``try`` inside the callback cannot close the gap, since CPython may run the handler on the
callback's very first instruction.

:func:`deferred_signals` closes it: for the duration of a block it replaces every *Python* handler
of SIGINT, SIGTERM and SIGHUP by one that only records the signal. The block polls
:meth:`SignalLatch.deliver` at points where an exception is safe (between two engine steps); the
first recorded signal is then handed to the handler that was installed before, which raises as it
always would (``KeyboardInterrupt`` for Ctrl-C). Handlers that are not Python callables
(``SIG_DFL``, ``SIG_IGN``) are left alone, and off the main thread the block changes nothing
(Python runs signal handlers only there). A signal that arrives during the block is therefore
acted on within one engine step, and never inside a callback.
"""

from __future__ import annotations

import _thread
import contextlib
import functools
import gc
import inspect
import signal
import threading
from typing import Iterator

__all__ = ["SignalLatch", "deferred_signals", "signals_held", "run_held", "STOPPING_SIGNALS", "request_stop", "check_stop",
           "clear_stop"]

STOPPING_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
"""The signals that stop a command (README, exit codes)."""


_requested: list[int] = []
"""The stopping signals received since :func:`clear_stop` (the command line's handler records them)."""


REDELIVER_S = 0.01
"""Delay (s) after which a signal that came while generated code or an import ran is handed to the main thread again."""


def _unsafe_to_raise(frame) -> bool:
    """Whether a KeyboardInterrupt raised in ``frame`` would pass through code where it must not, before it reaches
    this package's code (which passes it on to the command line's handler): a frame between ``frame`` and the
    nearest frame of this package is text that ``exec`` or ``eval`` is running, or the import machinery (a module
    being imported would be left half made, and the import lock's weakref callback discards the exception and
    prints "Exception ignored in: <function _get_module_lock.<locals>.cb>": seen once in 20 stops)."""
    while frame is not None:
        if frame.f_globals.get("__name__", "").partition(".")[0] == __name__.partition(".")[0]:
            return False
        code = frame.f_code
        if code.co_filename.startswith("<frozen importlib"):
            return True
        # (the root frame is the program itself, as with ``python -c``: what leaves it has nowhere else to go)
        if code.co_filename == "<string>" and code.co_name == "<module>" and frame.f_back is not None:
            return True
        frame = frame.f_back
    return False


def request_stop(signum, frame) -> None:
    """The command line's handler of SIGINT, SIGTERM and SIGHUP: record the signal, then raise KeyboardInterrupt.

    Python runs a handler wherever the main thread happens to be, and some places discard what it raises: a
    weakref callback or a ``__del__`` (matplotlib frees its transforms in such callbacks), a cffi callback. The
    record survives: :func:`check_stop`, called between the steps of every long computation, raises again.

    Two places must not see the exception at all: code that ``exec`` or ``eval`` compiled from a string (the
    methods ``dataclasses`` and ``namedtuple`` generate while a module is imported; a KeyboardInterrupt that
    leaves such code marks the interpreter as ended by an unhandled Ctrl-C, and it then kills itself with
    SIGINT at exit, whatever exit code the command chose: CI saw it once in about 60 stops), and the import
    machinery. There the signal is only recorded, and handed to the main thread again :data:`REDELIVER_S` later,
    until it arrives outside.
    """
    _requested.append(int(signum))
    if _unsafe_to_raise(frame):
        retry = threading.Timer(REDELIVER_S, _thread.interrupt_main, args=(int(signum),))
        retry.daemon = True
        retry.start()
        return
    raise KeyboardInterrupt


def check_stop() -> None:
    """Raise KeyboardInterrupt if a stopping signal was received (its first exception may have been discarded)."""
    if _requested:
        raise KeyboardInterrupt


def clear_stop() -> None:
    """Forget the signals received (a command starts with none)."""
    _requested.clear()


class SignalLatch:
    """The signals recorded while handlers are deferred, and the handlers they belong to."""

    def __init__(self) -> None:
        self.pending: tuple[int, object] | None = None
        self._previous: dict[int, object] = {}

    def _record(self, signum, frame) -> None:
        if self.pending is None:
            self.pending = (signum, frame)

    def _restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)
        self._previous = {}

    def deliver(self) -> None:
        """If a signal was recorded, restore the earlier handlers and run the recorded signal's (it raises)."""
        if self.pending is None:
            return
        signum, frame = self.pending
        self.pending = None
        handler = self._previous.get(signum)
        self._restore()
        if callable(handler):
            # acted on here, where the block chose to: the frame is this one, not the one the signal came in
            handler(signum, inspect.currentframe())
        else:
            raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_signals() -> Iterator[SignalLatch]:
    """Record SIGINT, SIGTERM and SIGHUP instead of acting on them inside the block (see the module docstring).

    Yields
    ------
    SignalLatch
        Call its ``deliver()`` where an exception is safe; a signal still pending when the block ends
        is delivered then.

    Examples
    --------
    >>> import os, signal
    >>> before = signal.signal(signal.SIGINT, signal.default_int_handler)   # Python's own Ctrl-C handler
    >>> try:
    ...     with deferred_signals() as latch:
    ...         os.kill(os.getpid(), signal.SIGINT)   # recorded, not raised here
    ...         reached = True
    ...         latch.deliver()                       # raised here, by the earlier handler
    ... except KeyboardInterrupt:
    ...     print(reached)
    True
    >>> _ = signal.signal(signal.SIGINT, before)
    """
    latch = SignalLatch()
    if threading.current_thread() is threading.main_thread():
        for signum in STOPPING_SIGNALS:
            handler = signal.getsignal(signum)
            if callable(handler):
                latch._previous[signum] = handler
                signal.signal(signum, latch._record)
    try:
        yield latch
    finally:
        if latch.pending is not None:
            latch.deliver()
        latch._restore()


def run_held(factory, *args):
    """Build (or fetch) a compiled kernel with ``factory`` and call it with ``args``, stopping signals held: numba
    calls back into Python from C while it loads a kernel, where a KeyboardInterrupt would be lost
    (:mod:`fieldassembly.physics.kernels`)."""
    with deferred_signals():
        return factory()(*args)


def signals_held(func):
    """Run ``func`` with stopping signals held (:func:`deferred_signals`), its garbage collected before they act.

    For code whose library frees objects in weakref callbacks, which discard an exception (Python prints
    "Exception ignored in ..."): matplotlib frees its transforms that way, and a figure's reference cycles may be
    collected at any later instant. The cycles are collected inside the block, so that a signal is acted on once
    ``func`` has returned, never inside a callback.
    """
    @functools.wraps(func)
    def held(*args, **kwargs):
        with deferred_signals():
            try:
                return func(*args, **kwargs)
            finally:
                gc.collect()
    return held
