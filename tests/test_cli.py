"""The fieldassembly command, called through main(): outputs, listings, and every bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from fieldassembly.app.cli import main
from fieldassembly.app.jobs.run import OUTPUT_FILES
from fieldassembly.io.outputs import MANIFEST
from fieldassembly.io.scenario import DEFAULT_EXAMPLE, example_text, list_examples, load_scenario

BASE = yaml.safe_load(example_text("rectangle_in_slot"))
BASE.pop("feedback")   # the default example open loop: these cases need its failures under errors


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


@pytest.mark.slow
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
    # a flush fit: P1 is pressed onto the seat by the dock, and report.json says so (issue 11, acceptance 5)
    contact = report["contact"]
    assert contact == report["execution"]["contact"]
    assert contact["touched"] and contact["pair"] == "seated" and contact["first_stage"] == "horizontal push"
    assert contact["final"] and all(p["impulse"] > 0 for p in contact["final"])
    assert 0 < contact["max_penetration"] <= 1.1 * contact["slop"]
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
    ("overlapping start", {**BASE, "parts": {
        "inserting": {**BASE["parts"]["inserting"], "pose": [3.0, -1.0, 0.0]},
        "inserted": {**BASE["parts"]["inserted"], "pose": [2.0, -1.5, 0.0]}}},
     "parts.inserted.pose: expected the inserted part clear of the inserting part at the start"),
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


@pytest.mark.slow
def test_failed_run_keeps_no_partial_directory(tmp_path, monkeypatch, capsys):
    import fieldassembly.app.viz.assembly as viz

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


@pytest.mark.slow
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


# ---- the viewer: run --no-viewer, view, and the Monte Carlo pages ------------------------------------


def embedded_data(page: Path) -> dict:
    """The JSON a viewer page carries (fieldassembly.app.viz.viewer.render_viewer_html)."""
    text = page.read_text(encoding="utf-8")
    tag = '<script type="application/json" id="viewer-data">'
    start = text.index(tag) + len(tag)
    return json.loads(text[start:text.index("</script>", start)])


def manifest_files(folder: Path) -> list[str]:
    return json.loads((folder / MANIFEST).read_text())["files"]


def tree(root: Path) -> dict:
    return {p.relative_to(root).as_posix(): p.read_bytes() if p.is_file() else None for p in sorted(root.rglob("*"))}


@pytest.fixture(scope="module")
def quiet_run(tmp_path_factory):
    """A run's outputs without the viewer page (and without figures, for speed)."""
    out = tmp_path_factory.mktemp("run") / "out"
    assert main(["run", "--out", str(out), "--no-gif", "--no-viewer"]) == 0
    return out


