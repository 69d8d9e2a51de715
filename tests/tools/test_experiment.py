"""The paper experiment: summary keys, the 3RRR's singularity crossing and the
redundant robot's margin, against the reference path of docs/model.md; the README
section; and the ROS node set reproducing the ROS-free summary (test_ros_run_matches_core)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pkm_sim.errors import ConfigError
from pkm_tools.experiment import RunSpec, run_matrix, select_runs
from pkm_tools.experiment.results_doc import END, START, write_results
from pkm_tools.experiment.runs import run_core
from pkm_tools.experiment.spec import split_run_name
from pkm_tools.experiment.summary import NON_PHYSICS_KEYS, REQUIRED_KEYS, run_summary, write_summary
from pkm_sim.robot import load_robot

# Shortened runs: the move is 0.3 s; 0.32 s covers it and the crossing at 0.26 s.
SHORT = 0.32


@pytest.fixture(scope="module")
def core_runs():
    specs = [RunSpec("3rrr", "none", False, duration=SHORT),
             RunSpec("3prrr", "gradient", False, duration=SHORT),
             RunSpec("3prrr", "fixed", False, duration=0.3)]
    out = {}
    for s in specs:
        rec = run_core(s, progress=None)
        out[s.name] = (s, rec, run_summary(s, load_robot(s.configuration), rec))
    return out


def test_run_matrix_is_the_issue_matrix():
    names = [r.name for r in run_matrix(planners=("fixed", "gradient", "optimized"))]
    assert names[:2] == ["3rrr_none_noff", "3rrr_none_ff"]
    assert len(names) == 2 + 3 * 3 * 2 and len(set(names)) == len(names)
    assert {r.planner for r in run_matrix() if r.configuration == "3rrr"} == {"none"}
    assert [r.name for r in select_runs(run_matrix(), "3prrr_grad*")] == ["3prrr_gradient_noff", "3prrr_gradient_ff"]
    with pytest.raises(ConfigError, match="matches no run"):
        select_runs(run_matrix(), "5rrr_*")


def test_split_run_name_inverts_the_run_name():
    """Configuration names hold underscores (prrr_2rrr), planner names do not."""
    for r in run_matrix(planners=("fixed", "gradient", "optimized")):
        assert split_run_name(r.name) == (r.configuration, (r.planner, "ff" if r.feedforward else "noff"))


@pytest.mark.parametrize("kw, match", [
    (dict(configuration="4rrr", planner="none"), "configuration"),
    (dict(configuration="3rrr", planner="gradient"), "planner"),
    (dict(configuration="3prrr", planner="flow"), "planner"),
    (dict(configuration="3prrr", planner="fixed", duration=-1.0), "duration"),
    (dict(configuration="3prrr", planner="fixed", id_time_step=3e-4), "id_time_step"),
    (dict(configuration="3prrr", planner="fixed", disturbance_duration=0.0), "disturbance_duration"),
])
def test_bad_run_specs_are_rejected(kw, match):
    with pytest.raises(ConfigError, match=match):
        RunSpec(feedforward=False, **kw)


def test_disturbance_schedule():
    s = RunSpec("3prrr", "fixed", False, disturbance_start=0.1, disturbance_duration=0.2)
    assert s.disturbance_at(0.0) == (0.0, 0.0, 0.0)
    assert s.disturbance_at(0.1) == (0.0, 0.0, 0.2)
    assert s.disturbance_at(0.2999) == (0.0, 0.0, 0.2)
    assert s.disturbance_at(0.3) == (0.0, 0.0, 0.0)
    assert RunSpec("3prrr", "fixed", False).disturbance_at(1.19) == (0.0, 0.0, 0.2)  # default: whole run


def test_summary_has_the_issue_keys(core_runs):
    for spec, rec, s in core_runs.values():
        assert set(REQUIRED_KEYS) <= set(s)
        assert s["configuration"] == spec.configuration and s["planner"] == spec.planner
        assert s["completed"] is True and s["bag"] is None and s["id_time_step_s"] == 1e-3
        assert rec.t.size == spec.n_steps + 1 and rec.effort.shape == (spec.n_steps, 6)
        assert np.all(rec.wrench == [0.0, 0.0, 0.2])  # the disturbance acted on every period
        json.dumps(s, allow_nan=False)  # JSON-safe, no NaN


def test_3rrr_crosses_the_type2_singularity_near_026s(core_runs):
    _, rec, s = core_runs["3rrr_none_noff"]
    # docs/model.md: along the plan det(A)/(l3^3 h) goes from -1.39 and crosses 0 once, at 0.2609 s
    assert rec.det_A_normalized[0] == pytest.approx(-1.39, abs=0.01)
    assert s["t_type2_crossing_plan_s"] == pytest.approx(0.2609, abs=1e-3)
    # the actual state crosses too (PID lag moves it a little)
    assert 0.24 < s["t_type2_crossing_s"] < 0.28
    assert s["min_type2_margin"] < 0.01 and 0.24 < s["t_min_type2_margin_s"] < 0.28
    # docs/model.md: inverse dynamics 398 N m on a 1 ms grid
    assert s["peak_id_torque_Nm"] == pytest.approx(398.0, rel=0.01)
    assert s["peak_force_N"] is None  # no active slider


def test_3prrr_keeps_its_margin(core_runs):
    _, _, fixed = core_runs["3prrr_fixed_noff"]
    # docs/model.md: zeta held at (0.10, -0.05, 0.02): |det A|/(l3^3 h) >= 1.06 along the plan,
    # inverse dynamics peaks 1.43 N m and 8.8 N
    assert fixed["min_type2_margin_plan"] >= 1.06
    assert fixed["peak_id_torque_Nm"] == pytest.approx(1.43, abs=0.01)
    assert fixed["peak_id_force_N"] == pytest.approx(8.8, abs=0.05)
    _, rec, grad = core_runs["3prrr_gradient_noff"]
    assert grad["min_type2_margin"] > 0.5  # far from the 3RRR's crossing
    assert grad["t_type2_crossing_s"] is None
    # the redundant robot holds its orientation at least 4x better than the 3RRR over the same
    # 0.32 s (measured 23.6 vs 128 mrad, a ratio of 0.18; 0.037 over the whole 1.2 s run)
    rrr = core_runs["3rrr_none_noff"][2]["peak_orientation_error_rad"]
    assert rrr > 0.1  # the 3RRR's crossing turned the platform
    assert grad["peak_orientation_error_rad"] < 0.25 * rrr
    assert np.ptp(rec.zeta_planned, axis=0).max() > 0.01  # the planner moved the sliders


def test_summary_files_and_results_section(core_runs, tmp_path):
    specs = [v[0] for v in core_runs.values()]
    entries = [v[2] for v in core_runs.values()]
    jpath, mpath = write_summary(entries, specs, tmp_path / "results")
    doc = json.loads(jpath.read_text())
    assert [r["run"] for r in doc["runs"]] == [s.name for s in specs]
    assert "| 3rrr | none |" in mpath.read_text()
    readme = tmp_path / "results.md"
    readme.write_text(f"# title\n\nintro\n\n{START}\nold text 12345\n{END}\n\n## After\n")
    headline = tmp_path / "README.md"
    headline.write_text("# README\n")
    write_results(jpath, readme, headline)
    text = readme.read_text()
    assert text.startswith("# title\n\nintro\n\n") and text.rstrip().endswith("## After")
    assert "old text 12345" not in text and text.count(START) == 1 and text.count(END) == 1
    r0 = doc["runs"][0]
    assert f"{r0['peak_id_torque_Nm']:.3g} N m" in text  # the numbers come from the summary
    head = headline.read_text()  # the README's headline block: its numbers from the summary too
    rrr = [r for r in doc["runs"] if r["configuration"] == "3rrr" and not r["feedforward"]]
    assert head.startswith("# README\n") and "(results.md)" in head
    assert all(f"{r['min_type2_margin']:.3g}" in head for r in rrr)
    write_results(jpath, readme, headline)
    assert readme.read_text() == text and headline.read_text() == head  # idempotent


def _assert_same_physics(a: dict, b: dict, tol: float = 1e-9) -> None:
    for key, va in a.items():
        if key in NON_PHYSICS_KEYS:
            continue
        vb = b[key]
        if isinstance(va, bool) or va is None or isinstance(va, (str, list, dict)):
            assert va == vb, key
        elif isinstance(va, (int, float)):
            assert math.isclose(va, vb, rel_tol=tol, abs_tol=tol), (key, va, vb)


def test_ros_run_matches_core(tmp_path, ros_domain):
    """The same run through the real node set (three processes over DDS, lockstep, bagged)
    and on the ROS-free cores: every numeric summary key agrees to 1e-9."""
    from pkm_tools.experiment.ros_runs import run_ros
    from pkm_tools.bag import topic_counts

    from conftest import processes_in_domain

    spec = RunSpec("3prrr", "gradient", True, duration=0.04)
    robot = load_robot("3prrr")
    ros = run_ros(spec, bag_root=tmp_path / "bags", domain_id=ros_domain, progress=None, timeout=120.0)
    assert ros.completed, (ros.error, ros.info)
    assert not processes_in_domain(ros_domain)  # the node processes are gone
    counts = topic_counts(ros.bag)
    assert counts["/joint_states"] >= spec.n_steps + 1 and counts["/pkm/actuator_efforts"] >= spec.n_steps
    core = run_core(spec, progress=None)
    a, b = run_summary(spec, robot, ros), run_summary(spec, robot, core)
    assert a["mode"] == "ros" and b["mode"] == "core" and a["bag"] == str(tmp_path / "bags" / spec.name)
    assert a["peak_force_N"] > 0.0 and a["peak_carriage_acceleration_m_s2"] > 0.0  # the sliders moved
    _assert_same_physics(a, b)
    np.testing.assert_allclose(ros.q, core.q, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ros.effort, core.effort)
