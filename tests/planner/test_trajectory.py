"""Pose paths: quintic boundary conditions, derivatives vs finite differences, validation."""
import math

import numpy as np
import pytest

from pkm_planner.trajectory import PosePath, paper_path, quintic
from pkm_sim.errors import ConfigError


def test_quintic_boundary_conditions():
    s0, ds0, dds0 = quintic(0.0)
    s1, ds1, dds1 = quintic(1.0)
    assert (s0, ds0, dds0) == (0.0, 0.0, 0.0)
    assert s1 == pytest.approx(1.0, abs=1e-15)
    assert ds1 == pytest.approx(0.0, abs=1e-15) and dds1 == pytest.approx(0.0, abs=1e-15)
    # symmetric: s(1/2) = 1/2, peak speed 15/8 at the middle
    s, ds, dds = quintic(0.5)
    assert s == pytest.approx(0.5) and ds == pytest.approx(15.0 / 8.0) and dds == pytest.approx(0.0, abs=1e-14)


def test_quintic_derivatives_match_finite_differences():
    tau = np.linspace(0.05, 0.95, 19)
    h = 1e-6
    s_p, ds_p, _ = quintic(tau + h)
    s_m, ds_m, _ = quintic(tau - h)
    _, ds, dds = quintic(tau)
    np.testing.assert_allclose((s_p - s_m) / (2 * h), ds, rtol=0, atol=1e-8)
    np.testing.assert_allclose((ds_p - ds_m) / (2 * h), dds, rtol=0, atol=1e-7)


def test_paper_path_endpoints_and_hold():
    p = paper_path()
    X0, V0, A0 = p.evaluate(0.0)
    np.testing.assert_allclose(X0, [0.150, 0.0, math.radians(25.0)], atol=1e-15)
    X1, V1, A1 = p.evaluate(0.3)
    np.testing.assert_allclose(X1, [-0.190, 0.020, math.radians(37.0)], atol=1e-14)
    for t in (-1.0, 0.0, 0.3, 0.7, 1.2, 5.0):
        _, V, A = p.evaluate(t)
        assert np.all(V == 0.0) and np.all(A == 0.0), t
    assert p.end_time == pytest.approx(1.2)
    assert p.motion_end_time == pytest.approx(0.3)
    # straight line: the midpoint in time is the midpoint in space (s(1/2) = 1/2)
    Xm, _, _ = p.evaluate(0.15)
    np.testing.assert_allclose(Xm, 0.5 * (X0 + X1), atol=1e-14)


def test_path_velocity_and_acceleration_vs_finite_differences():
    p = PosePath([[0.0, 0.0, 0.0], [0.1, -0.05, 0.3], [-0.02, 0.04, -0.2]], [0.25, 0.4], [0.1, 0.05, 0.2], start_time=0.5)
    h = 1e-6
    # off the knots (the jerk jumps there, which spoils central differences of V by O(h))
    for t in np.linspace(0.0, 2.0, 81) + 1.234e-3:
        X, V, A = p.evaluate(t)
        Xp, Vp, _ = p.evaluate(t + h)
        Xm, Vm, _ = p.evaluate(t - h)
        np.testing.assert_allclose((Xp - Xm) / (2 * h), V, atol=2e-6)
        np.testing.assert_allclose((Vp - Vm) / (2 * h), A, atol=2e-4)
    # the moves start after the holds
    np.testing.assert_allclose(p.evaluate(0.6)[0], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(p.evaluate(0.85)[0], [0.1, -0.05, 0.3], atol=1e-14)
    np.testing.assert_allclose(p.evaluate(0.9)[0], [0.1, -0.05, 0.3], atol=1e-14)
    assert p.end_time == pytest.approx(0.5 + 0.1 + 0.25 + 0.05 + 0.4 + 0.2)


def test_sample_matches_evaluate_and_params_roundtrip():
    p = paper_path()
    ts = np.linspace(-0.1, 1.3, 15)
    X, V, A = p.sample(ts)
    for j, t in enumerate(ts):
        x, v, a = p.evaluate(t)
        np.testing.assert_array_equal(X[j], x)
        np.testing.assert_array_equal(V[j], v)
        np.testing.assert_array_equal(A[j], a)
    q = PosePath.from_params(p.to_params())
    np.testing.assert_array_equal(q.poses, p.poses)
    np.testing.assert_array_equal(q.durations, p.durations)
    np.testing.assert_array_equal(q.holds, p.holds)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(poses=[[0, 0]], durations=[]), "poses"),
        (dict(poses=[[0, 0, 0], [1, 0, float("nan")]], durations=[1.0]), "poses"),
        (dict(poses=[[0, 0, 0], [1, 0, 0]], durations=[0.0]), "durations[0]"),
        (dict(poses=[[0, 0, 0], [1, 0, 0]], durations=[1.0, 2.0]), "durations"),
        (dict(poses=[[0, 0, 0], [1, 0, 0]], durations=[1.0], holds=[0.0, -1.0]), "holds[1]"),
        (dict(poses=[[0, 0, 0], [1, 0, 0]], durations=[1.0], holds=[0.0]), "holds"),
        (dict(poses=[[0, 0, 0], [1, 0, 0]], durations=[1.0], start_time=float("inf")), "start_time"),
    ],
)
def test_validation_names_parameter(kwargs, fragment):
    with pytest.raises(ConfigError, match=fragment.replace("[", r"\[").replace("]", r"\]")):
        PosePath(**kwargs)


def test_from_params_rejects_unknown_keys():
    with pytest.raises(ConfigError, match="unknown"):
        PosePath.from_params({"poses": [0, 0, 0], "durations": [], "speed": 1.0})
