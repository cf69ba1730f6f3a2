"""The viewer page in a real headless Chromium, driven through its controls.

Needs the ``playwright`` Python package and a system Chromium (``scripts/ensure_browser.py`` checks
both and installs Chromium where it can). Without them these tests are skipped on a developer's
machine, and fail in CI (``CI`` set) or when ``FIELDASSEMBLY_REQUIRE_BROWSER=1``.

Reference values are the execution's own: its stage durations, its stage end poses (the numbers
report.json writes, and report.json itself as ``fieldassembly run`` writes it), its trajectories' dense
output, its contact engine's recorded contacts, its final errors, and the simulator's field
(``Field.force_density``). Poses are read back from the SVG ``transform`` attribute of each part.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import io
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest

from fieldassembly.app.viz.viewer import build_viewer_data, write_viewer
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import PAPER_STRATEGY, PushKind, Strategy, plan_assembly
from fieldassembly.assembly.problem import ROLES
from fieldassembly.geometry.pose import Pose
from fieldassembly.io.scenario import load_example
from tests.test_viewer import reference_pose, stage_starts

pytestmark = pytest.mark.browser

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--no-first-run", "--disable-quic"]
POSE_TOL = 1e-6


def _load_ensure_browser():
    spec = importlib.util.spec_from_file_location("ensure_browser", ROOT / "scripts" / "ensure_browser.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def browser_required() -> bool:
    """In CI (``CI`` set to anything but empty, 0 or false) or on request the browser must be there."""
    ci = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")
    return ci or os.environ.get("FIELDASSEMBLY_REQUIRE_BROWSER") == "1"


def unavailable(reason: str):
    advice = "run `python scripts/ensure_browser.py` to see what is missing and how to install it"
    if browser_required():
        pytest.fail(f"the browser tests must run here (CI or FIELDASSEMBLY_REQUIRE_BROWSER=1) but {reason}; "
                    f"{advice}", pytrace=False)
    pytest.skip(f"{reason}; {advice}")


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        unavailable(f"the playwright package cannot be imported ({exc})")
    executable = _load_ensure_browser().find_chromium()
    if executable is None:
        unavailable("no Chromium executable was found (/usr/bin/chromium, chromium-browser, $FIELDASSEMBLY_CHROMIUM)")
    with sync_playwright() as pw:
        chromium = pw.chromium.launch(executable_path=executable, args=LAUNCH_ARGS)
        yield chromium
        chromium.close()


def perturbed_push(plan, problem, factor: float):
    """The plan with the horizontal push's gamma scaled by ``factor`` (so P1 stops short of its target)."""
    i = [s.name for s in plan.stages].index("horizontal push")
    stage = plan.stages[i]
    side = plan.inserting_side
    hp = stage.fields[side]
    push = PushKind(hp.gamma * factor, hp.angle, hp.distance, hp.tau)
    stages = list(plan.stages)
    stages[i] = stage.with_fields({side: push})
    return dataclasses.replace(plan, stages=tuple(stages))


@dataclasses.dataclass
class Run:
    problem: object
    plan: object
    result: object
    data: dict
    path: Path


def make_run(tmp, name: str, problem, plan, extra_events=None) -> Run:
    result = execute(problem, plan)
    data = build_viewer_data(problem, plan, result, extra_events=extra_events)
    return Run(problem, plan, result, data, write_viewer(data, tmp / f"{name}.html"))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("viewer")
    sc = load_example()
    problem = sc.to_problem()
    plan = plan_assembly(problem, sc.planner_settings())
    out = {"default": make_run(tmp, "default", problem, plan)}
    r = out["default"].result
    push_start = sum(s.duration for s in r.stages[:2])
    contact = [{"t": push_start + 7.5, "kind": "contact", "label": "P1 meets the slot floor",
                "points": [[0.5, -1.0], [2.0, -1.0]], "impulses": [[0.0, 0.2], [0.0, 0.1]]},
               {"t": push_start - 20.0, "kind": "sensing", "label": "camera fix"}]
    out["contact"] = make_run(tmp, "contact", problem, plan, contact)
    straddle = problem.with_changes(inserted_pose=Pose(0.6, -1.0, 0.3))  # P2 starts over x = 0
    # the paper's stages without the part separation (which would move P2 off the line first)
    without_separation = Strategy("paper", PAPER_STRATEGY.planners[1:])
    out["straddle"] = make_run(tmp, "straddle", straddle, plan_assembly(straddle, sc.planner_settings(),
                                                                        without_separation))
    out["failed"] = make_run(tmp, "failed", problem, perturbed_push(plan, problem, 0.8))
    return out


