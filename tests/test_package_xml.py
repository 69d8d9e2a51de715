"""package.xml says what the code needs: the imports of the installed modules against the
declared dependencies (rosdep keys), so the next undeclared import fails the suite.

Read from the source with ``ast`` (every ``import`` and ``from ... import``, also those inside
functions), plus the ROS type names the code imports by string (``"pkg/msg/Type"``, as
:func:`pkm_tools.bag.import_type` does).  Each top-level module maps to its rosdep key by
the explicit table :data:`KEYS`; the standard library (``sys.stdlib_module_names``) and the
project's own packages need none.
"""
from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[1]
#: The installed Python packages (setup.py) and the launch file: their imports are exec_depends.
INSTALLED = ("pkm_sim", "pkm_planner", "pkm_control", "pkm_ros", "pkm_tools")
#: Modules of the project itself (the installed packages and the tests' helpers).
OWN = set(INSTALLED) | {p.stem for p in (ROOT / "tests").glob("*.py")}  # the project and the suite's own helpers

#: top-level module -> rosdep key. Keys as in rosdistro's rosdep/python.yaml; "-pip" keys (and
#: mcap-ros2-support) are installed by rosdep with pip. A ROS package's module is its name.
KEYS: dict[str, str] = {
    # Python packages
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "numba": "python3-numba",
    "matplotlib": "python3-matplotlib",
    "PIL": "python3-pil",
    "rosbags": "python3-rosbags-pip",
    "dask": "python3-dask",
    "distributed": "python3-distributed",
    "pyarrow": "python3-pyarrow",
    "psutil": "python3-psutil",
    "pytest": "python3-pytest",
    "catkin_pkg": "python3-catkin-pkg",
    "mcap": "mcap-ros2-support",  # the pip package mcap-ros2-support requires mcap
    "mcap_ros2": "mcap-ros2-support",
    # ROS 2 packages
    **{name: name for name in (
        "rclpy", "launch", "launch_ros", "ament_index_python", "pkm_msgs", "builtin_interfaces",
        "rcl_interfaces", "rosgraph_msgs", "std_msgs", "std_srvs", "sensor_msgs", "geometry_msgs",
        "visualization_msgs", "diagnostic_msgs", "tf2_msgs", "trajectory_msgs",
    )},
}

#: exec_depends that no module needs to import, each with the reason.
NOT_IMPORTED: dict[str, str] = {
    # the /tf publisher (tf2_msgs/TFMessage, issue 10 section 4) is written on another branch;
    # declared here so that package.xml and that code land together
    "tf2_msgs": "/tf publishing",
}

_TYPE_NAME = re.compile(r"^([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z][A-Za-z0-9]*$")


def _sources(kind: str) -> list[Path]:
    if kind == "installed":
        files = [p for pkg in INSTALLED for p in sorted((ROOT / pkg).rglob("*.py"))]
        return files + sorted((ROOT / "launch").glob("*.py"))
    return sorted((ROOT / "tests").rglob("*.py"))


