"""The set-up gives a real ROS 2: rclpy over Fast DDS, pkm_msgs built by rosidl, a colcon workspace build."""
import os
import subprocess
import sys
import sysconfig
from pathlib import Path


ROOT = Path(__file__).resolve().parents[2]


def test_rclpy_is_real_and_uses_fast_dds():
    import rclpy
    from rclpy.utilities import get_rmw_implementation_identifier

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("install_probe", context=ctx)
        assert node.get_name() == "install_probe"
        node.destroy_node()
        assert get_rmw_implementation_identifier() == "rmw_fastrtps_cpp"
    finally:
        rclpy.shutdown(context=ctx)


def test_pkm_msgs_is_built_by_rosidl():
    import pkm_msgs.msg
    import pkm_msgs.srv

    from rclpy.serialization import deserialize_message, serialize_message
    from rclpy.type_support import check_for_type_support

    msgs = [getattr(pkm_msgs.msg, n) for n in dir(pkm_msgs.msg) if n[0].isupper()]
    srvs = [getattr(pkm_msgs.srv, n) for n in dir(pkm_msgs.srv) if n[0].isupper() and "_" not in n]
    assert {m.__name__ for m in msgs} == {p.stem for p in (ROOT / "msgs" / "msg").glob("*.msg")}
    assert {s.__name__ for s in srvs} == {p.stem for p in (ROOT / "msgs" / "srv").glob("*.srv")}
    # the generated C type support loads (a capsule from the compiled extension) and the
    # middleware serializes through it: a pure-Python imitation has neither
    for cls in [*msgs, *(t for s in srvs for t in (s.Request, s.Response, s.Event))]:
        check_for_type_support(cls)
        assert type(cls._TYPE_SUPPORT).__name__ == "PyCapsule", cls
        msg = cls()
        assert deserialize_message(serialize_message(msg), cls) == msg, cls
    assert sys.modules["pkm_msgs.pkm_msgs_s__rosidl_typesupport_c"].__file__.endswith(".so")
    # the bytes are plain CDR (truth: the CDR encoding, not rclpy): encapsulation little endian,
    # then the uint64 steps, the bool wait_until_done, and padding to a multiple of 4 bytes
    req = pkm_msgs.srv.StepSimulation.Request(steps=5, wait_until_done=True)
    assert serialize_message(req) == b"\x00\x01\x00\x00" + (5).to_bytes(8, "little") + b"\x01" + bytes(3)
    sp = pkm_msgs.msg.ActuatorSetpoints(status=1, name=["theta_1"], position=[0.25])
    assert deserialize_message(serialize_message(sp), pkm_msgs.msg.ActuatorSetpoints) == sp


def test_package_manifests_are_valid():
    from catkin_pkg.package import parse_package

    pkg = parse_package(ROOT / "package.xml")
    assert pkg.name == "redundant_pkm" and pkg.package_format == 3
    assert pkg.get_build_type() == "ament_python"
    deps = {d.name for d in pkg.exec_depends}
    assert {"rclpy", "pkm_msgs", "sensor_msgs", "geometry_msgs", "rosgraph_msgs", "visualization_msgs"} <= deps
    msgs = parse_package(ROOT / "msgs" / "package.xml")
    assert msgs.name == "pkm_msgs" and msgs.get_build_type() == "ament_cmake"
    assert "rosidl_interface_packages" in {g.name for g in msgs.member_of_groups}


def test_no_python_3_11_means_a_clear_stop_before_anything_is_installed(tmp_path):
    # an interpreter of the wrong version, and nothing else to fall back on
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "python3").write_text("#!/bin/sh\necho 'Python 3.12.0'; exit 1\n")
    (fake / "python3").chmod(0o755)
    env = dict(os.environ, PKM_VENV=str(tmp_path / "venv"), PKM_PYTHON=str(fake / "python3"),
               PKM_PYTHON_ONLY="1", HOME=str(tmp_path))
    r = subprocess.run(["bash", str(ROOT / "scripts" / "setup_venv.sh"), "deps"], env=env,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0
    assert "CPython 3.11" in r.stderr and "Nothing was installed" in r.stderr
    assert not (tmp_path / "venv").exists()


def test_colcon_builds_both_packages(tmp_path):
    """A normal ROS 2 workspace build: `colcon build --paths . msgs` (scripts/colcon_build.sh)."""
    r = subprocess.run(["bash", str(ROOT / "scripts" / "colcon_build.sh"), str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    inst = tmp_path / "install"
    for exe in ("simulator", "planner", "controller"):  # what `ros2 run redundant_pkm <exe>` runs
        assert (inst / "redundant_pkm" / "lib" / "redundant_pkm" / exe).is_file()
    share = inst / "redundant_pkm" / "share" / "redundant_pkm"
    assert (share / "package.xml").is_file() and (share / "config" / "robots" / "3prrr.yaml").is_file()
    assert (share / "config" / "rviz" / "pkm.rviz").is_file() and (share / "config" / "foxglove" / "pkm.json").is_file()
    assert (inst / "share" / "ament_index" / "resource_index" / "packages" / "pkm_msgs").exists() or (
        inst / "pkm_msgs" / "share" / "ament_index" / "resource_index" / "packages" / "pkm_msgs").exists()
    # the installed copies import and find their data through the ament index
    # -S: no .pth processing, so the venv's editable finder cannot shadow the installed copies
    site = [str(p) for p in inst.glob("*/lib/python3.11/site-packages")]
    site.append(sysconfig.get_paths()["purelib"])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(site),
               AMENT_PREFIX_PATH=os.pathsep.join([str(inst / "redundant_pkm"), str(inst / "pkm_msgs"), sys.prefix]))
    code = ("import pkm_msgs.msg, pkm_sim, pkm_sim.robot as r; print(pkm_sim.__file__); print(r.robots_dir()); "
            "print(pkm_sim.load_robot('3prrr').name)")
    out = subprocess.run([sys.executable, "-S", "-c", code], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.split()
    assert str(inst) in lines[0] and str(share) in lines[1] and lines[2] == "3prrr"


def test_console_scripts_are_on_the_venv_path():
    bindir = Path(sys.prefix) / "bin"
    for exe in ("pkm", "pkm-simulator", "pkm-planner", "pkm-controller"):
        assert (bindir / exe).is_file(), f"{exe} missing from {bindir}"
