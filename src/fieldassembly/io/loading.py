"""Reading scenario text within documented budgets: file checks, YAML 1.2 and TOML.

Every limit here is documented in ``docs/scenario.md`` ("Limits"):

* the file must be a regular file (not a folder, FIFO, device or socket), at most
  :data:`MAX_SCENARIO_BYTES` bytes (the environment variable ``FIELDASSEMBLY_MAX_SCENARIO_BYTES``
  overrides it), UTF-8 text without NUL bytes;
* YAML is read with the YAML 1.2 core schema for scalars — ``1e3`` is a float, ``017`` is 17,
  ``0o17`` is 15, ``1:30``, ``yes`` and ``on`` are strings, only ``true``/``false`` are booleans —
  duplicate keys are rejected, merge keys (``<<: *base``) are accepted, keys must be text;
* aliases are limited: at most :data:`MAX_ALIASES` of them, at most :data:`MAX_NODES` nodes once
  every alias is expanded (a "billion laughs" file is refused before anything is built), and at
  most :data:`MAX_DEPTH` levels of nesting;
* TOML is read with :mod:`tomllib` under the same size, depth and node limits;
* integers have at most :data:`MAX_INTEGER_DIGITS` digits.

Every budget bounds time as well as memory, because it is checked *while* the text is read, never
only after: YAML is parsed by libyaml (PyYAML's C parser, where it is installed) and composed here,
counting nodes and depth as they come, so a file is refused after at most :data:`MAX_NODES` nodes;
TOML is scanned once, linearly, before :mod:`tomllib` sees it (strings and comments set aside), and
refused if a key has more than :data:`MAX_DEPTH` dotted parts (tomllib builds such a key in time
quadratic in its length) or if it has more separators than :data:`MAX_NODES` values can need.
``docs/scenario.md`` (Limits) gives the time each budget bounds.

Errors never embed the input's text or ``repr`` beyond a short, bounded excerpt.
"""

from __future__ import annotations

import math
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, ScalarNode, SequenceNode
from yaml.parser import Parser
from yaml.reader import Reader
from yaml.resolver import BaseResolver
from yaml.scanner import Scanner

from fieldassembly.errors import ScenarioError
from fieldassembly.validators import describe

__all__ = [
    "MAX_SCENARIO_BYTES",
    "MAX_ALIASES",
    "MAX_NODES",
    "MAX_DEPTH",
    "MAX_INTEGER_DIGITS",
    "MAX_SCENARIO_BYTES_OVERRIDE",
    "scenario_size_limit",
    "read_text_file",
    "parse_yaml",
    "parse_toml",
    "parse_text",
    "check_tree",
]

MAX_SCENARIO_BYTES = 4 * 1024 * 1024
"""Largest scenario file read, in bytes, unless ``FIELDASSEMBLY_MAX_SCENARIO_BYTES`` says otherwise."""
MAX_ALIASES = 1000
"""Most YAML aliases (``*name``) in one file."""
MAX_NODES = 200_000
"""Most YAML or TOML nodes (scalars, lists, mappings) once every alias is expanded.

Two parts at the vertex limit need about 3 x 2 x 10,000 nodes; reading this many takes about a
second with libyaml (docs/scenario.md, Limits)."""
MAX_DEPTH = 64
"""Deepest nesting of lists and mappings, and most dotted parts of one TOML key."""
MAX_INTEGER_DIGITS = 64
"""Most digits of an integer (2^63, the largest seed, has 19)."""
MAX_SCENARIO_BYTES_OVERRIDE = 64 * 1024 * 1024
"""Largest byte limit ``FIELDASSEMBLY_MAX_SCENARIO_BYTES`` may set."""

SIZE_VARIABLE = "FIELDASSEMBLY_MAX_SCENARIO_BYTES"


def scenario_size_limit() -> int:
    """The byte limit on scenario files: :data:`MAX_SCENARIO_BYTES` or the environment's override."""
    raw = os.environ.get(SIZE_VARIABLE)
    if raw is None:
        return MAX_SCENARIO_BYTES
    text = raw.strip()
    value = int(text) if text.isdigit() and len(text) <= 20 else 0
    if not 1 <= value <= MAX_SCENARIO_BYTES_OVERRIDE:
        raise ScenarioError(f"{SIZE_VARIABLE}: expected a whole number of bytes in [1, {MAX_SCENARIO_BYTES_OVERRIDE}], "
                            f"got {describe(raw, 40)}")
    return value


