"""package.xml says what the code needs: the imports of the installed modules against the
declared dependencies (rosdep keys), so the next undeclared import fails the suite.

Read from the source with ``ast`` (every ``import`` and ``from ... import``, also those inside
functions), plus the ROS type names the code imports by string (``"pkg/msg/Type"``, as
:func:`pkm_tools.bag.import_type` does).  Each top-level module maps to its rosdep key by
the explicit table :data:`KEYS`; the standard library (``sys.stdlib_module_names``) and the
project's own packages need none; the modules without a rosdep key that only the design studies
import are setup.py's pip extra (:data:`PIP_EXTRAS`).  Every declared key is one of rosdistro's
names (tests/data/rosdep_keys.yaml, with its source and date): a key rosdep does not know stops
``rosdep install`` for every other dependency too.
"""
from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import yaml
from catkin_pkg.package import parse_package

ROOT = Path(__file__).resolve().parents[2]
#: The installed Python packages (setup.py) and the launch file: their imports are exec_depends.
INSTALLED = ("pkm_sim", "pkm_planner", "pkm_control", "pkm_ros", "pkm_tools")
#: Modules of the project itself (the installed packages and the tests' helpers).
OWN = set(INSTALLED) | {p.stem for p in (ROOT / "tests").glob("*.py")}  # the project and the suite's own helpers

#: top-level module -> rosdep key (each one of rosdistro's, tests/data/rosdep_keys.yaml); "-pip"
#: keys (and mcap-ros2-support) are installed by rosdep with pip. A ROS package's module is its name.
KEYS: dict[str, str] = {
    # Python packages
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "numba": "python3-numba",
    "matplotlib": "python3-matplotlib",
    "PIL": "python3-pil",
    "rosbags": "python3-rosbags-pip",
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

#: top-level module -> (pip extra of setup.py's EXTRAS, the requirement there that installs it): what
#: has no rosdep key and only some tools import (the design studies of ``pkm sweep``).
PIP_EXTRAS: dict[str, tuple[str, str]] = {
    "dask": ("studies", "dask[distributed]"),
    "distributed": ("studies", "dask[distributed]"),
    "pyarrow": ("studies", "pyarrow"),
}
#: rosdistro's names (tests/data/rosdep_keys.yaml): rosdep keys, ROS packages, and names that are no key.
ROSDISTRO = yaml.safe_load((ROOT / "tests" / "data" / "rosdep_keys.yaml").read_text())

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
            if mod in OWN or mod in sys.stdlib_module_names or mod in PIP_EXTRAS:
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
    assert "diagnostic_msgs" in imports_of(ROOT / "pkm_control" / "ros" / "node.py")  # inside a method
    assert "rosbags" in imports_of(ROOT / "pkm_tools" / "bag" / "recorder.py")  # inside functions
    assert "diagnostic_msgs" in imports_of(ROOT / "pkm_ros" / "diagnostics.py")  # inside a function
    assert "rosgraph_msgs" in imports_of(ROOT / "pkm_ros" / "wait_set_node.py")
    assert {"launch", "launch_ros"} <= imports_of(ROOT / "launch" / "pkm.launch.py")
    assert "ament_index_python" in imports_of(ROOT / "pkm_sim" / "robot.py")  # inside a function


def test_every_imported_module_has_a_rosdep_key_in_the_table():
    unknown = {k[1:]: files for kind in ("installed", "tests") for k, files in needed(kind).items()
               if k.startswith("?")}
    assert not unknown, "modules without a rosdep key in tests/repo/test_package_xml.py KEYS: " + "; ".join(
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
    unused = sorted(d.name for d in pkg.exec_depends if d.name not in used)
    assert not unused, f"package.xml declares <exec_depend> that no module imports: {unused}"


def _declared(path: Path) -> set[str]:
    pkg = _manifest(path)
    return {d.name for kind in ("build_depends", "buildtool_depends", "build_export_depends", "exec_depends",
                                "test_depends", "doc_depends") for d in getattr(pkg, kind)}


def test_every_declared_key_is_one_rosdep_resolves():
    """rosdep stops at a key it cannot locate, for every dependency: each name the two package.xml
    files declare is a rosdep key or a ROS package of rosdistro (tests/data/rosdep_keys.yaml), or a
    package of this repository (built from source: ``--ignore-src``)."""
    own = {_manifest(ROOT / "package.xml").name, _manifest(ROOT / "msgs" / "package.xml").name}
    known = set(ROSDISTRO["rosdep_keys"]) | set(ROSDISTRO["ros_packages"])
    assert not known & set(ROSDISTRO["not_keys"])
    for path in (ROOT / "package.xml", ROOT / "msgs" / "package.xml"):
        unknown = sorted(_declared(path) - known - own)
        assert not unknown, (f"{path.relative_to(ROOT)} declares {unknown}: not in rosdistro's rosdep files or "
                             "distributions (tests/data/rosdep_keys.yaml); a Python package without a key belongs "
                             "in a pip extra of setup.py")


def _setup_extras() -> dict[str, list[str]]:
    """setup.py's EXTRAS (the ``extras_require`` of the package), read without running setup.py."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "EXTRAS" for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no EXTRAS")


def test_the_modules_without_a_rosdep_key_are_a_pip_extra():
    """dask, distributed and pyarrow (the design studies) have no rosdep key: they are setup.py's
    ``studies`` extra, every one of them that the installed modules import, and only they are."""
    extras = _setup_extras()
    imported: dict[str, list[str]] = {}
    for path in _sources("installed"):
        for mod in imports_of(path) & set(PIP_EXTRAS):
            imported.setdefault(mod, []).append(str(path.relative_to(ROOT)))
    assert set(imported) == set(PIP_EXTRAS), imported  # the table names what is imported, no more
    for mod, (extra, requirement) in PIP_EXTRAS.items():
        assert requirement in extras.get(extra, []), f"{mod} (imported by {imported[mod]}): setup.py EXTRAS[{extra!r}]"
    from pkm_tools.sweep.cli import STUDY_MODULES

    assert set(STUDY_MODULES) == set(PIP_EXTRAS)  # what pkm sweep names when one is missing
    declared = _declared(ROOT / "package.xml")
    assert not declared & set(ROSDISTRO["not_keys"]), declared & set(ROSDISTRO["not_keys"])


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