class Viewer:
    """A loaded page, with everything it logged and requested."""

    def __init__(self, browser, run: "Run | Path"):
        self.run = run
        self.url = (run if isinstance(run, Path) else run.path).as_uri()
        self.page = browser.new_page(viewport={"width": 1280, "height": 900})
        self.requests: list[str] = []
        self.console: list[str] = []
        self.errors: list[str] = []
        self.page.on("request", lambda req: self.requests.append(req.url))
        self.page.on("console", lambda msg: self.console.append(f"{msg.type}: {msg.text}"))
        self.page.on("pageerror", lambda exc: self.errors.append(str(exc)))
        self.page.goto(self.url)
        self.page.wait_for_function("window.viewer !== undefined")

    def js(self, expression: str):
        return self.page.evaluate(expression)

    def pose(self, role: str) -> np.ndarray:
        """The pose written in the part group's transform: translate(x y) rotate(degrees)."""
        text = self.page.get_attribute(f'#world g.part[data-role="{role}"]', "transform")
        m = re.fullmatch(r"translate\(([-+0-9.eE]+) ([-+0-9.eE]+)\) rotate\(([-+0-9.eE]+)\)", text)
        assert m, text
        return np.array([float(m[1]), float(m[2]), math.radians(float(m[3]))])

    def slide_to(self, frame: int) -> None:
        self.page.fill("#slider", str(frame))  # sets the value and fires input, as a drag does

    def arrows(self, side: str) -> list[tuple[np.ndarray, np.ndarray]]:
        """(grid point, field value) of every arrow drawn for a half plane."""
        items = self.page.eval_on_selector_all(
            f"#quiver-{side} path.arrow", "els => els.map(e => [e.dataset.p, e.dataset.f])")
        return [(np.array(p.split(), float), np.array(f.split(), float)) for p, f in items]

    def assert_clean(self) -> None:
        assert self.errors == [], self.errors
        assert [c for c in self.console if c.startswith(("error", "warning"))] == []
        assert self.requests == [self.url], self.requests
        self.page.close()


def assert_pose(actual, expected, tol=POSE_TOL):
    assert np.abs(np.asarray(actual) - np.asarray(expected)).max() <= tol, (actual, expected)


# ---- the tests ----------------------------------------------------------------------------------


def test_loads_with_no_error_and_no_request_but_its_own_file(browser, runs):
    v = Viewer(browser, runs["default"])
    assert v.page.title().startswith("rectangle_in_slot")
    assert v.page.inner_text("#outcome-badge") == "assembled"
    assert v.js("viewer.frameCount()") == len(runs["default"].data["frames"]["t"])
    v.page.click("#play")
    v.page.wait_for_function("viewer.currentFrame() > 3")
    v.page.click("#play")
    v.assert_clean()


def test_the_slider_shows_each_part_at_its_frame_pose(browser, runs):
    run = runs["default"]
    v = Viewer(browser, run)
    times = run.data["frames"]["t"]
    for k in (0, 57, 250, 344, 471, 520, len(times) - 1):
        v.slide_to(k)
        assert v.js("viewer.currentFrame()") == k
        assert v.js("viewer.currentTime()") == times[k]
        for role in ROLES:
            assert_pose(v.pose(role), reference_pose(run.result, times[k], role))
    v.assert_clean()


def test_every_stage_boundary_shows_the_executions_end_pose(browser, runs):
    run = runs["default"]
    v = Viewer(browser, run)
    times = np.array(run.data["frames"]["t"])
    ends = np.cumsum([s.duration for s in run.result.stages])
    for i, stage in enumerate(run.result.stages):
        (k,) = np.flatnonzero(np.abs(times - ends[i]) <= 1e-9)
        v.slide_to(int(k))
        for role in ROLES:
            # the same values report.json writes under stages[i].end_poses
            assert_pose(v.pose(role), stage.end_poses[role].as_array())
        shown = run.result.stages[min(i + 1, len(ends) - 1)].name
        assert shown in v.page.inner_text("#readout")
    v.assert_clean()


