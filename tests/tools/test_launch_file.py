"""launch/pkm.launch.py, read as ros2 launch would need it (the launch packages are not
installable from PyPI, so the file is parsed, not run): it defines generate_launch_description,
starts only executables that setup.py installs, with parameter files that exist, and its
``scenario`` argument goes through the same resolver as ``pkm launch``.

Truths: setup.py's console_scripts (parsed), the files in config/, and paths built here.
"""
from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

from pkm_sim.errors import ConfigError
from pkm_tools.launch import NODE_MODULES, SIM_TIME_NODES, config_dir, node_command, plan, scenario_path

ROOT = Path(__file__).resolve().parents[2]
LAUNCH = ROOT / "launch" / "pkm.launch.py"


def _tree() -> ast.Module:
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


def _console_scripts() -> set[str]:
    """The executables `ros2 run redundant_pkm <name>` finds: setup.py's NODES keys (parsed)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "NODES" for t in node.targets):
            return set(ast.literal_eval(node.value))
    raise AssertionError("setup.py: no NODES mapping")


def test_launch_file_parses_and_defines_generate_launch_description():
    tree = _tree()
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in funcs
    assert not funcs["generate_launch_description"].args.args  # ros2 launch calls it without arguments
    # what it imports from this package exists there (the rest is launch / launch_ros)
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom):
            root = n.module.split(".")[0]
            assert root in ("launch", "launch_ros", "pkm_sim", "pkm_ros", "pkm_tools"), n.module
            if root.startswith("pkm_"):
                mod = __import__(n.module, fromlist=["_"])
                for a in n.names:
                    assert hasattr(mod, a.name), (n.module, a.name)
        elif isinstance(n, ast.Import):
            assert all(a.name.split(".")[0] in ("os", "launch", "launch_ros") for a in n.names)


def test_launch_file_starts_only_installed_executables_with_existing_parameter_files():
    tree = _tree()
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Node"]
    assert len(calls) == 1
    kw = {k.arg: k.value for k in calls[0].keywords}
    assert isinstance(kw["package"], ast.Name) and kw["package"].id == "PACKAGE"
    assigned = {t.id: n.value for n in tree.body if isinstance(n, ast.Assign) for t in n.targets}
    assert ast.literal_eval(assigned["PACKAGE"]) == "redundant_pkm" == (ROOT / "resource" / "redundant_pkm").name
    # executable=name, name iterating NODE_MODULES: so the executables are NODE_MODULES' keys
    loops = [n for n in ast.walk(tree) if isinstance(n, ast.For) and calls[0] in list(ast.walk(n))]
    assert loops and isinstance(loops[0].iter, ast.Name) and loops[0].iter.id == "NODE_MODULES"
    assert isinstance(kw["executable"], ast.Name) and kw["executable"].id == loops[0].target.id
    assert set(NODE_MODULES) <= _console_scripts()
    # its parameter files: config/<name>.yaml for each, all shipped (setup.py installs config/*.yaml)
    for name in NODE_MODULES:
        f = config_dir() / f"{name}.yaml"
        assert f.is_file() and f.parent.resolve() == (ROOT / "config").resolve(), f
    consts = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert "use_sim_time" in consts  # planner and controller on the simulator's /clock
    # the default scenario resolves
    decl = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "DeclareLaunchArgument"]
    assert [ast.literal_eval(d.args[0]) for d in decl] == ["scenario", "namespace", "planner", "start_paused"]
    assert "mode_overrides(" in LAUNCH.read_text()  # planner:=false, start_paused:=true: pkm launch's parameters
    default = ast.literal_eval({k.arg: k.value for k in decl[0].keywords}["default_value"])
    assert scenario_path(default) == (ROOT / "config" / "scenarios" / "paper_3prrr.yaml").resolve()


def test_scenario_resolver_takes_names_names_without_yaml_and_paths(tmp_path, monkeypatch):
    bundled = sorted((ROOT / "config" / "scenarios").glob("*.yaml"))
    assert bundled
    for f in bundled:
        want = f.resolve()
        assert scenario_path(f.name).resolve() == want  # paper_3rrr.yaml
        assert scenario_path(f.stem).resolve() == want  # paper_3rrr
        assert scenario_path(str(want)) == want  # an absolute path
    mine = tmp_path / "my_run.yaml"
    mine.write_text("/**:\n  ros__parameters: {}\n")
    assert scenario_path(str(mine)) == mine.resolve()
    monkeypatch.chdir(tmp_path)
    assert scenario_path("my_run.yaml") == mine.resolve()  # relative to the working folder
    with pytest.raises(ConfigError, match=r"no_such.*paper_3prrr"):
        scenario_path("no_such")
    with pytest.raises(ConfigError):
        scenario_path(str(tmp_path / "absent.yaml"))


def test_pkm_launch_and_the_launch_file_share_the_resolver_and_the_sim_time_nodes():
    src = LAUNCH.read_text()
    assert "scenario_path(" in src and "SIM_TIME_NODES" in src
    assert "scenario_path" in plan.plan_launch.__code__.co_names  # pkm launch resolves its scenario there
    assert set(SIM_TIME_NODES) == {"planner", "controller"}
    for name in NODE_MODULES:
        cmd = node_command(name, scenario_path(None))
        assert ("use_sim_time:=true" in cmd) is (name in SIM_TIME_NODES), cmd
        files = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--params-file"]
        assert files == [str(config_dir() / f"{name}.yaml"), str(scenario_path(None))]
        assert all(os.path.isfile(f) for f in files)
