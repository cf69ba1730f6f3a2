"""Safe output writing: nothing a user made is ever deleted or overwritten.

Every command that writes files goes through :func:`claim_output_directory`, which decides whether a
folder may receive that command's outputs:

* a missing folder, or an existing empty one, is fine;
* an existing folder that holds anything else is refused, unless it holds *only* this tool's own
  earlier outputs of the *same* command (listed in its manifest, :data:`MANIFEST`) and the caller
  passes ``overwrite=True`` (or ``resume=True`` for Monte Carlo runs); then only those files are
  replaced or removed;
* a path that is a file, a symbolic link, the current folder or one of its parents, the home
  folder or the filesystem root is always refused.

Files are written into a hidden sibling folder ``.NAME.partial-PID-XXXX`` (marked as ours by
:data:`PARTIAL_MARKER`) and moved into place only when everything is written, so an interrupted
or failed run leaves nothing half-written behind. A partial folder left by a process that was
killed (SIGKILL) is removed the next time a command writes beside it; SIGINT and SIGTERM clean up
at once. Symbolic links are never followed into deletion: an entry is replaced or unlinked as a
link, never through it.

**Every output is in the manifest before it is in the folder**, so a command interrupted at any
instant leaves a folder that holds only what its manifest lists (and this module's temporary files
of listed outputs, ``.NAME.fieldassembly-tmp-XXXX``, which are recognized as ours): the same
command can always ``--resume`` or ``--overwrite`` it.

**One writer per folder.** A claim holds an advisory lock (``fcntl.flock``) on its folder until the
command ends; a second command claiming the same folder is refused at once (:class:`OutputError`).
The lock is a file in a private folder of this user's runtime directory (``$XDG_RUNTIME_DIR`` or
the system's temporary folder, :func:`lock_directory`), named after the folder's canonical path and
removed when it is released: nothing is ever created in, or left behind beside, a user's folders.
Since the lock binds only this tool, a file that a user (or any other program) puts into the folder
while a command runs is never replaced: the folder is checked again before anything is moved in.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import math
import os
import re
import shutil
import stat
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from fieldassembly.errors import OutputError
from fieldassembly.interrupts import deferred_signals

__all__ = [
    "MANIFEST",
    "PARTIAL_MARKER",
    "OutputClaim",
    "as_claim",
    "claim_output_directory",
    "lock_directory",
    "release_output_locks",
    "output_directory",
    "record_outputs",
    "remove_previous_outputs",
    "remove_stale_partials",
    "new_file_path",
    "write_json_atomic",
    "write_text_atomic",
    "to_jsonable",
]

MANIFEST = ".fieldassembly-outputs.json"
"""The manifest a command leaves in its output folder: the command and every file it wrote."""

PARTIAL_MARKER = ".fieldassembly-partial"
"""Marker file inside a temporary folder: proof that this tool made it and may delete it."""

TEMPORARY_TAG = ".fieldassembly-tmp-"
"""Part of the name of a file being written atomically: ``.NAME.fieldassembly-tmp-XXXX`` beside NAME."""

_MANIFEST_LIMIT = 1_000_000
_WALK_LIMIT = 100_000


def _umask() -> int:
    current = os.umask(0o022)
    os.umask(current)
    return current


def _describe(path: Path) -> str:
    return f"--out {path}"


def _refuse_special(path: Path) -> None:
    """Refuse paths whose replacement could never be what the user meant."""
    where = _describe(path)
    if path.is_symlink():
        raise OutputError(f"{where}: is a symbolic link; give the real folder, links are never written through")
    absolute = Path(os.path.abspath(path))
    if absolute == Path(absolute.anchor):
        raise OutputError(f"{where}: is the filesystem root; choose a new or empty folder")
    real = path.resolve()
    cwd = Path.cwd().resolve()
    if real == cwd or real in cwd.parents:
        raise OutputError(f"{where}: is the current folder or one of its parents; choose a new or empty folder")
    home = Path.home().resolve()
    if real == home or real in home.parents:
        raise OutputError(f"{where}: is the home folder or one of its parents; choose a new or empty folder")
    if path.exists() and not path.is_dir():
        raise OutputError(f"{where}: is a file, not a folder; choose a new or empty folder")


def _read_manifest(folder: Path) -> dict | None:
    """The folder's manifest, or None where there is none or it is not this tool's.

    Raises
    ------
    OutputError
        The manifest is this tool's but names a path that does not stay inside the folder (see
        :func:`_inside`): it was edited, and nothing it lists may be replaced or removed.
    """
    path = folder / MANIFEST
    try:
        info = os.lstat(path)
    except FileNotFoundError:
        return None
    if not stat.S_ISREG(info.st_mode) or info.st_size > _MANIFEST_LIMIT:
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not (isinstance(data, dict) and data.get("tool") == "fieldassembly" and isinstance(data.get("files"), list)
            and all(isinstance(f, str) for f in data["files"])):
        return None
    for entry in data["files"]:
        problem = _inside(folder, entry)
        if problem is not None:
            raise OutputError(f"{_describe(folder)}: its {MANIFEST} lists {entry[:200]!r}, which {problem}; the "
                              "manifest was edited, so nothing in the folder is replaced or removed (choose a "
                              "new folder, or delete the manifest yourself)")
    return data


def _inside(folder: Path, entry: str) -> str | None:
    """Why the manifest entry ``entry`` could name something outside ``folder``, or None if it cannot.

    An entry must be a relative POSIX path in normal form (no empty, ``.`` or ``..`` component, no
    backslash, no NUL), not the manifest itself, and every folder on its way must be a real folder
    inside ``folder``: never a symbolic link, which could lead anywhere.
    """
    if not entry or "\x00" in entry or "\\" in entry:
        return "is not a relative path"
    if entry.startswith("/") or os.path.isabs(entry):
        return "is an absolute path"
    parts = entry.split("/")
    if any(part in ("", ".", "..") for part in parts):
        return "is not a plain relative path inside the folder (empty, '.' or '..' components)"
    if entry == MANIFEST:
        return "is the manifest itself"
    probe = folder
    for part in parts[:-1]:
        probe = probe / part
        if probe.is_symlink():
            return f"passes through the symbolic link {part!r}"
        if probe.exists() and not probe.is_dir():
            return f"passes through {part!r}, which is not a folder"
    return None


def _entries(folder: Path) -> Iterator[str]:
    """Relative paths of every entry under ``folder`` (links are not followed), files and folders."""
    count = 0
    for root, dirs, files in os.walk(folder, followlinks=False):
        rel_root = Path(root).relative_to(folder)
        for name in dirs + files:
            count += 1
            if count > _WALK_LIMIT:
                yield "…"
                return
            yield (rel_root / name).as_posix()


@dataclass(frozen=True)
class OutputClaim:
    """The right to write one command's outputs into a folder.

    Attributes
    ----------
    path : Path
        The output folder (it may not exist yet).
    command : str
        The command whose outputs go there (``run``, ``preimage``, ``montecarlo``, ...).
    previous : tuple of str
        Relative paths of this command's earlier outputs found there, which may be replaced.
    lock : FolderLock or None
        The folder's one-writer lock, held from the claim until :meth:`release` (or the end of the
        command line's command); not part of the claim's value.
    """

    path: Path
    command: str
    previous: tuple[str, ...]
    lock: "FolderLock | None" = field(default=None, compare=False, repr=False)

    def release(self) -> None:
        """Give up the folder's lock (a later write through this claim takes it again)."""
        if self.lock is not None:
            self.lock.release()

    def __enter__(self) -> "OutputClaim":
        return self

    def __exit__(self, *exc) -> None:
        """A job holds its claim in a ``with`` block: the lock is released however the job ends."""
        self.release()


