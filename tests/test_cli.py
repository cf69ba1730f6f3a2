"""The fieldassembly command, called through main(): outputs, listings, and every bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from fieldassembly.cli import main
from fieldassembly.outputs import MANIFEST
from fieldassembly.scenario import DEFAULT_EXAMPLE, example_text, list_examples, load_scenario
from fieldassembly.jobs import OUTPUT_FILES

BASE = yaml.safe_load(example_text("rectangle_in_slot"))


def write(tmp_path: Path, data, name: str = "scenario.yaml") -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data), encoding="utf-8")
    return path


def with_change(path: list[str], value):
    data = json.loads(json.dumps(BASE))
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_run_default_writes_all_outputs(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", "--out", str(out)])
    assert code == 0
    # the default scenario has an uncertainty section, so Figure 6 comes too
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES + ("preimage.png", MANIFEST))
    assert sorted(json.loads((out / MANIFEST).read_text())["files"]) == sorted(OUTPUT_FILES + ("preimage.png",))
    assert "uncertainty" in json.loads((out / "report.json").read_text())
    report = json.loads((out / "report.json").read_text())
    assert report["success"] is True
    assert report["scenario"]["name"] == DEFAULT_EXAMPLE
    assert {"scenario", "plan", "execution", "errors", "success", "warnings"} <= set(report)
    assert len(report["execution"]["stages"]) == len(report["plan"]["stages"])
    text = capsys.readouterr().out
    assert "centering" in text and "SUCCESS" in text
    assert not list(tmp_path.glob(".out.partial-*"))


def test_run_json_and_example(tmp_path, capsys):
    code = main(["run", "--example", "asymmetric_pair", "--out", str(tmp_path / "o"), "--no-gif", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["plan"]["pushes"] == 2 and report["success"]
    assert not (tmp_path / "o" / "assembly.gif").exists()


def test_plan_and_validate(tmp_path, capsys):
    path = write(tmp_path, BASE)
    assert main(["plan", str(path)]) == 0
    assert "horizontal push" in capsys.readouterr().out
    assert main(["plan", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["feasible"] is True
    assert main(["validate", str(path)]) == 0
    assert "valid scenario" in capsys.readouterr().out


def test_examples_list_and_export(tmp_path, capsys):
    assert main(["examples"]) == 0
    listing = capsys.readouterr().out
    for name in list_examples():
        assert name in listing
    assert len(list_examples()) >= 7
    target = tmp_path / "mine.yaml"
    assert main(["examples", "--export", "dovetail", "--to", str(target)]) == 0
    assert load_scenario(target).name == "dovetail"


def test_toml_is_accepted_and_yaml_exponents_are_floats(tmp_path):
    toml = """
