"""The built-in example scenarios: their names, one-line descriptions and YAML texts.

Conventions: ``docs/conventions.md``; every key: ``docs/scenario.md``. This module reads the packaged
files only (no parts are built), so listing or exporting an example starts in a fraction of a second.
"""

from __future__ import annotations

from importlib import resources

from fieldassembly.errors import ScenarioError
from fieldassembly.io.loading import parse_yaml

__all__ = ["DEFAULT_EXAMPLE", "list_examples", "example_text"]

DEFAULT_EXAMPLE = "rectangle_in_slot"
"""The scenario ``fieldassembly run`` (and ``make demo``) runs when no file is given."""


def _examples_dir():
    return resources.files("fieldassembly.io") / "examples"


def list_examples() -> dict[str, str]:
    """Built-in example names and their one-line descriptions.

    Examples
    --------
    >>> DEFAULT_EXAMPLE in list_examples()
    True
    """
    out = {}
    for entry in sorted(_examples_dir().iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".yaml"):
            data = parse_yaml(entry.read_text(encoding="utf-8"), entry.name)
            description = str(data.get("description") or "").strip()
            out[entry.name[:-5]] = description.splitlines()[0] if description else ""
    return out


def example_text(name: str) -> str:
    """The YAML text of a built-in example.

    Raises
    ------
    ScenarioError
        For a name that is not a built-in example (the message lists them).
    """
    names = list_examples()
    if name not in names:
        raise ScenarioError(f"--example: unknown example {name!r}; expected one of {', '.join(names)}")
    return (_examples_dir() / f"{name}.yaml").read_text(encoding="utf-8")