# ----------------------------------------------------------------------------------------------
# One writer per folder
# ----------------------------------------------------------------------------------------------


def lock_directory() -> Path:
    """This user's private folder of output-folder locks (created with mode 0700 when missing).

    ``$XDG_RUNTIME_DIR/fieldassembly-locks`` where that is a folder of this user, else
    ``fieldassembly-locks-UID`` in the system's temporary folder.

    Raises
    ------
    OutputError
        The folder exists but is not a real folder owned by this user (refusing to lock through it).
    """
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    base = None
    if runtime and os.path.isabs(runtime):
        with contextlib.suppress(OSError):
            info = os.lstat(runtime)
            if stat.S_ISDIR(info.st_mode) and info.st_uid == os.getuid():
                base = Path(runtime) / "fieldassembly-locks"
    if base is None:
        base = Path(tempfile.gettempdir()) / f"fieldassembly-locks-{os.getuid()}"
    with contextlib.suppress(FileExistsError):
        os.mkdir(base, 0o700)
    info = os.lstat(base)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid() or info.st_mode & 0o022:
        raise OutputError(f"{base}: the folder of fieldassembly's output locks is not a private folder of this user; "
                          "remove it, or set XDG_RUNTIME_DIR to a private folder")
    return base


def _canonical(folder: Path) -> str:
    """The folder's absolute path with every symbolic link of its existing part resolved."""
    absolute = Path(os.path.abspath(folder))
    missing: list[str] = []
    probe = absolute
    while not os.path.lexists(probe) and probe != probe.parent:
        missing.append(probe.name)
        probe = probe.parent
    return str(Path(os.path.realpath(probe)).joinpath(*reversed(missing)))