damping = 0.3
[workspace]
width = 20.0
height = 10.0
[parts.inserting]
vertices = [[0, 0], [3, 0], [3, 1], [0, 1]]
pose = [-6.5, 2.0, 0.9]
[parts.inserted]
shape = {library = "slot_block", width = 4, height = 3, slot_width = 1.2, slot_depth = 1.5}
pose = [5.0, -1.0, 2.5]
[assembly]
relative_pose = [-2.0, 1.0, 0.0]
"""
    sc = load_scenario(write(tmp_path, toml, "s.toml"))
    assert sc.damping == 0.3
    text = example_text("rectangle_in_slot").replace("position: 1.0e-3", "position: 1e-3")
    assert load_scenario(write(tmp_path, text)).tolerance.position == 1e-3


BAD_INPUTS = [
    ("malformed YAML", "damping: [0.3\nworkspace: {", "malformed YAML at line"),
    ("unknown key", with_change(["parts", "inserting", "colour"], "red"), "parts.inserting.colour: unknown key"),
    ("unknown top key", with_change(["dampng"], 0.3), "dampng: unknown key"),
    ("wrong type", with_change(["damping"], "slow"), "damping: input should be a valid number, got 'slow'"),
    ("wrong type bool", with_change(["workspace", "width"], True), "workspace.width: input should be a valid number"),
    ("missing key", with_change(["damping"], KeyError), "damping: missing required key"),
    ("non-finite", with_change(["parts", "inserted", "pose"], [5.0, float("nan"), 0.0]),
     "parts.inserted.pose.1: input should be a finite number"),
    ("negative density", with_change(["parts", "inserting", "density"], -1.0),
     "parts.inserting.density: input should be greater than 0, got -1.0"),
    ("invalid polygon", with_change(["parts", "inserting", "vertices"], [[0, 0], [1, 1], [1, 0], [0, 1]]),
     "parts.inserting.vertices: part 'inserting': polygon self-intersects at (0.5, 0.5)"),
    ("bad shape parameter", with_change(["parts", "inserted", "shape"], {"library": "slot_block", "widht": 4}),
     "parts.inserted.shape: shape 'slot_block': unknown parameter(s) widht"),
    ("same half plane", with_change(["parts", "inserted", "pose"], [-8.0, -2.5, 0.0]),
     "parts: both parts start in the left half plane"),
    ("over the dividing line", with_change(["parts", "inserting", "pose"], [-1.0, 2.0, 0.0]),
     "parts.inserting.pose: the part lies over the dividing line x = 0"),
    ("overlapping start", {**BASE, "parts": {
        "inserting": {**BASE["parts"]["inserting"], "pose": [3.0, -1.0, 0.0]},
        "inserted": {**BASE["parts"]["inserted"], "pose": [2.0, -1.5, 0.0]}}},
     "parts: the parts overlap at the start"),
    ("assembly overlap", with_change(["assembly", "relative_pose"], [-1.0, 1.0, 0.0]),
     "assembly.relative_pose: the parts overlap when assembled"),
    ("workspace too small", {**BASE, "workspace": {"width": 20.0, "height": 5.0}, "parts": {
        "inserting": {**BASE["parts"]["inserting"], "pose": [-6.5, -1.5, 0.0]},
        "inserted": {**BASE["parts"]["inserted"], "pose": [5.0, -1.5, 0.0]}}},
     "workspace: too small for the parts"),
]


@pytest.mark.parametrize("label, data, words", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
@pytest.mark.parametrize("command", ["run", "validate"])
def test_bad_input_is_one_line_exit_2_and_no_output(tmp_path, capsys, label, data, words, command):
    path = write(tmp_path, data)
    out = tmp_path / "out"
    args = [command, str(path)] + (["--out", str(out)] if command == "run" else [])
    assert main(args) == 2
    captured = capsys.readouterr()
    lines = [l for l in captured.err.splitlines() if l.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: ")
    assert words in lines[0]
    assert "Traceback" not in captured.err
    assert not out.exists()
    assert not list(tmp_path.glob(".out*"))


def test_scenario_and_example_together_is_an_error(tmp_path, capsys):
    path = write(tmp_path, BASE)
    assert main(["plan", str(path), "--example", "dovetail"]) == 2
    assert "not both" in capsys.readouterr().err


def test_unknown_example(capsys):
    assert main(["plan", "--example", "nope"]) == 2
    assert "unknown example 'nope'" in capsys.readouterr().err


def test_missing_file(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "absent.yaml")]) == 2
    assert "cannot read the scenario file" in capsys.readouterr().err


def test_failed_run_keeps_no_partial_directory(tmp_path, monkeypatch, capsys):
    import fieldassembly.viz.assembly as viz

    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(viz, "plot_fields", boom)
    # an unexpected exception is a bug: one line, exit 3, and nothing left behind
    assert main(["run", "--out", str(tmp_path / "out"), "--no-gif"]) == 3
    err = capsys.readouterr().err
    assert err.startswith("internal error (RuntimeError: disk full)") and len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()
    assert list(tmp_path.iterdir()) == []
    # with --debug the traceback is shown
    assert main(["--debug", "run", "--out", str(tmp_path / "out"), "--no-gif"]) == 3
    assert "Traceback" in capsys.readouterr().err


def test_orient_command(tmp_path, capsys):
    out = tmp_path / "orient"
    assert main(["orient", "--shape", "rectangle:width=2,height=1", "--target", "0.5", "--out", str(out),
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    names = [s["strategy"] for s in data["strategies"]]
    assert names == ["curl", "squeeze", "elliptic", "radial_gravity"]
    curl = data["strategies"][0]
    assert curl["reaches_target"] and curl["coverage"] == 1.0 and curl["needs_sensing"]
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "orientation.png", "strategies.json", "strategies.md"]


@pytest.mark.parametrize("args, words", [
    (["--shape", "blob", "--target", "1"], "unknown library shape 'blob'"),
    (["--shape", "peg:width", "--target", "1"], "expected key=value"),
    (["--example", "dovetail", "--part", "other", "--target", "1"], "--part: expected 'inserting' or 'inserted'"),
    (["--shape", "peg", "--example", "dovetail", "--target", "1"], "not both"),
])
def test_orient_bad_input(capsys, args, words):
    assert main(["orient", *args]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err
