"""No peer reads or writes files through the nodes; configuration files are read safely.

* Parameters naming a file or folder (``robot`` of the three nodes, the planner's
  ``optimized.cache_dir``) are read-only: a set through the real parameter service is
  refused by rclpy, and nothing is opened, read or created.
* Every configuration reader (robot description, planner and controller parameter files,
  scenarios) refuses FIFOs, devices and folders at once, refuses files above 1 MiB, and its
  errors quote nothing of the file beyond the value being checked.

Truths: the operating system (a FIFO opened for writing without blocking succeeds only while
a reader has it open; a folder that is not there was not created), file sizes counted here.
"""
from __future__ import annotations

import errno
import os
import re
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
import yaml

from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
from rclpy.parameter import Parameter

import pkm_sim
from pkm_control.controller import load_controller_config
from pkm_control.ros.parameters import CONTROLLER_PARAMETERS
from pkm_planner.ros.parameters import planner_parameters
from pkm_planner.setpoints import load_planner_params
from pkm_sim.config_files import MAX_CONFIG_BYTES, read_config_text
from pkm_sim.robot import robots_dir
from pkm_ros.param_spec import ParamSpec
from pkm_sim.ros.node import SIMULATOR_PARAMETERS
from pkm_tools.launch import scenario_path

from ros_helpers import NodeSet

SECRET = "hunter2-S3CRET-token"
ROOT = Path(__file__).resolve().parents[2]

#: every parameter of the three nodes that names a file or folder
FILE_PARAMETERS = {"simulator": {"robot"}, "planner": {"robot", "optimized.cache_dir"}, "controller": {"robot"}}

LOADERS = {
    "robot": pkm_sim.load_robot,
    "planner": load_planner_params,
    "controller": load_controller_config,
}