def imports_of(path: Path) -> set[str]:
    """Top-level modules ``path`` imports (absolute imports anywhere in the file, and ROS
    packages named in type-name strings such as ``"sensor_msgs/msg/JointState"``)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = _TYPE_NAME.match(node.value)
            if m:
                found.add(m.group(1))
    return found


def needed(kind: str) -> dict[str, list[str]]:
    """rosdep key -> the files (relative to the repository) whose imports need it; a module
    missing from :data:`KEYS` comes back under ``"?<module>"``."""
    keys: dict[str, list[str]] = {}
    for path in _sources(kind):
        for mod in sorted(imports_of(path)):
            if mod in OWN or mod in sys.stdlib_module_names:
                continue
            key = KEYS.get(mod, f"?{mod}")
            keys.setdefault(key, []).append(str(path.relative_to(ROOT)))
    return keys


def _manifest(path: Path):
    pkg = parse_package(path)
    pkg.evaluate_conditions({})
    return pkg


def test_the_scan_sees_function_level_imports_and_type_names():
    """The walk is not only over module-level imports (the scan itself checked on known files)."""
    assert "diagnostic_msgs" in imports_of(ROOT / "pkm_control" / "controller_node.py")  # inside a method
    assert "rosbags" in imports_of(ROOT / "pkm_tools" / "bag.py")  # inside functions
    assert {"rosgraph_msgs", "diagnostic_msgs", "pkm_msgs"} <= imports_of(ROOT / "pkm_ros" / "common.py")
    assert {"launch", "launch_ros"} <= imports_of(ROOT / "launch" / "pkm.launch.py")
    assert "ament_index_python" in imports_of(ROOT / "pkm_sim" / "robot.py")  # inside a function


def test_every_imported_module_has_a_rosdep_key_in_the_table():
    unknown = {k[1:]: files for kind in ("installed", "tests") for k, files in needed(kind).items()
               if k.startswith("?")}
    assert not unknown, "modules without a rosdep key in tests/test_package_xml.py KEYS: " + "; ".join(
        f"{m} (imported by {', '.join(sorted(set(f)))})" for m, f in sorted(unknown.items()))


def test_every_import_of_the_installed_modules_is_an_exec_depend():
    pkg = _manifest(ROOT / "package.xml")
    declared = {d.name for d in pkg.exec_depends if d.evaluated_condition is not False}
    missing = {k: f for k, f in needed("installed").items() if not k.startswith("?") and k not in declared}
    assert not missing, "package.xml lacks <exec_depend> for: " + "; ".join(
        f"{k} (imported by {', '.join(sorted(set(f)))})" for k, f in sorted(missing.items()))


def test_every_exec_depend_is_imported():
    pkg = _manifest(ROOT / "package.xml")
    used = set(needed("installed"))
    unused = sorted(d.name for d in pkg.exec_depends if d.name not in used and d.name not in NOT_IMPORTED)
    assert not unused, f"package.xml declares <exec_depend> that no module imports: {unused}"


def test_every_import_of_the_tests_is_a_test_or_exec_depend():
    pkg = _manifest(ROOT / "package.xml")
    declared = {d.name for d in pkg.exec_depends} | {d.name for d in pkg.test_depends}
    missing = {k: f for k, f in needed("tests").items() if not k.startswith("?") and k not in declared}
    assert not missing, "package.xml lacks <test_depend> for: " + "; ".join(
        f"{k} (imported by {', '.join(sorted(set(f)))})" for k, f in sorted(missing.items()))
    # what only the tests need is not an exec_depend of the installed package
    only_tests = {"python3-pytest", "python3-catkin-pkg", "mcap-ros2-support"}
    assert not only_tests & {d.name for d in pkg.exec_depends}


def _interface_packages(msgs: Path) -> dict[str, list[str]]:
    """Package -> the .msg/.srv/.action files whose fields use one of its types (``pkg/Type``); an
    action uses action_msgs and unique_identifier_msgs too (the goal id and status types rosidl
    generates for every action)."""
    used: dict[str, list[str]] = {}
    for f in sorted(msgs.glob("action/*.action")):
        for pkg in ("action_msgs", "unique_identifier_msgs"):
            used.setdefault(pkg, []).append(f.name)
    for f in sorted(msgs.glob("msg/*.msg")) + sorted(msgs.glob("srv/*.srv")) + sorted(msgs.glob("action/*.action")):
        for line in f.read_text().splitlines():
            line = line.split("#", 1)[0].strip()
            if not line or line == "---":
                continue
            ftype = line.split()[0].split("[", 1)[0]
            if "/" in ftype:
                used.setdefault(ftype.split("/", 1)[0], []).append(f.name)
    return used


def test_pkm_msgs_depends_on_exactly_the_packages_its_fields_use():
    msgs = _manifest(ROOT / "msgs" / "package.xml")
    used = _interface_packages(ROOT / "msgs")
    assert {"builtin_interfaces", "std_msgs", "geometry_msgs"} <= set(used)  # the parse sees the fields
    build = {d.name for d in msgs.build_depends}
    execd = {d.name for d in msgs.exec_depends}
    missing = sorted(p for p in used if p not in build or p not in execd)
    assert not missing, f"msgs/package.xml lacks <depend> (build and exec) for {missing}: " + "; ".join(
        f"{p} in {sorted(set(used[p]))}" for p in missing)
    generators = {"rosidl_default_generators", "rosidl_default_runtime", "ament_cmake"}
    unused = sorted((build | execd) - set(used) - generators)
    assert not unused, f"msgs/package.xml declares dependencies no field uses: {unused}"
    assert "rosidl_default_generators" in {d.name for d in msgs.buildtool_depends}
    assert "rosidl_default_runtime" in execd
