"""Workspace map: maps and fractions against pointwise kinematics calls (IK + eq. 7 per pose)."""
import itertools
import math

import numpy as np
import pytest

from pkm_sim import kinematics as K
from pkm_sim.errors import UnreachablePoseError
from pkm_sim.robot import load_robot
from pkm_sim.workspace import workspace_map, zeta_values

CONFIGS = ["3rrr", "prrr_2rrr", "2prrr_rrr", "3prrr"]


def _pointwise_margin(robot, pose, zeta):
    """|det(A)|/(l3^3 h) by the per-pose public API, or None if IK fails."""
    try:
        th, be = K.inverse_kinematics(robot, pose, zeta)
    except UnreachablePoseError:
        return None
    A, _ = K.jacobian_matrices(robot, pose, th, be, zeta)
    return K.type2_margin(A, robot)


@pytest.fixture(scope="module")
def maps():
    return {name: workspace_map(name) for name in CONFIGS}


def test_fractions_redundancy_never_worse_and_3rrr_unchanged(maps):
    for name, m in maps.items():
        assert m.n_reachable0 > 100, name
        assert m.n_reachable_any >= m.n_reachable0
        assert m.fraction_free_best >= m.fraction_free_zeta0, name
        assert np.all(m.free_best[m.free0]), name  # pose by pose, not only in number
        assert np.all(m.best_margin[m.reachable0] >= m.margin0[m.reachable0] - 1e-12), name
        for thr in (0.05, 0.2, 0.5):
            f0, fb = m.fractions(thr)
            assert fb >= f0
    m3 = maps["3rrr"]
    assert m3.n_reachable_any == m3.n_reachable0 and m3.n_free_best == m3.n_free0
    np.testing.assert_array_equal(m3.reachable_any, m3.reachable0)
    np.testing.assert_allclose(m3.best_margin, m3.margin0, rtol=0, atol=1e-12, equal_nan=True)
    assert m3.fraction_free_best == m3.fraction_free_zeta0
    # the 3PRRR has three sliders: strictly more reach than the 3RRR
    assert maps["3prrr"].n_reachable_any > m3.n_reachable0
    assert maps["3prrr"].stats["median_best_margin"] > m3.stats["median_margin_zeta0"]


def test_maps_match_pointwise_kinematics_at_sampled_poses(maps):
    rng = np.random.default_rng(5)
    for name in ("prrr_2rrr", "3prrr"):
        robot = load_robot(name)
        m = maps[name]
        iy, ix = np.nonzero(m.reachable_any)
        for k in rng.choice(len(iy), size=6, replace=False):
            j, i = iy[k], ix[k]
            pose = np.array([m.x[i], m.y[j], m.alpha])
            ref0 = _pointwise_margin(robot, pose, np.zeros(3))
            assert (ref0 is not None) == bool(m.reachable0[j, i])
            if ref0 is not None:
                assert m.margin0[j, i] == pytest.approx(ref0, rel=1e-9, abs=1e-12)
                assert m.det0[j, i] == pytest.approx(
                    K.det_A_normalized(K.jacobian_matrices(robot, pose, *K.inverse_kinematics(robot, pose, np.zeros(3)),
                                                           np.zeros(3))[0], robot), rel=1e-9, abs=1e-12)
            zb = m.best_zeta[j, i]
            assert np.all(zb[robot.locked] == 0.0)
            assert np.all(np.abs(zb) <= robot.stroke / 2 + 1e-15)
            refb = _pointwise_margin(robot, pose, zb)
            assert refb is not None and m.best_margin[j, i] == pytest.approx(refb, rel=1e-9, abs=1e-12)