def test_play_advances_time_and_pause_stops_it(browser, runs):
    v = Viewer(browser, runs["default"])
    assert v.js("viewer.currentTime()") == 0.0
    v.page.select_option("#speed", "4")
    v.page.click("#play")
    assert v.page.inner_text("#play") == "Pause"
    v.page.wait_for_function("viewer.currentFrame() >= 10")
    v.page.click("#play")
    assert v.page.inner_text("#play") == "Play" and not v.js("viewer.isPlaying()")
    stopped = v.js("viewer.currentTime()")
    assert stopped > 0.0
    before = v.pose("inserting")
    v.page.wait_for_timeout(300)
    assert v.js("viewer.currentTime()") == stopped
    assert_pose(v.pose("inserting"), before, 0.0)
    v.assert_clean()


def test_stage_buttons_jump_to_each_stage_start(browser, runs):
    run = runs["default"]
    v = Viewer(browser, run)
    v.slide_to(len(run.data["frames"]["t"]) - 1)
    for i, start in enumerate(stage_starts(run.result)):
        v.page.click(f'button.stage-button[data-stage="{i}"]')
        assert v.js("viewer.currentTime()") == pytest.approx(start, abs=1e-9)
        assert "current" in v.page.get_attribute(f'button.stage-button[data-stage="{i}"]', "class")
        assert f"{i + 1}/{len(run.result.stages)} {run.result.stages[i].name}" in v.page.inner_text("#readout")
        for role in ROLES:
            expected = (run.problem.pose(role).as_array() if i == 0
                        else run.result.stages[i - 1].end_poses[role].as_array())
            assert_pose(v.pose(role), expected)
    v.assert_clean()


def test_the_field_overlay_is_the_plans_field_toggles_and_changes_in_the_curl_stage(browser, runs):
    run = runs["default"]
    v = Viewer(browser, run)
    frames = run.data["frames"]
    rotation = run.data["stages"][1]
    fld = run.plan.stage("rotation").world_field()
    # two frames inside the curl's active phase [0, pi/2] of the rotation stage's own clock
    inside = [k for k, t in enumerate(frames["t"]) if 0.15 < t - rotation["start"] < 1.4]
    drawn = {}
    for k in (inside[0], inside[-1]):
        v.slide_to(k)
        local = frames["t"][k] - rotation["start"]
        for side in ("left", "right"):
            arrows = v.arrows(side)
            assert len(arrows) > 50
            for p, f in arrows:
                assert (p[0] < 0) == (side == "left")
                # the data keeps 12 significant digits, so agreement is to about 1e-11 of the field's size
                assert f == pytest.approx(fld.force_density(p, local), rel=1e-9, abs=1e-9)
        drawn[k] = v.arrows("right")
    first, last = (np.array([f for _, f in drawn[k]]) for k in (inside[0], inside[-1]))
    assert np.abs(first - last).max() > 0.1  # the curl fades: a dynamic field
    v.page.click("#show-field-left")
    assert v.arrows("left") == [] and len(v.arrows("right")) > 50
    v.page.click("#show-field-right")
    assert v.arrows("right") == []
    v.page.click("#show-field-left")
    assert len(v.arrows("left")) > 50 and v.arrows("right") == []
    v.assert_clean()


