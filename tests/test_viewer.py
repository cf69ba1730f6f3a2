"""The viewer's data and page, without a browser (the browser tests are in test_viewer_browser.py).

Reference values come from the execution itself (its stage durations, end poses and dense output),
from the plan's fields evaluated by the simulator (``Field.force_density``), or from the paper's
field laws written out (eqs. 6, 11 and 16 with the FadeOut profile of docs/conventions.md).
"""

from __future__ import annotations

import dataclasses
import json
import math
from html.parser import HTMLParser

import numpy as np
import pytest

from fieldassembly.app.viz.viewer import (
    SCHEMA,
    ViewerDataError,
    build_viewer_data,
    describe_field,
    render_viewer_html,
    write_viewer,
)
from fieldassembly.assembly.execution import execute
from fieldassembly.assembly.planning import RadialKind, plan_assembly
from fieldassembly.assembly.planning.kinds import ActuatedKind
from fieldassembly.assembly.problem import ROLES
from fieldassembly.geometry.pose import Pose
from fieldassembly.io.scenario import load_example
from fieldassembly.physics.fields.affine import Curl, Push, Radial
from fieldassembly.physics.fields.base import FieldSum
from fieldassembly.physics.fields.profiles import FadeOut, UserProfile
from fieldassembly.physics.fields.regions import HalfPlane


@pytest.fixture(scope="module")
def run():
    sc = load_example()
    problem = sc.to_problem()
    plan = plan_assembly(problem, sc.planner_settings())
    result = execute(problem, plan)
    return problem, plan, result, build_viewer_data(problem, plan, result)


def stage_starts(result) -> list[float]:
    """Global start of each stage: the running sum of the executed durations."""
    return list(np.concatenate([[0.0], np.cumsum([s.duration for s in result.stages])[:-1]]))


def reference_pose(result, t: float, role: str) -> np.ndarray:
    """The execution's dense-output pose at global time t (a boundary belongs to the stage it ends)."""
    starts = stage_starts(result)
    for i, stage in enumerate(result.stages):
        if t <= starts[i] + stage.duration + 1e-12 or i == len(result.stages) - 1:
            local = min(max(t - starts[i], 0.0), stage.duration)
            return stage.trajectory.trajectories[ROLES.index(role)].pose_at(local)
    raise AssertionError("unreachable")


def fadeout(t: float, t0: float, tau: float) -> float:
    """docs/conventions.md: g(t) = 1 - sin((t - t0)/tau) on [t0, t0 + tau pi/2], zero elsewhere."""
    s = (t - t0) / tau
    return 1.0 - math.sin(s) if 0.0 <= s <= math.pi / 2 else 0.0


def evaluate_terms(terms: list[dict], p: np.ndarray, t: float) -> np.ndarray:
    """The data's affine terms at a point, evaluated independently of the page's script."""
    out = np.zeros(2)
    for term in terms:
        if any(n0 * p[0] + n1 * p[1] > off for n0, n1, off in term["halfplanes"]):
            continue
        prof = term["profile"]
        if prof["kind"] == "constant":  # docs: the value from its start on (None: always)
            g = prof["value"] if prof["start"] is None or t >= prof["start"] else 0.0
        else:
            g = fadeout(t, prof["t0"], prof["tau"])
        out += g * (np.array(term["A"]) @ p + np.array(term["b"]))
    return out


# ---- the data -----------------------------------------------------------------------------------


