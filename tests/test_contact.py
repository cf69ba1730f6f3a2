"""The contact engine against closed forms, hand derivations and independent computations.

Reference values: closed-form damped motion (docs/notes.md, "Model"), shapely clipping for field resultants,
Newton's restitution law, conservation of momentum, and a hand derivation of two-point contact of a peg
in a slot (Whitney 1982). Tolerances name what they protect.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import settings as hyp_settings
from scipy.optimize import brentq, linprog
from shapely.geometry import Polygon
from shapely.ops import unary_union

from fieldassembly import InvalidFieldError, Part, Pose, SimulationError
from fieldassembly.geometry.pose import rotation_matrix
from fieldassembly.geometry.shapes import SHAPES, make_shape
from fieldassembly.physics.contact.engine import simulate_contact
from fieldassembly.physics.contact.pieces import convex_pieces
from fieldassembly.physics.contact.records import classify_contact
from fieldassembly.physics.contact.settings import ContactSettings
from fieldassembly.physics.dynamics import state_from_pose
from fieldassembly.physics.fields.affine import Push, Radial
from fieldassembly.physics.fields.profiles import Constant, FadeOut
from fieldassembly.physics.fields.regions import HalfPlane
from tests.conftest import random_star

NO_FIELD = Push(0.0)


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


# ----------------------------------------------------------------------------------------------
# Convex pieces
# ----------------------------------------------------------------------------------------------


def _boundary_edges(part: Part) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for ring in (part.vertices_local, *part.holes_local):
        for i in range(len(ring)):
            out.append((ring[i], ring[(i + 1) % len(ring)]))
    return out


def _check_pieces(part: Part) -> None:
    pieces = convex_pieces(part)
    scale = max(1.0, float(np.abs(part.vertices_local).max()))
    # union area equals the part's area (Green's theorem in Part), and the pieces do not overlap
    polys = [Polygon(p) for p in pieces]
    assert unary_union(polys).area == pytest.approx(part.area, rel=1e-12)
    assert sum(p.area for p in polys) == pytest.approx(part.area, rel=1e-12)
    for p in pieces:
        # counter-clockwise and convex: every turn to the left (cross products written out), and the
        # ring is its own convex hull
        e = np.roll(p, -1, axis=0) - p
        turns = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
        assert np.all(turns >= -1e-12 * scale * scale)
        assert Polygon(p).convex_hull.area == pytest.approx(Polygon(p).area, rel=1e-12)
    # every boundary edge lies whole on one edge of exactly one piece, and no piece vertex falls strictly
    # inside a boundary edge (which would split that face)
    for a, b in _boundary_edges(part):
        ab = b - a
        length = math.hypot(*ab)
        holders = 0
        for p in pieces:
            for i in range(len(p)):
                c, d = p[i], p[(i + 1) % len(p)]
                on_line = (abs(_cross(ab, c - a)) <= 1e-9 * length * scale
                           and abs(_cross(ab, d - a)) <= 1e-9 * length * scale)
                if not on_line:
                    continue
                s = sorted(((c - a) @ ab / length ** 2, (d - a) @ ab / length ** 2))
                if s[0] <= 1e-12 and s[1] >= 1 - 1e-12:
                    holders += 1
            for q in p:
                s = (q - a) @ ab / length ** 2
                if 1e-9 < s < 1 - 1e-9:
                    assert abs(_cross(ab, q - a)) > 1e-9 * length * scale, f"piece vertex {q} splits edge {a}-{b}"
        assert holders == 1, f"boundary edge {a}-{b} is on {holders} piece edges"


@pytest.mark.parametrize("fixture", ["unit_square", "triangle", "l_part", "holed_square"])
def test_convex_pieces_of_canonical_parts(fixture, request):
    _check_pieces(request.getfixturevalue(fixture))


def test_convex_pieces_of_library_shapes():
    for name in SHAPES:
        _check_pieces(make_shape(name))
    # a convex part stays one piece; the L needs two (one reflex vertex); the holed square four
    assert len(convex_pieces(make_shape("rectangle"))) == 1
    assert len(convex_pieces(make_shape("L"))) == 2


@hyp_settings(max_examples=25, deadline=None)
@given(random_star)
def test_convex_pieces_of_random_star_polygons(verts):
    _check_pieces(Part(verts))


# ----------------------------------------------------------------------------------------------
# Exact damping and field resultants
# ----------------------------------------------------------------------------------------------


def test_free_body_under_constant_push_matches_closed_form():
    # docs/notes.md, "Model": M dv/dt = F - k S v, so v(t) = v0 e^{-at} + F/(M a) (1 - e^{-at}), a = k / rho,
    # x(t) = x0 + (v0 - v_inf)(1 - e^{-at})/a + v_inf t; the spin decays at the same rate
    part = Part([[0, 0], [2, 0], [2, 1], [0, 1]], density=2.0)
    k, gamma, angle = 0.3, 1.0, 0.3
    a = k / part.density
    state0 = np.array([0.0, 0.0, 0.1, 0.5, -0.2, 0.05])
    run = simulate_contact([part], Push(gamma, angle), state0, k, 0.0, 20.0)
    assert run.steps > 500   # many steps, so rounding or a leaking force would accumulate
    t = run.times[:, None]
    force = gamma * part.area * np.array([math.cos(angle), math.sin(angle)])
    v_inf = force / (part.mass * a)
    v0 = state0[3:5]
    v_ref = v0 * np.exp(-a * t) + v_inf * (1 - np.exp(-a * t))
    x_ref = state0[:2] + (v0 - v_inf) * (1 - np.exp(-a * t)) / a + v_inf * t
    np.testing.assert_allclose(run.states[:, 3:5], v_ref, rtol=1e-12, atol=1e-12 * np.abs(v_inf).max())
    np.testing.assert_allclose(run.states[:, :2], x_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(run.states[:, 5], 0.05 * np.exp(-a * t[:, 0]), rtol=1e-12, atol=1e-16)
    np.testing.assert_allclose(run.states[:, 2], 0.1 + 0.05 * (1 - np.exp(-a * t[:, 0])) / a, atol=1e-12)


def test_fadeout_push_distance_is_eq17():
    # eq. 17 with docs/notes.md: a push gamma g(t) slides a free part d = gamma G / k, G = pi/2 - 1; the midpoint
    # sampling of the profile keeps the impulse second-order accurate, and the whole distance is covered
    part = make_shape("rectangle", width=3, height=1)
    k, gamma = 0.3, 0.8
    duration = math.pi / 2 + math.log(1e12) / k
    run = simulate_contact([part], Push(gamma, 0.0, profile=FadeOut()), [0, 0, 0, 0, 0, 0], k, 0.0, duration)
    d = gamma * (math.pi / 2 - 1) / k
    # midpoint rule on G: error h^2/24 |g'(pi/2) - g'(0)| = h^2/24 with the ceiling step h = 0.01 pi/2,
    # 1.8e-5 of G; the goal tolerance (1e-3) is far above
    assert run.final_state[0] == pytest.approx(d, rel=3e-5)


def test_field_resultant_on_a_straddling_part_is_exact():
    # a push confined to x <= 0 acts on the part of the L left of the line: shapely's clipped area and
    # centroid give F = gamma S_R n and T = (c_R - c) x F independently of fields.py's clipping
    part = Part([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], density=1.5)
    gamma, angle = 1.3, 0.7
    fld = Push(gamma, angle, profile=Constant()).within(HalfPlane((1.0, 0.0), 0.0))
    pose = Pose(-1.2, 0.4, 0.35)
    world = part.polygon_world(pose)
    clipped = world.intersection(Polygon([(-50, -50), (0, -50), (0, 50), (-50, 50)]))
    n = np.array([math.cos(angle), math.sin(angle)])
    force = gamma * clipped.area * n
    c = part.centroid_world(pose)
    c_r = np.array(clipped.centroid.coords[0])
    torque = _cross(c_r - c, force)
    k = 0.4
    run = simulate_contact([part], fld, state_from_pose(part, pose), k, 0.0, 1e-3,
                           settings=ContactSettings(step=1e-3))
    np.testing.assert_allclose(run.wrenches[0], [*force, torque], rtol=1e-12, atol=1e-12)
    # and the velocity after the step is the exact damped response to it (from rest)
    a, h = k / part.density, 1e-3
    gain = (1 - math.exp(-a * h)) / a
    np.testing.assert_allclose(run.states[1, 3:], [*(force / part.mass * gain), torque / part.inertia * gain],
                               rtol=1e-12, atol=1e-15)


# ----------------------------------------------------------------------------------------------
# Contact physics
# ----------------------------------------------------------------------------------------------


SQUARE = Part([[0, 0], [1, 0], [1, 1], [0, 1]], name="square")
WALL = Part([[0, 0], [0.5, 0], [0.5, 4], [0, 4]], name="wall")
WALL_AT_2 = [(WALL, Pose(2.0, -2.0, 0.0))]   # its face at x = 2


@pytest.mark.parametrize("e", [0.2, 0.5, 0.8])
@pytest.mark.parametrize("k", [0.0, 0.3])
def test_restitution_matches_request(e, k):
    # Newton's law: the normal rebound speed is e times the approach speed. With damping the speeds are
    # compared at the impact time from the closed form x(t) = v0 (1 - e^{-at})/a (face 1.5 from the wall)
    v0, gap = 0.5, 1.5
    run = simulate_contact([SQUARE], NO_FIELD, [0, 0, 0, v0, 0, 0], k, 0.0, 9.0,
                           settings=ContactSettings(restitution=e, friction=0.3), static_parts=WALL_AT_2)
    a = k / SQUARE.density
    t_impact = -math.log(1 - gap * a / v0) / a if a else gap / v0
    approach = v0 * math.exp(-a * t_impact)
    after = np.flatnonzero(run.states[:, 3] < 0)[0]
    rebound = -run.states[after, 3] * math.exp(a * (run.times[after] - t_impact))
    assert rebound / approach == pytest.approx(e, rel=0.01)


@pytest.mark.slow
def test_no_contact_gains_energy():
    # with the field off and no damping, kinetic energy changes only at contacts, and contacts with
    # e <= 1 and Coulomb friction are passive: K after a step <= K before it, to 1e-9 relative
    rng = np.random.default_rng(7)
    block = make_shape("slot_block", width=4, height=3, slot_width=1.2, slot_depth=1.5)
    bar = make_shape("rectangle", width=3, height=1)
    checked = 0
    for e in (0.0, 0.5, 1.0):
        for mu in (0.0, 0.5, 1.0):
            spin = rng.uniform(-1, 1)
            state = [-1.8, 1.5 + rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05), 0.6, rng.uniform(-0.1, 0.1), spin]
            run = simulate_contact([bar], NO_FIELD, state, 0.0, 0.0, 3.0,
                                   settings=ContactSettings(restitution=e, friction=mu),
                                   static_parts=[(block, Pose(0, 0, 0))])
            ke = run.kinetic_energy
            hit = np.array([bool(c) for c in run.contacts])
            assert hit.any()
            gain = (ke[1:] - ke[:-1])[hit[1:]]
            assert np.all(gain <= 1e-9 * ke[0]), (e, mu, gain.max() / ke[0])
            checked += int(hit.sum())
    # two free parts colliding obliquely, both spinning
    for e, mu in ((1.0, 1.0), (0.5, 0.2)):
        run = simulate_contact([SQUARE, SQUARE], NO_FIELD, [0, 0, 0.3, 0.8, 0.05, 1.0, 2.0, 0.4, 0.0, -0.3, 0, -0.5],
                               0.0, 0.0, 3.0, settings=ContactSettings(restitution=e, friction=mu))
        hit = np.array([bool(c) for c in run.contacts])
        assert hit.any()
        ke = run.kinetic_energy
        assert np.all((ke[1:] - ke[:-1])[hit[1:]] <= 1e-9 * ke[0])
        checked += int(hit.sum())
    assert checked > 20


def test_collision_of_two_free_parts_conserves_momentum_and_uses_the_pair_restitution():
    # no field, no damping: total momentum is conserved through the impact (Newton's third law), and the
    # normal relative velocity reverses by e (the pair's e sits on one part, 1 on the other)
    e = 0.6
    state = [0, 0, 0, 0.5, 0, 0, 2.0, 0, 0, -0.25, 0, 0]
    run = simulate_contact([SQUARE, SQUARE.with_density(2.0)], NO_FIELD, state, 0.0, 0.0, 4.0,
                           settings=ContactSettings(restitution=e, friction=0.4))
    m1, m2 = SQUARE.mass, 2.0 * SQUARE.area
    p0 = m1 * 0.5 + m2 * -0.25
    p = m1 * run.states[:, 3] + m2 * run.states[:, 9]
    np.testing.assert_allclose(p, p0, rtol=0, atol=1e-12)
    relative = run.states[-1, 9] - run.states[-1, 3]
    assert relative == pytest.approx(e * 0.75, rel=0.01)


def test_second_part_against_a_wall_gets_the_pair_values():
    # with two dynamic parts and a wall, the contact of the second part with the wall carries e too
    e = 0.4
    state = [-5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5, 0, 0]
    run = simulate_contact([SQUARE, SQUARE], NO_FIELD, state, 0.0, 0.0, 6.0,
                           settings=ContactSettings(restitution=e, friction=0.3), static_parts=WALL_AT_2)
    assert -run.states[-1, 9] / 0.5 == pytest.approx(e, rel=0.01)


def test_resting_contact_holds_within_the_slop():
    # a square pressed against a wall by a constant push comes to rest, overlapping by about the collision
    # slop (pymunk corrects only the overlap beyond it); the normal impulse per step balances the push
    gamma = 1.0
    run = simulate_contact([SQUARE], Push(gamma, 0.0), [1.4, 0, 0, 0, 0, 0], 0.3, 0.0, 10.0,
                           static_parts=WALL_AT_2)
    settled = run.times > 5.0
    assert run.max_penetration <= run.slop * 1.05
    # it holds: no drift beyond a hundredth of the slop, and speeds below a slop per time unit (the
    # tolerance classify_contact uses)
    assert np.ptp(run.states[settled, 0]) < 0.01 * run.slop
    assert np.max(np.abs(run.states[settled, 3:])) < run.slop
    last = run.final_contact
    assert len(last) == 2
    # at rest the contact removes exactly what the push adds over a step of unchanged length h:
    # M v_free = F (1 - e^{-ah}) / a (docs/notes.md damping); pymunk warm-starts with the last impulse scaled by
    # h / h_prev, so the accumulated impulse is the step's own only when h did not change
    dt = np.diff(run.times)
    j = int(np.flatnonzero((dt[1:] == dt[:-1]) & (run.times[2:] > 5.0))[-1]) + 2
    h, a = dt[j - 1], 0.3 / SQUARE.density
    assert sum(c.impulse for c in run.contacts[j]) == pytest.approx(
        gamma * SQUARE.area * (1 - math.exp(-a * h)) / a, rel=1e-6)   # F h differs by a h / 2 = 1e-3
    for c in last:
        np.testing.assert_allclose(c.normal_world, [1.0, 0.0], atol=1e-9)
        assert c.parts == (0, 1)
    state = classify_contact(run)
    assert state.kind == "stuck" and state.point_count == 2 and not state.opposing


def test_classification_free_and_resting():
    free = simulate_contact([SQUARE], NO_FIELD, [0, 0, 0, 0.1, 0, 0], 0.3, 0.0, 2.0, static_parts=WALL_AT_2)
    assert classify_contact(free).kind == "free"
    # a fading push presses the square on the wall; once it has ended the square rests there, untouched by
    # any field, and the run stops as settled
    run = simulate_contact([SQUARE], Push(1.0, 0.0, profile=FadeOut(0.0, 1.0)), [1.3, 0, 0, 0, 0, 0], 0.3, 0.0,
                           60.0, static_parts=WALL_AT_2, settle_speed=1e-7)
    assert run.status == "settled"
    state = classify_contact(run)
    assert state.kind == "resting" and state.applied_force == 0.0
    assert run.times[-1] > math.pi / 2


def test_separation_stops_the_run():
    # an elastic square bounces off the wall; the run stops once it is out of contact and 0.3 away
    margin = 0.3
    run = simulate_contact([SQUARE], NO_FIELD, [1.4, 0, 0, 0.5, 0, 0], 0.0, 0.0, 50.0,
                           settings=ContactSettings(restitution=0.8), static_parts=WALL_AT_2,
                           separation_margin=margin)
    assert run.status == "separated"
    assert run.first_contact_time == pytest.approx(0.2, abs=1e-3)
    gap = 2.0 - (run.final_state[0] + 0.5)
    # stopped beyond the margin, and soon after: within a few measurement strides of 0.8 * 0.5 speed
    assert margin < gap < margin + 0.05
    assert classify_contact(run).kind == "free"


# ----------------------------------------------------------------------------------------------
# Determinism, budget, convergence, settings
# ----------------------------------------------------------------------------------------------


def _peg_into_slot(step_scale: float = 1.0, t_end: float = 14.0):
    """The default example's final push: a 3x1 bar, a little off-axis and tilted, into a 1.2 wide slot."""
    bar = make_shape("rectangle", width=3, height=1)
    block = make_shape("slot_block", width=4, height=3, slot_width=1.2, slot_depth=1.5)
    state = [-1.62, 1.5, 0.03, 0.08, 0.0, 0.0]
    fld = Push(1.3, 0.0, profile=FadeOut(0.0, 1.0))
    return simulate_contact([bar], fld, state, 0.3, 0.0, t_end,
                            settings=ContactSettings(friction=0.3, step_scale=step_scale),
                            static_parts=[(block, Pose(0, 0, 0))])