class FolderLock:
    """The advisory lock of one output folder, held by this process (shared by its claims there)."""

    def __init__(self, key: str, path: Path, fd: int):
        self.key, self.path, self.fd, self.holders = key, path, fd, 1

    def release(self) -> None:
        """Drop one holder; the last one removes the lock file and unlocks."""
        if self.fd is None:
            return
        self.holders -= 1
        if self.holders > 0:
            return
        _LOCKS.pop(self.key, None)
        with contextlib.suppress(OSError):
            os.unlink(self.path)     # while still locked: a waiting process then finds a stale inode, see _acquire
        with contextlib.suppress(OSError):
            os.close(self.fd)
        self.fd = None


_LOCKS: dict[str, FolderLock] = {}


def _acquire(folder: Path) -> FolderLock:
    """Lock ``folder`` for this process, or raise OutputError at once when another process holds it."""
    key = _canonical(folder)
    held = _LOCKS.get(key)
    if held is not None:
        held.holders += 1
        return held
    try:
        path = lock_directory() / (hashlib.sha256(key.encode("utf-8", "surrogateescape")).hexdigest()[:32] + ".lock")
    except OSError as exc:
        raise OutputError(f"{_describe(folder)}: cannot lock the folder ({exc.strerror or exc})") from None
    for _ in range(100):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        except OSError as exc:
            raise OutputError(f"{_describe(folder)}: cannot lock the folder ({exc.strerror or exc})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise OutputError(f"{_describe(folder)}: another fieldassembly command is writing into this folder; "
                                  "wait until it ends, or choose another --out") from None
            raise OutputError(f"{_describe(folder)}: cannot lock the folder ({exc.strerror or exc})") from None
        # the holder before us may have removed the file after we opened it: then ours is stale
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path, follow_symlinks=False))
        except FileNotFoundError:
            same = False
        if same:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()} {key}\n".encode("utf-8", "surrogateescape"))
            lock = FolderLock(key, path, fd)
            _LOCKS[key] = lock
            return lock
        os.close(fd)
    raise OutputError(f"{_describe(folder)}: cannot lock the folder (its lock file keeps changing)")


def release_output_locks() -> None:
    """Release every output-folder lock this process holds (the command line does at the end of a command)."""
    for lock in list(_LOCKS.values()):
        lock.holders = 1
        lock.release()


def _locked(claim: OutputClaim) -> OutputClaim:
    """The claim with its folder's lock held again if it was released (a claim reused after its job)."""
    if claim.lock is not None and claim.lock.fd is not None:
        return claim
    lock = _acquire(claim.path)
    object.__setattr__(claim, "lock", lock)
    return claim


