"""Hostile and careless input: every case gives its documented exit code and one line, leaves the file
system exactly as it was, and finishes within its budget (docs/scenario.md, Limits; README, exit codes).

The cases are those of issue 9 (each listed there is here) plus others of the same kinds. Each runs
``main`` in a scratch folder that is also the current folder and the home folder; the folder's
whole content (paths, link targets, bytes) is snapshotted before and after.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from fieldassembly.app.cli import main
from fieldassembly.errors import InvalidFieldError, ScenarioError, SimulationError
from fieldassembly.io.loading import MAX_NODES, parse_yaml
from fieldassembly.io.outputs import MANIFEST, PARTIAL_MARKER
from fieldassembly.io.scenario import MAX_VERTICES, example_text
from tests.conftest import contact_free_example, snapshot

BASE = yaml.safe_load(example_text("rectangle_in_slot"))
BASE.pop("feedback")   # the default example open loop: these cases need its failures under errors
HANG_GUARD_S = 60
"""Liveness guard per case: a case still running after this is a hang (no case needs a second)."""


def changed(path: list, value) -> dict:
    data = json.loads(json.dumps(BASE))
    node = data
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    return data


def write(root: Path, name: str, content) -> str:
    path = root / name
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content if isinstance(content, str) else yaml.safe_dump(content), encoding="utf-8")
    return name


def alias_bomb() -> str:
    """A 'billion laughs' YAML file of about 1 KB: 9^9 strings once its aliases are expanded."""
    lines = ['damping: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(8):
        lines.append(f"k{i}: &{chr(98 + i)} [" + ", ".join([f"*{chr(97 + i)}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def deep_nesting(depth: int = 20_000) -> str:
    return "damping: " + "[" * depth + "]" * depth + "\n"


# (id, files to create {name: content}, argv, exit code, words in the one line)
CASES = [
    # 1. --out must never delete what is there
    ("preimage into the current folder", {}, ["preimage", "--out", "."], 2, "is the current folder"),
    ("preimage into the parent folder", {}, ["preimage", "--out", ".."], 2, "is the current folder or one of its"),
    ("run into a file", {}, ["run", "--out", "notes.txt"], 2, "is a file, not a folder"),
    ("run into a symlink", {}, ["run", "--out", "link_to_data"], 2, "is a symbolic link"),
    ("plain run into a user's ./out", {}, ["run"], 2, "holds files this tool did not write"),
    ("run into a user's folder", {}, ["run", "--out", "data"], 2, "holds files this tool did not write"),
    ("run --overwrite into a user's folder", {}, ["run", "--out", "data", "--overwrite"], 2,
     "holds files this tool did not write"),
    ("orient into the home folder", {}, ["orient", "--shape", "rectangle", "--target", "1", "--out", "{home}"], 2,
     "is the home folder"),
    ("orient into the current folder by name", {}, ["orient", "--shape", "rectangle", "--target", "1", "--out",
                                                     "{root}"], 2, "is the current folder"),
    ("preimage into the root", {}, ["preimage", "--out", "/"], 2, "is the filesystem root"),
    ("montecarlo into a user's results", {}, ["montecarlo", "--trials", "5", "--out", "results"], 2,
     "holds files this tool did not write"),
    ("montecarlo --overwrite into a user's results", {}, ["montecarlo", "--trials", "5", "--out", "results",
                                                          "--overwrite"], 2, "holds files this tool did not write"),
    ("sweep into a user's results", {}, ["sweep", "-g", "damping=0.3", "--trials", "5", "--out", "results"], 2,
     "holds files this tool did not write"),
    ("export over a user's file", {}, ["examples", "--export", "dovetail", "--to", "notes.txt"], 2,
     "already exists"),
    ("export through a symlink", {}, ["examples", "--export", "dovetail", "--to", "link_to_data"], 2,
     "already exists"),
    # 2. bounded resources
    ("a 1 KB alias bomb", {"bomb.yaml": alias_bomb()}, ["validate", "bomb.yaml"], 2,
     f"more than {MAX_NODES} values once its aliases are expanded"),
    ("20000-deep nesting", {"deep.yaml": deep_nesting()}, ["validate", "deep.yaml"], 2, "nested more than 64"),
    ("deep TOML nesting", {"deep.toml": "damping = " + "[" * 500 + "]" * 500 + "\n"}, ["validate", "deep.toml"], 2,
     "nested"),
    ("a recursive alias", {"rec.yaml": "damping: &a [*a]\n"}, ["validate", "rec.yaml"], 2, "recursive YAML alias"),
    ("too many vertices", {"many.yaml": changed(["parts", "inserting", "vertices"],
                                                np.round(np.c_[np.cos(np.linspace(0, 6.28, MAX_VERTICES + 1,
                                                                                  endpoint=False)),
                                                               np.sin(np.linspace(0, 6.28, MAX_VERTICES + 1,
                                                                                  endpoint=False))],
                                                         6).tolist())},
     ["validate", "many.yaml"], 2, f"at most {MAX_VERTICES} are allowed"),
    ("--workers above the CPU count", {}, ["montecarlo", "--trials", "5", "--out", "mc", "--workers", "4096"], 2,
     "add --oversubscribe"),
    ("a sweep of 1e10 grid points", {}, ["sweep", "-g", "damping=0.1:1:1e10", "--out", "sw"], 2,
     "COUNT must be a whole number"),
    ("a sweep beyond the point budget", {}, ["sweep", "-g", "damping=0.1:1:1000", "-g",
                                             "sensing_sigma=0:0.01:1000", "--out", "sw"], 2,
     "a sweep has at most 10000"),
    # 5-6. integrator and planner budgets
    ("rtol 1e-30", {"s.yaml": changed(["integrator"], {"rtol": 1e-30, "atol": 1e-300})}, ["run", "s.yaml"], 2,
     "integrator.rtol"),
    ("rtol and atol 1e300", {"s.yaml": changed(["integrator"], {"rtol": 1e300, "atol": 1e300})}, ["run", "s.yaml"],
     2, "integrator.rtol"),
    # the planner's time scales are limited to [1e-100, 1e100] (issue 21); at the edge the stage budget refuses
    ("rotation_tau 1e100 (plan)", {"s.yaml": changed(["planner"], {"rotation_tau": 1e100})}, ["plan", "s.yaml"], 2,
     "stage 'rotation': it would last"),
    ("rotation_tau 1e100 (validate)", {"s.yaml": changed(["planner"], {"rotation_tau": 1e100})},
     ["validate", "s.yaml"], 2, "the budget is 10000"),
    ("damping 1e10", {"s.yaml": changed(["damping"], 1e10)}, ["plan", "s.yaml"], 2, "stage 'centering'"),
    ("damping 1e-300", {"s.yaml": changed(["damping"], 1e-300)}, ["validate", "s.yaml"], 2,
     "expected a rate in [1e-100, 1e+100]"),
    ("relative pose 1e12", {"s.yaml": changed(["assembly", "relative_pose"], [1e12, 0.0, 0.0])},
     ["validate", "s.yaml"], 2, "assembled inserting part lies outside the workspace"),
    ("tolerance 1e-50", {"s.yaml": changed(["tolerance", "position"], 1e-50)}, ["plan", "s.yaml"], 2,
     "tolerance.position: expected at least 1e-09 of the workspace size"),
    ("velocity uncertainty 2.0", {"s.yaml": changed(["uncertainty", "velocity_uncertainty"], 2.0)},
     ["validate", "s.yaml"], 2, "uncertainty.velocity_uncertainty"),
    ("density 1e-320", {"s.yaml": changed(["parts", "inserting", "density"], 1e-320)}, ["validate", "s.yaml"], 2,
     "k/rho = inf for the inserting part"),
    ("density 1e300", {"s.yaml": changed(["parts", "inserting", "density"], 1e300)}, ["validate", "s.yaml"], 2,
     "expected a rate in"),
    ("a gain error of 90%", {"s.yaml": changed(["monte_carlo", "field_error"], {"push": 0.9})},
     ["validate", "s.yaml"], 2, "monte_carlo.field_error.push"),
    # 7. what used to end in a traceback
    ("a binary file", {"bin.yaml": bytes(range(256))}, ["validate", "bin.yaml"], 2, "is not UTF-8 text"),
    ("a Latin-1 file", {"latin.yaml": "name: caf\xe9\n".encode("latin-1")}, ["validate", "latin.yaml"], 2,
     "is not UTF-8 text"),
    ("NUL bytes", {"nul.yaml": "damping: 0.3\x00\n"}, ["validate", "nul.yaml"], 2, "contains NUL bytes"),
    ("/dev/zero", {}, ["validate", "/dev/zero"], 2, "is not a regular file"),
    ("a FIFO", {"fifo": "FIFO"}, ["validate", "fifo"], 2, "is not a regular file"),
    ("a folder as scenario", {}, ["plan", "data"], 2, "is a folder"),
    ("a missing file", {}, ["plan", "absent.yaml"], 2, "cannot read the scenario file"),
    ("a list as a key", {"key.yaml": "? [1, 2]\n: 3\n"}, ["validate", "key.yaml"], 2, "expected a text key"),
    ("a number as a key", {"key.yaml": "1: 3\n"}, ["validate", "key.yaml"], 2, "expected a text key"),
    ("a top-level list", {"list.yaml": "- 1\n- 2\n"}, ["validate", "list.yaml"], 2, "expected a mapping of keys"),
    ("an empty file", {"empty.yaml": ""}, ["validate", "empty.yaml"], 2, "expected a mapping of keys"),
    ("a python tag", {"py.yaml": "damping: !!python/object/apply:os.system [ls]\n"}, ["validate", "py.yaml"], 2,
     "could not determine a constructor"),
    ("1e400 overflows to inf", {"s.yaml": "damping: 1e400\n"}, ["validate", "s.yaml"], 2, "damping"),
    ("--seed -1", {}, ["montecarlo", "--seed", "-1", "--out", "mc"], 2, "--seed: expected an integer"),
    ("--trials 0", {}, ["montecarlo", "--trials", "0", "--out", "mc"], 2, "--trials: expected an integer"),
    ("--trials not a number", {}, ["montecarlo", "--trials", "many", "--out", "mc"], 2,
     "Invalid value for '--trials'"),
    ("--chunk-size 0", {}, ["montecarlo", "--chunk-size", "0", "--out", "mc"], 2, "--chunk-size"),
    ("--out an unwritable path", {}, ["run", "--out", "/proc/fieldassembly/out", "--no-gif"], 2,
     "cannot create the folder"),
    ("--out below a file", {}, ["run", "--out", "notes.txt/out", "--no-gif"], 2, "notes.txt"),
    ("examples --to /proc", {}, ["examples", "--export", "dovetail", "--to", "/proc/x/y.yaml"], 2,
     "cannot write there"),
    ("sweep damping=1e10,0.3", {}, ["sweep", "-g", "damping=1e10,0.3", "--trials", "5", "--out", "sw"], 2,
     "--grid damping=1e+10: stage 'centering'"),
    ("sweep damping=0", {}, ["sweep", "-g", "damping=0,0.3", "--trials", "5", "--out", "sw"], 2,
     "expected values in (0, inf]"),
    ("sweep with a repeated parameter", {}, ["sweep", "-g", "damping=0.3", "-g", "damping=0.4", "--out", "sw"], 2,
     "each parameter may appear once"),
    ("unknown example", {}, ["plan", "--example", "nope"], 2, "unknown example 'nope'"),
    ("unknown option", {}, ["run", "--bogus"], 2, "No such option"),
    ("orient --target nan", {}, ["orient", "--shape", "rectangle", "--target", "nan"], 2, "--target"),
    ("orient --damping 1e300", {}, ["orient", "--shape", "rectangle", "--target", "1", "--damping", "1e300"], 2,
     "--damping"),
    # the viewer: `view` reads a run's report.json, and refuses anything else before writing
    ("view a user's folder", {}, ["view", "data"], 2, "cannot read the report"),
    ("view a missing path", {}, ["view", "absent"], 2, "cannot read the report"),
    ("view a text file", {}, ["view", "notes.txt"], 2, "is not a JSON report"),
    ("view JSON that is no run report", {"r.json": '{"scenario": {}}'}, ["view", "r.json"], 2,
     "is not a report of 'fieldassembly run'"),
    ("view a FIFO", {"fifo": "FIFO"}, ["view", "fifo"], 2, "is not a regular file"),
    ("view /dev/zero", {}, ["view", "/dev/zero"], 2, "is not a regular file"),
    # 8. partial output
    ("montecarlo --backend bogus", {}, ["montecarlo", "--trials", "5", "--out", "mc", "--backend", "bogus"], 2,
     "--backend: expected one of local, dask"),
    ("--resume with nothing to resume", {}, ["montecarlo", "--trials", "5", "--out", "mc", "--resume"], 2,
     "no earlier run to resume"),
    ("--resume and --overwrite", {}, ["montecarlo", "--out", "mc", "--resume", "--overwrite"], 2, "not both"),
    # 10. silent acceptance
    ("YAML 1.1 sexagesimal 1:30", {"s.yaml": example_text("rectangle_in_slot").replace("damping: 0.3", "damping: 1:30")},
     ["validate", "s.yaml"], 2, "damping: input should be a valid number, got '1:30'"),
    ("yes is not a boolean", {"s.yaml": example_text("rectangle_in_slot") + "planner: {adjust: yes}\n"},
     ["validate", "s.yaml"], 2, "planner.adjust: input should be a valid boolean, got 'yes'"),
    ("on is not a boolean", {"s.yaml": example_text("rectangle_in_slot") + "planner: {adjust: on}\n"},
     ["validate", "s.yaml"], 2, "got 'on'"),
    ("a long string is not echoed", {"s.yaml": changed(["damping"], "x" * 100_000)}, ["validate", "s.yaml"], 2,
     "damping: input should be a valid number"),
    # the contact section (issue 11): bad values are bad input, and run writes nothing
    ("restitution above 1", {"s.yaml": example_text("rectangle_in_slot") + "contact: {restitution: 1.5}\n"},
     ["run", "s.yaml", "--out", "o"], 2, "contact.restitution: expected a number in [0, 1], got 1.5"),
    ("negative friction", {"s.yaml": example_text("rectangle_in_slot") + "contact: {friction: -0.1}\n"},
     ["run", "s.yaml", "--out", "o"], 2, "contact.friction: expected a finite number >= 0, got -0.1"),
    ("restitution NaN", {"s.yaml": example_text("rectangle_in_slot") + "contact: {restitution: .nan}\n"},
     ["run", "s.yaml", "--out", "o"], 2, "contact.restitution: input should be a finite number"),
    ("enabled is a boolean", {"s.yaml": example_text("rectangle_in_slot") + "contact: {enabled: maybe}\n"},
     ["run", "s.yaml", "--out", "o"], 2, "contact.enabled: input should be a valid boolean, got 'maybe'"),
]


def _guard(signum, frame):
    raise TimeoutError(f"a case ran longer than its {HANG_GUARD_S} s liveness guard")


SLOW_CASES = {"too many vertices", "--out an unwritable path", "--out below a file"}
"""Cases of the table that take seconds (they build parts or plan before the refusal): make test only."""


@pytest.mark.parametrize("label, files, argv, code, words",
                         [pytest.param(*c, marks=pytest.mark.slow) if c[0] in SLOW_CASES else c for c in CASES],
                         ids=[c[0] for c in CASES])
def test_hostile_input(scratch, capsys, label, files, argv, code, words):
    for name, content in files.items():
        if content == "FIFO":
            os.mkfifo(scratch / name)
        else:
            write(scratch, name, content)
    argv = [a.replace("{root}", str(scratch)).replace("{home}", str(scratch / "home")) for a in argv]
    before = snapshot(scratch)
    previous = signal.signal(signal.SIGALRM, _guard)
    signal.alarm(HANG_GUARD_S)
    try:
        result = main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert result == code, captured.err
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: ")
    assert words in lines[0], lines[0]
    assert "Traceback" not in captured.err and captured.out == ""
    assert len(lines[0]) < 700
    assert snapshot(scratch) == before


def test_the_long_string_is_not_in_the_message(scratch, capsys):
    write(scratch, "s.yaml", changed(["damping"], "y" * 100_000))
    assert main(["validate", "s.yaml"]) == 2
    assert "y" * 100 not in capsys.readouterr().err


# ---- acceptance 3: the alias bomb in its own process, with its peak memory ------------------------

CHILD = ("import sys\n"
         "from fieldassembly.app.cli import main\n"
         "code = main(sys.argv[1:])\n"
         "peak = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')][0].split()[1]\n"
         "print('peak_rss_kb', peak, file=sys.stderr)\n"
         "sys.exit(code)\n")
"""Runs the command line and reports its own peak resident memory (VmHWM: this process only)."""


def _child(args, cwd, timeout=HANG_GUARD_S):
    return subprocess.run([sys.executable, "-c", CHILD, *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def test_alias_bomb_is_refused_with_little_memory(tmp_path):
    (tmp_path / "bomb.yaml").write_text(alias_bomb())
    assert len(alias_bomb()) < 1100
    done = _child(["validate", "bomb.yaml"], tmp_path)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert "aliases are limited" in lines[0]
    rss_mb = int(lines[-1].split()[-1]) / 1024
    assert rss_mb < 200, f"peak RSS {rss_mb:.0f} MB"  # the acceptance bound: 200 MB (measured about 95 MB)


def test_a_two_million_vertex_file_is_refused_by_size(tmp_path):
    # about 52 MB, as in the issue: refused from its size alone, before it is read
    ring = ", ".join(f"[{i}.5, {i}.25]" for i in range(2_000_000))
    text = example_text("rectangle_in_slot").replace("vertices: [[0, 0], [3, 0], [3, 1], [0, 1]]",
                                                     f"vertices: [{ring}]")
    (tmp_path / "big.yaml").write_text(text)
    assert (tmp_path / "big.yaml").stat().st_size > 40e6
    done = _child(["validate", "big.yaml"], tmp_path)
    assert done.returncode == 2
    assert "scenario files are limited to 4194304 bytes" in done.stderr
    assert int(done.stderr.strip().splitlines()[-1].split()[-1]) / 1024 < 200


def test_the_size_limit_is_overridable(scratch, capsys, monkeypatch):
    write(scratch, "s.yaml", BASE)
    monkeypatch.setenv("FIELDASSEMBLY_MAX_SCENARIO_BYTES", "100")
    assert main(["validate", "s.yaml"]) == 2
    assert "limited to 100 bytes (set FIELDASSEMBLY_MAX_SCENARIO_BYTES" in capsys.readouterr().err
    monkeypatch.setenv("FIELDASSEMBLY_MAX_SCENARIO_BYTES", "100000")
    assert main(["validate", "s.yaml"]) == 0


# ---- YAML 1.2 ---------------------------------------------------------------------------------


@pytest.mark.parametrize("text, value", [
    ("1:30", "1:30"),     # YAML 1.1 read this as 90 (sexagesimal)
    ("017", 17),          # YAML 1.1: 15 (octal)
    ("0o17", 15),         # YAML 1.2 octal
    ("0x1F", 31),
    ("yes", "yes"), ("on", "on"), ("no", "no"), ("off", "off"),  # YAML 1.1 booleans
    ("true", True), ("False", False),
    ("1e3", 1000.0), ("-1.5e-3", -0.0015), (".5", 0.5), ("1_000", "1_000"), ("2001-12-14", "2001-12-14"),
    ("~", None), ("null", None),
])
def test_yaml_1_2_scalars(text, value):
    # reference: the YAML 1.2.2 specification, section 10.3 (core schema)
    assert parse_yaml(f"a: {text}") == {"a": value}


def test_merge_keys_are_accepted_and_duplicates_refused(scratch):
    data = parse_yaml("base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  y: 3\n")
    assert data["c"] == {"x": 1, "y": 3}
    text = ("part: &part\n  density: 1.0\n  pose: [0, 0, 0]\n" + example_text("rectangle_in_slot"))
    text = text.replace("    density: 1.0\n    pose: [-6.5, 2.0, 0.9]", "    <<: *part\n    pose: [-6.5, 2.0, 0.9]")
    with pytest.raises(ScenarioError, match="part: unknown key"):
        from fieldassembly.io.scenario import parse_scenario

        parse_scenario(parse_yaml(text))
    with pytest.raises(ScenarioError, match="a: duplicate key"):
        parse_yaml("a: 1\na: 2\n")


def test_a_merged_scenario_validates(scratch, capsys):
    text = example_text("rectangle_in_slot").replace(
        "tolerance: {position: 1.0e-3, orientation: 1.0e-3}",
        "defaults: &tol {position: 1.0e-3}\ntolerance:\n  <<: *tol\n  orientation: 1.0e-3")
    text = text.replace("defaults: &tol {position: 1.0e-3}\n", "")
    text = text.replace("tolerance:\n  <<: *tol", "tolerance: &tol2\n  position: 1.0e-3\n  <<: {orientation: 1.0e-3}")
    write(scratch, "m.yaml", text)
    assert main(["validate", "m.yaml"]) == 0, capsys.readouterr().err


# ---- outputs: overwrite only our own, clean partials ------------------------------------------------


@pytest.mark.slow
def test_overwrite_replaces_only_this_commands_outputs(scratch, capsys):
    out = scratch / "mine"
    assert main(["run", "--out", "mine", "--no-gif"]) == 0
    first = snapshot(out)
    assert main(["run", "--out", "mine", "--no-gif"]) == 2
    assert "add --overwrite" in capsys.readouterr().err
    assert snapshot(out) == first
    # the gif is added on the second run and recorded; nothing else is touched
    assert main(["run", "--out", "mine", "--overwrite"]) == 0
    manifest = json.loads((out / MANIFEST).read_text())
    assert "assembly.gif" in manifest["files"] and (out / "assembly.gif").exists()
    assert main(["run", "--out", "mine", "--overwrite", "--no-gif"]) == 0
    assert not (out / "assembly.gif").exists()
    # another command's outputs are not ours to replace
    assert main(["preimage", "--out", "mine", "--overwrite"]) == 2
    assert "not of 'preimage'" in capsys.readouterr().err
    # a user's file dropped in makes the folder off-limits
    (out / "my_notes.txt").write_text("mine\n")
    before = snapshot(scratch)
    assert main(["run", "--out", "mine", "--overwrite", "--no-gif"]) == 2
    assert snapshot(scratch) == before


@pytest.mark.slow
def test_a_symlink_inside_our_outputs_is_replaced_not_followed(scratch):
    assert main(["run", "--out", "mine", "--no-gif"]) == 0
    target = scratch / "thesis.tex"
    before = target.read_bytes()
    (scratch / "mine" / "report.json").unlink()
    (scratch / "mine" / "report.json").symlink_to(target)
    assert main(["run", "--out", "mine", "--no-gif", "--overwrite"]) == 0
    assert target.read_bytes() == before
    assert not (scratch / "mine" / "report.json").is_symlink()


@pytest.mark.slow
def test_a_stale_partial_folder_is_cleaned_and_a_users_is_not(scratch):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = scratch / f".mine.partial-{dead}-abc123"
    stale.mkdir()
    (stale / PARTIAL_MARKER).write_text("")
    (stale / "report.json").write_text("{}")
    lookalike = scratch / f".mine.partial-{dead}-users"
    lookalike.mkdir()
    (lookalike / "precious.txt").write_text("not ours: no marker\n")
    assert main(["run", "--out", "mine", "--no-gif"]) == 0
    assert not stale.exists()
    assert (lookalike / "precious.txt").read_text() == "not ours: no marker\n"


def test_montecarlo_backend_error_leaves_nothing(scratch, capsys):
    before = snapshot(scratch)
    assert main(["montecarlo", "--trials", "5", "--out", "mc", "--backend", "bogus"]) == 2
    assert snapshot(scratch) == before
    assert main(["montecarlo", "--trials", "5", "--out", "mc"]) == 0


# ---- exit codes of every command ---------------------------------------------------------------


def _exit_code_files(scratch) -> None:
    failing = changed(["parts", "inserting", "sensed_theta"], 0.95)  # the planner turns by the wrong angle
    write(scratch, "fail.yaml", failing)
    # trials sense without error but the push gain is off by 2%: almost every trial misses (issue 11)
    write(scratch, "gain.yaml", changed(["monte_carlo", "field_error"], {"push": 0.02}))
    write(scratch, "bad.yaml", {"damping": "x"})


_slow = pytest.mark.slow
EXIT_CODES = [  # (argv, exit code); the commands that simulate run in make test only
    (["plan"], 0), (["validate", "fail.yaml"], 0), (["examples"], 0),
    pytest.param(["run", "--out", "r", "--no-gif"], 0, marks=_slow),
    pytest.param(["run", "fail.yaml", "--out", "f", "--no-gif"], 1, marks=_slow),
    pytest.param(["preimage", "--out", "p"], 0, marks=_slow),
    pytest.param(["orient", "--shape", "rectangle", "--target", "1"], 0, marks=_slow),
    pytest.param(["montecarlo", "--trials", "20", "--out", "m"], 0, marks=_slow),
    pytest.param(["montecarlo", "gain.yaml", "--trials", "20", "--out", "m2", "--min-success", "0.5"], 1, marks=_slow),
    pytest.param(["sweep", "-g", "damping=0.3", "--trials", "10", "--out", "s"], 0, marks=_slow),
]


@pytest.mark.parametrize("args, code", EXIT_CODES, ids=lambda v: " ".join(v) if isinstance(v, list) else str(v))
def test_exit_codes_of_every_command(scratch, capsys, args, code):
    _exit_code_files(scratch)
    assert main(args) == code, (args, capsys.readouterr().err)


@pytest.mark.parametrize("command", ["run", "plan", "validate", "preimage", "montecarlo", "sweep", "orient"])
def test_every_command_refuses_a_bad_file_in_one_line_with_exit_2(scratch, capsys, command):
    _exit_code_files(scratch)
    extra = {"montecarlo": ["--out", "x"], "sweep": ["-g", "damping=0.3", "--out", "x"],
             "orient": ["--target", "1"]}.get(command, [])
    assert main([command, "bad.yaml", *extra]) == 2, command
    assert capsys.readouterr().err.count("\n") == 1


def test_exporting_an_unknown_example_exits_2(scratch):
    assert main(["examples", "--export", "nope"]) == 2


# ---- interruption ---------------------------------------------------------------------------


def _wait_for(predicate, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return False


def _rows(db: Path):
    con = sqlite3.connect(db)
    try:
        return con.execute("SELECT * FROM trials ORDER BY point, trial").fetchall()
    finally:
        con.close()


def _chunks(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=0.2)
        try:
            return con.execute("SELECT COUNT(*) FROM chunks").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


@pytest.mark.slow
def test_sigint_stops_two_workers_and_resume_completes_the_table(tmp_path):
    scenario = str(contact_free_example(tmp_path, "asymmetric_pair"))
    args = ["montecarlo", scenario, "--trials", "8000", "--chunk-size", "250",
            "--seed", "5", "--workers", "2"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "fieldassembly.app.cli", *args, "--out", "cut"], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    db = tmp_path / "cut" / "results.sqlite"
    assert _wait_for(lambda: _chunks(db) >= 4 or proc.poll() is not None, 300)
    assert proc.poll() is None, "the run finished before it could be interrupted"
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    stopped = time.monotonic() - sent
    print(f"SIGINT to exit: {stopped:.2f} s")  # acceptance 4: within 2 s (measured about 0.2 s)
    assert proc.returncode == 130
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted: ") and "--resume" in last
    stored = len(_rows(db))
    assert 0 < stored < 8000 and f"interrupted: {stored} of 8000" in last
    assert not [p for p in tmp_path.glob("*/") if p.name.startswith(".")]
    # the workers are gone
    time.sleep(0.5)
    ps = subprocess.run(["ps", "-eo", "ppid"], capture_output=True, text=True).stdout.split()
    assert str(proc.pid) not in ps
    # a changed chunk size is refused, resume without it completes to the uninterrupted table
    cut = subprocess.run([sys.executable, "-m", "fieldassembly.app.cli", "montecarlo", scenario,
                          "--out", "cut", "--resume", "--chunk-size", "500"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=HANG_GUARD_S)
    assert cut.returncode == 2 and "spec.chunk_size differ" in cut.stderr
    done = subprocess.run([sys.executable, "-m", "fieldassembly.app.cli", "montecarlo", scenario,
                           "--out", "cut", "--resume", "--workers", "2"], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "8000 of 8000 trials" in done.stdout or "of 8000 trials succeeded" in done.stdout
    full = subprocess.run([sys.executable, "-m", "fieldassembly.app.cli", *args, "--out", "full"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert full.returncode == 0, full.stderr
    assert _rows(db) == _rows(tmp_path / "full" / "results.sqlite")


@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM, marks=pytest.mark.slow)],
                         ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_run_leaves_nothing(tmp_path, sig):
    (tmp_path / "keep.txt").write_text("mine\n")
    before = snapshot(tmp_path)
    proc = subprocess.Popen([sys.executable, "-m", "fieldassembly.app.cli", "run", "--out", "out"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert _wait_for(lambda: any(p.name.startswith(".out.partial-") for p in tmp_path.iterdir())
                     or proc.poll() is not None, HANG_GUARD_S)
    assert proc.poll() is None
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 130
    assert err.strip().splitlines()[-1] == "interrupted; nothing was written"
    assert snapshot(tmp_path) == before


# ---- scale-free checks (acceptance 5) ----------------------------------------------------------

LENGTH_PARAMETERS = {
    "width", "height", "slot_width", "slot_depth", "slot_offset", "tab_width", "tab_length", "tab_offset",
    "thickness", "notch_width", "notch_depth", "bar_thickness", "bar_height", "stem_width", "stem_length",
    "head_width", "head_depth", "neck_width", "neck_depth", "tail_length", "tail_root", "tail_tip", "depth",
    "mouth", "bottom"}


def scaled(data: dict, s: float) -> dict:
    """The scenario with every length times s (angles, densities, damping and stiffness unchanged)."""
    d = json.loads(json.dumps(data))
    d["workspace"] = {k: v * s for k, v in d["workspace"].items()}
    for role in ("inserting", "inserted"):
        p = d["parts"][role]
        if "vertices" in p:
            p["vertices"] = [[x * s, y * s] for x, y in p["vertices"]]
        if "shape" in p:
            p["shape"] = {k: (v * s if k in LENGTH_PARAMETERS else v) for k, v in p["shape"].items()}
        p["pose"] = [p["pose"][0] * s, p["pose"][1] * s, p["pose"][2]]
    x, y, theta = d["assembly"]["relative_pose"]
    d["assembly"]["relative_pose"] = [x * s, y * s, theta]
    d.setdefault("tolerance", {})["position"] = d.get("tolerance", {}).get("position", 1e-3) * s
    if "uncertainty" in d and "position_uncertainty" in d["uncertainty"]:
        d["uncertainty"]["position_uncertainty"] *= s
    return d


@pytest.mark.parametrize("example, factor", [  # one scale in make check, every scale and l_in_notch in make test
    ("rectangle_in_slot", 1e-6),
    *(pytest.param(e, f, marks=pytest.mark.slow) for e, f in [("rectangle_in_slot", 1e7), ("rectangle_in_slot", 1e6),
                                                              ("l_in_notch", 1e7), ("l_in_notch", 1e-6),
                                                              ("l_in_notch", 1e6)])])
def test_a_scaled_scenario_plans_and_runs_like_the_original(example, factor):
    from fieldassembly.assembly.execution import execute
    from fieldassembly.assembly.planning import plan_assembly
    from fieldassembly.io.scenario import load_example, parse_scenario

    base = load_example(example)
    big = parse_scenario(scaled(base.echo(), factor))
    plans = [plan_assembly(sc.to_problem(), sc.planner_settings()) for sc in (base, big)]
    assert plans[0].feasible and plans[1].feasible
    assert [c.passed for c in plans[0].checks] == [c.passed for c in plans[1].checks]
    for a, b in zip(plans[0].stages, plans[1].stages):
        assert a.name == b.name
        assert b.duration == pytest.approx(a.duration, rel=1e-9)  # durations do not depend on length
        for key, value in a.magnitudes.items():
            # eq. 17: gamma = d k / G scales with the length; beta (eqs. 6, 15) does not
            expected = value * factor if key.startswith("gamma") else value
            assert b.magnitudes[key] == pytest.approx(expected, rel=1e-9)
    results = [execute(sc.to_problem(), p) for p, sc in zip(plans, (base, big))]
    assert results[0].success and results[1].success
    # the final error scales with the length (to 1e-3 of the tolerance it is judged against)
    tol = base.tolerance.position
    assert results[1].errors.position / factor == pytest.approx(results[0].errors.position, abs=1e-3 * tol)


def test_a_tiny_part_is_a_part():
    from fieldassembly.geometry.part import Part

    part = Part(np.array([[0, 0], [3, 0], [3, 1], [0, 1]]) * 1e-12)
    assert part.area == pytest.approx(3e-24, rel=1e-12)


# ---- the integrator's own failures ---------------------------------------------------------------


def test_integrator_failures_are_simulation_errors():
    from fieldassembly import IntegratorSettings, Part, simulate
    from fieldassembly.physics.fields.affine import Radial

    sq = Part([[0, 0], [1, 0], [1, 1], [0, 1]])
    with pytest.raises(SimulationError, match="integration failed at t = "):
        simulate(sq, Radial(1.0), (1e300, 1e300, 0.0), damping=0.3, duration=10)
    with pytest.raises(InvalidFieldError, match="IntegratorSettings.rtol"):
        IntegratorSettings(rtol=1e-30)
    with pytest.raises(SimulationError, match="budget of 50 steps"):
        simulate(sq, Radial(1.0), (3.0, 0.0, 0.0), damping=0.01, duration=1000,
                 settings=IntegratorSettings(max_steps=50))


# ---- property: every numeric input validate accepts plans and runs, with an end -------------------

from hypothesis import HealthCheck, event, given, settings  # noqa: E402
from hypothesis import strategies as st


def log_uniform(low: float, high: float):
    """Floats whose base-10 logarithm is uniform on [log10 low, log10 high]."""
    import math

    return st.floats(math.log10(low), math.log10(high)).map(lambda e: float(10.0 ** e))


@pytest.mark.slow
@settings(max_examples=25, deadline=None, derandomize=True, database=None, suppress_health_check=list(HealthCheck))
@given(damping=log_uniform(1e-4, 1e4), density1=log_uniform(1e-3, 1e3), density2=log_uniform(1e-3, 1e3),
       stiffness=log_uniform(1e-3, 1e3), rotation_tau=log_uniform(1e-3, 1e3), push_tau=log_uniform(1e-3, 1e3),
       settle=st.floats(1e-3, 0.999), position=log_uniform(1e-8, 1.0), orientation=log_uniform(1e-9, 3.0),
       rtol=log_uniform(1e-13, 1e-2), atol=log_uniform(1e-15, 1e-2), scale=log_uniform(1e-6, 1e6))
def test_every_accepted_numeric_input_plans_and_runs(damping, density1, density2, stiffness, rotation_tau, push_tau,
                                                     settle, position, orientation, rtol, atol, scale):
    from fieldassembly.assembly.execution import execute
    from fieldassembly.assembly.judge import FAILURE_CAUSES
    from fieldassembly.assembly.planning import plan_assembly
    from fieldassembly.errors import FieldAssemblyError
    from fieldassembly.io.scenario import parse_scenario
    from fieldassembly.physics.dynamics import IntegratorSettings

    data = scaled(BASE, scale)
    data.pop("uncertainty")
    data["damping"] = damping
    data["parts"]["inserting"]["density"] = density1
    data["parts"]["inserted"]["density"] = density2
    data["planner"] = {"radial_stiffness": stiffness, "rotation_tau": rotation_tau, "push_tau": push_tau,
                       "settle_fraction": settle}
    data["tolerance"] = {"position": position * scale, "orientation": orientation}
    data["integrator"] = {"rtol": rtol, "atol": atol}
    previous = signal.signal(signal.SIGALRM, _guard)
    signal.alarm(4 * HANG_GUARD_S)
    try:
        try:
            sc = parse_scenario(data)
            problem = sc.to_problem()
            plan = plan_assembly(problem, sc.planner_settings())
        except FieldAssemblyError as exc:
            assert 0 < len(str(exc)) < 700  # a clear refusal is an allowed outcome
            event(f"refused: {type(exc).__name__}")
            return
        try:
            result = execute(problem, plan, IntegratorSettings(rtol=rtol, atol=atol,
                                                               overlap_tolerance=problem.tolerance.overlap))
        except SimulationError as exc:
            assert "budget" in str(exc) or "integration failed" in str(exc)
            event("executed: integrator budget")
            return
        event(f"executed: {result.failure or 'success'}")
        # an assembly that fails is an allowed outcome too, judged by the one judge with one of its causes
        assert result.failure is None or result.failure in FAILURE_CAUSES
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