def test_identical_runs_are_bit_identical():
    a, b = _peg_into_slot(t_end=4.0), _peg_into_slot(t_end=4.0)
    assert np.array_equal(a.times, b.times)
    assert np.array_equal(a.states, b.states)
    assert np.array_equal(a.contact_table, b.contact_table)


def test_step_halving_converges_on_a_peg_into_slot_push():
    # the project's default goal tolerance is 1e-3; halving the automatic step must change the final
    # pose (the slot block is fixed at the origin, so this is the relative pose) by less than a tenth of it.
    # The bar enters, strikes the slot's bottom with a corner, turns and comes to rest inside the slot, so
    # the final pose depends on the whole contact history.
    runs = [_peg_into_slot(scale) for scale in (1.0, 0.5, 0.25)]
    for run in runs:
        assert run.first_contact_time is not None
        tip = run.final_poses[0].to_world(np.array([[3.0, 0.5]]))[0]
        assert 1.0 < tip[0] < 1.5 + 1e-3     # inside the 1.5 deep slot
    for coarse, fine in zip(runs, runs[1:]):
        delta = np.abs(coarse.final_state[:3] - fine.final_state[:3])
        assert np.all(delta < 1e-4), delta


def test_step_budget_raises():
    with pytest.raises(SimulationError, match=r"max_steps = 50 .*raise max_steps"):
        simulate_contact([SQUARE], Push(1.0), [0, 0, 0, 0, 0, 0], 0.3, 0.0, 10.0,
                         settings=ContactSettings(max_steps=50))