def claim_output_directory(path: str | Path, command: str, overwrite: bool = False,
                           resume: bool = False) -> OutputClaim:
    """Check that ``path`` may receive ``command``'s outputs, and take its one-writer lock.

    Nothing in or beside the folder is touched; the lock (see the module docstring) is held until
    :meth:`OutputClaim.release`, :func:`release_output_locks` or the end of the process.

    Parameters
    ----------
    path : path
        The output folder.
    command : str
        The command name recorded in the manifest.
    overwrite : bool
        Allow replacing this command's own earlier outputs.
    resume : bool
        Allow continuing this command's own earlier run (Monte Carlo stores).

    Returns
    -------
    OutputClaim

    Raises
    ------
    OutputError
        The path is special (see the module docstring), or the folder holds something this
        command did not write, or earlier outputs are there and neither ``overwrite`` nor
        ``resume`` was given, or another command holds the folder's lock.
    """
    folder = Path(path)
    _refuse_special(folder)
    lock = _acquire(folder)
    try:
        previous = _check_claim(folder, command, overwrite, resume)
    except BaseException:
        lock.release()
        raise
    return OutputClaim(folder, command, previous, lock)


def _ours(folder: Path, files) -> set[str]:
    """What a folder whose manifest lists ``files`` may hold: those files, their folders, the manifest, and
    the temporary files of any of them (left by a command killed while writing one)."""
    listed = {MANIFEST, *files}
    ours = set(listed)
    ours |= {p.as_posix() for f in files for p in Path(f).parents if p != Path(".")}
    for entry in _entries(folder):
        parent, _, name = entry.rpartition("/")
        if name.startswith(".") and TEMPORARY_TAG in name:
            target = name[1:name.index(TEMPORARY_TAG)]
            if (f"{parent}/{target}" if parent else target) in listed:
                ours.add(entry)
    return ours


def _check_claim(folder: Path, command: str, overwrite: bool, resume: bool) -> tuple[str, ...]:
    """The earlier outputs of ``command`` in ``folder`` that the claim may replace; raise if it may not."""
    entries = [e for e in _entries(folder)] if folder.exists() else []
    if not entries:
        if resume:
            raise OutputError(f"{_describe(folder)}: there is no earlier run to resume there")
        return ()
    manifest = _read_manifest(folder)
    if manifest is None:
        raise OutputError(f"{_describe(folder)}: the folder holds files this tool did not write "
                          f"(for example {entries[0]!r}); choose a new or empty folder")
    ours = _ours(folder, manifest["files"])
    foreign = [e for e in entries if e not in ours]
    if foreign:
        raise OutputError(f"{_describe(folder)}: the folder holds files this tool did not write "
                          f"(for example {foreign[0]!r}); choose a new or empty folder")
    if manifest.get("command") != command:
        raise OutputError(f"{_describe(folder)}: the folder holds the outputs of 'fieldassembly "
                          f"{manifest.get('command')}', not of '{command}'; choose another folder")
    if not (overwrite or resume):
        hint = "--resume to continue it or --overwrite to replace it" if command in ("montecarlo", "sweep") \
            else "--overwrite to replace them"
        raise OutputError(f"{_describe(folder)}: the folder holds earlier outputs of 'fieldassembly {command}'; "
                          f"add {hint}")
    stale = sorted(e for e in ours - {MANIFEST, *manifest["files"]} if TEMPORARY_TAG in e)
    return tuple(sorted(manifest["files"])) + tuple(stale)


def as_claim(out: "OutputClaim | str | Path", command: str) -> OutputClaim:
    """``out`` as a claim: an :class:`OutputClaim` as is, a path claimed for ``command`` (no overwrite)."""
    if isinstance(out, OutputClaim):
        if out.command != command:
            raise OutputError(f"{_describe(out.path)}: claimed for '{out.command}', not for '{command}'")
        return out
    return claim_output_directory(out, command)


def _write_manifest(folder: Path, command: str, files: list[str]) -> None:
    text = json.dumps({"tool": "fieldassembly", "command": command, "files": sorted(set(files))}, indent=2) + "\n"
    write_text_atomic(folder / MANIFEST, text)


def record_outputs(claim: OutputClaim, files: list[str]) -> None:
    """Create the claimed folder if needed and record ``files`` (relative paths) as this command's.

    Monte Carlo runs write their store into the folder as they go, so they record the files first
    and add to the record as more are written: a file is always listed before it exists.

    Raises
    ------
    OutputError
        One of ``files`` is not yet this command's and something is already there: a user's file
        that appeared while the command ran, which is never replaced.
    """
    _locked(claim)
    try:
        claim.path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{_describe(claim.path)}: cannot create the folder ({exc.strerror or exc})") from None
    known = {f for f in claim.previous if TEMPORARY_TAG not in f}
    manifest = _read_manifest(claim.path)
    if manifest is not None and manifest.get("command") == claim.command:
        known |= set(manifest["files"])
    _check_paths(claim.path, set(files) - known)
    for rel in sorted(set(files) - known):
        if os.path.lexists(claim.path / rel):
            raise OutputError(_appeared(claim.path, rel))
    _write_manifest(claim.path, claim.command, sorted(known | set(files)))


