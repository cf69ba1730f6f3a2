"""Scenario files: parsing, defaults, the physical checks with their key paths, TOML, and the echo.

The command line's view of the same inputs (exit codes, one-line messages, nothing written) is in
``tests/test_cli.py`` and ``tests/test_hostile_input.py``; here the library is called directly.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.errors import FieldAssemblyError, ScenarioError
from fieldassembly.io.scenario import (
    DEFAULT_EXAMPLE,
    MAX_VERTICES,
    example_text,
    list_examples,
    load_example,
    load_scenario,
    parse_scenario,
)

MINIMAL = """
damping: 0.3
workspace: {width: 20.0, height: 10.0}
parts:
  inserting:
    vertices: [[0, 0], [3, 0], [3, 1], [0, 1]]
    pose: [-6.5, 2.0, 0.9]
  inserted:
    shape: {library: slot_block, width: 4, height: 3, slot_width: 1.2, slot_depth: 1.5}
    pose: [5.0, -1.0, 2.5]
assembly:
  relative_pose: [-2.0, 1.0, 0.0]
"""
"""The keys docs/scenario.md marks required, and nothing else."""


def minimal(**changes) -> dict:
    data = yaml.safe_load(MINIMAL)
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for key in keys[:-1]:
            node = node.setdefault(key, {})
        node[keys[-1]] = value
    return data


# ----------------------------------------------------------------------------------------------
# Parsing and defaults
# ----------------------------------------------------------------------------------------------


def test_the_minimal_scenario_gets_the_documented_defaults():
    sc = parse_scenario(minimal())
    # docs/scenario.md, "Keys"
    assert (sc.name, sc.description) == ("scenario", "")
    assert sc.parts.inserting.density == 1.0 and sc.parts.inserting.holes == []
    assert sc.parts.inserting.sensed_theta is None and sc.parts.inserting.name is None
    assert sc.assembly.inserted_theta == 0.0
    assert (sc.tolerance.position, sc.tolerance.orientation, sc.tolerance.overlap) == (1e-3, 1e-3, 1e-6)
    p = sc.planner
    assert (p.radial_stiffness, p.rotation_tau, p.push_tau, p.settle_fraction, p.hold_during_rotation, p.adjust) == (
        1.0, 1.0, 1.0, 0.1, True, True)
    assert (sc.integrator.rtol, sc.integrator.atol) == (1e-11, 1e-12)
    assert sc.uncertainty is None
    settings = sc.planner_settings()
    assert (settings.radial_stiffness, settings.rotation_tau, settings.push_tau, settings.settle_fraction,
            settings.hold_during_rotation, settings.adjust) == (1.0, 1.0, 1.0, 0.1, True, True)
    problem = sc.to_problem()
    # the sensed angle defaults to the true one, and a part is named after its role
    assert problem.sensed_theta("inserting") == 0.9 and problem.sensed_theta("inserted") == 2.5
    assert (problem.inserting.name, problem.inserted.name) == ("inserting", "inserted")
    assert problem.inserting.density == 1.0
    assert (problem.tolerance.position, problem.tolerance.orientation, problem.tolerance.overlap) == (
        1e-3, 1e-3, 1e-6)
    assert problem.name == "scenario"


def test_the_problem_carries_what_the_file_says():
    sc = parse_scenario(minimal(parts__inserting__density=2.5, parts__inserting__sensed_theta=0.95,
                                parts__inserting__name="bar", assembly__inserted_theta=0.25, name="task.1"))
    problem = sc.to_problem()
    assert problem.damping == 0.3
    assert (problem.workspace.width, problem.workspace.height) == (20.0, 10.0)
    assert problem.inserting_pose.as_array().tolist() == [-6.5, 2.0, 0.9]
    assert problem.inserted_pose.as_array().tolist() == [5.0, -1.0, 2.5]
    assert problem.sensed_theta("inserting") == 0.95
    assert problem.inserting.density == 2.5 and problem.inserting.name == "bar"
    assert problem.assembly.inserted_theta == 0.25
    assert problem.assembly.relative_pose.as_array().tolist() == [-2.0, 1.0, 0.0]
    assert problem.name == "task.1"
    np.testing.assert_array_equal(problem.inserting.vertices_local, [[0, 0], [3, 0], [3, 1], [0, 1]])
    # the slot block of docs/scenario.md: a 4 x 3 block less a 1.2 x 1.5 slot
    assert problem.inserted.area == pytest.approx(4 * 3 - 1.2 * 1.5, rel=1e-12)


def test_every_built_in_example_parses_and_is_a_valid_task():
    names = list_examples()
    assert DEFAULT_EXAMPLE in names
    for name, description in names.items():
        sc = load_example(name)
        assert sc.name == name
        data = yaml.safe_load(example_text(name))
        assert description == data["description"].strip().splitlines()[0]
        problem = sc.to_problem()
        assert problem.damping == data["damping"]
        assert problem.inserting_pose.as_array().tolist() == data["parts"]["inserting"]["pose"]
        assert problem.inserted_pose.as_array().tolist() == data["parts"]["inserted"]["pose"]


def test_parse_rejects_what_is_not_a_mapping():
    with pytest.raises(ScenarioError, match=r"^here: expected a mapping of keys at the top level, got list$"):
        parse_scenario([1, 2], "here")


def test_only_the_first_schema_problem_is_reported_with_a_count():
    data = minimal(damping=-1.0)
    data["parts"]["inserting"]["density"] = 0.0
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    message = str(info.value)
    assert message.startswith("damping: input should be greater than 0, got -1.0")
    assert message.endswith("(and 1 more problem)")


# ----------------------------------------------------------------------------------------------
# Every check, with its key path (docs/scenario.md, "Physical checks")
# ----------------------------------------------------------------------------------------------

SCHEMA_CASES = [
    # (changes, the message's start) -- refused while parsing
    (dict(parts__inserting__shape={"library": "rectangle"}), "parts.inserting: give exactly one of 'vertices' or 'shape'"),
    (dict(parts__inserted__holes=[[[1, 1], [2, 1], [2, 2]]]),
     "parts.inserted: 'holes' go with 'vertices', not with a library 'shape'"),
    (dict(parts__inserted__shape={"library": "slot_block", "width": "wide"}),
     "parts.inserted.shape: shape parameter 'width' must be a finite number, got 'wide'"),
    (dict(name="my task"), "name: expected letters, digits, '_', '-' or '.', got 'my task'"),
    (dict(tolerance__orientation=4.0), "tolerance.orientation: expected a number in [1e-09, 3.14159], got 4.0"),
    (dict(tolerance__overlap=1.0), "tolerance.overlap: expected a number in (0, 1), got 1.0"),
    (dict(parts__inserting__pose=[0.0, 1.0]), "parts.inserting.pose: list should have at least 3 items"),
    (dict(parts__inserting__vertices=[[math.cos(t), math.sin(t)] for t in np.linspace(0, 6.28, MAX_VERTICES + 1)]),
     f"parts.inserting: the part has {MAX_VERTICES + 1} vertices (holes included); at most {MAX_VERTICES} are allowed"),
]

CHECK_CASES = [
    # (changes, the message's start) -- refused when the problem is built
    (dict(parts__inserting__vertices=[[0, 0], [1, 1], [1, 0], [0, 1]]),
     "parts.inserting.vertices: part 'inserting': polygon self-intersects at (0.5, 0.5)"),
    (dict(parts__inserted__shape={"library": "slot_block", "widht": 4}),
     "parts.inserted.shape: shape 'slot_block': unknown parameter(s) widht"),
    (dict(parts__inserted__pose=[8.5, -1.0, 0.0]), "parts.inserted.pose: the part extends outside the workspace"),
    (dict(parts__inserting__pose=[-10.5, 0.0, 0.0]), "parts.inserting.pose: the part extends outside the workspace"),
    (dict(parts__inserting__pose=[3.0, -1.0, 0.0], parts__inserted__pose=[2.0, -1.5, 0.0]),
     "parts.inserted.pose: expected the inserted part clear of the inserting part at the start, got an overlap"),
    (dict(workspace={"width": 20.0, "height": 5.0}, parts__inserting__pose=[-6.5, -1.5, 0.0],
          parts__inserted__pose=[5.0, -1.5, 0.0]),
     "workspace: too small for the parts: the inserted part (radius"),
    (dict(assembly__relative_pose=[-1.0, 1.0, 0.0]), "assembly.relative_pose: the parts overlap when assembled"),
    (dict(assembly__relative_pose=[-2.0, 7.0, 0.0]),
     "assembly.relative_pose: the assembled inserting part lies outside the workspace"),
    # 1e-9 of the workspace size 20 is 2e-8 (scenario.RESOLUTION)
    (dict(tolerance__position=1.5e-8), "tolerance.position: expected at least 1e-09 of the workspace size (2e-08)"),
]


@pytest.mark.parametrize("changes, start", SCHEMA_CASES, ids=[c[1].split(":")[0] + f"-{i}" for i, c in
                                                              enumerate(SCHEMA_CASES)])
def test_schema_errors_start_with_their_key_path(changes, start):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(minimal(**changes))
    message = str(info.value)
    assert message.startswith(start), message
    assert "\n" not in message


@pytest.mark.parametrize("changes, start", CHECK_CASES, ids=[c[1].split(":")[0] + f"-{i}" for i, c in
                                                            enumerate(CHECK_CASES)])
def test_physical_checks_name_their_key(changes, start):
    sc = parse_scenario(minimal(**changes))  # the schema accepts it
    with pytest.raises(ScenarioError) as info:
        sc.to_problem()
    message = str(info.value)
    assert message.startswith(start), message
    assert "\n" not in message


def test_a_tolerance_at_the_resolution_is_accepted():
    # exactly 1e-9 of the workspace size is the finest accepted
    problem = parse_scenario(minimal(tolerance__position=2e-8)).to_problem()
    assert problem.tolerance.position == 2e-8


def test_a_damping_rate_out_of_range_names_the_part():
    # docs/scenario.md, Limits: k/rho in [1e-100, 1e100] for both parts
    sc = parse_scenario(minimal(parts__inserted__density=1e-101, damping=1e-0))
    with pytest.raises(FieldAssemblyError, match=r"^damping: k/rho = 1e\+101 for the inserted part"):
        sc.to_problem()


# ----------------------------------------------------------------------------------------------
# TOML and YAML; the echo
# ----------------------------------------------------------------------------------------------


def toml_text(data: dict) -> str:
    """A TOML rendering of plain scenario data: nested mappings as tables, the rest as inline values."""

    def value(v) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{" + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + "}"
        raise TypeError(type(v))

    lines: list[str] = []

    def table(prefix: str, node: dict) -> None:
        plain = {k: v for k, v in node.items() if not isinstance(v, dict)}
        nested = {k: v for k, v in node.items() if isinstance(v, dict)}
        if prefix and plain:
            lines.append(f"[{prefix}]")
        lines.extend(f"{k} = {value(v)}" for k, v in plain.items())
        for k, v in nested.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", data)
    return "\n".join(lines) + "\n"


def same_problem(a, b) -> None:
    """Assert two problems describe the same task, field by field."""
    for role in ("inserting", "inserted"):
        pa, pb = a.part(role), b.part(role)
        np.testing.assert_array_equal(pa.vertices_local, pb.vertices_local)
        assert len(pa.holes_local) == len(pb.holes_local)
        for ha, hb in zip(pa.holes_local, pb.holes_local):
            np.testing.assert_array_equal(ha, hb)
        assert (pa.density, pa.name) == (pb.density, pb.name)
        assert a.pose(role) == b.pose(role) and a.sensed_theta(role) == b.sensed_theta(role)
    assert (a.damping, a.workspace, a.assembly, a.tolerance, a.name, a.contact) == (
        b.damping, b.workspace, b.assembly, b.tolerance, b.name, b.contact)


@pytest.mark.parametrize("name", sorted(list_examples()))
def test_toml_and_yaml_give_the_same_scenario(tmp_path, name):
    data = yaml.safe_load(example_text(name))
    (tmp_path / "s.yaml").write_text(example_text(name), encoding="utf-8")
    (tmp_path / "s.toml").write_text(toml_text(data), encoding="utf-8")
    from_yaml, from_toml = load_scenario(tmp_path / "s.yaml"), load_scenario(tmp_path / "s.toml")
    assert from_toml == from_yaml
    same_problem(from_toml.to_problem(), from_yaml.to_problem())


@pytest.mark.parametrize("name", sorted(list_examples()))
def test_the_echo_reproduces_the_same_problem_and_plan(tmp_path, name):
    sc = load_example(name)
    echo = sc.echo()
    again = parse_scenario(json.loads(json.dumps(echo)))  # through report.json's JSON
    assert again == sc
    same_problem(again.to_problem(), sc.to_problem())
    assert plan_assembly(again.to_problem(), again.planner_settings()).table() == \
        plan_assembly(sc.to_problem(), sc.planner_settings()).table()
    # and through a YAML file, as `examples --export` and the counterexample files write it
    (tmp_path / "echo.yaml").write_text(yaml.safe_dump(echo), encoding="utf-8")
    assert load_scenario(tmp_path / "echo.yaml") == sc