@pytest.mark.parametrize("kwargs, words", [
    (dict(restitution=1.5), "restitution: expected a number in [0, 1], got 1.5"),
    (dict(restitution=float("nan")), "restitution: expected a finite number in [0, 1], got nan"),
    (dict(friction=-1), "friction: expected a finite number >= 0, got -1"),
    (dict(friction=float("inf")), "friction: expected a finite number >= 0, got inf"),
    (dict(slop_fraction=0.0), "slop_fraction: expected a number in (0, 0.01]"),
    (dict(step=-1e-3), "step: expected a finite number > 0, got -0.001"),
    (dict(step_scale=2.0), "step_scale: expected a number in (0, 1]"),
    (dict(max_steps=0), "max_steps: expected an integer >= 1"),
    (dict(max_steps=1.5), "max_steps: expected an integer >= 1"),
])
def test_bad_settings_raise(kwargs, words):
    with pytest.raises(InvalidFieldError) as info:
        ContactSettings(**kwargs)
    assert words in str(info.value)
    assert str(info.value).startswith("ContactSettings.")


@pytest.mark.parametrize("kwargs, words", [
    (dict(damping=-0.1), "damping: expected a finite number >= 0"),
    (dict(t_end=0.0), "t_end: expected a time after t_start"),
    (dict(state0=[0, 0, 0]), "state0: expected 6 numbers"),
    (dict(state0=[0, 0, float("nan"), 0, 0, 0]), "state0: expected finite numbers"),
    (dict(separation_margin=0.0), "separation_margin: expected a finite number > 0"),
    (dict(settle_speed=-1.0), "settle_speed: expected a finite number > 0"),
])
def test_bad_arguments_raise(kwargs, words):
    args = dict(parts=[SQUARE], field=NO_FIELD, state0=[0, 0, 0, 0, 0, 0], damping=0.3, t_start=0.0, t_end=1.0)
    args.update(kwargs)
    with pytest.raises(InvalidFieldError, match="simulate_contact") as info:
        simulate_contact(**args)
    assert words in str(info.value)


# ----------------------------------------------------------------------------------------------
# Two-point contact of a peg in a slot (Whitney 1982)
# ----------------------------------------------------------------------------------------------

PEG_L, PEG_D, SLOT_D, SLOT_DEPTH, BLOCK_H = 3.0, 1.0, 1.1, 2.0, 3.0


