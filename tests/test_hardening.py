"""Hardening, second round (issue 21): an edited manifest deletes nothing outside ``--out``; a signal
during a contact computation always stops the command with its documented code, and the store keeps
only whole, exact trials.

Each case runs the command line in a scratch folder full of a user's files (``tests/test_hostile_input.py``'s
``scratch`` fixture) and compares a byte-level snapshot of the folder before and after.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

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
        stops.append(stopped)
        assert "Exception ignored" not in err, err
        assert proc.returncode == 130, (sig, err)
        assert stopped < STOP_WITHIN_S, (sig, stopped)
        assert "Traceback" not in err
        kept = _trials(out / "results.sqlite")
        assert kept == reference[:len(kept)], f"try {attempt}: the stored trials are not the uninterrupted run's"
    print(f"signal to exit over {len(stops)} tries: max {max(stops):.2f} s, median {sorted(stops)[len(stops) // 2]:.2f} s")
    assert len(stops) >= SIGNAL_TRIES // 2
