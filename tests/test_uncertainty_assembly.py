"""Section 4 on the built-in examples: preimage, guarantee, simulation checks, CLI and report."""

from __future__ import annotations

import json

import numpy as np
import pytest
from shapely.geometry import Point

from fieldassembly.app.cli import main
from fieldassembly.app.jobs.common import scenario_uncertainty
from fieldassembly.assembly.planning import plan_assembly
from fieldassembly.geometry.pose import wrap_angle
from fieldassembly.io.scenario import load_example
from fieldassembly.studies.montecarlo.batch import run_batch
from fieldassembly.studies.montecarlo.sampling import ErrorModel, MonteCarloSpec, draw_trials
from fieldassembly.studies.uncertainty import PointRobotWorld, sample_cone_directions
from fieldassembly.studies.uncertainty.assembly import (
    SourceErrors,
    analyze_uncertainty,
    probe_starts,
    verify_guarantee_by_simulation,
)


def example_report(name):
    sc = load_example(name)
    problem = sc.to_problem()
    plan = plan_assembly(problem, sc.planner_settings())
    return problem, plan, scenario_uncertainty(sc, problem, plan)


def test_gross_and_precise_examples():
    _, _, gross = example_report("rectangle_in_slot")
    _, _, precise = example_report("dovetail")
    # paper section 4.1: delta = (S_g - S_p) / S_p against the threshold 0.2
    assert gross.cspace.classification == "gross" and gross.cspace.size_difference_rate > 0.2
    assert precise.cspace.classification == "precise" and precise.cspace.size_difference_rate < 0.2
    for rep in (gross, precise):
        assert rep.guaranteed and rep.analysis.guarantee.margin > 0
        assert rep.preimage.covers(Point(rep.start).buffer(rep.model.position_uncertainty))
        assert rep.preimage.contains(rep.cspace.goal_kernel.representative_point())


def test_point_robot_agrees_with_the_preimage_of_an_example():
    """2000 sampled starts and cone directions for the default example (acceptance 5)."""
    _, _, rep = example_report("rectangle_in_slot")
    bp = rep.analysis.backprojection
    cs = rep.cspace
    eps = rep.model.velocity_uncertainty
    world = PointRobotWorld(cs.c_obstacle, cs.goal_kernel, rep.model.friction, bounds=bp.window.bounds)
    rng = np.random.default_rng(7)
    inner = bp.preimage.buffer(-1e-9)
    x0, y0, x1, y1 = bp.preimage.bounds
    inside = outside = failed_outside = 0
    while inside + outside < 2000:
        start = rng.uniform((x0 - 0.5, y0 - 0.15), (x1, y1 + 0.15))
        if cs.c_obstacle.contains(Point(start)):
            continue
        if inner.contains(Point(start)):
            inside += 1
            run = world.run(start, rep.direction + rng.uniform(-eps, eps))
            assert run.reached_goal, (start, run.outcome)
        elif not bp.preimage.contains(Point(start)):
            outside += 1
            directions = sample_cone_directions(rep.direction, eps, 8, rng, include_extremes=True)
            failed_outside += any(not world.run(start, v).reached_goal for v in directions)
    assert inside >= 300
    # measured: every sampled outside start fails for some direction in the cone
    assert failed_outside / outside >= 0.95


@pytest.mark.slow
def test_full_physics_runs_from_the_guaranteed_disk_all_succeed_without_contact():
    """Gross assembly: every one of 200 starts in the disk succeeds, judged by the one success function.

    The slot is deeper than the insertion and wider than P1, so no run touches P2 (every pair ends free);
    the disk (r, phi, eps of the example) is small enough that the final pose is within the tolerance.
    """
    problem, plan, rep = example_report("rectangle_in_slot")
    counts = verify_guarantee_by_simulation(problem, plan, rep, starts=200, seed=1)
    assert counts["succeeded"] == 200
    assert counts["pair_states"] == {"free": 200}


@pytest.mark.slow
def test_flush_fit_runs_from_the_guaranteed_disk_seat_with_contact():
    """Precise assembly with contact: starts in the dovetail's disk seat, judged by the one success function.

    The contact engine runs with the model's friction mu, so P1 slides along the dovetail's faces as the
    backprojection assumes. 10 starts here (about 3 s each); ``benchmarks/contact_montecarlo.py
    --section guarantee`` runs 1000.
    """
    problem, plan, rep = example_report("dovetail")
    assert rep.guaranteed
    counts = verify_guarantee_by_simulation(problem, plan, rep, starts=10, seed=1)
    assert counts["succeeded"] == 10, counts["failed"]
    assert counts["pair_states"] == {"seated": 10}
    assert counts["friction"] == rep.model.friction