def copy_of(folder: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(folder, to)
    return to


@pytest.mark.slow
def test_no_viewer_leaves_the_page_out_and_view_rebuilds_it(quiet_run, tmp_path, capsys):
    out = copy_of(quiet_run, tmp_path / "out")
    assert not (out / "viewer.html").exists() and "viewer.html" not in manifest_files(out)
    assert main(["view", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    page = out / "viewer.html"
    assert "viewer.html" in manifest_files(out)
    # the page shows the poses of report.json at every stage boundary (the data keeps 12 digits)
    data, report = embedded_data(page), json.loads((out / "report.json").read_text())
    for i, stage in enumerate(report["execution"]["stages"]):
        k = data["stages"][i]["end_frame"]
        for role in ("inserting", "inserted"):
            assert data["frames"]["poses"][role][k] == pytest.approx(stage["end_poses"][role], abs=1e-9)
    # the page is never replaced unasked; --overwrite replaces only it
    before = tree(out)
    assert main(["view", str(out)]) == 2
    assert "already exists (this run's viewer page); add --overwrite" in capsys.readouterr().err
    assert tree(out) == before
    assert main(["view", str(out / "report.json"), "--overwrite"]) == 0
    assert sorted(tree(out)) == sorted(before)
    # elsewhere, as a new file only
    assert main(["view", str(out), "--out", str(tmp_path / "copy.html")]) == 0
    assert embedded_data(tmp_path / "copy.html") == data
    assert main(["view", str(out), "--out", str(tmp_path / "copy.html")]) == 2
    assert "already exists" in capsys.readouterr().err
    # the page is the run's own output: a later run --overwrite --no-viewer removes it
    assert main(["run", "--out", str(out), "--no-gif", "--no-viewer", "--overwrite"]) == 0
    assert not page.exists()


def _tampered(report: dict) -> dict:
    report["execution"]["stages"][-1]["end_poses"]["inserting"][0] += 1e-6
    return report


def _bad_scenario(report: dict) -> dict:
    report["scenario"]["damping"] = "slow"
    return report


@pytest.mark.parametrize("change, argv, words", [
    (_tampered, [], "execution.stages[2].end_poses.inserting: the run re-executed from the report's scenario"),
    (_bad_scenario, [], "damping: input should be a valid number, got 'slow'"),
    (lambda r: {"scenario": r["scenario"]}, [], "is not a report of 'fieldassembly run'"),
    (None, ["--copy"], "is written into a folder of 'fieldassembly run' outputs, and this one is refused"),
], ids=["tampered pose", "bad scenario", "a preimage-like report", "a folder that is not a run's"])
def test_view_bad_input_is_one_line_exit_2_and_nothing_written(quiet_run, tmp_path, capsys, change, argv, words):
    out = copy_of(quiet_run, tmp_path / "out")
    if change is not None:
        (out / "report.json").write_text(json.dumps(change(json.loads((out / "report.json").read_text()))))
    if argv == ["--copy"]:
        # report.json copied into a folder of the user's: the page goes there only with --out
        (tmp_path / "mine").mkdir()
        (tmp_path / "mine" / "report.json").write_bytes((out / "report.json").read_bytes())
        out, argv = tmp_path / "mine", []
    before = tree(tmp_path)
    assert main(["view", str(out), *argv]) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], lines
    assert tree(tmp_path) == before


def _gain_error_scenario(tmp_path: Path, guarantee: bool) -> Path:
    # the push gain off by 2%: almost every trial stops short of the slot (issue 11)
    data = json.loads(json.dumps(BASE))
    data.setdefault("monte_carlo", {})["field_error"] = {"push": 0.02}
    if not guarantee:
        data.pop("uncertainty")
    return write(tmp_path, data, f"gain_{guarantee}.yaml")


@pytest.mark.slow
def test_montecarlo_writes_viewer_pages_of_failed_trials(tmp_path, capsys):
    from collections import Counter

    from fieldassembly.app.jobs.montecarlo import MAX_FAILURE_PAGES

    mc = tmp_path / "mc"
    assert main(["montecarlo", str(_gain_error_scenario(tmp_path, False)), "--trials", "5", "--out", str(mc)]) == 0
    assert "viewer pages of failed trials" in capsys.readouterr().out
    summary = json.loads((mc / "summary.json").read_text())
    pages = summary["viewers"]
    causes = Counter(p["cause"] for p in pages)
    assert pages and sum(summary["failures"].values()) > len(pages)
    assert all(n <= MAX_FAILURE_PAGES for n in causes.values())
    for p in pages:
        path = mc / p["page"]
        assert p["page"].startswith("failed_trials/") and p["page"] in manifest_files(mc)
        data = embedded_data(path)
        assert data["name"].endswith(f"Monte Carlo trial {p['trial']}")
        assert data["outcome"]["warnings"][0].startswith(f"Monte Carlo trial {p['trial']} (seed ")
        assert repr(p["cause"]) in data["outcome"]["warnings"][0]
    # the pages are of the first failing trials of each cause, as the store records them
    import sqlite3

    con = sqlite3.connect(mc / "results.sqlite")
    try:
        rows = con.execute("SELECT trial, cause FROM trials WHERE point = 0 ORDER BY trial").fetchall()
    finally:
        con.close()
    first: dict[str, list[int]] = {}
    for trial, cause in rows:
        if cause and len(first.setdefault(cause, [])) < MAX_FAILURE_PAGES:
            first[cause].append(trial)
    assert sorted(p["trial"] for p in pages) == sorted(t for ts in first.values() for t in ts)
    # --no-viewer writes none
    assert main(["montecarlo", str(_gain_error_scenario(tmp_path, False)), "--trials", "5", "--no-viewer",
                 "--out", str(tmp_path / "bare")]) == 0
    assert json.loads((tmp_path / "bare" / "summary.json").read_text())["viewers"] == []
    assert not list((tmp_path / "bare").rglob("*.html"))


def _oversized_disk_scenario(tmp_path: Path) -> Path:
    # a guaranteed disk 40 times the default's, and sensing errors that start the final push inside it but end it
    # outside the tolerance: counterexamples within the guarantee's model (no error of the final push itself; a
    # push-gain error would put them outside it, counted apart)
    data = json.loads(json.dumps(BASE))
    data["uncertainty"].update(position_uncertainty=2e-2, orientation_uncertainty=5e-3, velocity_uncertainty=2e-3)
    data.setdefault("monte_carlo", {})["sensing_error"] = {"distribution": "bounded", "scale": 1.5e-3}
    return write(tmp_path, data, "oversized.yaml")


@pytest.mark.slow
def test_montecarlo_writes_a_viewer_page_beside_each_counterexample(tmp_path):
    mc = tmp_path / "mc"
    assert main(["montecarlo", str(_oversized_disk_scenario(tmp_path)), "--trials", "3", "--out", str(mc)]) == 0
    summary = json.loads((mc / "summary.json").read_text())
    saved = sorted(Path(p).relative_to(mc).as_posix() for p in summary["guarantee"]["counterexamples"])
    assert saved and sorted(p["page"] for p in summary["viewers"]) == sorted(s[:-len("yaml")] + "html" for s in saved)
    for name in saved:
        page = mc / (name[:-len("yaml")] + "html")
        assert page.is_file() and page.relative_to(mc).as_posix() in manifest_files(mc)