def read_text_file(path: str | Path, max_bytes: int | None = None) -> str:
    """Read a UTF-8 text file within the byte limit, refusing anything that is not a regular file.

    Raises
    ------
    ScenarioError
        Missing, unreadable, not a regular file, too large, not UTF-8, or containing NUL bytes.
    """
    path = Path(path)
    limit = scenario_size_limit() if max_bytes is None else max_bytes
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; it is then refused by fstat
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a folder; expected a scenario file") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file ({exc.strerror or exc})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise ScenarioError(f"{path}: is a folder; expected a scenario file")
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f"{path}: is not a regular file (a FIFO, device or socket); expected a scenario file")
        if info.st_size > limit:
            raise ScenarioError(f"{path}: is {info.st_size} bytes; scenario files are limited to {limit} bytes "
                                f"(set {SIZE_VARIABLE} to raise the limit)")
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=False) as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file ({exc.strerror or exc})") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise ScenarioError(f"{path}: is more than {limit} bytes; scenario files are limited to {limit} bytes "
                            f"(set {SIZE_VARIABLE} to raise the limit)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                            "save the scenario as UTF-8") from None
    if "\x00" in text:
        raise ScenarioError(f"{path}: contains NUL bytes; expected a text file")
    return text


# ----------------------------------------------------------------------------------------------
# YAML 1.2 core schema with limits
# ----------------------------------------------------------------------------------------------


class _Resolver12(BaseResolver):
    """Implicit tags of the YAML 1.2 core schema (plus merge keys), instead of PyYAML's YAML 1.1."""