@pytest.mark.slow
def test_dovetail_starts_well_outside_the_preimage_fail_for_some_direction():
    problem, plan, rep = example_report("dovetail")
    # measured at 0.3 (60 r) in 4 directions: +x and -x seat, +y jams inside the preimage (the backprojection
    # lets P1 slide where the contact engine's friction holds it), -y jams outside the preimage
    probes = probe_starts(problem, plan, rep, 60 * rep.model.position_uncertainty, directions=4)
    assert not all(p["inside_preimage"] for p in probes)
    assert any(not p["success"] for p in probes if not p["inside_preimage"])


def test_starts_outside_a_failed_guarantee_do_fail_in_physics():
    # the same plan with a disk far larger than the slot's clearance: the runs hit the slot walls
    from fieldassembly.studies.uncertainty import UncertaintyModel

    problem, plan, _ = example_report("rectangle_in_slot")
    problem = problem.with_changes(contact=None)   # the runs that hit a wall overlap it (contact: slow jams)
    rep = analyze_uncertainty(problem, plan, UncertaintyModel(0.3, 0.0, 0.0))
    assert not rep.guaranteed
    counts = verify_guarantee_by_simulation(problem, plan, rep, starts=8, seed=2)
    assert counts["succeeded"] < 8
    assert sum(counts["causes"].values()) == 8 - counts["succeeded"] == len(counts["failed"])


@pytest.mark.slow
def test_propagated_bounds_hold_in_simulation():
    """Trials with errors inside the source bounds start the final push inside (r, phi)."""
    sc = load_example("peg_in_hole")
    problem = sc.to_problem().with_changes(contact=None)   # only the start of the final push is compared
    plan = plan_assembly(problem)
    bounds = SourceErrors(sensing_error=0.001, beta_relative_error=0.0005, gamma_relative_error=0.0005,
                          damping_relative_error=0.0005)
    rep = analyze_uncertainty(problem, plan, errors=bounds)
    spec = MonteCarloSpec(seed=4, sensing_error=ErrorModel(0.001, "bounded"), curl_error=ErrorModel(0.0005, "bounded"),
                          radial_error=ErrorModel(0.0005, "bounded"), push_error=ErrorModel(0.0005, "bounded"),
                          damping_error=ErrorModel(0.0005, "bounded"))
    trials = draw_trials(problem, plan, spec, 0, 400)
    res = run_batch(problem, plan, trials)
    p2 = res.final_poses["inserted"]
    target = plan.targets["inserted"]
    c1 = np.array([problem.inserting.centroid_world(q) for q in res.push_start])
    d = c1 - p2[:, :2]
    cos, sin = np.cos(p2[:, 2]), np.sin(p2[:, 2])
    seen = target.to_world(np.stack([cos * d[:, 0] + sin * d[:, 1], -sin * d[:, 0] + cos * d[:, 1]], axis=-1))
    offset = np.hypot(*(seen - rep.start).T)
    rel = np.array([wrap_angle(a) for a in res.push_start[:, 2] - p2[:, 2] - problem.assembly.relative_pose.theta])
    assert offset.max() <= rep.model.position_uncertainty
    assert np.abs(rel).max() <= rep.model.orientation_uncertainty
    # and the bounds are not vacuous: the trials use a good part of them
    assert offset.max() > 0.2 * rep.model.position_uncertainty


def test_preimage_command_writes_report_and_figure(tmp_path, capsys):
    out = tmp_path / "pre"
    code = main(["preimage", "--example", "rectangle_in_slot", "--position-uncertainty", "0.01",
                 "--orientation-uncertainty", "0.002", "--velocity-uncertainty", "0.005", "--out", str(out)])
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == [".fieldassembly-outputs.json", "preimage.png", "report.json"]
    report = json.loads((out / "report.json").read_text())
    u = report["uncertainty"]
    assert u["model"]["position_uncertainty"] == 0.01 and u["guaranteed"] is True
    assert u["crossed_first"]["kind"] in ("goal edge", "obstacle edge", "ray", "workspace bound")
    assert "GUARANTEED" in capsys.readouterr().out


@pytest.mark.parametrize("args, words", [
    (["--position-uncertainty", "-0.1"], "expected a finite number >= 0, got -0.1"),
    (["--velocity-uncertainty", "1.5708"], "expected a cone half-angle in [0, pi/2)"),
    (["--orientation-uncertainty", "-1"], "expected a finite number >= 0"),
])
def test_preimage_bad_input(tmp_path, capsys, args, words):
    out = tmp_path / "pre"
    assert main(["preimage", "--example", "rectangle_in_slot", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err
    assert not out.exists()


@pytest.mark.slow
def test_run_report_has_an_uncertainty_section(tmp_path):
    out = tmp_path / "run"
    assert main(["run", "--example", "dovetail", "--out", str(out), "--no-gif"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["uncertainty"]["classification"] == "precise"
    assert (out / "preimage.png").exists()