def _two_point_pose(theta: float) -> tuple[Pose, float]:
    """The peg (frame [0, 3] x [0, 1], tip face at x = 3) tilted by theta in two-point contact.

    Its lower side touches the lower mouth corner B = (0, H/2 - D/2) of the slot, and its upper tip corner
    touches the upper wall y = H/2 + D/2. With l the distance along the peg from B to the tip face, the
    corner's height gives ``l sin(theta) + d cos(theta) = D``.
    """
    l = (SLOT_D - PEG_D * math.cos(theta)) / math.sin(theta)
    b = np.array([0.0, BLOCK_H / 2 - SLOT_D / 2])
    origin = b - rotation_matrix(theta) @ np.array([PEG_L - l, 0.0])
    return Pose(origin[0], origin[1], theta), l


def _two_point_prediction(peg: Part, theta: float, mu: float, force: np.ndarray) -> dict:
    """Hand analysis of the peg in two-point contact, at rest, under a torque-free force at its centroid.

    See the docstring of ``test_two_point_contact_of_a_peg_in_a_slot``.
    """
    pose, l = _two_point_pose(theta)
    c = peg.centroid_world(pose)
    a_pt = pose.to_world(np.array([[PEG_L, PEG_D]]))[0]
    b_pt = np.array([0.0, BLOCK_H / 2 - SLOT_D / 2])
    r_a, r_b = a_pt - c, b_pt - c
    u = np.array([math.cos(theta), math.sin(theta)])
    n_a, n_b = np.array([0.0, -1.0]), np.array([-math.sin(theta), math.cos(theta)])
    t_a = np.array([1.0, 0.0])
    constraints = np.array([[*n_a, _cross(r_a, n_a)], [*n_b, _cross(r_b, n_b)]])
    q = np.linalg.svd(constraints)[2][-1]

    def point_velocity(r):
        return q[:2] + q[2] * np.array([-r[1], r[0]])

    if point_velocity(r_a) @ t_a < 0:
        q = -q
    slide_b = math.copysign(1.0, point_velocity(r_b) @ u)

    def wrench(f, r):
        return np.array([f[0], f[1], _cross(r, f)])

    w_a = wrench(n_a - mu * t_a, r_a)
    w_b = wrench(n_b - mu * slide_b * u, r_b)
    metric = np.diag([peg.mass, peg.mass, peg.inertia])
    sigma, normal_a, normal_b = np.linalg.solve(np.column_stack([metric @ q, -w_a, -w_b]), [*force, 0.0])
    columns = [wrench(n + s * mu * t, r) for n, t, r in ((n_a, t_a, r_a), (n_b, u, r_b)) for s in (1, -1)]
    static = linprog(np.zeros(4), A_eq=np.array(columns).T, b_eq=-np.array([*force, 0.0]),
                     bounds=[(0, None)] * 4).status == 0
    wedge = l <= mu * PEG_D and abs(l * math.cos(theta) - PEG_D * math.sin(theta)) <= mu * SLOT_D
    return dict(sigma=sigma, normals=(normal_a, normal_b), static=static, wedge=wedge, l=l)


def _jams(peg: Part, theta: float, mu: float, force: np.ndarray) -> bool:
    p = _two_point_prediction(peg, theta, mu, force)
    return p["sigma"] <= 0 and min(p["normals"]) >= 0 and p["static"]


@pytest.mark.slow
def test_two_point_contact_of_a_peg_in_a_slot():
    """A 3x1 peg in two-point contact in a 1.1 wide slot, pushed along the slot by a uniform push.

    Setup (docs/contact.md's prototype): the slot block is a static ``slot_block`` (one convex piece per wall,
    so the sliding faces are whole), damping 0.3, push 1 per unit area along +x. The peg starts at rest,
    tilted by theta, touching the lower mouth corner B with its lower side and the upper wall with its tip
    corner A, at the depth l of ``l sin(theta) + d cos(theta) = D``.

    What holds the tilt: nothing but the two contacts. A uniform push exerts no torque on a part wholly
    inside it, and in one-point contact the peg turns freely; in two-point contact the slot walls leave
    one degree of freedom, the slide s inward along which theta falls as l grows.

    Whitney's wedging condition (Whitney 1982). The contact forces can balance each other without any
    load when the line AB lies inside both friction cones. AB = l u + d v (u along the peg, v its normal):
    at B, whose normal is v, the line makes the angle atan(l/d), and at A, whose normal is -y, the angle
    atan(|l cos(theta) - d sin(theta)| / D); so wedging is possible iff ``l <= mu d`` and
    ``|l cos(theta) - d sin(theta)| <= mu D``, for small angles Whitney's ``l/D < mu``. Such a pair is a
    preload: real parts build it by elastic deformation, rigid contacts carry none. A rigid engine can
    keep a wedge that an impact loaded but need not, so this condition alone does not decide what a rigid
    peg does. (Started from rest at tilt 0.16 with mu = 0.8, inside the wedge region, the peg slides in.)
    An impact that loads both contacts does build the wedge, in Whitney's region:
    ``test_whitney_wedging_region_is_reproduced``.

    What decides it (derived here, rigid bodies with Coulomb friction). In two-point contact at rest, let
    xi = s q be the velocity (vx, vy, omega) that keeps both contacts (the null space of
    ``n_i . (v + omega z x r_i) = 0``), oriented so that A moves inward. Sliding in, the contact forces
    are ``N_A (n_A - mu t_A)`` and ``N_B (n_B - mu u)`` (friction opposing the slide). The per-area damping
    of docs/notes.md gives translation and rotation the same rate a = k/rho, so the equations of motion are
    ``diag(M, M, I_z) q sigma = G + N_A w_A + N_B w_B`` with ``sigma = s' + a s`` and w the force and
    torque of each contact force: three linear equations for sigma, N_A, N_B. From rest, the peg slides
    in if ``sigma > 0`` with both normal forces >= 0, and leaves two-point contact if a normal force comes
    out negative. If ``sigma <= 0`` with both normal forces >= 0, sliding in is inconsistent, and the peg
    stays put (jams) when the contact forces can hold the push statically (a feasibility LP over the two
    friction cones). The prediction is independent of the damping.

    The grid covers tilt x mu; cells within 10 % of a critical mu (where sigma or a normal force changes
    sign, or static holding becomes possible) are left out as near the boundary, and at least 95 % of the
    others must agree. A jammed peg must also end stuck, in opposing two-point contact, where it started.
    """
    peg = make_shape("rectangle", width=PEG_L, height=PEG_D)
    block = make_shape("slot_block", width=4, height=BLOCK_H, slot_width=SLOT_D, slot_depth=SLOT_DEPTH)
    push = np.array([peg.area, 0.0])   # gamma = 1 per unit area along +x
    tilts = (0.08, 0.12, 0.16, 0.2, 0.24, 0.28, 0.32)
    frictions = (0.2, 0.4, 0.6, 0.8, 1.0)

    def critical(theta, name):
        def g(mu):
            p = _two_point_prediction(peg, theta, mu, push)
            return {"sigma": p["sigma"], "normal_a": p["normals"][0], "normal_b": p["normals"][1]}[name]
        grid = np.linspace(0.05, 1.5, 59)
        values = [g(m) for m in grid]
        return [brentq(g, grid[i], grid[i + 1]) for i in range(len(grid) - 1) if values[i] * values[i + 1] < 0]

    def static_boundary(theta):
        grid = np.linspace(0.05, 1.5, 59)
        flags = [_two_point_prediction(peg, theta, m, push)["static"] for m in grid]
        out = []
        for i in range(len(grid) - 1):
            if flags[i] != flags[i + 1]:
                lo, hi = grid[i], grid[i + 1]
                for _ in range(40):
                    mid = 0.5 * (lo + hi)
                    if _two_point_prediction(peg, theta, mid, push)["static"] == flags[i]:
                        lo = mid
                    else:
                        hi = mid
                out.append(0.5 * (lo + hi))
        return out

    agree = considered = 0
    for theta in tilts:
        boundaries = critical(theta, "sigma") + critical(theta, "normal_a") + critical(theta, "normal_b")
        boundaries += static_boundary(theta)
        pose, l = _two_point_pose(theta)
        # start 1e-3 back along -x: B opens by 1e-3 sin(theta), A slides along its wall
        start = Pose(pose.x - 1e-3, pose.y, pose.theta)
        for mu in frictions:
            jams = _jams(peg, theta, mu, push)
            run = simulate_contact([peg], Push(1.0, 0.0), state_from_pose(peg, start), 0.3, 0.0, 1.5,
                                   settings=ContactSettings(friction=mu), static_parts=[(block, Pose(0, 0, 0))])
            moved = run.final_state[0] - run.states[0, 0]
            stuck = moved < 0.01
            if jams and stuck:
                state = classify_contact(run)
                assert state.kind == "stuck" and state.opposing and state.point_count >= 2
                assert abs(run.final_state[2] - theta) < 1e-3
            if any(abs(mu - b) <= 0.1 * b for b in boundaries):
                continue
            considered += 1
            agree += stuck == jams
    assert considered >= 20
    assert agree >= 0.95 * considered, f"{agree} of {considered} cells agree"