def test_keyboard_shortcuts(browser, runs):
    v = Viewer(browser, runs["default"])
    last = v.js("viewer.frameCount()") - 1
    v.page.keyboard.press("End")
    assert v.js("viewer.currentFrame()") == last
    v.page.keyboard.press("Home")
    assert v.js("viewer.currentFrame()") == 0
    for _ in range(3):
        v.page.keyboard.press("ArrowRight")
    v.page.keyboard.press("ArrowLeft")
    assert v.js("viewer.currentFrame()") == 2
    v.page.focus("#slider")  # the slider's own arrow-key handling must not add a second step
    v.page.keyboard.press("ArrowRight")
    assert v.js("viewer.currentFrame()") == 3
    v.page.keyboard.press(" ")
    assert v.js("viewer.isPlaying()")
    v.page.wait_for_function("viewer.currentFrame() > 3")
    v.page.keyboard.press(" ")
    assert not v.js("viewer.isPlaying()")
    v.page.click("#step-forward")  # a focused button must not also click itself on space
    frame = v.js("viewer.currentFrame()")
    v.page.keyboard.press(" ")
    v.page.keyboard.press(" ")
    assert not v.js("viewer.isPlaying()") and v.js("viewer.currentFrame()") >= frame
    v.assert_clean()


def test_readout_errors_at_the_end_are_the_executions(browser, runs):
    run = runs["default"]
    v = Viewer(browser, run)
    v.page.keyboard.press("End")
    shown = v.js("viewer.errors()")
    for key, value in run.result.errors.to_dict().items():
        assert shown[key] == pytest.approx(value, rel=1e-6, abs=1e-12)
    assert f"{run.result.errors.position:.3e}".replace("e-0", "e-") in v.page.inner_text("#readout")
    v.assert_clean()


def test_zoom_pan_and_fit(browser, runs):
    run = runs["default"]
    v = Viewer(browser, run)
    start = v.js("viewer.viewBox()")
    assert start["w"] > run.problem.workspace.width
    box = v.page.locator("#scene").bounding_box()
    v.page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    v.page.mouse.wheel(0, -400)
    zoomed = v.js("viewer.viewBox()")
    assert zoomed["w"] < 0.8 * start["w"]
    v.page.mouse.down()
    v.page.mouse.move(box["x"] + box["width"] / 2 + 100, box["y"] + box["height"] / 2, steps=4)
    v.page.mouse.up()
    panned = v.js("viewer.viewBox()")
    assert panned["x"] < zoomed["x"] and panned["w"] == zoomed["w"]
    v.page.keyboard.press("End")
    v.page.click("#fit-parts")
    fit = v.js("viewer.viewBox()")
    for role in ROLES:
        part = run.problem.part(role)
        world = run.result.final_poses[role].to_world(part.vertices_local)
        assert fit["x"] <= world[:, 0].min() and world[:, 0].max() <= fit["x"] + fit["w"]
        assert fit["y"] <= -world[:, 1].max() and -world[:, 1].min() <= fit["y"] + fit["h"]  # the view's y is -y
    assert fit["w"] < 0.6 * start["w"]
    v.assert_clean()


def test_contact_events_are_drawn_at_their_time_and_marked_on_the_timeline(browser, runs):
    run = runs["contact"]
    v = Viewer(browser, run)
    assert v.page.locator(".marker.sensing").count() == 1
    assert v.page.locator("#contacts circle.contact-point").count() == 0
    v.page.click(".marker.contact")
    (event,) = [e for e in run.data["events"] if e["kind"] == "contact"]
    assert v.js("viewer.currentTime()") == event["t"]
    points = v.page.eval_on_selector_all("#contacts circle.contact-point",
                                         "els => els.map(e => [Number(e.getAttribute('cx')), Number(e.getAttribute('cy'))])")
    assert points == [[0.5, -1.0], [2.0, -1.0]]
    assert v.page.locator("#contacts path.impulse").count() == 2
    for role in ROLES:
        assert_pose(v.pose(role), reference_pose(run.result, event["t"], role))
    v.page.keyboard.press("Home")
    assert v.page.locator("#contacts circle.contact-point").count() == 0
    v.assert_clean()


