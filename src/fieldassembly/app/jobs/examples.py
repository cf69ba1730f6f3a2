"""The examples job: list the built-in scenarios and export one as a file (``fieldassembly examples``).

Conventions: ``docs/conventions.md``. It reads the packaged files only, so it starts fast.
"""

from __future__ import annotations

from pathlib import Path

from fieldassembly.io.catalog import DEFAULT_EXAMPLE, example_text, list_examples
from fieldassembly.io.outputs import new_file_path, write_text_atomic

__all__ = ["example_listing", "export_example"]


def example_listing() -> tuple[str, dict[str, str]]:
    """The default example's name and every built-in example with its one-line description."""
    return DEFAULT_EXAMPLE, list_examples()


def export_example(name: str, to: str | Path | None = None) -> Path:
    """Write a built-in example's YAML to ``to`` (default ``NAME.yaml``; a folder gets ``NAME.yaml``).

    An existing file is never replaced.
    """
    text = example_text(name)
    target = Path(to) if to is not None else Path(f"{name}.yaml")
    if target.is_dir() and not target.is_symlink():
        target = target / f"{name}.yaml"
    write_text_atomic(new_file_path(target, "--to"), text, exclusive=True)
    return target
