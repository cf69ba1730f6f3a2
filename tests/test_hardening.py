"""Hardening, second round (issue 21): an edited manifest deletes nothing outside ``--out``; a signal
during a contact computation always stops the command with its documented code, and the store keeps
only whole, exact trials.

Each case runs the command line in a scratch folder full of a user's files (``tests/test_hostile_input.py``'s
``scratch`` fixture) and compares a byte-level snapshot of the folder before and after.
"""

from __future__ import annotations

import contextlib
import json
import os
import random
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fieldassembly.app.cli import main
from fieldassembly.io.outputs import MANIFEST
from fieldassembly.studies.montecarlo.store import TRIAL_COLUMNS
from tests.conftest import contact_free_example, snapshot
from tests.test_hostile_input import _wait_for


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: ") and "Traceback" not in captured.err
    return lines[0]


@pytest.fixture(scope="module")
def earlier_run(tmp_path_factory) -> Path:
    """One ``run --out mine`` of the default example (its outputs and manifest), copied into each case."""
    folder = tmp_path_factory.mktemp("earlier")
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        assert main(["run", "--out", "mine", "--no-gif", "--no-viewer"]) == 0
    finally:
        os.chdir(cwd)
    return folder / "mine"


def _earlier_outputs(earlier_run: Path, root: Path) -> Path:
    shutil.copytree(earlier_run, root / "mine", symlinks=True)
    return root / "mine"


def _edit_manifest(folder: Path, extra: list[str]) -> None:
    path = folder / MANIFEST
    data = json.loads(path.read_text())
    data["files"] += extra
    path.write_text(json.dumps(data))


# ---- defect 1: the manifest is data a user can edit ----------------------------------------------

OUTSIDE = [
    ("a parent path", lambda root: "../victim/v1.txt"),
    ("two parents", lambda root: "../../work/victim/v1.txt"),
    ("an absolute path", lambda root: str(root / "victim" / "v2.txt")),
    ("a parent inside the path", lambda root: "figs/../../victim/v1.txt"),
    ("a dot component", lambda root: "./report.json"),
    ("an empty component", lambda root: "figs//x.png"),
    ("a backslash", lambda root: "..\\victim\\v1.txt"),
    ("the manifest itself", lambda root: MANIFEST),
]


@pytest.mark.parametrize("label, entry", OUTSIDE, ids=[c[0] for c in OUTSIDE])
def test_overwrite_refuses_a_manifest_that_names_a_path_outside_out(scratch, capsys, earlier_run, label, entry):
    victim = scratch / "victim"
    victim.mkdir()
    (victim / "v1.txt").write_text("the user's first file\n")
    (victim / "v2.txt").write_text("the user's second file\n")
    _earlier_outputs(earlier_run, scratch)
    _edit_manifest(scratch / "mine", [entry(scratch)])
    before = snapshot(scratch)
    assert main(["run", "--out", "mine", "--no-gif", "--no-viewer", "--overwrite"]) == 2
    line = _one_error_line(capsys)
    assert MANIFEST in line and "nothing in the folder is replaced or removed" in line, line
    assert snapshot(scratch) == before


def test_overwrite_refuses_a_manifest_entry_through_a_symlinked_folder(scratch, capsys, earlier_run):
    victim = scratch / "victim"
    victim.mkdir()
    (victim / "v1.txt").write_text("the user's file\n")
    _earlier_outputs(earlier_run, scratch)
    (scratch / "mine" / "figs").symlink_to(victim)
    _edit_manifest(scratch / "mine", ["figs/v1.txt"])
    before = snapshot(scratch)
    assert main(["run", "--out", "mine", "--no-gif", "--no-viewer", "--overwrite"]) == 2
    assert "symbolic link 'figs'" in _one_error_line(capsys)
    assert snapshot(scratch) == before


@pytest.mark.parametrize("flag", ["--overwrite", "--resume"])
def test_montecarlo_refuses_an_edited_manifest(scratch, capsys, flag):
    victim = scratch / "victim"
    victim.mkdir()
    (victim / "v1.txt").write_text("the user's file\n")
    scenario = contact_free_example(scratch, "rectangle_in_slot").name
    args = ["montecarlo", scenario, "--trials", "40", "--chunk-size", "20", "--out", "mc", "--no-viewer"]
    assert main(args) == 0
    capsys.readouterr()
    _edit_manifest(scratch / "mc", ["../victim/v1.txt", str(victim / "v1.txt")])
    before = snapshot(scratch)
    assert main(args + [flag]) == 2
    assert MANIFEST in _one_error_line(capsys)
    assert snapshot(scratch) == before


def test_a_listed_folder_is_never_removed_as_a_file(scratch, capsys, earlier_run):
    # an entry that names a folder of ours (edited in) is not a path out, but it is not unlinked either
    _earlier_outputs(earlier_run, scratch)
    (scratch / "mine" / "sub").mkdir()
    (scratch / "mine" / "sub" / "kept.txt").write_text("listed\n")
    _edit_manifest(scratch / "mine", ["sub", "sub/kept.txt"])
    assert main(["run", "--out", "mine", "--no-gif", "--no-viewer", "--overwrite"]) == 0
    assert (scratch / "mine" / "report.json").is_file()
    assert not (scratch / "mine" / "sub" / "kept.txt").exists()


# ---- defect 2: a signal during a contact computation is never swallowed --------------------------

