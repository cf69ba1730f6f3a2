"""The layers of docs/conventions.md hold: the folders are the layers, no module imports one above its
layer, there is no import cycle (imports inside functions count), the CLI only calls the jobs and starts
without the heavy libraries, no module is over 800 lines and no function over 100, and the checks, angle
wraps, settle times and ring extractors are each written once."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "fieldassembly"

# docs/conventions.md, "Layers": the top-level name under fieldassembly -> its layer
LAYERS = {
    0: {"errors", "validators", "version", "interrupts", "lazy"},
    1: {"geometry"},
    2: {"physics"},
    3: {"assembly"},
    4: {"studies"},
    5: {"io"},
    6: {"app"},
}
LAYER_OF = {name: layer for layer, names in LAYERS.items() for name in names}
MAX_MODULE_LINES = 800
MAX_FUNCTION_LINES = 100
HEAVY = ("scipy", "matplotlib", "shapely", "pymunk", "numba")


def module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, ast.Module]:
    return {module_name(p): ast.parse(p.read_text(encoding="utf-8")) for p in sorted(SRC.rglob("*.py"))}


def imports_of(name: str, tree: ast.Module) -> set[str]:
    """Every fieldassembly module ``name`` imports, at any depth (inside functions too)."""
    package = name if (SRC.parent / Path(*name.split("."))).is_dir() else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("fieldassembly")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if not target.startswith("fieldassembly"):
                continue
            for alias in node.names:
                full = f"{target}.{alias.name}"
                out.add(full if (SRC.parent / Path(*full.split("."))).with_suffix(".py").exists()
                        or (SRC.parent / Path(*full.split("."))).is_dir() else target)
    return out


def top(name: str) -> str:
    parts = name.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_module_has_a_layer():
    unknown = {top(n) for n in modules() if n != "fieldassembly"} - set(LAYER_OF)
    assert not unknown, f"modules without a layer in docs/conventions.md: {sorted(unknown)}"


def test_no_module_imports_above_its_layer():
    bad = []
    for name, tree in modules().items():
        if name == "fieldassembly":
            continue  # the curated public namespace sits above every layer
        for target in imports_of(name, tree):
            if target == "fieldassembly":
                bad.append(f"{name} imports the package root")
            elif LAYER_OF[top(target)] > LAYER_OF[top(name)]:
                bad.append(f"{name} (layer {LAYER_OF[top(name)]}) imports {target} (layer {LAYER_OF[top(target)]})")
    assert not bad, "\n".join(bad)


def test_there_is_no_import_cycle():
    graph = {name: {t for t in imports_of(name, tree) if t != name} for name, tree in modules().items()
             if name != "fieldassembly"}
    # a package imports its own submodules to re-export them; edges into a package mean its __init__
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, path: list[str]) -> bool:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt.startswith(node + "."):
                continue
            if state.get(nxt) == 1:
                cycle.extend(path + [node, nxt])
                return True
            if state.get(nxt) is None and visit(nxt, path + [node]):
                return True
        state[node] = 2
        return False

    for node in sorted(graph):
        if state.get(node) is None and visit(node, []):
            break
    assert not cycle, " -> ".join(cycle)


def test_the_cli_only_parses_and_calls_the_jobs():
    tree = modules()["fieldassembly.app.cli"]
    assert imports_of("fieldassembly.app.cli", tree) <= {"fieldassembly.app.jobs", "fieldassembly.errors",
                                                         "fieldassembly.interrupts", "fieldassembly.io.catalog"}


def test_the_command_line_starts_without_the_heavy_libraries():
    # `fieldassembly --help` and `examples` must start fast: the jobs (and with them scipy, matplotlib,
    # shapely and pymunk) are imported only when a command needs them
    code = ("import sys, fieldassembly.cli\n"
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert loaded == "", f"import fieldassembly.cli loaded {loaded}"


def _lines(path: Path) -> int:
    return len(path.read_text(encoding="utf-8").splitlines())


def test_no_module_is_over_its_line_budget():
    long = {str(p.relative_to(SRC)): _lines(p) for p in SRC.rglob("*.py") if _lines(p) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"


def test_no_function_is_over_its_line_budget():
    long = []
    for name, tree in modules().items():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION_LINES:
                    long.append(f"{name}.{node.name}: {length}")
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines: {long}"


def test_the_folders_are_the_layers():
    # every module sits in a layer's folder (or is one of the base modules at the top)
    top_level = {p.stem for p in SRC.glob("*.py")} - {"__init__"}
    folders = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert top_level <= LAYERS[0], f"modules outside a layer folder: {sorted(top_level - LAYERS[0])}"
    assert folders == set(LAYER_OF) - LAYERS[0], sorted(folders)


def definitions() -> list[tuple[str, str]]:
    return [(name, node.name) for name, tree in modules().items() for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]


@pytest.mark.parametrize("what, matches, home", [
    ("validator", lambda f: f.lstrip("_") in {"positive", "nonnegative", "finite_number", "number", "finite",
                                              "in_range", "cone_half_angle", "relative_error", "pair", "vector"},
     {"fieldassembly.validators"}),
    ("angle wrap", lambda f: "wrap" in f and "wrapper" not in f or f.lstrip("_") in {"angle_in_period", "wrap0"},
     {"fieldassembly.geometry.pose"}),
    ("settle time", lambda f: "settle_time" in f or f.lstrip("_") in {"settle_first_order", "first_order_settle",
                                                                    "slow_rate", "decay_rate"},
     {"fieldassembly.physics.closed_form"}),
    ("ring extractor", lambda f: f.lstrip("_") in {"rings", "rings_of", "oriented_rings"},
     {"fieldassembly.geometry.polygons"}),
])
def test_written_once(what, matches, home):
    found = [(m, f) for m, f in definitions() if matches(f)]
    outside = [f"{m}.{f}" for m, f in found if m not in home]
    assert not outside, f"{what} written outside {sorted(home)}: {outside}"
    names = [f.lstrip("_") for _, f in found]
    assert len(names) == len(set(names)), f"{what} written twice: {found}"