# Whitney's wedging: the peg swings about the mouth corner into the opposite wall

UPPER_WALL_Y = BLOCK_H / 2 + SLOT_D / 2
MOUTH_CORNER_B = np.array([0.0, BLOCK_H / 2 - SLOT_D / 2])


def _wedging_friction(theta: float) -> float:
    """Whitney's wedging threshold mu*(theta) of the 3 x 1 peg in the 1.1 wide slot, exact at any tilt.

    Source: Whitney 1982, "Quasi-static assembly of compliantly supported rigid parts" (J. Dyn. Sys.,
    Meas., Control 104), section "Wedging": a peg in two-point contact can wedge when its two contact
    forces can point straight at each other, each inside its friction cone; for small angles
    ``l/D < mu``. In the plane this is the two-contact force-closure condition (Nguyen 1988,
    "Constructing force-closure grasps", IJRR 7(3)): the segment joining the contacts lies inside both
    friction cones. ``_force_closure`` checks it independently with a linear program.

    Exact form for this geometry (hand derivation). With u = (cos t, sin t) along the peg and
    v = (-sin t, cos t) its normal, contact B is the lower mouth corner against the peg's lower side
    (normal v) and contact A the peg's upper tip corner against the upper wall (normal -y). With l the
    distance along the peg from B to the tip face, ``A - B = l u + d v`` (d = PEG_D), whose height is
    the slot width D = SLOT_D: ``l sin t + d cos t = D``, so ``l = (D - d cos t) / sin t``. A force at B
    along B -> A has normal component d and tangential component l: inside B's cone iff ``l <= mu d``.
    A force at A along A -> B has normal component D and tangential component ``|l cos t - d sin t|``:
    inside A's cone iff ``|l cos t - d sin t| <= mu D``. So::

        mu* = max(l / d, |l cos t - d sin t| / D)

    For this slot B's cone binds (l/d), which for small t is Whitney's ``l/D < mu`` with d ≈ D.
    """
    l = (SLOT_D - PEG_D * math.cos(theta)) / math.sin(theta)
    return max(l / PEG_D, abs(l * math.cos(theta) - PEG_D * math.sin(theta)) / SLOT_D)


def _force_closure(theta: float, mu: float) -> bool:
    """Whether forces in the two friction cones can balance each other with no load (a linear program).

    Independent of ``_wedging_friction``: the cone edges ``n ± mu t`` at A and B, with their torques
    about B, must give a zero wrench with weights >= 0 summing to 1 (a non-zero self-balancing pair).
    """
    pose, l = _two_point_pose(theta)
    a_pt = pose.to_world(np.array([[PEG_L, PEG_D]]))[0]
    n_a, t_a = np.array([0.0, -1.0]), np.array([1.0, 0.0])
    n_b, t_b = np.array([-math.sin(theta), math.cos(theta)]), np.array([math.cos(theta), math.sin(theta)])
    columns = [[*(n + s * mu * t), _cross(p - MOUTH_CORNER_B, n + s * mu * t)]
               for n, t, p in ((n_a, t_a, a_pt), (n_b, t_b, MOUTH_CORNER_B)) for s in (1, -1)]
    a_eq = np.vstack([np.array(columns).T, np.ones(4)])
    return linprog(np.zeros(4), A_eq=a_eq, b_eq=[0, 0, 0, 1], bounds=[(0, None)] * 4).status == 0


def _swing_into_wall(theta: float, mu: float, omega: float = 0.3, duration: float = 0.4,
                     step_scale: float = 1.0, iterations: int = ContactSettings().iterations):
    """Whitney's last step before two-point contact, from the instant of impact.

    The peg rests with its lower side on the mouth corner B and swings about B at ``omega`` (rad per
    time unit, counter-clockwise: the tilt grows), so that its upper tip corner A strikes the upper
    wall at tilt theta, in the two-point pose of ``_two_point_pose``. The run starts at the instant of
    impact: both contacts overlap by half the collision slop (the engine corrects no overlap below the
    slop), so the solver sees the impact at A and the contact at B in the same step. The push,
    1 per unit area along the slot (+x), stays on, with damping 0.3, as in docs/contact.md's prototype.
    """
    peg = make_shape("rectangle", width=PEG_L, height=PEG_D)
    block = make_shape("slot_block", width=4, height=BLOCK_H, slot_width=SLOT_D, slot_depth=SLOT_DEPTH)
    slop = ContactSettings().slop_fraction * peg.radius   # the engine's slop: slop_fraction x radius
    pose, _ = _two_point_pose(theta)
    n_b = np.array([-math.sin(theta), math.cos(theta)])
    # shift s with -s.n_b (overlap at B) = s.y (overlap at A) = slop / 2
    shift = np.linalg.solve(np.array([-n_b, [0.0, 1.0]]), [slop / 2, slop / 2])
    state = state_from_pose(peg, Pose(pose.x + shift[0], pose.y + shift[1], theta))
    lever = state[:2] - MOUTH_CORNER_B
    state[3:6] = [-omega * lever[1], omega * lever[0], omega]   # rotation about B
    return simulate_contact([peg], Push(1.0, 0.0), state, 0.3, 0.0, duration,
                            settings=ContactSettings(friction=mu, step_scale=step_scale, iterations=iterations),
                            static_parts=[(block, Pose(0, 0, 0))])