SIGNAL_TRIES = 20
"""Tries at random instants (acceptance 2 of issue 21 asks for at least 20)."""
STOP_WITHIN_S = 2.0


def _contact_scenario(folder: Path) -> Path:
    """The asymmetric pair with push-gain errors large enough that every trial is finished in contact."""
    from fieldassembly.io.scenario import example_text

    path = folder / "contact_heavy.yaml"
    path.write_text(example_text("asymmetric_pair")
                    + "monte_carlo:\n  trials: 6\n  chunk_size: 1\n  seed: 11\n"
                      "  field_error: {distribution: gaussian, push: 0.05}\n")
    return path


def _trials(db: Path) -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return con.execute("SELECT * FROM trials ORDER BY point, trial").fetchall()
    finally:
        con.close()


def _exits(proc) -> bool:
    return proc.poll() is not None


@pytest.mark.slow
def test_signals_at_random_instants_stop_contact_trials_and_keep_an_exact_prefix(tmp_path):
    scenario = _contact_scenario(tmp_path)
    cli = [sys.executable, "-m", "fieldassembly.app.cli", "montecarlo", str(scenario),
           "--no-viewer"]
    full = subprocess.run(cli + ["--out", "full"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert full.returncode == 0, full.stderr
    reference = _trials(tmp_path / "full" / "results.sqlite")
    contact = 2 + TRIAL_COLUMNS.index("contact")   # rows are (point, trial, *TRIAL_COLUMNS)
    assert len(reference) == 6 and all(row[contact] == 1.0 for row in reference)   # every trial ends in contact
    rng = random.Random(2026)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    stops = []
    for attempt in range(SIGNAL_TRIES):
        sig = (signal.SIGINT, signal.SIGTERM)[attempt % 2]
        out = tmp_path / f"cut{attempt}"
        proc = subprocess.Popen(cli + ["--out", str(out)], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        # wait until the run is computing (its store exists), then a random instant into the contact trials
        assert _wait_for(lambda: (out / "results.sqlite").exists() or _exits(proc), 120)
        time.sleep(rng.uniform(0.0, 2.5))
        if _exits(proc):
            proc.communicate()
            continue
        sent = time.monotonic()
        proc.send_signal(sig)
        try:
            _, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        stopped = time.monotonic() - sent
        assert "Exception ignored" not in err, err
        if proc.returncode == 0:
            # the signal came after the last trial was stored: the run is whole
            assert _trials(out / "results.sqlite") == reference
            continue
        stops.append(stopped)
        assert proc.returncode == 130, (sig, err)
        assert stopped < STOP_WITHIN_S, (sig, stopped)
        assert "Traceback" not in err
        kept = _trials(out / "results.sqlite")
        assert kept == reference[:len(kept)], f"try {attempt}: the stored trials are not the uninterrupted run's"
    assert len(stops) >= SIGNAL_TRIES // 2, f"only {len(stops)} of {SIGNAL_TRIES} tries were still running"
    print(f"signal to exit over {len(stops)} tries: max {max(stops):.2f} s, median {sorted(stops)[len(stops) // 2]:.2f} s")
    assert len(stops) >= SIGNAL_TRIES // 2


# ==================================================================================================
# Defects 3 to 7 (issue 21): each case runs main() in the scratch folder of a user's files and checks
# the exit code, one stderr line, no traceback, and that the user's files are byte for byte as they were
# ==================================================================================================

import threading  # noqa: E402
import warnings  # noqa: E402


from fieldassembly.io.loading import MAX_NODES  # noqa: E402
from fieldassembly.io.scenario import MAX_HOLES, MAX_VERTICES, example_text  # noqa: E402
from tests.test_hostile_input import BASE, HANG_GUARD_S, _child, _guard, changed, write  # noqa: E402


def _users_files(root: Path, *ours: str) -> dict:
    """The snapshot of the scratch folder without the folders this tool was asked to write (``ours``)."""
    return {k: v for k, v in snapshot(root).items() if k.split("/")[0] not in ours}


def _guarded(argv: list[str]) -> int:
    previous = signal.signal(signal.SIGALRM, _guard)
    signal.alarm(HANG_GUARD_S)
    try:
        return main(argv)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _one_line_refusal(capsys, words: str) -> str:
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: ") and "Traceback" not in captured.err, captured.err
    assert words in lines[0], lines[0]
    assert len(lines[0]) < 700
    return lines[0]


def _holes(count: int) -> list:
    """``count`` tiny triangular holes in a grid inside the 3 x 1 bar of the default example."""
    cols = int(np.ceil(np.sqrt(count * 3)))
    rows = int(np.ceil(count / cols))
    size = 0.2 / cols
    out = []
    for k in range(count):
        r, c = divmod(k, cols)
        x, y = 0.05 + 2.9 * c / cols, 0.05 + 0.9 * r / rows
        out.append([[x, y], [x + size, y], [x, y + size]])
    return out


def _zigzag(count: int) -> list:
    """The 3 x 1 bar with its top edge a zigzag of ``count - 2`` vertices: every other vertex is reflex,
    the worst case for convex decomposition, contact pieces and the C-space's Minkowski sums."""
    top = [[3.0 - 3.0 * i / (count - 3), 1.0 - 0.02 * (i % 2)] for i in range(count - 2)]
    return [[0.0, 0.0], [3.0, 0.0]] + top


REPORT = {"scenario": BASE, "execution": "x"}

# (id, files {name: content}, argv, environment, words in the one line); every case exits 2
BAD_INPUT_21 = [
    # defect 5: budgets in time, checked while reading
    ("TOML with 10^6 nested tables (2 MB)", {"nested.toml": "[" + ".".join(["a"] * 10 ** 6) + "]\n"},
     ["validate", "nested.toml"], {}, "a key of more than 64 dotted parts"),
    ("TOML array of 1.9 M items", {"big.toml": "damping = [" + ",".join(["1"] * 1_900_000) + "]\n"},
     ["validate", "big.toml"], {}, f"more than {MAX_NODES} values"),
    ("YAML list of 1.9 M items (3.8 MB)", {"big.yaml": "damping: [" + ",".join(["1"] * 1_900_000) + "]\n"},
     ["validate", "big.yaml"], {}, f"more than {MAX_NODES} values"),
    ("a part over the vertex limit", {"many.yaml": changed(["parts", "inserting", "vertices"], _zigzag(MAX_VERTICES + 1))},
     ["validate", "many.yaml"], {}, f"at most {MAX_VERTICES} are allowed"),
    ("3,000 tiny holes", {"holes.yaml": changed(["parts", "inserting", "holes"], _holes(3000))},
     ["validate", "holes.yaml"], {}, f"at most {MAX_HOLES} holes"),
    ("actuator_pitch 1e6", {"s.yaml": changed(["monte_carlo", "actuator_pitch"], 1e6)},
     ["montecarlo", "s.yaml", "--trials", "2", "--out", "mc"], {}, "monte_carlo.actuator_pitch: expected a pitch in"),
    ("actuator_pitch 1e-6", {"s.yaml": changed(["monte_carlo", "actuator_pitch"], 1e-6)},
     ["montecarlo", "s.yaml", "--trials", "2", "--out", "mc"], {}, "cells per half plane"),
    ("a sweep of actuator_pitch 1e-6", {}, ["sweep", "-g", "actuator_pitch=1e-6", "--trials", "2", "--out", "sw"], {},
     "cells per half plane"),
    # defect 6: exit 3 for bad input
    ("view a 10^5-deep JSON", {"deep.json": "[" * 100_000 + "]" * 100_000}, ["view", "deep.json", "--out", "v.html"],
     {}, "nested 100000 levels deep"),
    ("view a report whose execution is a string", {"r.json": json.dumps(REPORT)}, ["view", "r.json", "--out", "v.html"],
     {}, "is not a report of 'fieldassembly run'"),
    ("damping 1e-12", {"s.yaml": changed(["damping"], 1e-12)}, ["validate", "s.yaml"], {}, "far too lightly damped"),
    ("planner.push_tau 1e-300", {"s.yaml": changed(["planner", "push_tau"], 1e-300)}, ["validate", "s.yaml"], {},
     "planner.push_tau: expected a number in [1e-100, 1e+100], got 1e-300"),
    ("planner.radial_stiffness 1e100", {"s.yaml": changed(["planner", "radial_stiffness"], 1e100)},
     ["validate", "s.yaml"], {}, "far too lightly damped"),
    ("FIELDASSEMBLY_MAX_SCENARIO_BYTES=2^63-1", {"s.yaml": BASE}, ["validate", "s.yaml"],
     {"FIELDASSEMBLY_MAX_SCENARIO_BYTES": "9223372036854775807"}, "expected a whole number of bytes in [1, 67108864]"),
    ("a 5,000-digit integer", {"s.yaml": example_text("rectangle_in_slot").replace("damping: 0.3", "damping: "
                                                                                   + "9" * 5000)},
     ["validate", "s.yaml"], {}, "an integer of 5000 digits"),
    ("a 5,000-digit integer in TOML", {"s.toml": "damping = " + "9" * 5000 + "\n"}, ["validate", "s.toml"], {},
     "integers have at most 64 digits"),
    ("--scheduler garbage://x", {}, ["montecarlo", "--trials", "5", "--out", "mc", "--backend", "dask", "--scheduler",
                                      "garbage://x"], {}, "not a Dask address"),
    # defect 7
    ("atol 1e-300", {"s.yaml": changed(["integrator", "atol"], 1e-300)}, ["run", "s.yaml", "--out", "o"], {},
     "integrator.atol: expected a number in [1e-100, 0.01], got 1e-300"),
    ("relative_pose angle 1e17", {"s.yaml": changed(["assembly", "relative_pose"], [-2.0, 1.0, 1e17])},
     ["run", "s.yaml", "--out", "o"], {}, "assembly.relative_pose: the angle (the third value) must lie within ±1000"),
    ("a pose angle 1e17", {"s.yaml": changed(["parts", "inserting", "pose"], [-6.5, 2.0, 1e17])},
     ["plan", "s.yaml"], {}, "parts.inserting.pose: the angle"),
    ("view a 60 MB report", {"big.json": "SPARSE"}, ["view", "big.json", "--out", "v.html"], {},
     "a run report has at most 8388608"),
]


@pytest.mark.parametrize("label, files, argv, env, words", BAD_INPUT_21, ids=[c[0] for c in BAD_INPUT_21])
def test_bad_input_is_exit_2_and_one_line(scratch, capsys, monkeypatch, label, files, argv, env, words):
    for name, content in files.items():
        if content == "SPARSE":
            with open(scratch / name, "wb") as fh:
                fh.truncate(60 * 1024 * 1024)
        else:
            write(scratch, name, content)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    before = snapshot(scratch)
    assert _guarded(argv) == 2
    _one_line_refusal(capsys, words)
    assert capsys.readouterr().out == ""
    assert snapshot(scratch) == before


def test_the_budget_cases_are_refused_with_little_memory(tmp_path):
    # the parse-time budgets in a process of their own, with its peak memory (before issue 21: the YAML list
    # took 930 MB, the 60 MB report 360 MB to 1.6 GB, and the TOML file did not end)
    (tmp_path / "big.yaml").write_text("damping: [" + ",".join(["1"] * 1_900_000) + "]\n")
    (tmp_path / "nested.toml").write_text("[" + ".".join(["a"] * 10 ** 6) + "]\n")
    with open(tmp_path / "report.json", "w") as fh:
        fh.write('{"scenario": {}, "execution": {"stages": [{"end_poses": {}}]}, "padding": [')
        fh.write(",".join(["[0.1,0.2]"] * 6_000_000) + "]}")
    assert (tmp_path / "report.json").stat().st_size > 60e6
    for args, words in ((["validate", "big.yaml"], "values"), (["validate", "nested.toml"], "dotted parts"),
                        (["view", "report.json", "--out", "v.html"], "a run report has at most")):
        name = args[1]
        done = _child(args, tmp_path)
        assert done.returncode == 2, done.stderr
        lines = done.stderr.strip().splitlines()
        assert words in lines[0] and len(lines) == 2
        rss_mb = int(lines[-1].split()[-1]) / 1024
        assert rss_mb < 250, f"{name}: peak RSS {rss_mb:.0f} MB"


# ---- defect 3: every output is in the manifest before it is written ---------------------------------


def _interrupt_after(monkeypatch, module, name: str, target: str):
    """Replace ``module.name`` (a writer) by one that raises KeyboardInterrupt right after writing ``target``."""
    original = getattr(module, name)

    def writer(path, *args, **kwargs):
        written = original(path, *args, **kwargs)
        if Path(path).name == target:
            raise KeyboardInterrupt
        return written

    monkeypatch.setattr(module, name, writer)


@pytest.mark.parametrize("command, writer, target", [
    ("montecarlo", "write_json_atomic", "summary.json"),
    ("sweep", "write_text_atomic", "sweep.csv"),
], ids=["montecarlo summary.json", "sweep sweep.csv"])
def test_a_run_interrupted_as_soon_as_an_output_exists_can_resume_and_overwrite(scratch, capsys, monkeypatch,
                                                                                  command, writer, target):
    from fieldassembly.app.jobs import montecarlo as job

    scenario = contact_free_example(scratch, "rectangle_in_slot").name
    args = [command, scenario, "--trials", "20", "--chunk-size", "10", "--out", "mc"]
    args += ["-g", "damping=0.3"] if command == "sweep" else ["--no-viewer"]
    users = _users_files(scratch, "mc")
    with monkeypatch.context() as patch:
        _interrupt_after(patch, job, writer, target)
        assert _guarded(args) == 130
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert lines[-1].startswith("interrupted: 20 of 20 trials are stored") and "--resume" in lines[-1]
    assert (scratch / "mc" / target).exists()
    assert target in json.loads((scratch / "mc" / MANIFEST).read_text())["files"]
    assert _guarded(args + ["--resume"]) == 0, capsys.readouterr().err
    assert _guarded(args + ["--overwrite"]) == 0, capsys.readouterr().err
    assert _users_files(scratch, "mc") == users


def test_a_run_stopped_while_its_outputs_are_moved_in_can_be_overwritten(scratch, capsys, monkeypatch,
                                                                         earlier_run):
    from fieldassembly.io import outputs

    _earlier_outputs(earlier_run, scratch)
    users = _users_files(scratch, "mine")
    with monkeypatch.context() as patch:
        # the new files are in place, the earlier ones not yet removed, the final manifest not yet written
        patch.setattr(outputs, "remove_previous_outputs", lambda claim, keep=(): (_ for _ in ()).throw(
            KeyboardInterrupt))
        assert _guarded(["run", "--out", "mine", "--no-gif", "--overwrite"]) == 130
    assert (scratch / "mine" / "viewer.html").exists()   # new in this run: listed before it was moved in
    assert "viewer.html" in json.loads((scratch / "mine" / MANIFEST).read_text())["files"]
    assert _guarded(["run", "--out", "mine", "--no-gif", "--no-viewer", "--overwrite"]) == 0, capsys.readouterr().err
    assert not (scratch / "mine" / "viewer.html").exists()
    assert _users_files(scratch, "mine") == users


def test_a_temporary_file_left_by_a_killed_write_is_ours(scratch, capsys):
    # SIGKILL while summary.json was being written leaves '.summary.json.fieldassembly-tmp-XXXX' beside it
    scenario = contact_free_example(scratch, "rectangle_in_slot").name
    args = ["montecarlo", scenario, "--trials", "20", "--chunk-size", "10", "--out", "mc", "--no-viewer"]
    assert _guarded(args) == 0
    (scratch / "mc" / ".summary.json.fieldassembly-tmp-abc123").write_text('{"half": ')
    assert _guarded(args + ["--resume"]) == 0, capsys.readouterr().err
    assert _guarded(args + ["--overwrite"]) == 0, capsys.readouterr().err
    assert not (scratch / "mc" / ".summary.json.fieldassembly-tmp-abc123").exists()
    # a file of that form that belongs to no listed output is a user's: the folder is refused
    (scratch / "mc" / ".notes.txt.fieldassembly-tmp-abc123").write_text("mine\n")
    capsys.readouterr()
    assert _guarded(args + ["--overwrite"]) == 2
    _one_line_refusal(capsys, "holds files this tool did not write")


# ---- defect 4: one writer per folder --------------------------------------------------------------

CLI = [sys.executable, "-m", "fieldassembly.app.cli"]


def _env(scratch: Path) -> dict:
    """The environment of a command run in ``scratch``: matplotlib's cache kept out of the user's home there."""
    return dict(os.environ, PYTHONUNBUFFERED="1", MPLCONFIGDIR=str(scratch.parent / "mplconfig"))


def test_two_runs_into_one_new_folder_exactly_one_proceeds(scratch):
    users = _users_files(scratch, "both")
    procs = [subprocess.Popen(CLI + ["run", "--out", "both", "--no-gif", "--no-viewer"], cwd=scratch,
                              env=_env(scratch), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    results = [(p.wait(timeout=300), p.communicate()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    refused = next(err for code, (_, err) in results if code == 2).strip().splitlines()
    assert len(refused) == 1 and refused[0].startswith("error: --out both: "), refused
    assert "Traceback" not in refused[0]
    # the second finds the first at work (the lock) or its finished outputs: it never writes either way
    manifest = json.loads((scratch / "both" / MANIFEST).read_text())
    assert sorted(p.name for p in (scratch / "both").iterdir()) == sorted(manifest["files"] + [MANIFEST])
    assert _users_files(scratch, "both") == users


def test_a_second_writer_is_refused_at_once_while_a_run_is_active(scratch, capsys):
    scenario = contact_free_example(scratch, "asymmetric_pair").name
    args = ["montecarlo", scenario, "--trials", "4000", "--chunk-size", "100", "--out", "mc", "--no-viewer"]
    first = subprocess.Popen(CLI + args, cwd=scratch, env=_env(scratch), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: (scratch / "mc" / "results.sqlite").exists() or first.poll() is not None, 120)
        assert first.poll() is None, "the first run ended before the second could start"
        before = snapshot(scratch)
        # before issue 21: --resume died with exit 3 (readonly database), --overwrite too
        for extra in (["--resume"], ["--overwrite"], []):
            assert _guarded(args + extra) == 2
            _one_line_refusal(capsys, "--out mc: another fieldassembly command is writing into this folder")
        assert _guarded(["run", "--out", "mc", "--no-gif"]) == 2
        _one_line_refusal(capsys, "another fieldassembly command is writing into this folder")
        # nothing of the first run's was touched by the refused ones (the first may have stored more chunks)
        after = snapshot(scratch)
        assert {k: v for k, v in after.items() if not k.startswith("mc")} == \
               {k: v for k, v in before.items() if not k.startswith("mc")}
        first.send_signal(signal.SIGINT)
        _, err = first.communicate(timeout=60)
        assert first.returncode == 130, err
    finally:
        if first.poll() is None:
            first.kill()
    # the lock ends with the command: the same folder can now be resumed
    assert _guarded(args + ["--resume", "--trials", "4000"]) in (0,)


def test_a_users_file_that_appears_during_a_run_is_never_replaced(scratch, capsys, monkeypatch):
    from fieldassembly.app.jobs import run as job

    original = job.write_json_atomic

    def meanwhile(path, data):
        # while this run writes its outputs, the user saves a report of their own into the new folder
        (scratch / "new").mkdir(exist_ok=True)
        (scratch / "new" / "report.json").write_text('{"the user": "wrote this"}\n')
        return original(path, data)

    monkeypatch.setattr(job, "write_json_atomic", meanwhile)
    assert _guarded(["run", "--out", "new", "--no-gif", "--no-viewer"]) == 2
    _one_line_refusal(capsys, "'report.json' appeared in the folder while this command ran; it is not replaced")
    assert (scratch / "new" / "report.json").read_text() == '{"the user": "wrote this"}\n'
    assert sorted(p.name for p in (scratch / "new").iterdir()) == ["report.json"]
    assert not [p for p in scratch.iterdir() if ".partial-" in p.name]


def test_a_users_file_that_appears_during_a_montecarlo_run_is_never_replaced(scratch, capsys, monkeypatch):
    from fieldassembly.studies.montecarlo import runner

    original = runner.summarize

    def meanwhile(store, point=0):
        (scratch / "mc" / "summary.json").write_text('{"mine": true}\n')
        return original(store, point)

    monkeypatch.setattr(runner, "summarize", meanwhile)
    scenario = contact_free_example(scratch, "rectangle_in_slot").name
    assert _guarded(["montecarlo", scenario, "--trials", "10", "--out", "mc", "--no-viewer"]) == 2
    line = [x for x in capsys.readouterr().err.splitlines() if x.strip()][-1]
    assert "'summary.json' appeared in the folder while this command ran" in line, line
    assert (scratch / "mc" / "summary.json").read_text() == '{"mine": true}\n'


def test_a_lock_leaves_nothing_behind(scratch, monkeypatch):
    from fieldassembly.io.outputs import claim_output_directory, lock_directory

    # a lock folder of this test's own (the shared one also holds the locks of tests running beside it)
    runtime = scratch.parent / "runtime"
    runtime.mkdir(mode=0o700)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(runtime))
    before = set(lock_directory().iterdir())
    claim = claim_output_directory(scratch / "fresh", "run")
    assert not (scratch / "fresh").exists() and len(set(lock_directory().iterdir()) - before) == 1
    claim.release()
    assert set(lock_directory().iterdir()) == before
    assert not [p for p in scratch.rglob("*") if "lock" in p.name]


# ---- defect 6: a damaged store, a full disk ------------------------------------------------------


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory) -> Path:
    """A finished Monte Carlo run of 40 contact-free trials in chunks of 10, some of them failed (a push gain
    error of 0.1 %), copied into each case."""
    folder = tmp_path_factory.mktemp("mc")
    scenario = contact_free_example(folder, "rectangle_in_slot")
    scenario.write_text(scenario.read_text() + "monte_carlo: {field_error: {push: 0.001}}\n")
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        assert main(["montecarlo", scenario.name, "--trials", "40", "--chunk-size", "10", "--out", "mc",
                     "--no-viewer"]) == 0
    finally:
        os.chdir(cwd)
    successes = sum(row[2] for row in _trials(folder / "mc" / "results.sqlite"))   # (point, trial, success, ...)
    assert 0 < successes < 40
    return folder


def _copy_run(finished_run: Path, root: Path) -> list[str]:
    shutil.copytree(finished_run / "mc", root / "mc", symlinks=True)
    shutil.copy(finished_run / "rectangle_in_slot.yaml", root / "rectangle_in_slot.yaml")
    return ["montecarlo", "rectangle_in_slot.yaml", "--trials", "40", "--chunk-size", "10", "--out", "mc",
            "--no-viewer", "--resume"]


STORE_EDITS = [
    ("a row deleted", "DELETE FROM trials WHERE trial = 17", "does not match its checksum"),
    ("a REAL cell set to text", "UPDATE trials SET position_error = 'oops' WHERE trial = 3",
     "does not match its checksum"),
    ("every trial made a success", "UPDATE trials SET success = 1", "does not match its checksum"),
    ("a trial added outside every chunk", "INSERT INTO trials (point, trial) VALUES (0, 99)", "holds 41 trials"),
    ("the chunk table emptied", "DELETE FROM chunks", "holds 40 trials, its chunks 0"),
]


@pytest.mark.parametrize("label, sql, words", STORE_EDITS, ids=[c[0] for c in STORE_EDITS])
def test_an_edited_store_is_refused_on_resume(scratch, capsys, finished_run, label, sql, words):
    args = _copy_run(finished_run, scratch)
    con = sqlite3.connect(scratch / "mc" / "results.sqlite")
    with con:
        con.execute(sql)
    con.close()
    before = snapshot(scratch)
    assert _guarded(args) == 2
    _one_line_refusal(capsys, words)
    assert snapshot(scratch) == before


def test_a_stop_while_the_store_is_created_leaves_a_store_that_resumes(tmp_path, monkeypatch):
    """CI found it: SIGINT just after results.sqlite appeared left a store without settings, refused by --resume."""
    from fieldassembly.studies.montecarlo import store as store_module

    connect = sqlite3.connect

    def connect_then_signal(*args, **kwargs):
        con = connect(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)   # the file exists, its tables and settings do not yet
        return con

    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        monkeypatch.setattr(store_module.sqlite3, "connect", connect_then_signal)
        with pytest.raises(KeyboardInterrupt):
            store_module.ResultStore(tmp_path / "results.sqlite", {"trials": 40}, resume=False)
    finally:
        monkeypatch.undo()
        signal.signal(signal.SIGINT, before)
    assert store_module.ResultStore.read_settings(tmp_path / "results.sqlite") == {"trials": 40}
    resumed = store_module.ResultStore(tmp_path / "results.sqlite", {"trials": 40}, resume=True)
    assert resumed.count() == 0
    resumed.close()


@pytest.mark.parametrize("link", ["symbolic", "hard"])
def test_a_store_replaced_by_a_link_is_refused(scratch, capsys, finished_run, link):
    args = _copy_run(finished_run, scratch)
    store = scratch / "mc" / "results.sqlite"
    elsewhere = scratch / "data" / "elsewhere.sqlite"
    store.rename(elsewhere)
    (store.symlink_to if link == "symbolic" else store.hardlink_to)(elsewhere)
    before = snapshot(scratch)
    assert _guarded(args) == 2
    _one_line_refusal(capsys, "is a symbolic link" if link == "symbolic" else "has 2 names (hard links)")
    assert snapshot(scratch) == before


def test_a_full_disk_during_montecarlo_is_exit_2_and_keeps_the_finished_chunks(tmp_path):
    import resource

    scenario = contact_free_example(tmp_path, "rectangle_in_slot").name
    args = ["montecarlo", scenario, "--trials", "2000", "--chunk-size", "100", "--out", "mc", "--no-viewer"]
    limit = 160 * 1024   # a store of about 20 chunks: the disk "fills" part way through the run

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    done = subprocess.run(CLI + args, cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          preexec_fn=small_files)
    lines = [line for line in done.stderr.splitlines() if line.strip() and not line.startswith("trials")]
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    assert lines[-1].startswith("error: ") and "cannot write the result store" in lines[-1], lines
    assert "--resume" in lines[-1]
    kept = _trials(tmp_path / "mc" / "results.sqlite")
    assert 0 < len(kept) < 2000 and len(kept) % 100 == 0
    resumed = subprocess.run(CLI + args + ["--resume"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr


# ---- defect 7: schedulers that do not answer, terminal output, warnings -------------------------------


class _Server:
    """A TCP server on 127.0.0.1 that accepts connections and then says nothing, or sends ``reply``."""

    def __init__(self, reply: bytes | None = None):
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.reply, self.held = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.held.append(conn)
            if self.reply is not None:
                with contextlib.suppress(OSError):
                    conn.sendall(self.reply)

    def close(self):
        self.sock.close()
        for conn in self.held:
            conn.close()


@pytest.mark.parametrize("kind", ["silent", "http", "refused"])
def test_a_scheduler_that_is_no_dask_scheduler_ends_in_bounded_time_and_leaves_nothing(scratch, capsys, monkeypatch,
                                                                                        kind):
    from fieldassembly.studies.montecarlo import runner

    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT", 3.0)
    server = None if kind == "refused" else _Server(None if kind == "silent" else
                                                     b"HTTP/1.1 200 OK\r\nContent-Length: 1000000000\r\n\r\n" * 8)
    address = "tcp://127.0.0.1:1" if server is None else server.address
    before = snapshot(scratch)
    try:
        # before issue 21: 'silent' hung, 'http' said "out of memory", 'refused' left a store behind
        assert _guarded(["montecarlo", "--trials", "5", "--out", "mc", "--backend", "dask", "--scheduler",
                         address]) == 2
    finally:
        if server is not None:
            server.close()
    words = {"silent": "no Dask scheduler answered within 3 s", "http": "does not speak Dask's protocol",
             "refused": "cannot connect to a Dask scheduler there"}[kind]
    _one_line_refusal(capsys, words)
    assert snapshot(scratch) == before


def test_control_characters_in_a_part_name_do_not_reach_the_terminal(scratch, capsys):
    write(scratch, "s.yaml", changed(["parts", "inserting", "name"], "peg\x1b[2J\x1b]0;pwned\x07\r\x9b31m"))
    assert _guarded(["orient", "s.yaml", "--target", "1"]) == 0
    out = capsys.readouterr().out
    assert "peg" in out and not any(c in out for c in "\x1b\x07\r\x9b"), repr(out[:200])


def test_a_part_named_like_rich_markup_is_printed_as_it_is(scratch, capsys):
    # before issue 21: MarkupError, exit 3
    write(scratch, "s.yaml", changed(["parts", "inserting", "name"], "[/]"))
    assert _guarded(["orient", "s.yaml", "--target", "1"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith("[/]: symmetry") and "error" not in captured.err


def test_numerical_warnings_are_reported_once(scratch, capsys, monkeypatch):
    from fieldassembly.app import jobs

    real = jobs.plan_scenario

    def noisy(scenario):
        for i in range(7):   # seven warnings at seven places, as atol 1e-300 gave
            warnings.warn_explicit(f"overflow encountered in place {i}", RuntimeWarning, f"lib{i}.py", i)
        return real(scenario)

    monkeypatch.setattr(jobs, "plan_scenario", noisy)
    assert _guarded(["plan"]) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith("warning: 7 numerical warnings") and "place 0" in err[0], err


def test_a_large_angle_is_refused_by_the_library_too():
    from fieldassembly.assembly.problem import AssemblySpec
    from fieldassembly.errors import PlanningError

    with pytest.raises(PlanningError, match="assembly.relative_pose: expected an angle within ±1000 rad"):
        AssemblySpec(0.0, (-2.0, 1.0, 1e17))


def test_sighup_stops_a_run_with_exit_130_and_leaves_nothing(tmp_path):
    (tmp_path / "keep.txt").write_text("mine\n")
    before = snapshot(tmp_path)
    proc = subprocess.Popen(CLI + ["run", "--out", "out"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert _wait_for(lambda: any(p.name.startswith(".out.partial-") for p in tmp_path.iterdir())
                     or proc.poll() is not None, HANG_GUARD_S)
    assert proc.poll() is None
    proc.send_signal(signal.SIGHUP)
    _, err = proc.communicate(timeout=HANG_GUARD_S)
    assert proc.returncode == 130   # README, exit codes: SIGHUP stops like SIGTERM
    assert err.strip().splitlines()[-1] == "interrupted; nothing was written"
    assert snapshot(tmp_path) == before


def _zigzag_with_holes() -> dict:
    """A zigzag shell and the most holes (decagons), MAX_VERTICES vertices in all."""
    holes = []
    per = (MAX_VERTICES // 2) // MAX_HOLES
    for k in range(MAX_HOLES):
        r, c = divmod(k, 25)
        angles = np.linspace(0.0, 2 * np.pi, per, endpoint=False)
        holes.append([[0.1 + 2.8 * c / 25 + 0.03 * np.cos(a), 0.15 + 0.6 * r / 4 + 0.03 * np.sin(a)]
                      for a in angles])
    return {"vertices": _zigzag(MAX_VERTICES - per * MAX_HOLES), "holes": holes}


@pytest.mark.slow
@pytest.mark.parametrize("label, part", [
    ("a zigzag at the vertex limit", lambda: {"vertices": _zigzag(MAX_VERTICES)}),
    ("a zigzag with the most holes", _zigzag_with_holes),
], ids=["vertices", "holes"])
def test_a_part_at_the_limits_plans_and_runs(tmp_path, label, part):
    # docs/scenario.md, Limits: a part at the vertex limit plans and runs, with the uncertainty analysis, in
    # under a minute on the 2-core machine (measured about 25 s of CPU time; not asserted here)
    data = json.loads(json.dumps(BASE))
    data["parts"]["inserting"].update(json.loads(json.dumps(part(), default=float)))
    count = len(data["parts"]["inserting"]["vertices"]) + sum(map(len, data["parts"]["inserting"].get("holes", [])))
    assert count == MAX_VERTICES
    write(tmp_path, "limit.yaml", data)
    started = time.monotonic()
    done = subprocess.run(CLI + ["run", "limit.yaml", "--out", "out", "--no-gif", "--no-viewer"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    print(f"{label}: run took {time.monotonic() - started:.1f} s")
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_stop_whose_exception_a_callback_discarded_still_stops():
    # Python discards what a weakref callback raises (matplotlib frees its transforms in such callbacks, and a
    # signal handled there lost its KeyboardInterrupt): the recorded signal raises again at the next check
    import gc
    import weakref

    from fieldassembly.interrupts import check_stop, clear_stop, request_stop

    class Node:
        pass

    clear_stop()
    check_stop()   # nothing received: no exception
    node = Node()
    ref = weakref.ref(node, lambda _: request_stop(signal.SIGTERM, None))
    del node
    gc.collect()
    assert ref() is None   # the callback ran, and its KeyboardInterrupt was discarded ("Exception ignored in")
    with pytest.raises(KeyboardInterrupt):
        check_stop()
    clear_stop()
    check_stop()


EXEC_STOP_PROGRAM = '''
import os, signal, sys, time
from fieldassembly.interrupts import request_stop

signal.signal(signal.SIGINT, request_stop)


def main():
    made = {}
    try:
        # text run by exec, as dataclasses and namedtuple run it while a module is imported
        exec("import os, signal\\nos.kill(os.getpid(), signal.SIGINT)\\nfor i in range(10000): pass\\ndone = 1", made)
        time.sleep(5.0)
        print("not stopped")
    except KeyboardInterrupt:
        print("stopped, the text ran to its end:", made.get("done"))
    return 130


sys.exit(main())
'''


def test_a_signal_inside_text_run_by_exec_stops_after_it_and_the_exit_code_is_kept(tmp_path):
    # CI saw "interrupted: 6 of 6 trials are stored" and then the process killed by SIGINT (returncode -2, not
    # 130): a KeyboardInterrupt that leaves code exec ran from text (a dataclass being made while matplotlib is
    # imported) marks the interpreter as ended by Ctrl-C, and it kills itself at exit whatever sys.exit said
    (tmp_path / "exec_stop.py").write_text(EXEC_STOP_PROGRAM)
    done = subprocess.run([sys.executable, "-m", "exec_stop"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=60, env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert done.stdout.strip() == "stopped, the text ran to its end: 1", done.stderr
    assert done.returncode == 130, done.stderr


IMPORT_STOP_PROGRAM = '''
import signal, sys, time
from fieldassembly.interrupts import request_stop

signal.signal(signal.SIGINT, request_stop)
imported = []
try:
    import stop_while_imported      # it sends itself SIGINT while it is imported
    imported.append(stop_while_imported.WHOLE)
    time.sleep(5.0)
    print("not stopped")
except KeyboardInterrupt:
    print("stopped after the import:", imported)
'''


def test_a_signal_during_an_import_acts_after_it(tmp_path):
    # the signal test saw "Exception ignored in: <function _get_module_lock.<locals>.cb>" once in 20 stops: raised
    # inside the import machinery, a KeyboardInterrupt is discarded there, or leaves a module half made. (In a
    # process of its own: a pytest worker runs its tests inside text exec ran, where every signal is deferred.)
    (tmp_path / "stop_while_imported.py").write_text("import os, signal\nos.kill(os.getpid(), signal.SIGINT)\n"
                                                     "WHOLE = True\n")
    (tmp_path / "import_stop.py").write_text(IMPORT_STOP_PROGRAM)
    done = subprocess.run([sys.executable, "-m", "import_stop"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=60, env=dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path])))
    assert done.stdout.strip() == "stopped after the import: [True]", done.stderr
    assert "Exception ignored" not in done.stderr


def test_a_signal_while_a_figure_is_drawn_acts_after_it_and_never_inside_a_callback(monkeypatch):
    # the signal loop saw 1 stop in 200 print "Exception ignored in: <function TransformNode.set_children...>":
    # matplotlib frees its transforms in weakref callbacks (also when the garbage collector gets to a figure's
    # cycles, at any later instant), and a KeyboardInterrupt raised there is discarded and printed
    import gc
    import weakref

    from fieldassembly.interrupts import clear_stop, request_stop, signals_held

    class Node:
        pass

    discarded, ran = [], []
    monkeypatch.setattr(sys, "unraisablehook", lambda info: discarded.append(info))

    @signals_held
    def draw():
        node = Node()
        node.cycle = node   # freed only by the collector, as a figure is
        weakref.finalize(node, lambda: ran.append("freed"))
        del node
        os.kill(os.getpid(), signal.SIGINT)
        ran.append("drawn")
        return "figure"

    before = signal.signal(signal.SIGINT, request_stop)
    try:
        gc.disable()
        with pytest.raises(KeyboardInterrupt):
            draw()
    finally:
        gc.enable()
        signal.signal(signal.SIGINT, before)
        clear_stop()
    assert ran == ["drawn", "freed"]   # the whole function ran, its garbage was collected, then the stop came
    assert discarded == []
