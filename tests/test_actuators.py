"""Discrete actuator arrays: exact resultants, the cell rules, convergence to the continuous field."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize
from shapely.geometry import box

from fieldassembly import InvalidFieldError, Part, Pose
from fieldassembly.geometry.moments import ring_moments
from fieldassembly.geometry.shapes import reference_shapes
from fieldassembly.physics.actuators import ActuatorArray, clip_batch
from fieldassembly.physics.closed_form import rotation_angle
from fieldassembly.physics.dynamics import IntegratorSettings, simulate
from fieldassembly.physics.fields.affine import Curl, Elliptic, Push, Radial
from fieldassembly.physics.fields.nonaffine import FunctionField, squeeze
from fieldassembly.physics.fields.profiles import FadeOut
from fieldassembly.physics.fields.regions import HalfPlane
from fieldassembly.studies.statics import equilibria
from tests.conftest import random_star

SHAPES = reference_shapes()
FAST = IntegratorSettings(rtol=1e-10, atol=1e-12)


def shapely_resultant(array: ActuatorArray, part: Part, pose: Pose, time: float = 0.0):
    """Independent resultant: intersect the posed part with every cell in shapely."""
    poly = part.polygon_world(pose)
    c = part.centroid_world(pose)
    table = array.cell_forces(time)
    ny, nx = array.shape
    x0, _, y0, _ = array.extent
    h = array.pitch
    force, torque = np.zeros(2), 0.0
    for j in range(ny):
        for i in range(nx):
            piece = poly.intersection(box(x0 + i * h, y0 + j * h, x0 + (i + 1) * h, y0 + (j + 1) * h))
            if piece.area == 0.0:
                continue
            f = table[j, i]
            r = np.array(piece.centroid.coords[0]) - c
            force += piece.area * f
            torque += piece.area * (r[0] * f[1] - r[1] * f[0])
    return force, torque


HOLED = Part([[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[1, 1], [3, 1], [3, 3], [1, 3]]], name="holed")


@pytest.mark.parametrize("part, pose", [
    (SHAPES["T_slot"], Pose(-0.93, -0.71, 0.61)),
    (HOLED, Pose(-2.0, -2.0, 0.0)),            # every edge on a grid line
    (HOLED, Pose(-2.2, -1.9, 0.4)),
    (HOLED, Pose(1.0, 0.5, 0.3)),              # partly outside the extent
    (SHAPES["triangle"], Pose(0.1, 0.2, 2.0)),
])
@pytest.mark.parametrize("method", ["edges", "clip"])
def test_array_resultant_is_exact(part, pose, method):
    for fld in (Curl(1.3, center=(0.1, 0.2)), Radial(2.0) + Push(0.5, 1.0).within(HalfPlane((1, 1), 0.2))):
        for rule in ("center", "average"):
            array = ActuatorArray(fld, 0.5, (-3, 3, -3, 3), rule=rule, method=method)
            w = array.wrench(part, pose, 0.0)
            force, torque = shapely_resultant(array, part, pose)
            assert np.allclose(w.force_world, force, atol=1e-12)
            assert w.torque == pytest.approx(torque, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(random_star, st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-math.pi, math.pi),
       st.sampled_from([0.25, 0.4, 0.5, 1.0]))
def test_edge_and_clip_resultants_agree_on_random_parts(star, x, y, theta, pitch):
    # two independent exact methods: Green's theorem on row primitives and cell-by-cell clipping
    part = Part(star)
    pose = Pose(x, y, theta)
    fld = Curl(0.8, center=(0.2, -0.1)) + Radial(0.5) + Push(0.3, 1.0)
    a = ActuatorArray(fld, pitch, (-3, 3, -3, 3)).wrench(part, pose, 0.0)
    b = ActuatorArray(fld, pitch, (-3, 3, -3, 3), method="clip").wrench(part, pose, 0.0)
    assert np.allclose(a.force_world, b.force_world, atol=1e-12)
    assert a.torque == pytest.approx(b.torque, abs=1e-12)


def test_clip_batch_keeps_exact_moments():
    # a unit square clipped by x <= 0.25 and by the diagonal x + y <= 1 (hand derivation)
    sq = np.array([[[0, 0], [1, 0], [1, 1], [0, 1]]], dtype=float).repeat(2, axis=0)
    normals = np.array([[1.0, 0.0], [1 / math.sqrt(2), 1 / math.sqrt(2)]])
    out = clip_batch(sq, normals, np.array([0.25, 1 / math.sqrt(2)]))
    raw = ring_moments(out)
    assert raw[0, 0] == pytest.approx(0.25)
    assert raw[0, 1] == pytest.approx(0.25 ** 2 / 2)
    assert raw[1, 0] == pytest.approx(0.5)
    assert raw[1, 1:3] == pytest.approx([1 / 6, 1 / 6])


def test_average_rule_is_exact_for_confined_and_polynomial_fields():
    # a push confined to x <= 0.3 on the cell [0, 1]²: average = 0.3 gamma (hand derivation)
    array = ActuatorArray(Push(2.0, 0.0).within(HalfPlane((1.0, 0.0), 0.3)), 1.0, (0, 2, 0, 1), rule="average")
    assert np.allclose(array.cell_forces(0.0)[0, 0], [0.6, 0.0])
    assert np.allclose(array.cell_forces(0.0)[0, 1], [0.0, 0.0])
    # f = (x², y³): cell averages (a² + a h + h²/3, ...) with Gauss order 2 exact for degree 3
    poly = FunctionField(lambda x, y, t: (x * x, y ** 3))
    array = ActuatorArray(poly, 0.5, (0, 1, 0, 1), rule="average", quadrature_order=2)
    a, h = 0.5, 0.5
    mean_x2 = a * a + a * h + h * h / 3
    mean_y3 = ((a + h) ** 4 - a ** 4) / (4 * h)
    assert np.allclose(array.cell_forces(0.0)[1, 1], [mean_x2, mean_y3], rtol=1e-14)
    # for an unconfined affine field the two rules agree (the center is the cell centroid)
    center = ActuatorArray(Elliptic(1.0, 3.0), 0.4, (-2, 2, -2, 2)).cell_forces(0.0)
    average = ActuatorArray(Elliptic(1.0, 3.0), 0.4, (-2, 2, -2, 2), rule="average").cell_forces(0.0)
    assert np.allclose(center, average, atol=1e-15)


def test_saturation_and_seeded_noise():
    base = ActuatorArray(Radial(1.0), 0.5, (-2, 2, -2, 2))
    sat = ActuatorArray(Radial(1.0), 0.5, (-2, 2, -2, 2), saturation=0.8)
    f0, f1 = base.cell_forces(0.0), sat.cell_forces(0.0)
    mag0, mag1 = np.hypot(*np.moveaxis(f0, -1, 0)), np.hypot(*np.moveaxis(f1, -1, 0))
    assert mag1.max() == pytest.approx(0.8)
    assert np.allclose(mag1, np.minimum(mag0, 0.8))
    noisy = [ActuatorArray(Radial(1.0), 0.5, (-2, 2, -2, 2), gain_noise=0.1, angle_noise=0.05, seed=s)
             for s in (7, 7, 8)]
    assert np.array_equal(noisy[0].cell_forces(0.0), noisy[1].cell_forces(0.0))
    assert not np.allclose(noisy[0].cell_forces(0.0), noisy[2].cell_forces(0.0))
    assert np.allclose(np.hypot(*np.moveaxis(noisy[0].cell_forces(0.0), -1, 0)) / np.maximum(mag0, 1e-300),
                       noisy[0]._gains, atol=1e-12)


def test_field_interface():
    array = ActuatorArray(Curl(1.0, profile=FadeOut(t0=2.0)), 0.5, (-1, 1, -1, 1))
    assert array.breakpoints() == (2.0, 2.0 + math.pi / 2)
    assert array.boundaries() == []
    lines = ActuatorArray(Curl(1.0), 0.5, (-1, 1, -1, 1), restart_at_grid_lines=True).boundaries()
    assert len(lines) == 10
    pts = np.array([[0.1, 0.1], [0.3, 0.2], [5.0, 0.0]])
    values = ActuatorArray(Curl(1.0), 0.5, (-1, 1, -1, 1)).force_density(pts, 0.0)
    assert np.allclose(values[0], values[1])          # same cell, same force
    assert np.allclose(values[0], [-0.25, 0.25])      # curl at the cell center (0.25, 0.25)
    assert np.allclose(values[2], 0.0)                # outside the extent
    confined = ActuatorArray(Push(1.0, 0.0), 0.5, (-1, 1, -1, 1)).within(HalfPlane((1.0, 0.0), 0.0))
    assert np.allclose(confined.cell_forces(0.0)[:, :2], [1.0, 0.0]) and np.allclose(confined.cell_forces(0.0)[:, 2:], 0)


# ----------------------------------------------------------------------------------------------
# Acceptance 4: the curl rotation converges to beta (pi - 2)/(2k)
# ----------------------------------------------------------------------------------------------


def observed_order(hs, errors) -> float:
    return float(np.polyfit(np.log(hs), np.log(errors), 1)[0])


@pytest.mark.slow
def test_curl_rotation_on_an_array_converges_to_the_continuous_law():
    part = SHAPES["triangle"]
    k, beta = 0.3, 1.0
    exact = rotation_angle(beta, k)  # eq. 15, docs/notes.md: beta (pi - 2) / (2 k)
    hs = [0.2, 0.1, 0.05]
    errors = []
    for h in hs:
        center = (0.013, 0.029)  # off the grid's symmetry lines
        array = ActuatorArray(Curl(beta, center=center, profile=FadeOut()), h, (-3, 3, -3, 3))
        start = part.pose_from_centroid(center, 0.0)
        traj = simulate(part, array, start, k, math.pi / 2, settings=FAST)
        s = traj.states[-1]
        # after the FadeOut the field is zero: the rest of the turn is omega rho / k, exactly
        turned = s[2] + s[5] * part.density / k
        errors.append(abs(turned - exact))
    assert errors[-1] < 1e-3
    assert errors[0] > errors[1] > errors[2]
    assert observed_order(hs, errors) > 1.8


def test_centering_residual_on_an_array_converges():
    part = SHAPES["L"]
    hs = [0.4, 0.2, 0.1, 0.05]
    residuals = []
    for h in hs:
        o = np.array([0.37, 0.11])
        array = ActuatorArray(Radial(1.0, center=tuple(o)), h, (-3, 3, -3, 3))

        def force(c):
            return array.wrench(part, part.pose_from_centroid(c, 0.3), 0.0).force_world

        sol = optimize.root(force, o, method="hybr", options={"xtol": 1e-14})
        residuals.append(float(np.linalg.norm(sol.x - o)))
    assert residuals[-1] < 1e-5
    assert observed_order(hs, residuals) > 1.8


@pytest.mark.slow
def test_centering_on_an_array_settles_where_the_exact_wrench_vanishes():
    # the continuous radial field exerts no torque (eq. 10); the array does, and picks an orientation
    part = SHAPES["L"]
    array = ActuatorArray(Radial(1.0), 0.4, (-2.4, 2.4, -2.4, 2.4))
    start = part.pose_from_centroid((0.5, -0.3), 0.3)
    assert Radial(1.0).wrench(part, start, 0.0).torque == 0.0
    assert abs(array.wrench(part, part.pose_from_centroid((0.0, 0.0), 0.3), 0.0).torque) > 1e-3
    traj = simulate(part, array, start, 1.0, 200.0, settings=FAST)
    s = traj.states[-1]
    w = array.wrench(part, part.pose_from_centroid(s[:2], s[2]), 0.0)
    assert np.linalg.norm(w.force_world) < 1e-9 and abs(w.torque) < 1e-9
    assert abs(s[2] - 0.3) > 0.1                               # turned by the discreteness torque
    assert 1e-6 < np.linalg.norm(s[:2]) < 0.05                 # and left off center


# ----------------------------------------------------------------------------------------------
# Luntz, Messner and Choset: discreteness destabilizes an orientation
# ----------------------------------------------------------------------------------------------


def test_discretization_destabilizes_a_continuum_stable_orientation():
    rect = Part([[-1, -0.5], [1, -0.5], [1, 0.5], [-1, 0.5]], name="bar")
    fld = Elliptic(1.0, 2.0)
    assert [e.stability for e in equilibria(rect, fld)][0] == "stable"   # theta = 0, continuum
    # pitch 1.2 with the field center on a cell center (five cells across the extent)
    array = ActuatorArray(fld, 1.2, (-3.0, 3.0, -3.0, 3.0))

    def torque(theta):
        def force(c):
            return array.wrench(rect, rect.pose_from_centroid(c, theta), 0.0).force_world

        c = optimize.root(force, np.zeros(2), method="hybr", options={"xtol": 1e-13}).x
        return array.wrench(rect, rect.pose_from_centroid(c, theta), 0.0).torque

    slope = (torque(1e-4) - torque(-1e-4)) / 2e-4
    assert slope > 0.3          # torque pushes away from theta = 0: unstable (continuum: -0.5)
    cont = simulate(rect, fld, (0.0, 0.0, 0.02), 1.0, 60.0, settings=FAST)
    disc = simulate(rect, array, (0.0, 0.0, 0.02), 1.0, 60.0, settings=FAST)
    assert abs(cont.states[-1, 2]) < 1e-6
    assert abs(disc.states[-1, 2]) > 0.2


def test_squeeze_on_a_grid_aligned_with_its_line_is_reproduced_exactly():
    # a squeeze is piecewise constant already: on cells that do not straddle the line the array is exact
    part = SHAPES["peg"]
    pose = Pose(-0.7, -0.43, 0.3)
    array = ActuatorArray(squeeze(0.0), 0.25, (-3, 3, -3, 3))
    w, ref = array.wrench(part, pose, 0.0), squeeze(0.0).wrench(part, pose, 0.0)
    assert np.allclose(w.force_world, ref.force_world, atol=1e-13)
    assert w.torque == pytest.approx(ref.torque, abs=1e-13)


# ----------------------------------------------------------------------------------------------
# Bad inputs
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs, words", [
    (dict(pitch=0.0), "pitch: expected a finite number > 0"),
    (dict(pitch=0.7), "not a whole number of cells"),
    (dict(extent=(0, 0, 0, 1)), "xmin < xmax"),
    (dict(extent=(0, 1)), r"\(xmin, xmax, ymin, ymax\)"),
    (dict(rule="nearest"), "rule: expected one of"),
    (dict(method="fast"), "method: expected one of"),
    (dict(gain_noise=-0.1), "gain_noise: expected a finite number >= 0"),
    (dict(saturation=0.0), "saturation: expected a finite number > 0"),
    (dict(quadrature_order=0), r"quadrature_order: expected an integer in \[1, 20\]"),
    (dict(field="curl"), "field: expected a Field"),
])
def test_bad_array_parameters_raise(kwargs, words):
    args = dict(field=Curl(1.0), pitch=0.5, extent=(-1, 1, -1, 1))
    args.update(kwargs)
    with pytest.raises(InvalidFieldError, match=words):
        ActuatorArray(**args)