def test_data_is_plain_json_with_the_documented_keys(run):
    *_, data = run
    text = json.dumps(data, allow_nan=False)
    assert json.loads(text) == data
    assert data["schema"] == SCHEMA
    assert set(data) >= {"workspace", "parts", "targets", "assembly", "stages", "frames", "events", "plan",
                         "outcome"}
    assert data["workspace"]["dividing_line_x"] == 0.0
    assert data["workspace"]["origins"] == {"left": [-5.0, 0.0], "right": [5.0, 0.0]}  # (±W/4, 0), W = 20
    assert data["parts"]["inserting"]["label"] == "P1" and data["parts"]["inserted"]["label"] == "P2"
    # the default bar is the 3 x 1 rectangle of rectangle_in_slot.yaml, centroid (1.5, 0.5) by hand
    assert data["parts"]["inserting"]["shell"] == [[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [0.0, 1.0]]
    assert data["parts"]["inserting"]["centroid"] == pytest.approx([1.5, 0.5], abs=1e-12)


def test_targets_and_outcome_are_the_executions(run):
    problem, plan, result, data = run
    for r in ROLES:
        assert data["targets"][r] == pytest.approx(plan.targets[r].as_array().tolist(), abs=1e-10)
    out = data["outcome"]
    assert out["success"] is True and out["failure"] is None
    assert out["errors"]["position"] == pytest.approx(result.errors.position, rel=1e-11)
    assert out["tolerance"]["position"] == problem.tolerance.position
    assert [c["name"] for c in data["plan"]["checks"]] == [c.name for c in plan.checks]
    assert data["plan"]["table"] == plan.table()
    assert [r["stage"] for r in data["plan"]["rows"]] == ["centering", "rotation", "horizontal push"]


def test_stages_chain_on_one_global_clock(run):
    _, _, result, data = run
    starts = stage_starts(result)
    for i, (stage, res) in enumerate(zip(data["stages"], result.stages)):
        assert stage["name"] == res.name
        assert stage["start"] == pytest.approx(starts[i], abs=1e-9)
        assert stage["end"] - stage["start"] == pytest.approx(res.duration, abs=1e-9)
        if i:
            assert stage["start"] == data["stages"][i - 1]["end"]  # the same number, not just close
    assert data["stages"][0]["start"] == 0.0


def test_every_stage_boundary_is_a_frame_with_the_stage_end_pose(run):
    problem, _, result, data = run
    frames = data["frames"]
    starts = stage_starts(result)
    for i, (stage, res) in enumerate(zip(data["stages"], result.stages)):
        k = stage["end_frame"]
        assert frames["t"][k] == stage["end"]
        assert frames["t"][k] == pytest.approx(starts[i] + res.duration, abs=1e-9)
        for r in ROLES:
            assert frames["poses"][r][k] == pytest.approx(res.end_poses[r].as_array().tolist(), abs=1e-9)
        # a boundary frame is displayed as the start of the next stage
        assert frames["stage"][k] == min(i + 1, len(result.stages) - 1)
        assert data["stages"][min(i + 1, len(result.stages) - 1)]["start_frame"] == k or i == len(result.stages) - 1
    for r in ROLES:
        assert frames["poses"][r][0] == pytest.approx(problem.pose(r).as_array().tolist(), abs=1e-12)
    assert frames["t"][-1] == data["stages"][-1]["end"]


def test_frames_follow_the_executions_dense_output(run):
    _, _, result, data = run
    frames = data["frames"]
    for k in range(0, len(frames["t"]), 17):
        for r in ROLES:
            assert frames["poses"][r][k] == pytest.approx(reference_pose(result, frames["t"][k], r), abs=1e-9)


def test_frames_are_about_the_count_asked_and_denser_where_parts_move(run):
    _, _, result, data = run
    t = np.array(data["frames"]["t"])
    assert np.all(np.diff(t) > 0)
    assert 600 <= len(t) <= 600 + 4 + len(data["events"])
    fewer = build_viewer_data(*run[:3], frames=50)
    assert 50 <= len(fewer["frames"]["t"]) <= 50 + 4 + len(fewer["events"])
    # the horizontal push is active on its first tau pi/2 (FadeOut, tau = 1): many frames there,
    # against the last quarter of the stage where P1 only creeps to rest
    push = data["stages"][2]
    active = np.count_nonzero((t >= push["start"]) & (t <= push["start"] + math.pi / 2)) / (math.pi / 2)
    tail = np.count_nonzero(t >= push["end"] - push["duration"] / 4) / (push["duration"] / 4)
    assert active > 3 * tail


def test_integrator_restarts_are_exact_frames(run):
    _, _, result, data = run
    starts = stage_starts(result)
    restarts = [e for e in data["events"] if e["kind"] == "restart"]
    expected = sorted(starts[i] + ev.time for i, s in enumerate(result.stages) for ev in s.trajectory.events)
    assert [e["t"] for e in restarts] == pytest.approx(expected, abs=1e-9)
    # the curl's FadeOut ends at tau pi/2 = pi/2 after the rotation starts (docs/conventions.md)
    assert any(e["t"] == pytest.approx(starts[1] + math.pi / 2, abs=1e-9) for e in restarts)
    for e in data["events"]:
        assert data["frames"]["t"][e["frame"]] == e["t"]


def test_extra_events_become_exact_frames_and_keep_their_keys(run):
    problem, plan, result, _ = run
    starts = stage_starts(result)
    t_contact = starts[2] + 4.321
    events = [
        {"t": t_contact, "kind": "contact", "label": "P1 touches P2", "points": [[0.0, -0.5], [0.0, 0.5]],
         "impulses": [[0.1, 0.0], [0.05, 0.0]]},
        {"t": starts[1] + 0.75, "kind": "sensing", "label": "camera", "sigma": 0.01},
        {"t": starts[1], "kind": "correction"},
    ]
    data = build_viewer_data(problem, plan, result, extra_events=events)
    got = {e["kind"]: e for e in data["events"]}
    contact = got["contact"]
    assert contact["points"] == [[0.0, -0.5], [0.0, 0.5]] and contact["impulses"] == [[0.1, 0.0], [0.05, 0.0]]
    assert got["sensing"]["sigma"] == 0.01 and got["correction"]["label"] == "correction"
    k = contact["frame"]
    assert data["frames"]["t"][k] == contact["t"] == pytest.approx(t_contact, abs=1e-9)
    for r in ROLES:
        assert data["frames"]["poses"][r][k] == pytest.approx(reference_pose(result, t_contact, r), abs=1e-9)
    # an event on a stage boundary shares the boundary's frame and its end-of-stage pose
    assert got["correction"]["frame"] == data["stages"][1]["start_frame"]


@pytest.mark.parametrize("event, words", [
    ({"kind": "sensing"}, "missing key(s) t"),
    ({"t": -1.0, "kind": "sensing"}, "extra_events[0].t"),
    ({"t": 1e9, "kind": "sensing"}, "global clock"),
    ({"t": 1.0, "kind": ""}, "extra_events[0].kind"),
    ({"t": 1.0, "kind": "contact", "points": [[0, 0]]}, "one impulse per contact point"),
    ({"t": 1.0, "kind": "contact", "points": [[0, 0, 0]], "impulses": [1.0]}, "[x, y] points"),
    ({"t": 1.0, "kind": "contact", "points": [[0, 0]], "impulses": [[1, 2, 3]]}, "impulses[0]"),
    ("contact at 1", "expected a mapping"),
])
def test_bad_extra_events_say_what_is_wrong(run, event, words):
    with pytest.raises(ViewerDataError) as info:
        build_viewer_data(*run[:3], extra_events=[event])
    assert words in str(info.value)


def test_field_terms_reproduce_the_simulators_fields(run):
    problem, plan, _, data = run
    rng = np.random.default_rng(13)
    w, h = problem.workspace.width / 2, problem.workspace.height / 2
    points = np.column_stack([rng.uniform(-w, w, 60), rng.uniform(-h, h, 60)])
    for stage_data, stage in zip(data["stages"], plan.stages):
        for side in ("left", "right"):
            hp = stage.fields[side]
            terms = stage_data["fields"][side]["terms"]
            assert stage_data["fields"][side]["kind"] == hp.name
            field = hp.build(stage.line.region(side))
            for t in (0.0, 0.4, 1.2, 3.0):
                for p in points:
                    expected = np.zeros(2) if field is None else field.force_density(p, t)
                    assert evaluate_terms(terms, p, t) == pytest.approx(expected, abs=1e-10)


def test_curl_stage_terms_are_the_papers_laws(run):
    _, plan, _, data = run
    params = plan.stage("rotation").fields["left"].parameters
    beta, beta_r, tau, (cx, cy) = params["beta"], params["beta_r"], params["tau"], params["center"]
    terms = data["stages"][1]["fields"]["left"]["terms"]
    for p, t in (((-7.0, 1.0), 0.3), ((-2.5, -3.0), 1.0), ((-4.0, 2.0), 2.0)):
        x, y = p
        # eq. 11: beta (-(y - cy), x - cx) (1 - sin t/tau) plus the radial hold of eq. 6
        g = 1 - math.sin(t / tau) if t <= tau * math.pi / 2 else 0.0
        expected = [g * beta * -(y - cy) - beta_r * (x - cx), g * beta * (x - cx) - beta_r * (y - cy)]
        assert evaluate_terms(terms, np.array(p), t) == pytest.approx(expected, abs=1e-10)
    # the left field is zero in the right half plane
    assert evaluate_terms(terms, np.array([3.0, 1.0]), 0.3) == pytest.approx([0.0, 0.0], abs=0)


def test_a_half_plane_without_field_has_no_terms(run):
    *_, data = run
    push = data["stages"][2]["fields"]
    assert push["right"] == {"kind": "none", "parameters": {}, "terms": []}
    assert len(push["left"]["terms"]) == 1
    assert push["left"]["terms"][0]["profile"] == {"kind": "fadeout", "t0": 0.0, "tau": 1.0}
    assert push["left"]["terms"][0]["halfplanes"] == [[1.0, 0.0, 0.0]]  # x <= 0


def test_describe_field_flattens_sums_and_keeps_regions():
    left = HalfPlane((1.0, 0.0), 0.0)
    fld = FieldSum((Curl(2.0, (1.0, 1.0), profile=FadeOut(0.5, 2.0)), Push(3.0, math.pi / 2))).within(left)
    curl, push = describe_field(fld)
    assert curl["A"] == [[0.0, -2.0], [2.0, 0.0]] and curl["b"] == [2.0, -2.0]  # 2 rot90(p - (1, 1))
    assert curl["profile"] == {"kind": "fadeout", "t0": 0.5, "tau": 2.0}
    assert push["b"] == pytest.approx([0.0, 3.0], abs=1e-15) and push["profile"] == {"kind": "constant", "value": 1.0, "start": None}
    assert curl["halfplanes"] == push["halfplanes"] == [[1.0, 0.0, 0.0]]
    assert describe_field(None) == []
    assert describe_field(Radial(1.0))[0]["halfplanes"] == []


def test_fields_the_page_cannot_evaluate_are_refused_with_where_they_are(run):
    problem, plan, result, _ = run
    stage = plan.stages[0]
    array = ActuatedKind(RadialKind(1.0, (-5.0, 0.0)), pitch=0.5, extent=(-10, 0, -5, 5))
    bad_stage = stage.with_fields({"left": array})
    bad = dataclasses.replace(plan, stages=(bad_stage,) + plan.stages[1:])
    # the page draws the stages the result ran
    ran = dataclasses.replace(result, stages=(dataclasses.replace(result.stages[0], stage=bad_stage),)
                              + result.stages[1:])
    with pytest.raises(ViewerDataError) as info:
        build_viewer_data(problem, bad, ran)
    assert "ActuatorArray" in str(info.value) and "stage 'centering', left half plane" in str(info.value)
    with pytest.raises(ViewerDataError, match="UserProfile"):
        describe_field(Push(1.0, profile=UserProfile(lambda t: 1.0, support=(0.0, 1.0))))


def test_inputs_that_do_not_fit_are_refused(run):
    problem, plan, result, _ = run
    with pytest.raises(ViewerDataError, match="frames"):
        build_viewer_data(problem, plan, result, frames=1)
    short = dataclasses.replace(plan, stages=plan.stages[:2])
    with pytest.raises(ViewerDataError, match="not the plan's stages"):
        build_viewer_data(problem, short, result)


@pytest.fixture(scope="module")
def contact_run():
    """peg_in_hole: its push ends in a dock (a radial field switched on mid-stage) and P1 seats in P2's hole."""
    sc = load_example("peg_in_hole")
    problem = sc.to_problem()
    plan = plan_assembly(problem, sc.planner_settings())
    result = execute(problem, plan)
    assert problem.contact is not None and result.contact is not None and result.contact.first_stage is not None
    return problem, plan, result, build_viewer_data(problem, plan, result)


def expected_contacts(result, t: float) -> list:
    """The contacts the contact engine recorded at the last step at or before global time t, or []."""
    for start, stage in zip(stage_starts(result), result.stages):
        report = stage.trajectory.contact
        for run in () if report is None else report.runs:
            local = t - start
            if run.times[0] - 1e-9 <= local <= run.times[-1] + 1e-9:
                step = int(np.searchsorted(run.times, local + 1e-9, side="right")) - 1
                return [[*c.point_world, *c.normal_world, c.impulse, c.depth] for c in run.contacts[step]]
    return []


def test_frames_carry_the_contact_engines_contacts(contact_run):
    _, _, result, data = contact_run
    frames = data["frames"]
    with_contacts = 0
    for t, drawn in zip(frames["t"], frames["contacts"]):
        expected = expected_contacts(result, t)
        assert len(drawn) == len(expected)
        for got, want in zip(drawn, expected):
            assert got == pytest.approx(want, rel=1e-11, abs=1e-14)
        with_contacts += bool(expected)
    assert with_contacts >= 5


def test_the_first_contact_is_an_exact_frame_and_an_event(contact_run):
    _, _, result, data = contact_run
    summary = result.contact
    start = stage_starts(result)[[s.name for s in result.stages].index(summary.first_stage)]
    first = [e for e in data["events"] if e["kind"] == "contact"][0]
    assert first["t"] == pytest.approx(start + summary.first_time, abs=1e-9)
    assert first["label"].startswith("first contact")
    assert data["frames"]["t"][first["frame"]] == first["t"]
    assert data["frames"]["contacts"][first["frame"]] != []
    assert data["outcome"]["contact"]["pair"] == summary.pair
    assert data["outcome"]["contact"]["first_time"] == summary.first_time
    text = render_viewer_html(data)
    assert f"Contact: first in stage '{summary.first_stage}' at stage time {summary.first_time:.4f}; " \
           f"the pair ends {summary.pair}" in text


def test_a_run_without_contact_model_has_no_contacts():
    sc = load_example()
    problem = sc.to_problem().with_changes(contact=None)
    plan = plan_assembly(problem, sc.planner_settings())
    data = build_viewer_data(problem, plan, execute(problem, plan), frames=30)
    assert data["outcome"]["contact"] is None
    assert all(c == [] for c in data["frames"]["contacts"])
    assert not [e for e in data["events"] if e["kind"] in ("contact", "separation")]


def test_a_dock_switched_on_mid_stage_is_drawn_from_its_start(contact_run):
    problem, plan, _, data = contact_run
    index = [s.name for s in plan.stages].index("horizontal push")
    stage = plan.stages[index]
    side = plan.inserting_side
    params = stage.fields[side].parameters
    dock_start = params["dock_start"]
    # points inside the corridor (its pieces' vertex means) and elsewhere in the workspace
    inside = [np.mean(np.asarray(ring, dtype=float), axis=0) for ring in params["corridor"]]
    rng = np.random.default_rng(5)
    w, h = problem.workspace.width / 2, problem.workspace.height / 2
    points = inside + list(np.column_stack([rng.uniform(-w, w, 30), rng.uniform(-h, h, 30)]))
    for s in ("left", "right"):
        terms = data["stages"][index]["fields"][s]["terms"]
        fld = stage.fields[s].build(stage.line.region(s))
        # the data keeps 12 significant digits, so the switch-on is tested a little off the start itself
        for t in (0.5 * dock_start, dock_start - 1e-6, dock_start + 1e-9, dock_start + 1.0, stage.duration):
            for p in points:
                expected = np.zeros(2) if fld is None else fld.force_density(np.asarray(p), t)
                assert evaluate_terms(terms, np.asarray(p), t) == pytest.approx(expected, abs=1e-10)
    # eq. 6 written out at the corridor point on P1's side, once the push is over (tau pi/2) and the
    # dock is on: -beta_d (p - c*); before the dock starts, nothing
    beta, center = params["beta_dock"], np.asarray(params["dock_center"])
    terms = data["stages"][index]["fields"][side]["terms"]
    (p,) = [q for q in inside if problem.workspace.region(side).contains(q)][:1]
    assert params["tau"] * math.pi / 2 < 0.5 * dock_start
    assert evaluate_terms(terms, p, dock_start + 1.0) == pytest.approx(-beta * (p - center), abs=1e-10)
    assert evaluate_terms(terms, p, 0.5 * dock_start) == pytest.approx([0.0, 0.0], abs=0)


@pytest.mark.slow
def test_a_straddling_start_is_reported_as_a_violation_event():
    sc = load_example()
    problem = sc.to_problem().with_changes(inserted_pose=Pose(0.6, -1.0, 0.3))  # P2 over x = 0
    # the paper's stages without the part separation (which would move P2 off the line first)
    from fieldassembly.assembly.planning import PAPER_STRATEGY, Strategy

    plan = plan_assembly(problem, sc.planner_settings(), Strategy("paper", PAPER_STRATEGY.planners[1:]))
    result = execute(problem, plan)
    data = build_viewer_data(problem, plan, result, frames=100)
    violations = [e for e in data["events"] if e["kind"] == "violation"]
    assert [v["part"] for v in violations] == [v.part for v in result.violations]
    assert data["outcome"]["failure"] == result.failure == "half-plane violation"
    shell = np.array(data["parts"]["inserted"]["shell"])
    x = Pose(*data["frames"]["poses"]["inserted"][0]).to_world(shell)[:, 0]
    assert x.min() < 0.0 < x.max()


# ---- the page -----------------------------------------------------------------------------------


class _Page(HTMLParser):
    """Collects tags with their attributes and the text of each script and style element."""

    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.scripts: list[tuple[dict, str]] = []
        self.styles: list[str] = []
        self._open = None

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag in ("script", "style"):
            self._open = (tag, dict(attrs), [])

    def handle_data(self, text):
        if self._open:
            self._open[2].append(text)

    def handle_endtag(self, tag):
        if self._open and tag == self._open[0]:
            kind, attrs, parts = self._open
            if kind == "script":
                self.scripts.append((attrs, "".join(parts)))
            else:
                self.styles.append("".join(parts))
            self._open = None


def parse_page(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    page.close()
    return page


def test_the_page_is_one_self_contained_file(run):
    *_, data = run
    text = render_viewer_html(data)
    assert len(text.encode("utf-8")) < 1_000_000
    page = parse_page(text)
    for tag, attrs in page.tags:
        assert "src" not in attrs, (tag, attrs)
        if "href" in attrs:
            assert attrs["href"].startswith("data:"), (tag, attrs)
    assert ("link", {"rel": "icon", "href": "data:,"}) in page.tags
    assert [t for t, _ in page.tags].count("link") == 1
    json_scripts = [s for a, s in page.scripts if a.get("type") == "application/json"]
    code = [s for a, s in page.scripts if "type" not in a]
    assert len(json_scripts) == 1 and len(code) == 1 and len(page.styles) == 1
    assert "window.viewer" in code[0] and "function profileValue" in code[0]
    assert ".part[data-role" in page.styles[0]
    for fetching in ("fetch(", "XMLHttpRequest", "import(", "@import", "url(", "WebSocket", "sendBeacon"):
        assert fetching not in code[0] and fetching not in page.styles[0], fetching
    # the only absolute URL is the SVG namespace name, which is an identifier and never loaded
    assert text.count("http://") == text.count("http://www.w3.org/2000/svg") == 1
    assert "https://" not in text


def test_the_embedded_json_survives_hostile_text(run):
    problem, plan, result, _ = run
    nasty = "</script><script>alert(1)</script><!-- & \u2028 —"
    data = build_viewer_data(problem, plan, result, frames=20,
                             extra_events=[{"t": 1.0, "kind": "sensing", "label": nasty}])
    data["name"] = nasty
    data["plan"]["checks"][0]["detail"] = nasty
    data["outcome"]["warnings"] = [nasty]
    text = render_viewer_html(data)
    assert "<script>alert(1)" not in text
    page = parse_page(text)
    (embedded,) = [s for a, s in page.scripts if a.get("type") == "application/json"]
    assert json.loads(embedded) == data
    assert any(e["label"] == nasty for e in json.loads(embedded)["events"])
    assert [t for t, _ in page.tags].count("script") == 2


def test_the_report_shows_the_plan_checks_and_outcome(run):
    _, plan, result, data = run
    text = render_viewer_html(data)
    for stage in plan.stages:
        assert f"<td>{stage.name}</td>" in text and f"<td>{stage.duration:.3f}</td>" in text
    assert text.count('<span class="ok">ok</span>') == len(plan.checks)  # every check of the default passes
    assert '<span id="outcome-badge" class="badge ok">assembled</span>' in text
    assert f'<td class="ok">{result.errors.position:.3e}</td>' in text
    assert "The assembly succeeded." in text


def test_write_viewer_writes_the_rendered_page(run, tmp_path):
    *_, data = run
    path = write_viewer(data, tmp_path / "viewer.html")
    assert path == tmp_path / "viewer.html"
    assert path.read_text(encoding="utf-8") == render_viewer_html(data)


def test_render_refuses_what_is_not_viewer_data():
    with pytest.raises(ViewerDataError, match="build_viewer_data"):
        render_viewer_html({"name": "x"})