def test_best_zeta_is_the_exhaustive_maximum_and_counts_match():
    """Small grid, brute force over every zeta combination with per-pose IK calls."""
    robot = load_robot("3prrr")
    alpha = math.radians(31.0)
    xs = np.linspace(-0.33, 0.33, 7)
    m = workspace_map(robot, alpha, x=xs, y=xs, n_zeta=3, threshold=0.5)
    zv = zeta_values(robot, 3)
    assert zv.tolist() == [-robot.stroke / 2, 0.0, robot.stroke / 2]
    n_r0 = n_f0 = n_ra = n_fb = 0
    for j, i in itertools.product(range(7), range(7)):
        pose = np.array([xs[i], xs[j], alpha])
        margins = [mg for z in itertools.product(zv, repeat=3)
                   if (mg := _pointwise_margin(robot, pose, np.array(z))) is not None]
        m0 = _pointwise_margin(robot, pose, np.zeros(3))
        n_r0 += m0 is not None
        n_f0 += m0 is not None and m0 >= 0.5
        if margins:
            n_ra += 1
            n_fb += max(margins) >= 0.5
            assert m.best_margin[j, i] == pytest.approx(max(margins), rel=1e-9, abs=1e-12)
        else:
            assert not m.reachable_any[j, i] and np.isnan(m.best_margin[j, i])
    assert (m.n_reachable0, m.n_free0, m.n_reachable_any, m.n_free_best) == (n_r0, n_f0, n_ra, n_fb)
    assert n_ra > n_r0  # the grid includes poses only the sliders make reachable
    assert m.stats["fraction_free_zeta0"] == pytest.approx(n_f0 / n_r0)


def test_type1_threshold_excludes_stretched_legs():
    robot = load_robot("3prrr")
    loose = workspace_map(robot, n_grid=21, n_zeta=5)
    strict = workspace_map(robot, n_grid=21, n_zeta=5, leg_reach_threshold=0.3)
    assert strict.n_reachable_any < loose.n_reachable_any
    assert np.all(strict.best_margin[strict.reachable_any] <= loose.best_margin[strict.reachable_any] + 1e-12)
    j, i = np.argwhere(strict.reachable_any)[0]
    pose = np.array([strict.x[i], strict.y[j], strict.alpha])
    th, be = K.inverse_kinematics(robot, pose, strict.best_zeta[j, i])
    assert K.leg_reach_indicator(th, be) >= 0.3 - 1e-12


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(n_zeta=0), "n_zeta"),
        (dict(n_grid=1), "n_grid"),
        (dict(threshold=-0.1), "threshold"),
        (dict(leg_reach_threshold=2.0), "leg_reach_threshold"),
        (dict(alpha=float("nan")), "alpha"),
        (dict(x=[0.0, float("inf")], y=[0.0]), "x"),
        (dict(branches=(1, 0, 1)), "branches"),
    ],
)
def test_bad_input_names_the_parameter(kwargs, word):
    with pytest.raises(ValueError, match=word):
        workspace_map("3prrr", **kwargs)


def test_workspace_map_paragraph_discriminates_from_the_maps():
    """The README's workspace map (make demo): per configuration and threshold, the fractions
    printed are those of the map arrays (poses reachable at zeta = 0 with margin >= threshold at
    zeta = 0 / at the best stroke position), and the words name the threshold where the
    configurations differ most, not the default 0.05 where they all look the same."""
    from pkm_tools.experiment.app import WORKSPACE_THRESHOLDS, workspace_map_summary
    from pkm_tools.experiment.summary import workspace_markdown

    wm, maps = workspace_map_summary(("3rrr", "3prrr"))
    md = workspace_markdown(wm, {"3rrr": "3RRR", "3prrr": "3PRRR"})
    rows = {ln.split("|")[1].strip(): [c.strip() for c in ln.strip("|").split("|")[1:]]
            for ln in md.splitlines() if ln.startswith("| 3")}
    spread = {}
    for label, m in zip(("3RRR", "3PRRR"), maps):
        r0 = m.reachable0
        for j, t in enumerate(WORKSPACE_THRESHOLDS):
            f0, fb = np.mean(m.margin0[r0] >= t), np.mean(m.best_margin[r0] >= t)
            assert rows[label][j] == f"{100 * f0:.0f} % / {100 * fb:.0f} %", (label, t)
            spread.setdefault(t, []).append(fb)
        assert rows[label][-2] == f"{np.median(m.margin0[r0]):.2f} / {np.median(m.best_margin[r0]):.2f}"
    t_best = max(spread, key=lambda t: max(spread[t]) - min(spread[t]))
    assert t_best != WORKSPACE_THRESHOLDS[0]
    assert f"at {t_best:g} (where they differ most) 3RRR keeps {100 * spread[t_best][0]:.0f} %" in md
