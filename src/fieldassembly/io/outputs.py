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
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import signal
import stat
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from fieldassembly.errors import OutputError

__all__ = [
    "MANIFEST",
    "PARTIAL_MARKER",
    "OutputClaim",
    "as_claim",
    "claim_output_directory",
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
    """

    path: Path
    command: str
    previous: tuple[str, ...]


def claim_output_directory(path: str | Path, command: str, overwrite: bool = False,
                           resume: bool = False) -> OutputClaim:
    """Check that ``path`` may receive ``command``'s outputs, without touching anything.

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
        ``resume`` was given.
    """
    folder = Path(path)
    _refuse_special(folder)
    if not folder.exists():
        if resume:
            raise OutputError(f"{_describe(folder)}: there is no earlier run to resume there")
        return OutputClaim(folder, command, ())
    entries = [e for e in _entries(folder)]
    if not entries:
        if resume:
            raise OutputError(f"{_describe(folder)}: there is no earlier run to resume there")
        return OutputClaim(folder, command, ())
    manifest = _read_manifest(folder)
    if manifest is None:
        raise OutputError(f"{_describe(folder)}: the folder holds files this tool did not write "
                          f"(for example {entries[0]!r}); choose a new or empty folder")
    ours = {MANIFEST, *manifest["files"]}
    # folders that contain only our files are ours too
    ours |= {Path(f).parent.as_posix() for f in manifest["files"] if Path(f).parent != Path(".")}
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
    return OutputClaim(folder, command, tuple(sorted(manifest["files"])))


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
    and add to the record as more are written.
    """
    claim.path.mkdir(parents=True, exist_ok=True)
    known = set(claim.previous)
    manifest = _read_manifest(claim.path)
    if manifest is not None and manifest.get("command") == claim.command:
        known |= set(manifest["files"])
    _write_manifest(claim.path, claim.command, sorted(known | set(files)))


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
        # a Ctrl-C or SIGTERM is held back while the folder and its marker are made, so that the
        # clean-up below always knows the folder (it is delivered, as KeyboardInterrupt, right after)
        with _signals_held():
            try:
                tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.partial-{os.getpid()}-", dir=parent))
            except OSError as exc:
                raise OutputError(f"{_describe(final)}: cannot write there ({exc.strerror or exc})") from None
            (tmp / PARTIAL_MARKER).write_text("", encoding="utf-8")
            os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
        (tmp / PARTIAL_MARKER).unlink()
        new_files = [e for e in _entries(tmp) if (tmp / e).is_file()]
        if not final.exists():
            _write_manifest(tmp, claim.command, new_files)
            os.rename(tmp, final)
        else:
            _move_into(tmp, final, new_files, claim)
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        _remove_empty(created)
        raise


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Block SIGINT and SIGTERM for the block (main thread, where the CLI runs); pending ones follow it."""
    held = {signal.SIGINT, signal.SIGTERM}
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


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
    _check_paths(final, set(new_files) | set(claim.previous))
    for rel in new_files:
        target = final / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp / rel, target)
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
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write there ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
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
