"""The layers of docs/conventions.md hold: no module imports one above its layer, there is no import
cycle (imports inside functions count), the CLI only calls the jobs, and the checks, angle wraps,
settle times and ring extractors are each written once."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "fieldassembly"

# docs/conventions.md, "Layers"
LAYERS = {
    0: {"errors", "interrupts", "validators", "version", "geometry", "polygons", "shapes"},
    1: {"fields", "closed_form", "dynamics", "contact", "hybrid", "actuators", "friction"},
    2: {"problem", "planning", "execution", "judge"},
    3: {"uncertainty", "montecarlo", "statics", "orientation", "friction_study"},
    4: {"loading", "scenario"},
    5: {"outputs", "viz", "jobs"},
    6: {"cli"},
}
LAYER_OF = {name: layer for layer, names in LAYERS.items() for name in names}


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
    tree = modules()["fieldassembly.cli"]
    assert imports_of("fieldassembly.cli", tree) == {"fieldassembly.jobs", "fieldassembly.errors"}


def definitions() -> list[tuple[str, str]]:
    return [(name, node.name) for name, tree in modules().items() for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))]


@pytest.mark.parametrize("what, matches, home", [
    ("validator", lambda f: f.lstrip("_") in {"positive", "nonnegative", "finite_number", "number", "finite",
                                              "in_range", "cone_half_angle", "relative_error", "pair", "vector"},
     {"fieldassembly.validators"}),
    ("angle wrap", lambda f: "wrap" in f and "wrapper" not in f or f.lstrip("_") in {"angle_in_period", "wrap0"},
     {"fieldassembly.geometry"}),
    ("settle time", lambda f: "settle_time" in f or f.lstrip("_") in {"settle_first_order", "first_order_settle",
                                                                    "slow_rate", "decay_rate"},
     {"fieldassembly.closed_form"}),
    ("ring extractor", lambda f: f.lstrip("_") in {"rings", "rings_of", "oriented_rings"},
     {"fieldassembly.polygons"}),
])
def test_written_once(what, matches, home):
    found = [(m, f) for m, f in definitions() if matches(f)]
    outside = [f"{m}.{f}" for m, f in found if m not in home]
    assert not outside, f"{what} written outside {sorted(home)}: {outside}"
    names = [f.lstrip("_") for _, f in found]
    assert len(names) == len(set(names)), f"{what} written twice: {found}"