def _appeared(folder: Path, rel: str) -> str:
    return (f"{_describe(folder)}: {rel[:200]!r} appeared in the folder while this command ran; it is not "
            "replaced, and this command's outputs were not written (move it away and run again, or choose "
            "another --out)")


_PARTIAL = re.compile(r"^\.(?P<name>.+)\.partial-(?P<pid>\d+)-[A-Za-z0-9_]+$")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_partials(parent: str | Path) -> list[Path]:
    """Remove temporary folders of this tool whose process is gone; return what was removed.

    Only folders named ``.NAME.partial-PID-XXXX`` that carry :data:`PARTIAL_MARKER` and whose
    process no longer runs are removed: nothing else can be proven to be ours.
    """
    removed = []
    parent = Path(parent)
    try:
        candidates = list(parent.iterdir())
    except OSError:
        return removed
    for entry in candidates:
        match = _PARTIAL.match(entry.name)
        if not match or entry.is_symlink() or not entry.is_dir():
            continue
        if _alive(int(match["pid"])) or not (entry / PARTIAL_MARKER).is_file():
            continue
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    return removed


@contextlib.contextmanager
def output_directory(claim: OutputClaim) -> Iterator[Path]:
    """Yield a temporary folder; its files replace the claimed folder's outputs when the block succeeds.

    On success the new files are moved into the claimed folder (created if missing), the earlier
    outputs of the same command that were not rewritten are removed, and the manifest lists the new
    files. On any error, including KeyboardInterrupt, the temporary folder is removed and the
    claimed folder is left exactly as it was.
    """
    _locked(claim)
    final = claim.path
    parent = Path(os.path.abspath(final)).parent
    created: list[Path] = []
    probe = parent
    while not probe.exists():
        created.append(probe)
        probe = probe.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"{_describe(final)}: cannot create the folder ({exc.strerror or exc})") from None
    remove_stale_partials(parent)
    tmp = None
    try:
        # a Ctrl-C, SIGTERM or SIGHUP is recorded while the folder and its marker are made, so that the
        # clean-up below always knows the folder (it is delivered, as KeyboardInterrupt, right after).
        # Python-level deferral, not a signal mask: a mask is per thread, and a signal delivered to one
        # of numpy's or pymunk's threads would still raise in the main thread between mkdtemp and here
        with deferred_signals():
            try:
                tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-{os.getpid()}-", dir=parent))
            except OSError as exc:
                raise OutputError(f"{_describe(final)}: cannot write there ({exc.strerror or exc})") from None
            (tmp / PARTIAL_MARKER).write_text("", encoding="utf-8")
            os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        (tmp / PARTIAL_MARKER).unlink()
        new_files = [e for e in _entries(tmp) if (tmp / e).is_file()]
        if not os.path.lexists(final):
            _write_manifest(tmp, claim.command, new_files)
            try:
                os.rename(tmp, final)
            except OSError as exc:
                if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                    raise
                raise OutputError(_appeared(final.parent, final.name)) from None
        else:
            _move_into(tmp, final, new_files, claim)
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(created)
        raise


def _check_paths(final: Path, entries) -> None:
    """Refuse, before anything is touched, any entry whose way out of ``final`` is not plain (:func:`_inside`)."""
    for rel in sorted(set(entries)):
        problem = _inside(final, rel)
        if problem is not None:
            raise OutputError(f"{_describe(final)}: {rel[:200]!r} {problem}; refusing to write or delete through it "
                              "(remove the link, or choose another --out)")