def _final_normal_impulses(run) -> tuple[float, float]:
    """Normal impulses of the last step at A (on the upper wall) and at the mouth corner B."""
    at_a = sum(c.impulse for c in run.final_contact if abs(c.point_world[1] - UPPER_WALL_Y) < 1e-3)
    at_b = sum(c.impulse for c in run.final_contact if np.hypot(*(c.point_world - MOUTH_CORNER_B)) < 1e-3)
    return at_a, at_b


def _wedge_outcome(run) -> str:
    """``"wedged"``, ``"slid in"`` or ``"other"``.

    Wedged: at rest (every speed below a slop per time unit) in opposing two-point contact, with load
    at A (on the upper wall) and at the mouth corner B, its tip more than 0.1 short of the slot's
    bottom, while the push still acts. Slid in: moving inward along the slot faster than a slop per time
    unit, or at the bottom. Anything else (a peg thrown clear of both walls and not moving in, say)
    is "other" and agrees with no prediction.
    """
    state = classify_contact(run)
    at_a, at_b = _final_normal_impulses(run)
    tip_x = run.final_poses[0].to_world(np.array([[PEG_L, 0.0], [PEG_L, PEG_D]]))[:, 0].max()
    if state.kind == "stuck" and state.opposing and at_a > 0 and at_b > 0 and tip_x < SLOT_DEPTH - 0.1:
        return "wedged"
    if run.final_state[3] > run.slop or tip_x > SLOT_DEPTH - 1e-3:
        return "slid in"
    return "other"


@pytest.mark.parametrize("theta, figure", [(0.10, 1.05), (0.15, 0.74), (0.25, 0.53)])
def test_wedging_threshold_is_contact_md_l_over_d(theta, figure):
    # docs/contact.md quotes l/D = 1.05, 0.74, 0.53 at tilts 0.10, 0.15, 0.25 for its prototype; they are l/d
    # with d = 1 the peg's width (the "D" of the peg), to two decimals; over the slot width 1.1 they would
    # be 0.96, 0.68, 0.48. Both readings put mu = 0.8 on the same side at each tilt.
    _, l = _two_point_pose(theta)
    assert l / PEG_D == pytest.approx(figure, abs=0.005)
    assert _wedging_friction(theta) == pytest.approx(l / PEG_D, rel=1e-12)   # B's cone binds here
    assert (0.8 > _wedging_friction(theta)) == (0.8 > l / SLOT_D) == (theta > 0.12)


def test_whitney_wedge_is_a_squeeze_that_holds_and_repeats_bit_identically():
    # tilt 0.25: mu* = 0.530. At mu = 0.8 the peg wedges; at mu = 0.4 it slides in
    wedge = _swing_into_wall(0.25, 0.8)
    assert _wedge_outcome(wedge) == "wedged"
    # the wedged contact forces point at each other along AB: with the same magnitude P along AB their
    # normal components are P D/|AB| at A and P d/|AB| at B (hand derivation, _wedging_friction), so the
    # normal impulses stand in the ratio D/d = 1.1; the push's share of them is below 1e-3 here
    at_a, at_b = _final_normal_impulses(wedge)
    assert at_a / at_b == pytest.approx(SLOT_D / PEG_D, rel=1e-3)
    assert abs(wedge.final_state[2] - 0.25) < 1e-4   # it keeps the impact's tilt (measured 3.5e-5)
    # a resting contact under load holds within the slop, through the impact too
    assert wedge.max_penetration <= wedge.slop
    assert all(c.depth <= wedge.slop for c in wedge.final_contact)
    slide = _swing_into_wall(0.25, 0.4)
    assert _wedge_outcome(slide) == "slid in"
    # repeated runs are bit-identical; halving the step keeps both outcomes
    again = _swing_into_wall(0.25, 0.8)
    assert np.array_equal(again.states, wedge.states) and np.array_equal(again.contact_table, wedge.contact_table)
    assert _wedge_outcome(_swing_into_wall(0.25, 0.8, step_scale=0.5)) == "wedged"
    assert _wedge_outcome(_swing_into_wall(0.25, 0.4, step_scale=0.5)) == "slid in"


@pytest.mark.slow
def test_whitney_wedging_region_is_reproduced():
    """Issue 11, acceptance 1: over tilt x mu, the peg wedges where Whitney's condition says it can.

    Protocol (``_swing_into_wall``): Whitney's sequence ends with the peg in one-point contact at the
    mouth corner B, turning about it until its tip corner A meets the opposite wall. The impact at A
    with B engaged is what loads the wedge: rigid statics cannot say how hard two contacts squeeze each
    other (any self-balancing pair can be added), real parts get that preload from deformation, and the
    engine gets it from the impact's impulses, which its warm start carries on as a self-balancing pair
    along AB (measured: the normal impulses at A and B stand in the ratio D/d). A peg placed at rest in
    two-point contact has no preload, and under a push it slides wherever sliding is consistent, wedge
    region or not (``test_two_point_contact_of_a_peg_in_a_slot``); that is jamming, not wedging.

    Prediction (``_wedging_friction``, checked against the force-closure LP ``_force_closure``): wedged
    iff mu > mu*(theta) = max(l/d, |l cos theta - d sin theta| / D) at the impact's tilt.

    Comparison: 7 tilts x 7 frictions, 0.4 time units each (``_wedge_outcome``: wedged, stuck in
    opposing two-point contact short of the bottom; slid in, moving in or at the bottom). Cells within
    10 % of the boundary (|mu/mu* - 1| <= 0.1) are left out. A cell agrees when the peg wedges where
    predicted, or slides in where not predicted; "other" disagrees either way. At least 95 % of the
    others must agree (measured: 45 of 47 at 100 solver iterations; the misses are tilts 0.30 and 0.35 at mu
    0.4, 15-18 % below mu*, where the push alone holds the peg: jammed, not wedged, its normal impulses at A
    and B in the ratio 0.82-0.84, not D/d). Where a wedge is predicted and found, it is a squeeze along AB: the normal impulses stand
    in the ratio D/d (see the test above), and the peg keeps the impact's tilt.
    """
    tilts = (0.10, 0.12, 0.16, 0.20, 0.25, 0.30, 0.35)
    frictions = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5)
    agree = considered = 0
    misses = []
    for theta in tilts:
        mu_star = _wedging_friction(theta)
        for mu in frictions:
            # the closed form and the LP agree away from the boundary itself
            if abs(mu / mu_star - 1) > 1e-3:
                assert _force_closure(theta, mu) == (mu > mu_star), (theta, mu)
            run = _swing_into_wall(theta, mu)
            assert run.max_penetration <= run.slop
            outcome = _wedge_outcome(run)
            if outcome == "wedged" and mu > mu_star:
                at_a, at_b = _final_normal_impulses(run)
                assert at_a / at_b == pytest.approx(SLOT_D / PEG_D, rel=1e-2), (theta, mu)
                assert abs(run.final_state[2] - theta) < 1e-3, (theta, mu)
            if abs(mu / mu_star - 1) <= 0.1:
                continue
            considered += 1
            if outcome == ("wedged" if mu > mu_star else "slid in"):
                agree += 1
            else:
                misses.append((theta, mu, outcome))
    assert considered >= 30
    assert agree >= 0.95 * considered, f"{agree} of {considered} cells agree; misses {misses}"