_Resolver12.yaml_implicit_resolvers = {}
for _tag, _pattern, _first in (
    ("tag:yaml.org,2002:bool", r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    ("tag:yaml.org,2002:null", r"^(?:~|null|Null|NULL|)$", ["~", "n", "N", ""]),
    ("tag:yaml.org,2002:int", r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", "-+0123456789"),
    ("tag:yaml.org,2002:float",
     r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
     "-+0123456789."),
    ("tag:yaml.org,2002:merge", r"^(?:<<)$", "<"),
):
    _Resolver12.add_implicit_resolver(_tag, re.compile(_pattern), list(_first))


class _Constructor12(SafeConstructor):
    """SafeConstructor with YAML 1.2 integers and floats, text keys and duplicate-key detection."""

    def construct_yaml_int(self, node):  # type: ignore[override]
        value = self.construct_scalar(node)
        if len(value.lstrip("+-")) > MAX_INTEGER_DIGITS:
            raise ScenarioError(f"line {node.start_mark.line + 1}: an integer of {len(value)} digits; integers have at "
                                f"most {MAX_INTEGER_DIGITS} (docs/scenario.md, Limits)")
        if value.startswith("0o"):
            return int(value[2:], 8)
        if value.startswith("0x"):
            return int(value[2:], 16)
        return int(value, 10)

    def construct_yaml_float(self, node):  # type: ignore[override]
        value = self.construct_scalar(node).lower()
        if value.endswith(".inf"):
            return -math.inf if value.startswith("-") else math.inf
        if value == ".nan":
            return math.nan
        return float(value)

    def construct_mapping(self, node, deep=False):  # type: ignore[override]
        seen = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            line = key_node.start_mark.line + 1
            if not isinstance(key_node, ScalarNode):
                raise ScenarioError(f"line {line}: expected a text key, got a {'list' if isinstance(key_node, SequenceNode) else 'mapping'}")
            key = key_node.value
            if key in seen:
                raise ScenarioError(f"{key}: duplicate key (line {line})")
            seen.add(key)
        mapping = super().construct_mapping(node, deep=deep)
        for key in mapping:
            if not isinstance(key, str):
                raise ScenarioError(f"{describe(key)}: expected a text key (line {node.start_mark.line + 1})")
        return mapping


_Constructor12.add_constructor("tag:yaml.org,2002:int", _Constructor12.construct_yaml_int)
_Constructor12.add_constructor("tag:yaml.org,2002:float", _Constructor12.construct_yaml_float)
_Constructor12.add_constructor("tag:yaml.org,2002:map", _Constructor12.construct_yaml_map)


class _Composer12(Composer):
    """A composer that counts aliases, nodes and nesting while it builds the node graph."""

    def compose_node(self, parent, index):  # type: ignore[override]
        if self.check_event(yaml.AliasEvent):
            self.alias_count += 1
            if self.alias_count > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise ScenarioError(f"line {mark.line + 1}: more than {MAX_ALIASES} YAML aliases; "
                                    "aliases are limited (docs/scenario.md, Limits)")
        else:
            self.node_count += 1
            if self.node_count > MAX_NODES:
                mark = self.peek_event().start_mark
                raise ScenarioError(f"line {mark.line + 1}: more than {MAX_NODES} values; scenario files are "
                                    "limited (docs/scenario.md, Limits)")
        self.depth += 1
        if self.depth > MAX_DEPTH:
            mark = self.peek_event().start_mark
            raise ScenarioError(f"line {mark.line + 1}: nested more than {MAX_DEPTH} levels deep; "
                                "nesting is limited (docs/scenario.md, Limits)")
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


def _start_counting(loader) -> None:
    """The composer, constructor and resolver of a loader set up, its alias, node and depth counts at zero."""
    _Composer12.__init__(loader)
    _Constructor12.__init__(loader)
    _Resolver12.__init__(loader)
    loader.alias_count = 0
    loader.node_count = 0
    loader.depth = 0


class _Loader12(Reader, Scanner, Parser, _Composer12, _Constructor12, _Resolver12):
    """Safe YAML loader: YAML 1.2 scalars, limited aliases, nodes and depth, no Python tags."""

    def __init__(self, stream):
        Reader.__init__(self, stream)
        Scanner.__init__(self)
        Parser.__init__(self)
        _start_counting(self)


try:
    from yaml._yaml import CParser
except ImportError:  # PyYAML built without libyaml: the pure-Python loader, about 6 times slower
    _CLoader12 = None
else:
    class _CLoader12(_Composer12, CParser, _Constructor12, _Resolver12):
        """:class:`_Loader12` with libyaml's scanner and parser; this module's composer comes first in
        the bases, so that nodes, aliases and depth are still counted as the events arrive."""

        def __init__(self, stream):
            CParser.__init__(self, stream)
            _start_counting(self)

_YAML_LOADER = _CLoader12 or _Loader12


def _expanded_size(root) -> int:
    """Number of nodes with every alias expanded, computed on the shared node graph (memoized).

    Raises ScenarioError for a recursive alias (an anchor used inside its own value).
    """
    sizes: dict[int, int] = {}
    open_nodes: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, ready = stack.pop()
        key = id(node)
        if isinstance(node, ScalarNode):
            sizes[key] = 1
            continue
        children = [c for pair in node.value for c in pair] if isinstance(node, MappingNode) else list(node.value)
        if ready:
            open_nodes.discard(key)
            sizes[key] = min(1 + sum(sizes[id(c)] for c in children), MAX_NODES + 1)
            continue
        if key in sizes:
            continue
        if key in open_nodes:
            raise ScenarioError(f"line {node.start_mark.line + 1}: a recursive YAML alias (an anchor used inside "
                                "its own value)")
        open_nodes.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in sizes)
    return sizes[id(root)]


def parse_yaml(text: str, source: str = "scenario") -> Any:
    """Parse YAML text with the YAML 1.2 core schema and the limits of this module."""
    loader = _YAML_LOADER(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size = _expanded_size(node)
        if size > MAX_NODES:
            raise ScenarioError(f"{source}: more than {MAX_NODES} values once its aliases are expanded; "
                                "aliases are limited (docs/scenario.md, Limits)")
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        if "nesting depth" in problem:  # libyaml's own limit (1000 levels), met while it looks ahead
            raise ScenarioError(f"{source}: nested more than {MAX_DEPTH} levels deep{where}; nesting is limited "
                                "(docs/scenario.md, Limits)") from None
        raise ScenarioError(f"{source}: malformed YAML{where}: {describe(problem, 120)[1:-1]}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply; nesting is limited to {MAX_DEPTH} levels") from None
    finally:
        loader.dispose()


def check_tree(data: Any, source: str) -> None:
    """Depth and size limits on parsed data (TOML, JSON: no aliases, but they may nest deeply).

    Raises
    ------
    ScenarioError
        More than :data:`MAX_NODES` values, or nesting deeper than :data:`MAX_DEPTH`.
    """
    count = 0
    stack = [(data, 1)]
    while stack:
        value, depth = stack.pop()
        count += 1
        if count > MAX_NODES:
            raise ScenarioError(f"{source}: more than {MAX_NODES} values; scenario files are limited "
                                "(docs/scenario.md, Limits)")
        if depth > MAX_DEPTH:
            raise ScenarioError(f"{source}: nested more than {MAX_DEPTH} levels deep; nesting is limited "
                                "(docs/scenario.md, Limits)")
        if isinstance(value, dict):
            stack.extend((v, depth + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value)


# strings and comments of TOML, in the order a TOML reader tries them; each alternative is linear
_TOML_SKIPPED = re.compile(r'''
    """(?:[^"\\]|\\.|"(?!""))*"""(?:""?)?     # multi-line basic string
  | \'\'\'(?:[^\']|\'(?!\'\'))*\'\'\'(?:\'\'?)?   # multi-line literal string
  | "(?:[^"\\\n]|\\.)*"                       # basic string
  | \'[^\'\n]*\'                                # literal string
  | \#[^\n]*                                    # comment
''', re.VERBOSE | re.DOTALL)
# a key of more than MAX_DEPTH dotted parts, starting where a key can start
_TOML_LONG_KEY = re.compile(r"(?:^|(?<=[\s\[{,]))(?:[^\s\[\]{},=.]+[ \t]*\.[ \t]*){%d}" % MAX_DEPTH)


def _scan_toml(text: str, source: str) -> None:
    """Refuse, in one linear pass, TOML whose parse would not be bounded by the node and depth budgets.

    Strings and comments are replaced by one placeholder character first, so that what they contain
    is never taken for keys or separators.
    """
    bare = _TOML_SKIPPED.sub(lambda m: "" if m.group(0).startswith("#") else "s", text)
    long_key = _TOML_LONG_KEY.search(bare)
    if long_key:
        line = bare.count("\n", 0, long_key.start()) + 1
        raise ScenarioError(f"{source}: line {line}: a key of more than {MAX_DEPTH} dotted parts; nesting is limited "
                            "(docs/scenario.md, Limits)")
    # every value, table or dotted key part needs a separator, dot or bracket of its own (at most two
    # nodes each): their count bounds the nodes, and the work of tomllib, before it starts
    separators = sum(bare.count(c) for c in ",=[{.")
    if separators > MAX_NODES:
        raise ScenarioError(f"{source}: more than {MAX_NODES} values; scenario files are limited "
                            "(docs/scenario.md, Limits)")


def parse_toml(text: str, source: str = "scenario") -> Any:
    """Parse TOML text under the depth and size limits of this module."""
    _scan_toml(text, source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: malformed TOML: {describe(str(exc), 120)[1:-1]}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: nested too deeply; nesting is limited to {MAX_DEPTH} levels") from None
    except ValueError as exc:  # an integer beyond Python's digit limit for conversions
        raise ScenarioError(f"{source}: unreadable TOML value ({describe(str(exc), 80)[1:-1]}); integers have at "
                            f"most {MAX_INTEGER_DIGITS} digits (docs/scenario.md, Limits)") from None
    check_tree(data, source)
    return data


def parse_text(text: str, suffix: str, source: str) -> Any:
    """Parse scenario text by its file suffix: ``.toml`` as TOML, anything else as YAML."""
    if suffix == ".toml":
        return parse_toml(text, source)
    return parse_yaml(text, source)