def remove_previous_outputs(claim: OutputClaim, keep=()) -> None:
    """Remove the claim's earlier outputs (those not in ``keep``), and the subfolders this empties.

    Every path is checked first (:func:`_inside`); then only files and links are unlinked, never
    followed: a folder found where a file was listed is left as it is. Nothing outside the claimed
    folder is ever touched, whatever the manifest said.
    """
    final = claim.path
    stale = set(claim.previous) - set(keep)
    _check_paths(final, stale)
    for rel in sorted(stale):
        target = final / rel
        try:
            info = os.lstat(target)
        except FileNotFoundError:
            continue
        if stat.S_ISDIR(info.st_mode):
            continue
        with contextlib.suppress(FileNotFoundError):
            os.unlink(target)
    for rel in sorted({Path(r).parent for r in stale if Path(r).parent != Path(".")}, reverse=True):
        with contextlib.suppress(OSError):
            os.rmdir(final / rel)


def _move_into(tmp: Path, final: Path, new_files: list[str], claim: OutputClaim) -> None:
    """Move new files into an existing folder that holds nothing but this command's own outputs.

    Every folder on the way to a file written or removed must be a real folder: a symbolic link that
    replaced one of our subfolders is refused before anything is moved (writing or deleting through it
    would touch files we did not create).
    """
    _refuse_special(final)
    _check_paths(final, set(new_files) | set(claim.previous))
    # the folder is checked again: a file that appeared while the command ran is never replaced
    ours = _ours(final, claim.previous)
    for rel in _entries(final):
        if rel not in ours:
            raise OutputError(_appeared(final, rel))
    # listed before they are in place: a command stopped while moving leaves only listed files
    _write_manifest(final, claim.command, sorted({f for f in claim.previous if TEMPORARY_TAG not in f} | set(new_files)))
    previous = set(claim.previous)
    linked = []
    try:
        for rel in new_files:
            target = final / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            if rel in previous:
                os.replace(tmp / rel, target)
                continue
            try:
                os.link(tmp / rel, target, follow_symlinks=False)   # never replaces what is there
            except FileExistsError:
                raise OutputError(_appeared(final, rel)) from None
            except OSError:   # a file system without hard links: check, then move (a narrow race remains)
                if os.path.lexists(target):
                    raise OutputError(_appeared(final, rel)) from None
                os.rename(tmp / rel, target)
                linked.append(target)
                continue
            linked.append(target)
            os.unlink(tmp / rel)
    except OutputError:
        for target in linked:
            with contextlib.suppress(OSError):
                os.unlink(target)
        raise
    remove_previous_outputs(claim, keep=new_files)
    _write_manifest(final, claim.command, new_files)


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        with contextlib.suppress(OSError):
            folder.rmdir()


def new_file_path(path: str | Path, what: str) -> Path:
    """Check that a single output file may be created at ``path``: it must not exist yet.

    Raises
    ------
    OutputError
        The path exists (file, folder or link), or its folder cannot be written.
    """
    path = Path(path)
    if path.is_symlink() or path.exists():
        raise OutputError(f"{what} {path}: already exists; choose a new file name (existing files are never "
                          "overwritten)")
    return path


def to_jsonable(value: Any) -> Any:
    """Numpy arrays and scalars to lists and floats; non-finite floats to strings."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else str(v)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_text_atomic(path: str | Path, text: str, exclusive: bool = False) -> Path:
    """Write text to ``path`` through a temporary file and an atomic rename.

    With ``exclusive=True`` the file must not exist yet, and an existing one is never replaced (the
    final step is a hard link, which fails if the name is taken).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMPORARY_TAG}", dir=path.parent)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write there ({exc.strerror or exc})") from None
    try:
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
        except OSError as exc:   # a full disk, a file size limit: one line, and the temporary file goes
            raise OutputError(f"{path}: cannot write there ({exc.strerror or exc})") from None
        os.chmod(tmp, 0o666 & ~_umask())
        if exclusive:
            try:
                os.link(tmp, path)
            except FileExistsError:
                raise OutputError(f"{path}: already exists; choose a new file name (existing files are never "
                                  "overwritten)") from None
            os.unlink(tmp)
        else:
            os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def write_json_atomic(path: str | Path, data: Any) -> Path:
    """Write JSON (numpy values converted) to ``path`` atomically."""
    return write_text_atomic(path, json.dumps(to_jsonable(data), indent=2) + "\n")
