"""Names that load on first use: a package's curated names, each imported from its module when asked for.

The package root, the jobs and the contact engine use it, so that ``import fieldassembly.cli`` (and with it
``fieldassembly --help`` and ``examples``) loads none of scipy, matplotlib, shapely or pymunk.
"""

from __future__ import annotations

import importlib
from typing import Callable

__all__ = ["lazy_exports"]


def lazy_exports(package: str, modules: dict[str, tuple[str, ...]], namespace: dict,
                 fallback: Callable[[str], object] | None = None):
    """``(__getattr__, __dir__, __all__)`` for ``package``, whose names live in ``modules`` (module -> names).

    A name is imported from its module on first access and then cached in ``namespace`` (the package's
    globals). ``fallback(name)`` is asked for any other name (it raises AttributeError or returns a value).

    Examples
    --------
    >>> ns = {}
    >>> getattr_, dir_, all_ = lazy_exports("demo", {"math": ("pi",)}, ns)
    >>> round(getattr_("pi"), 3), "pi" in ns, all_
    (3.142, True, ['pi'])
    """
    module_of = {name: module for module, names in modules.items() for name in names}
    exported = sorted(module_of)

    def __getattr__(name: str):
        module = module_of.get(name)
        if module is None:
            if fallback is not None:
                return fallback(name)
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exported))

    return __getattr__, __dir__, exported