# ---- signals during a step (issue 21, defect 2) --------------------------------------------------


@pytest.mark.parametrize("where", ["post_solve", "pre_solve"])
def test_a_signal_inside_a_pymunk_callback_stops_the_run(monkeypatch, where):
    # cffi discards an exception raised inside a callback ("Exception ignored from cffi callback"): a
    # Ctrl-C that arrived while pymunk ran this package's contact callback used to be lost and the run went
    # on to its end. The signal is sent from inside the callback itself, so it lands there for certain.
    import os
    import signal

    import fieldassembly.physics.contact.engine as contact

    sent = []
    original = contact._Engine._record

    def record_and_signal(self, arbiter, space, data):
        if not sent:
            sent.append(self.step_index)
            os.kill(os.getpid(), signal.SIGINT)
        return original(self, arbiter, space, data)

    if where == "post_solve":
        monkeypatch.setattr(contact._Engine, "_record", record_and_signal)
        parts, state, statics = [SQUARE], [1.4, 0, 0, 0, 0, 0], WALL_AT_2
    else:
        # three dynamic parts: the pre_solve pair_values callback runs for the pairs without the first part
        real_space = contact.pymunk.Space

        class SignallingSpace(real_space):
            def on_collision(self, a=None, b=None, pre_solve=None, **kw):
                if pre_solve is not None:
                    inner = pre_solve

                    def pre_solve(arbiter, space_, data):
                        if not sent:
                            sent.append(True)
                            os.kill(os.getpid(), signal.SIGINT)
                        inner(arbiter, space_, data)
                return super().on_collision(a, b, pre_solve=pre_solve, **kw)

        monkeypatch.setattr(contact.pymunk, "Space", SignallingSpace)
        parts = [SQUARE, SQUARE, SQUARE]
        state = [-5.0, 0, 0, 0, 0, 0, 0, 0, 0, 0.5, 0, 0, 0, 3, 0, 0, 0, 0]
        statics = WALL_AT_2
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            simulate_contact(parts, Push(1.0, 0.0), state, 0.3, 0.0, 20.0, static_parts=statics)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert sent
    # the handlers are restored: the engine leaves no deferral behind
    assert signal.getsignal(signal.SIGINT) is previous


def _energy_excess(run) -> list[tuple[float, float]]:
    """Per step that ends in contact: the kinetic energy after it less the free motion's (the field's held wrench
    and the exact damping over the step, from the state before it), and the free motion's."""
    from fieldassembly.physics.contact.stepping import _decay_factors

    steps = {int(s) for s in run.contact_table[:, 0]} if len(run.contact_table) else set()
    out = []
    for k in sorted(s - 1 for s in steps if 0 < s < len(run.times)):
        h = run.times[k + 1] - run.times[k]
        k_free = k_end = 0.0
        for i, part in enumerate(run.parts):
            s0, s1 = run.states[k, 6 * i:6 * i + 6], run.states[k + 1, 6 * i:6 * i + 6]
            fx, fy, torque = run.wrenches[k, 3 * i:3 * i + 3]
            d, phi1, _ = _decay_factors(run.damping / part.density * h)
            vx, vy = s0[3] * d + fx / part.mass * h * phi1, s0[4] * d + fy / part.mass * h * phi1
            om = s0[5] * d + torque / part.inertia * h * phi1
            k_free += 0.5 * part.mass * (vx * vx + vy * vy) + 0.5 * part.inertia * om * om
            k_end += 0.5 * part.mass * (s1[3] ** 2 + s1[4] ** 2) + 0.5 * part.inertia * s1[5] ** 2
        out.append((k_end - k_free, k_free))
    return out


@pytest.mark.slow
def test_no_contact_step_adds_energy_beyond_the_fields_work_with_damping():
    """Issue 20, point 5: with a field and damping, 9 of 44 665 contact steps of these runs ended with up to 2.7e-6 more
    kinetic energy than the field's work over the step allows, because the passive clamp acted only where the
    contact's velocity change opposed the motion. Now it acts in every case: no step ends above the free motion's
    energy (to 1e-12 relative). A bar pushed into a slot block under a fade-out push and a weak radial field, and two
    squares, one pushed into the other."""
    block = make_shape("slot_block", width=4, height=3, slot_width=1.2, slot_depth=1.5)
    bar = make_shape("rectangle", width=3, height=1)
    rng = np.random.default_rng(3)
    checked = 0
    runs = []
    for e in (0.0, 0.5):
        for mu in (0.0, 0.3, 1.0):
            for k in (0.3, 1.0):
                state = [-3.0, 1.5 + rng.uniform(-0.08, 0.08), rng.uniform(-0.05, 0.05), 0.3, 0.0, 0.0]
                fld = Push(0.8, profile=FadeOut(tau=2.0)) + Radial(0.05, (0.5, 1.5))
                runs.append(simulate_contact([bar], fld, state, k, 0.0, 15.0,
                                             settings=ContactSettings(restitution=e, friction=mu),
                                             static_parts=[(block, Pose(0, 0, 0))]))
    for mu in (0.2, 1.0):
        runs.append(simulate_contact([SQUARE, SQUARE], Push(0.5).within(HalfPlane((1.0, 0.0), 0.9)),
                                     [0, 0, 0.1, 0.2, 0.0, 0.0, 1.6, 0.3, 0.0, 0.0, 0.0, 0.0], 0.3, 0.0, 10.0,
                                     settings=ContactSettings(friction=mu)))
    for run in runs:
        for gain, k_free in _energy_excess(run):
            assert gain <= 1e-12 * max(k_free, 1e-300), (gain, k_free)
            checked += 1
    assert checked > 10_000


def _sat_depth(a: np.ndarray, b: np.ndarray) -> float:
    """Penetration depth of two convex polygons: the least overlap of their projections on the edge normals
    (separating-axis theorem; 0 where an axis separates them)."""
    best = math.inf
    for poly in (a, b):
        for i in range(len(poly)):
            e = poly[(i + 1) % len(poly)] - poly[i]
            n = np.array([e[1], -e[0]]) / math.hypot(*e)
            pa, pb = a @ n, b @ n
            overlap = min(pa.max(), pb.max()) - max(pa.min(), pb.min())
            if overlap <= 0.0:
                return 0.0
            best = min(best, overlap)
    return best


def test_the_judged_depth_is_the_geometric_overlap_after_the_step():
    """Issue 20, point 4: the depth the judge reads was pymunk's contact distance, found before the step's solve (a bar
    rocking onto its long face reported 1.06 slop where the overlap was 0.77). It is now the overlap of the poses
    after the step: equal to the separating-axis depth of the convex pieces at every recorded step in contact,
    computed here independently, and below the pre-solve figure (measured: 0.17 against 0.42 slop)."""
    wall = Part([[0, 0], [2, 0], [2, 6], [0, 6]])
    bar = make_shape("rectangle", width=3, height=1)
    state = [-2.2, 3.0, math.pi / 2 + 0.05, 0.5, 0.0, 0.0]     # standing, tilted, moving into the wall's face
    run = simulate_contact([bar], Push(1.0), state, 0.3, 0.0, 12.0, settings=ContactSettings(friction=0.3),
                           static_parts=[(wall, Pose(0, 0, 0))])
    steps = sorted({int(s) for s in run.contact_table[:, 0]})
    walls = [np.asarray(p, dtype=float) for p in convex_pieces(wall)]

    def placed(piece, s):
        c, sn = math.cos(s[2]), math.sin(s[2])
        return (np.asarray(piece, dtype=float) - bar.centroid) @ np.array([[c, sn], [-sn, c]]) + s[:2]

    overlap = max(_sat_depth(placed(p, run.states[k]), w) for k in steps for p in convex_pieces(bar) for w in walls)
    assert len(steps) > 100 and overlap > 0.05 * run.slop
    assert run.max_penetration == pytest.approx(overlap, rel=1e-9)
    assert run.contact_table[:, 6].max() > 1.5 * run.max_penetration