def test_a_straddling_part_renders_at_its_pose(browser, runs):
    run = runs["straddle"]
    v = Viewer(browser, run)
    frames = run.data["frames"]
    part = run.problem.part("inserted")
    over = [k for k, p in enumerate(frames["poses"]["inserted"])
            if (lambda x: x.min() < 0.0 < x.max())(Pose(*p).to_world(part.vertices_local)[:, 0])]
    assert over and over[0] == 0
    for k in (over[0], over[len(over) // 2], over[-1]):
        v.slide_to(k)
        assert_pose(v.pose("inserted"), reference_pose(run.result, frames["t"][k], "inserted"))
    assert v.page.locator(".marker.violation").count() == len(run.result.violations) >= 1
    assert v.page.inner_text("#outcome-badge") == "failed: half-plane violation"
    v.assert_clean()


def test_a_failed_run_renders_with_its_outcome(browser, runs):
    run = runs["failed"]
    assert not run.result.success and run.result.failure == "position error"
    v = Viewer(browser, run)
    assert v.page.inner_text("#outcome-badge") == "failed: position error"
    assert "The assembly failed (position error)." in v.page.inner_text("#outcome")
    v.page.keyboard.press("End")
    for role in ROLES:
        assert_pose(v.pose(role), run.result.final_poses[role].as_array())
    assert v.js("viewer.errors()")["position"] == pytest.approx(run.result.errors.position, rel=1e-6)
    v.assert_clean()


def test_a_screenshot_is_not_blank(browser, runs, tmp_path):
    from PIL import Image

    v = Viewer(browser, runs["default"])
    v.slide_to(360)  # early in the rotation: both parts, the quiver and the trails are drawn
    png = v.page.screenshot(path=str(tmp_path / "viewer.png"))
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3).astype(int)
    assert pixels.std(axis=0).min() > 20
    assert len(np.unique(pixels // 16, axis=0)) > 50
    # P1's orange (#d95f02 at 0.8 opacity on the pale half-plane tint) and P2's green are on screen
    orange = (pixels[:, 0] > 190) & (pixels[:, 1] > 80) & (pixels[:, 1] < 140) & (pixels[:, 2] < 90)
    green = (pixels[:, 0] < 110) & (pixels[:, 1] > 140) & (pixels[:, 2] > 100) & (pixels[:, 2] < 160)
    assert orange.sum() > 500 and green.sum() > 500
    v.assert_clean()


# ---- the pages `fieldassembly run` writes, against its report.json ---------------------------------


@pytest.fixture(scope="module")
def written_runs(tmp_path_factory):
    """report.json and viewer.html as ``fieldassembly run`` writes them (through the job it calls)."""
    from fieldassembly.app.jobs.run import run_assembly

    out = {}
    for name in ("rectangle_in_slot", "peg_in_hole"):
        folder = tmp_path_factory.mktemp(name) / "out"
        run_assembly(load_example(name), folder, figures=False, gif=False)
        out[name] = folder
    return out


@pytest.mark.parametrize("example", ["rectangle_in_slot", "peg_in_hole"])
def test_the_page_matches_report_json_at_every_stage_boundary(browser, written_runs, example):
    """Acceptance 3: at t = 0 and at every stage boundary each part is where report.json says, to 1e-6."""
    folder = written_runs[example]
    report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    stages = report["execution"]["stages"]
    # the boundaries on the page's one clock: the running sums of the reported stage durations
    ends = np.cumsum([s["duration"] for s in stages])
    v = Viewer(browser, folder / "viewer.html")
    assert v.js("viewer.data.stages.map(s => s.name)") == [s["name"] for s in stages]
    v.page.keyboard.press("Home")
    for role in ROLES:
        assert_pose(v.pose(role), report["scenario"]["parts"][role]["pose"])
    for i, stage in enumerate(stages):
        # by the slider, at the stage's end frame ...
        v.slide_to(v.js(f"viewer.data.stages[{i}].end_frame"))
        assert v.js("viewer.currentTime()") == pytest.approx(ends[i], abs=1e-9)
        for role in ROLES:
            assert_pose(v.pose(role), stage["end_poses"][role])
        # ... and by the time itself, from the page's other frames
        v.js("viewer.setFrame(1)")
        v.js(f"viewer.setTime({float(ends[i])!r})")
        for role in ROLES:
            assert_pose(v.pose(role), stage["end_poses"][role])
    v.assert_clean()


def test_a_contact_run_draws_its_contacts_and_marks_the_first(browser, written_runs):
    folder = written_runs["peg_in_hole"]
    report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    summary = report["execution"]["contact"]
    assert summary["touched"]
    # the reference: the contact engine's own record of the same execution
    sc = load_example("peg_in_hole")
    problem = sc.to_problem()
    result = execute(problem, plan_assembly(problem, sc.planner_settings()))
    index = [s.name for s in result.stages].index(summary["first_stage"])
    start = stage_starts(result)[index]
    (run, *_) = [r for r in result.stages[index].trajectory.contact.runs if r.first_contact_time is not None]
    assert run.first_contact_time == summary["first_time"]
    v = Viewer(browser, folder / "viewer.html")
    assert v.page.locator("#contacts circle.contact-point").count() == 0
    first = v.page.locator(".marker.contact").first
    assert "first contact" in first.get_attribute("title")
    first.click()
    assert v.js("viewer.currentTime()") == pytest.approx(start + summary["first_time"], abs=1e-9)

    def drawn():
        points = v.page.eval_on_selector_all(
            "#contacts g.run circle.contact-point",
            "els => els.map(e => [Number(e.getAttribute('cx')), Number(e.getAttribute('cy'))])")
        ticks = v.page.eval_on_selector_all(
            "#contacts g.run path.impulse",
            "els => els.map(e => e.getAttribute('d').slice(1).split(/[ l]/).map(Number))")
        return np.array(points).reshape(-1, 2), np.array(ticks).reshape(-1, 4)

    for k in (v.js("viewer.currentFrame()"), v.js("viewer.currentFrame()") + 7):
        v.js(f"viewer.setFrame({k})")
        local = v.js("viewer.currentTime()") - start
        step = int(np.searchsorted(run.times, local + 1e-9, side="right")) - 1
        expected = run.contacts[step]
        points, ticks = drawn()
        assert len(points) == len(expected) >= 1
        for p, (x, y, dx, dy), c in zip(points, ticks, expected):
            np.testing.assert_allclose(p, c.point_world, atol=1e-9)
            np.testing.assert_allclose([x, y], c.point_world, atol=1e-9)
            # the tick: along the normal, its length in proportion to the impulse (one scale per page)
            nx, ny = c.normal_world
            assert dx * ny - dy * nx == pytest.approx(0.0, abs=1e-9 * max(1.0, abs(dx) + abs(dy)))
            assert dx * nx + dy * ny >= 0.0
        lengths = np.hypot(ticks[:, 2], ticks[:, 3])
        impulses = np.array([c.impulse for c in expected])
        np.testing.assert_allclose(lengths * impulses.max(), impulses * lengths.max(), rtol=1e-6, atol=1e-15)
        assert f"{len(expected)} · impulse" in v.page.inner_text("#readout")
    v.page.keyboard.press("Home")
    assert v.page.locator("#contacts circle.contact-point").count() == 0
    v.assert_clean()


def test_the_divider_is_each_stages_own_dividing_line(browser, tmp_path):
    # both parts in the left half plane: the separation stage's line at an angle, then the paper's x = 0
    from fieldassembly.assembly.planning import StageKind

    sc = load_example("figure1")
    base = sc.to_problem()
    problem = base.with_changes(
        inserting_pose=base.part("inserting").pose_from_centroid(np.array([-5.0, 2.5]), base.inserting_pose.theta),
        inserted_pose=base.part("inserted").pose_from_centroid(np.array([-5.0, -2.5]), base.inserted_pose.theta),
        inserting_sensed_theta=None, inserted_sensed_theta=None)
    plan = plan_assembly(problem, sc.planner_settings())
    assert plan.stages[0].kind == StageKind.SEPARATION
    run = make_run(tmp_path, "separated", problem, plan)
    v = Viewer(browser, run)
    w, h = problem.workspace.width / 2, problem.workspace.height / 2
    for frame, line in ((0, plan.stages[0].line), (len(run.data["frames"]["t"]) - 1, plan.stages[-1].line)):
        v.slide_to(frame)
        ends = np.array(v.js("['x1', 'y1', 'x2', 'y2'].map(a => +document.querySelector('.divider').getAttribute(a))"))
        ends = ends.reshape(2, 2)
        # both ends on the stage's line, on the workspace's boundary
        np.testing.assert_allclose(line.signed_distance(ends), 0.0, atol=1e-9)
        assert all(abs(abs(x) - w) < 1e-9 or abs(abs(y) - h) < 1e-9 for x, y in ends)
    v.assert_clean()