class FifoWatch:
    """Watches a FIFO from a thread: ``opened`` is set if anybody opens it for reading, and that
    reader is then given end-of-file, so a regression fails the test instead of hanging it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.opened = threading.Event()
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)
        self._th.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_NONBLOCK)
            except OSError as exc:
                if exc.errno != errno.ENXIO:  # ENXIO: no reader has it open
                    raise
                time.sleep(0.01)
                continue
            self.opened.set()
            os.close(fd)  # the reader sees end-of-file
            time.sleep(0.01)

    def stop(self) -> None:
        self._stop.set()
        self._th.join(5.0)


@pytest.fixture
def fifo(tmp_path):
    p = tmp_path / "robot.yaml"  # a .yaml name: it is taken as a path, not a bundled name
    os.mkfifo(p)
    return p


def _robot_text() -> str:
    return (robots_dir() / "3prrr.yaml").read_text()


# ----------------------------------------------------------------------------- read-only parameters
def _node_specs() -> dict:
    """{node: its ParamSpecs} for the three nodes."""
    return {"simulator": SIMULATOR_PARAMETERS, "planner": planner_parameters(), "controller": CONTROLLER_PARAMETERS}


def test_file_parameters_are_declared_read_only():
    specs = _node_specs()
    for node, names in FILE_PARAMETERS.items():
        flagged = {s.name for s in specs[node] if s.names_file}
        assert flagged == names, node
        assert all(not s.dynamic for s in specs[node] if s.names_file), node
    with pytest.raises(AssertionError, match="must be read-only"):
        ParamSpec("log_dir", "", "a folder", names_file=True, dynamic=True)


def test_security_doc_lists_the_file_parameters_and_how_to_limit_peers():
    """docs/security.md's table of read-only file parameters is the code's (every ``names_file``
    ParamSpec of the three nodes, no more), and the doc says how to limit who is a peer."""
    text = (ROOT / "docs" / "security.md").read_text()
    listed = set(re.findall(r"^\s*\| (simulator|planner|controller) \| `([^`]+)` \|", text, flags=re.MULTILINE))
    in_code = {(node, s.name) for node, ss in _node_specs().items() for s in ss if s.names_file}
    assert listed == in_code, (listed ^ in_code)
    for means in ("ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST", "ROS_DOMAIN_ID", "--enclave", "create_enclave"):
        assert means in text, means


def test_peers_cannot_set_file_parameters_and_nothing_is_read_or_written(ros_context, tmp_path, fifo):
    secret = tmp_path / "secret.yaml"
    secret.write_text(f"password: {SECRET}\n  bad: [\n")
    ns = NodeSet(ros_context, sim=[("start_paused", True)])
    watch = FifoWatch(fifo)
    try:
        def set_(node: str, name: str, value) -> object:
            req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
            return ns.call(SetParameters, f"/{node}/set_parameters", req).results[0]

        def get(node: str, name: str):
            r = ns.call(GetParameters, f"/{node}/get_parameters", GetParameters.Request(names=[name]))
            return r.values[0].string_value

        for node, names in FILE_PARAMETERS.items():
            d = ns.call(DescribeParameters, f"/{node}/describe_parameters",
                        DescribeParameters.Request(names=sorted(names)))
            assert all(x.read_only for x in d.descriptors), node
            for name in names:
                before = get(node, name)
                values = [str(fifo), str(secret)] if name == "robot" else [str(tmp_path / "a" / ".." / "evil")]
                for v in values:
                    res = set_(node, name, v)
                    assert not res.successful, (node, name, v)
                    assert res.reason == f"Trying to set a read-only parameter: {name}.", res.reason
                    assert SECRET not in res.reason
                    assert get(node, name) == before
        # the planner still answers (its parameter services did not hang) and took nothing from the caller
        assert set_("planner", "strategy", "fixed").successful
        assert get("planner", "optimized.cache_dir") == "default"
        assert not (tmp_path / "evil").exists() and not (tmp_path / "a").exists()
        assert not watch.opened.is_set(), "a node opened the FIFO named by a refused parameter"
    finally:
        watch.stop()
        ns.close()


# ----------------------------------------------------------------------------- the readers
_FIFO_CHILD = textwrap.dedent("""
    import sys
    from pkm_sim.errors import ConfigError
    import pkm_sim
    from pkm_control.controller import load_controller_config
    from pkm_planner.setpoints import load_planner_params
    from pkm_tools.launch import scenario_path
    for name, load in (("robot", pkm_sim.load_robot), ("planner", load_planner_params),
                       ("controller", load_controller_config), ("scenario", scenario_path)):
        try:
            load(sys.argv[1])
        except ConfigError as exc:
            print(name, "|", exc, flush=True)
        else:
            print(name, "| no error", flush=True)