@pytest.mark.slow
def test_wedging_outcomes_and_poses_do_not_move_with_twice_the_iterations_or_half_the_step():
    """Issue 20, point 2: the solver's iterations (100; pymunk's own default is 10) and the contact step are
    converged on Whitney's grid. Ten cells of the grid (wedged and slid in, on both sides of the boundary), each run
    with the defaults, with twice the iterations and with half the step, end with the same outcome; a wedged peg
    ends at the same pose to a tenth of the slop (measured: within 9e-6, 0.06 slop). This failed at pymunk's 10
    iterations, the engine's setting before: three wedged cells, (0.25, 0.8), (0.30, 0.6) and (0.35, 1.5), moved 0.12,
    0.18 and 0.17 slop with twice the iterations or half the step. A sliding peg is a motion in
    progress whose two-point friction the sequential-impulse solver does not converge in iterations: after the
    grid's 0.4 time units its position moves by up to 2e-3 between 100 and 200 iterations (6.7e-4 between 400 and
    800), which docs/contact.md reports; its outcome does not change."""
    cells = [(0.10, 0.4), (0.10, 1.2), (0.12, 0.2), (0.16, 0.6), (0.20, 0.4), (0.20, 1.0), (0.25, 0.8), (0.30, 0.2),
             (0.30, 0.6), (0.35, 1.5)]
    iterations = ContactSettings().iterations
    assert iterations == 100
    outcomes = []
    for theta, mu in cells:
        runs = [_swing_into_wall(theta, mu), _swing_into_wall(theta, mu, iterations=2 * iterations),
                _swing_into_wall(theta, mu, step_scale=0.5)]
        kinds = [_wedge_outcome(run) for run in runs]
        assert kinds[0] == kinds[1] == kinds[2], (theta, mu, kinds)
        outcomes.append(kinds[0])
        if kinds[0] == "wedged":
            for other in runs[1:]:
                np.testing.assert_allclose(other.final_state[:3], runs[0].final_state[:3], atol=0.1 * runs[0].slop)
    assert outcomes.count("wedged") >= 4 and outcomes.count("slid in") >= 4


def _natural_entry(theta: float, mu: float):
    """The peg outside the slot at rest at tilt ``theta``, its lower tip corner 0.05 before the mouth and 0.02 above
    B, pushed in (1 per unit area along +x, damping 0.3) for 2.5 time units; returns the run and the step of its
    first two-point contact (A on the upper wall and B on the mouth corner), or None."""
    peg = make_shape("rectangle", width=PEG_L, height=PEG_D)
    block = make_shape("slot_block", width=4, height=BLOCK_H, slot_width=SLOT_D, slot_depth=SLOT_DEPTH)
    u = np.array([math.cos(theta), math.sin(theta)])
    origin = np.array([-0.05, MOUTH_CORNER_B[1] + 0.02]) - PEG_L * u
    run = simulate_contact([peg], Push(1.0, 0.0), state_from_pose(peg, Pose(origin[0], origin[1], theta)), 0.3,
                           0.0, 2.5, settings=ContactSettings(friction=mu), static_parts=[(block, Pose(0, 0, 0))])
    for i, contacts in enumerate(run.contacts):
        on_a = any(abs(c.point_world[1] - UPPER_WALL_Y) < 1e-3 for c in contacts)
        on_b = any(np.hypot(*(c.point_world - MOUTH_CORNER_B)) < 1e-3 for c in contacts)
        if on_a and on_b:
            return run, i
    return run, None


@pytest.mark.slow
def test_a_natural_entry_arrives_glancing_and_a_predicted_wedge_slides_in():
    """Issue 20, point 3, the route the docs take (docs/contact.md, "Results": the natural entry): a peg pushed in from
    rest reaches two-point contact sliding fast and turning slowly, so the impact at A is a glancing one, and a
    rigid pair of contacts holds no preload; a predicted wedge then slides in. Started at the instant of impact at
    the same tilt (the swing protocol, which reproduces Whitney's rule in 45 of 47 cells), the same peg with the
    same friction wedges. Measured: started at tilt 0.16 with mu = 1.2, the peg reaches two-point contact at tilt
    0.1996 (mu* = 0.605, so mu is twice it) at speed 0.88 turning at 0.087 rad per time unit. At pymunk's 10 solver
    iterations (the engine's setting before issue 20) this peg wedged: the unconverged solve left a squeeze in the
    warm start that the converged one
    (``test_wedging_outcomes_and_poses_do_not_move_with_twice_the_iterations_or_half_the_step``) does not, which is
    why the docs' natural-entry agreement fell from 33 to 28 of 38 cells."""
    run, first = _natural_entry(0.16, 1.2)
    assert first is not None
    theta = float(run.states[first, 2])
    assert 1.2 >= 1.5 * _wedging_friction(theta)               # well inside Whitney's wedging region
    assert np.hypot(*run.states[first - 1, 3:5]) > 0.5 and abs(run.states[first - 1, 5]) < 0.2
    assert _wedge_outcome(run) == "slid in"
    assert _wedge_outcome(_swing_into_wall(theta, 1.2)) == "wedged"


@pytest.mark.slow
def test_a_predicted_jam_holds_for_twenty_time_units():
    """Issue 20, point 2: where the quasi-static analysis of ``test_two_point_contact_of_a_peg_in_a_slot`` says the push
    cannot slide the peg in and the contacts can hold it, the peg stays put for 20 time units, not 1.5 (an outside
    check found a jam of another peg creeping at 1-3e-3 per time unit under pymunk's 10 iterations). Here it holds
    at 10 iterations too (measured: the 1e-3 start gap closes, then nothing moves)."""
    peg = make_shape("rectangle", width=PEG_L, height=PEG_D)
    block = make_shape("slot_block", width=4, height=BLOCK_H, slot_width=SLOT_D, slot_depth=SLOT_DEPTH)
    push = np.array([peg.area, 0.0])
    for theta, mu in ((0.24, 0.8), (0.28, 0.6), (0.32, 0.4)):
        assert _jams(peg, theta, mu, push)
        pose, _ = _two_point_pose(theta)
        start = Pose(pose.x - 1e-3, pose.y, pose.theta)
        run = simulate_contact([peg], Push(1.0, 0.0), state_from_pose(peg, start), 0.3, 0.0, 20.0,
                               settings=ContactSettings(friction=mu), static_parts=[(block, Pose(0, 0, 0))])
        assert run.final_state[0] - run.states[0, 0] < 2e-3
        assert abs(run.final_state[2] - theta) < 1e-3
        assert classify_contact(run).kind == "stuck"
