"""Where ``pkm launch`` places its processes (pkm_tools.launch.cpu_layout): the rule, the scenario key and
the CLI option, and a real recorded realtime launch whose node processes run where the rule says
while the caller's own CPUs are given back at the end."""
from __future__ import annotations

import os

import pytest

from pkm_tools.launch import cpu_layout as cpu


def test_auto_lays_out_only_a_realtime_recording_on_two_or_three_cpus():
    lay = cpu.layout("auto", recording=True, realtime=True, cpus=[2, 5])
    assert lay == {"simulator": {2}, "controller": {2}, "planner": {5}, "launcher": {5}}
    assert cpu.layout("auto", recording=True, realtime=True, cpus=[0, 1, 2])["planner"] == {1, 2}
    assert cpu.describe(lay) == "simulator+controller on CPU 2, planner+recorder on CPU 5"
    for kwargs in (dict(recording=False, realtime=True, cpus=[0, 1]),  # unrecorded: a CPU each is better
                   dict(recording=True, realtime=False, cpus=[0, 1]),  # lockstep: no gain measured
                   dict(recording=True, realtime=True, cpus=[0]),  # nothing to lay out
                   dict(recording=True, realtime=True, cpus=[0, 1, 2, 3])):  # room for every process
        assert cpu.layout("auto", **kwargs) is None, kwargs
    assert cpu.layout("off", recording=True, realtime=True, cpus=[0, 1]) is None
    with pytest.raises(ValueError, match=r"cpu_layout: 'on': expected one of \['auto', 'off'\]"):
        cpu.layout("on", recording=True, realtime=True, cpus=[0, 1])


def test_the_scenario_key_and_the_option_are_checked(tmp_path):
    from pkm_sim.errors import ConfigError
    from pkm_tools.launch import read_launcher_options

    f = tmp_path / "s.yaml"
    for text in ("off", "'off'"):  # YAML 1.1 reads a bare off as false
        f.write_text(f"launcher:\n  ros__parameters:\n    cpu_layout: {text}\n")
        assert read_launcher_options(f).cpu_layout == "off"
    for text, shown in (("on", "True"), ("pinned", "'pinned'"), ("2", "2")):
        f.write_text(f"launcher:\n  ros__parameters:\n    cpu_layout: {text}\n")
        with pytest.raises(ConfigError, match=rf"launcher.cpu_layout: {shown}: expected one of \['auto', 'off'\]"):
            read_launcher_options(f)
    f.write_text("launcher:\n  ros__parameters:\n    respawn: []\n")
    assert read_launcher_options(f).cpu_layout == "auto"


def test_a_recorded_realtime_launch_runs_its_nodes_where_the_layout_says(ros_processes, tmp_path):
    from pkm_tools.launch import launch

    mine = os.sched_getaffinity(0)
    two = set(sorted(mine)[:2])
    seen: dict[str, set[int]] = {}

    def on_started(procs):
        for name, p in procs.procs.items():
            cpus = set()
            for tid in os.listdir(f"/proc/{p.pid}/task"):
                cpus |= os.sched_getaffinity(int(tid))
            seen[name] = cpus
        seen["launcher"] = os.sched_getaffinity(0)

    os.sched_setaffinity(0, two)  # as on a 2-CPU machine, whatever this one has
    try:
        r = launch("realtime_1khz", record=tmp_path / "bag", until=0.05, domain_id=ros_processes.domain,
                   log_dir=tmp_path / "logs", on_started=on_started, progress=lambda m: None, timeout=120.0)
        after = os.sched_getaffinity(0)
    finally:
        os.sched_setaffinity(0, mine)
    assert r.finished and not r.failed, r.message
    a, b = sorted(two)
    assert seen == {"simulator": {a}, "controller": {a}, "planner": {b}, "launcher": {b}}
    assert after == two  # the caller (here pytest) has its CPUs back