""")


def test_a_fifo_is_refused_at_once_by_every_reader(fifo):
    # a child process with a bound: should a reader block on the FIFO, the test fails instead of hanging
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    try:
        out = subprocess.run([sys.executable, "-c", _FIFO_CHILD, str(fifo)], capture_output=True, text=True,
                             timeout=120, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail("a configuration reader blocked on a FIFO")
    assert out.returncode == 0, out.stderr
    lines = dict(line.split(" | ", 1) for line in out.stdout.strip().splitlines())
    assert set(lines) == {"robot", "planner", "controller", "scenario"}
    for name, msg in lines.items():
        assert "is a FIFO" in msg and str(fifo) in msg and f"at most {MAX_CONFIG_BYTES} bytes" in msg, (name, msg)
        assert "\n" not in msg


@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_folders_and_devices_are_refused(tmp_path, loader):
    folder = tmp_path / "robot.yaml"
    folder.mkdir()
    with pytest.raises(pkm_sim.ConfigError, match="is a folder; valid: a regular file of at most 1048576 bytes"):
        LOADERS[loader](folder)
    with pytest.raises(pkm_sim.ConfigError, match="'/dev/zero' is a character device"):
        LOADERS[loader]("/dev/zero")


@pytest.mark.parametrize("loader", sorted(LOADERS))
def test_a_file_above_the_limit_is_refused_one_at_the_limit_is_read(tmp_path, loader):
    text = _robot_text() if loader == "robot" else (ROOT / "config" / f"{loader}.yaml").read_text()
    pad = MAX_CONFIG_BYTES - len(text.encode())
    f = tmp_path / "big.yaml"
    f.write_text(text + "#" * (pad - 1) + "\n")  # a comment: the file is as valid as before
    assert f.stat().st_size == MAX_CONFIG_BYTES
    LOADERS[loader](f)
    f.write_text(text + "#" * pad + "\n")
    with pytest.raises(pkm_sim.ConfigError) as exc:
        LOADERS[loader](f)
    assert str(exc.value) == (f"{'robot description' if loader == 'robot' else loader + ' parameter file'} "
                              f"{str(f)!r} has {MAX_CONFIG_BYTES + 1} bytes; valid: a regular file of at most "
                              f"{MAX_CONFIG_BYTES} bytes (1 MiB)")


def test_a_large_scenario_is_refused(tmp_path):
    f = tmp_path / "huge.yaml"
    f.write_bytes(b"#" * (MAX_CONFIG_BYTES + 10))
    with pytest.raises(pkm_sim.ConfigError, match=f"has {MAX_CONFIG_BYTES + 10} bytes"):
        scenario_path(f)


@pytest.mark.parametrize("loader", sorted(LOADERS))
@pytest.mark.parametrize("text", [
    f"password: {SECRET}\n  bad: [\n",             # a syntax error: PyYAML prints the line
    f"user: root\npassword: [{SECRET}\n",           # an unclosed flow sequence
    f"key: *{SECRET}\n",                            # an undefined alias: PyYAML names it
    f"key: !{SECRET} 1\n",                          # an unknown tag
    f"\t{SECRET}: 1\n",                             # a tab
    f"- {SECRET}\n",                                # not a mapping
    "\xff\xfe" + SECRET,                            # not UTF-8
])
def test_errors_do_not_quote_the_file(tmp_path, loader, text):
    f = tmp_path / "secrets.yaml"
    f.write_bytes(text.encode("latin-1") if text.startswith("\xff") else text.encode())
    with pytest.raises(ValueError) as exc:  # ConfigError is a ValueError
        LOADERS[loader](f)
    msg = str(exc.value)
    assert SECRET not in msg and "S3CRET" not in msg, msg
    assert "\n" not in msg and str(f) in msg, msg


def test_a_mapping_that_is_no_robot_description_is_not_listed(tmp_path):
    f = tmp_path / "credentials.yaml"
    f.write_text(f"user: root\npassword: {SECRET}\n")
    with pytest.raises(pkm_sim.ConfigError) as exc:
        pkm_sim.load_robot(f)
    assert str(exc.value) == (f"{f}: not a robot description: none of the sections "
                              "['geometry', 'inertia', 'chains', 'actuators']")


def test_yaml_errors_give_the_position(tmp_path):
    f = tmp_path / "r.yaml"
    f.write_text(f"password: {SECRET}\n  bad: [\n")
    with pytest.raises(pkm_sim.ConfigError) as exc:
        pkm_sim.load_robot(f)
    assert str(exc.value) == (f"robot description {str(f)!r}: not valid YAML: mapping values are not allowed "
                              "here at line 2, column 6")


def test_a_value_being_checked_is_named_but_cut_short(tmp_path):
    data = yaml.safe_load(_robot_text())
    data["geometry"]["h"] = "x" * 500
    f = tmp_path / "r.yaml"
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(pkm_sim.ConfigError) as exc:
        pkm_sim.load_robot(f)
    msg = str(exc.value)
    assert "key 'geometry.h' has value 'xxxx" in msg and "x" * 100 not in msg and "valid: a finite number" in msg


def test_read_config_text_reads_a_regular_file(tmp_path):
    f = tmp_path / "a.yaml"
    f.write_text("a: 1\n")
    assert read_config_text(f) == "a: 1\n"
    with pytest.raises(pkm_sim.ConfigError, match="does not exist"):
        read_config_text(tmp_path / "nothing.yaml", "robot description")
