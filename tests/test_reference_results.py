"""Today's results, pinned: a sample of ``tests/data/reference_results.json``.

The file was written by ``benchmarks/reference_results.py --write`` at the commit it names (issue 17,
acceptance 1: the restructuring leaves every result unchanged). It holds, for every built-in example,
the plan, the execution and a Monte Carlo run of the example's own ``monte_carlo`` section (2000 trials
of the default example, 200 of each flush example). Recomputing all of it costs about 45 CPU seconds
(``--check``; 15 CPU minutes before issue 19's speed-ups); this file recomputes a sample and compares it with
the record, through the same functions of the script, so that "what is recorded" is written once:

* every example's plan, exactly: its feasibility, reason, strategy and stages, and its numbers
  (durations, magnitudes) to the bit. They are closed forms of the scenario; a refactoring that
  keeps the arithmetic keeps every bit;
* the default example's execution and its first 100 Monte Carlo trials (fast), and each flush
  example's execution and first 5 trials (slow: the executions with contact);
* of an execution and of each trial: success and failure cause exactly, and both parts' final
  poses within ``POSE_RTOL`` relative plus ``POSE_ATOL`` (length units, or radians for the angles).

Why 1e-9: the executions integrate at rtol 1e-11 (the examples' ``integrator`` section), and moving
an example's start by 1e-15 to 1e-12 relative moves its final poses by at most 3e-14 (measured on
rectangle_in_slot, rectangle_pair and t_slot), so reordered arithmetic stays far inside 1e-9, while
a changed law, stage or settle time moves a pose by far more. The acceptance itself allows a tenth of
the tolerance (1e-4 here) where the arithmetic changed on purpose: ``--check`` says, per quantity,
whether results are bit-identical, within that tenth, or different. A change it calls ``close`` is
re-recorded with ``--write`` once reviewed, never absorbed by widening the bounds here.

The first trials of a run of N equal those of the recorded run: every trial's draws depend only on
(seed, trial index) and the batch engine computes each trial element by element (runner docstring).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = json.loads((ROOT / "tests" / "data" / "reference_results.json").read_text())
POSE_RTOL = 1e-9
POSE_ATOL = 1e-9
DEFAULT_SAMPLE = 100
FLUSH_SAMPLE = 5


def _script():
    spec = importlib.util.spec_from_file_location("reference_results", ROOT / "benchmarks" / "reference_results.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


script = _script()
NAMES = script.example_names()
DEFAULT, FLUSH = NAMES[0], NAMES[1:]


def assert_poses_close(recorded, computed, what: str) -> None:
    np.testing.assert_allclose(np.asarray(computed, dtype=float), np.asarray(recorded, dtype=float),
                               rtol=POSE_RTOL, atol=POSE_ATOL, err_msg=what)


def check_execution(name: str, computed: dict) -> None:
    recorded = REFERENCE["examples"][name]["execution"]
    ours = computed["execution"]
    assert (ours["success"], ours["failure"], ours["pair_state"]) == \
        (recorded["success"], recorded["failure"], recorded["pair_state"]), name
    for role in script.ROLE_NAMES:
        assert_poses_close(recorded["final_poses"][role], ours["final_poses"][role], f"{name}: {role} final pose")


def check_trials(name: str, trials: int) -> None:
    recorded = REFERENCE["examples"][name]["montecarlo"]
    assert recorded["columns"] == list(script.TRIAL_COLUMNS)
    computed = script.compute_montecarlo(name, trials)
    assert computed["seed"] == recorded["seed"]
    head = recorded["records"][:trials]
    # index, success and cause of every trial, exactly
    assert [r[:3] for r in computed["records"]] == [r[:3] for r in head], name
    assert_poses_close([r[3:] for r in head], [r[3:] for r in computed["records"]], f"{name}: trial final poses")


def test_the_record_covers_every_example_with_its_trial_counts():
    assert sorted(REFERENCE["examples"]) == sorted(NAMES)
    for name, example in REFERENCE["examples"].items():
        mc = example["montecarlo"]
        assert mc["trials"] == (2000 if name == DEFAULT else 200) == len(mc["records"])
        assert [r[0] for r in mc["records"]] == list(range(mc["trials"]))
        # the counts are the records' (what --check compares on a full run)
        assert mc["successes"] == sum(r[1] for r in mc["records"])
        causes = {}
        for r in mc["records"]:
            if r[2]:
                causes[r[2]] = causes.get(r[2], 0) + 1
        assert mc["failures"] == causes


@pytest.mark.parametrize("name", NAMES)
def test_the_plan_is_todays(name):
    computed = script.compute_plan_and_execution(name, execute=False)
    recorded = REFERENCE["examples"][name]
    assert computed["tolerance"] == recorded["tolerance"]
    # exact, numbers included (see the module docstring)
    assert computed["plan"] == recorded["plan"]


def test_the_default_example_executes_and_its_first_trials_end_as_today():
    check_execution(DEFAULT, script.compute_plan_and_execution(DEFAULT))
    check_trials(DEFAULT, DEFAULT_SAMPLE)


@pytest.mark.slow
@pytest.mark.parametrize("name", FLUSH)
def test_a_flush_example_executes_and_its_first_trials_end_as_today(name):
    check_execution(name, script.compute_plan_and_execution(name))
    check_trials(name, FLUSH_SAMPLE)
