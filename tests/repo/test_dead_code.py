"""No dead code: vulture (the version ``requirements.txt`` pins) finds no unused function, class,
method, attribute or variable in the packages, tools and tests, and every name a module exports
in ``__all__`` is used somewhere beside its own definition.

Names that only look unused (called by a framework, or kept for the caller) are listed in
:data:`USED_ELSEWHERE` with the reason.  Both checks are also shown to bite.
"""
from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
#: What vulture reads: everything that may hold or use a name of the project.
SOURCES = ("pkm_sim", "pkm_ros", "pkm_planner", "pkm_control", "pkm_tools", "bench", "scripts", "launch", "tests",
           "setup.py")
PACKAGES = ("pkm_sim", "pkm_ros", "pkm_planner", "pkm_control", "pkm_tools")

#: Names vulture cannot see used, and who uses them.
USED_ELSEWHERE = {
    "generate_launch_description": "ros2 launch calls it (launch/pkm.launch.py)",
    "integer_range": "a field of rcl_interfaces/ParameterDescriptor, read by rclpy",
    "floating_point_range": "a field of rcl_interfaces/ParameterDescriptor, read by rclpy",
    "can_execute": "rclpy's CallbackGroup interface, called by the executor",
    "beginning_execution": "rclpy's CallbackGroup interface",
    "ending_execution": "rclpy's CallbackGroup interface",
    "entity": "the argument of rclpy's CallbackGroup methods",
    "governor_steps": "GradientFlow's documented diagnostic counter, for the caller",
    "final_qd": "a field of closed_loop.BatchResult, for the caller",
    "_watchdog": "the simulator node keeps its timer alive by holding it",
    "_realtime_timer": "the simulator node keeps its timer alive by holding it",
    "sim_services": "the simulator node holds its services (their callbacks are its methods)",
    "_negative_number_matcher": "argparse reads it to tell negative numbers from options",
    "_ros_session_isolation": "an autouse pytest fixture",
    "pytest_configure": "a pytest hook (tests/conftest.py: the markers)",
    "pytest_collection_modifyitems": "a pytest hook (tests/conftest.py: the markers by folder)",
    "Offset": "a test strategy registered by its decorator",
}


def vulture(*paths: str, ignore: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "vulture", *paths, "--min-confidence", "60"]
    if ignore:
        cmd += ["--ignore-names", ",".join(ignore)]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_vulture_is_the_pinned_version():
    pins = {f: re.findall(r"^vulture==(\S+)", (ROOT / f).read_text(), flags=re.MULTILINE)
            for f in ("requirements.in", "requirements.txt")}
    assert all(len(v) == 1 for v in pins.values()) and pins["requirements.in"] == pins["requirements.txt"], pins
    res = subprocess.run([sys.executable, "-m", "vulture", "--version"], capture_output=True, text=True, timeout=60)
    assert res.stdout.split() == ["vulture", pins["requirements.txt"][0]], res.stdout + res.stderr


def test_vulture_finds_no_dead_code():
    res = vulture(*SOURCES, ignore=tuple(USED_ELSEWHERE))
    assert res.returncode == 0 and not res.stdout.strip(), (
        f"vulture found unused code (remove it, or add the name to USED_ELSEWHERE with who uses it):\n"
        f"{res.stdout}{res.stderr}")


def test_vulture_finds_what_it_is_for(tmp_path: Path):
    bad = tmp_path / "bad.py"
    bad.write_text("def used():\n    return 1\n\n\ndef never_called():\n    x = used()\n    return 2\n\n\nused()\n")
    res = vulture(str(bad))
    assert res.returncode == 3, res.stdout + res.stderr
    assert "unused function 'never_called'" in res.stdout and "'used'" not in res.stdout, res.stdout


def _top_level_names(tree: ast.Module) -> set[str]:
    out: set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            if not node.decorator_list:  # a decorated one may be registered by it (register_strategy)
                out.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for t in node.targets if isinstance(node, ast.Assign) else [node.target]:
                out |= {n.id for n in ast.walk(t) if isinstance(n, ast.Name)}
    return out


def _exports(tree: ast.Module) -> list[str]:
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return [e.value for e in node.value.elts if isinstance(e, ast.Constant)]  # type: ignore[attr-defined]
    return []


def unused_exports(root: Path) -> list[str]:
    """``module: name`` for each name of a module's ``__all__``, defined there, that no other file
    below ``root`` mentions and the module itself mentions only in its definition and ``__all__``."""
    files = [p for d in SOURCES if (root / d).is_dir() for p in (root / d).rglob("*.py")] + list(root.glob("*.py"))
    texts = {p: p.read_text(encoding="utf-8") for p in files}
    out = []
    for p, text in texts.items():
        rel = p.relative_to(root)
        if rel.parts[0] not in PACKAGES:
            continue
        tree = ast.parse(text)
        defined = _top_level_names(tree)
        for name in _exports(tree):
            if name not in defined:
                continue  # re-exported from another module (checked there), or registered by a decorator
            word = re.compile(rf"\b{re.escape(name)}\b")
            if len(word.findall(text)) > 2 or any(word.search(t) for q, t in texts.items() if q != p):
                continue
            out.append(f"{rel}: {name}")
    return sorted(out)


def test_every_export_is_used():
    assert unused_exports(ROOT) == []


def test_unused_exports_are_found(tmp_path: Path):
    pkg = tmp_path / "pkm_sim"
    pkg.mkdir()
    (pkg / "m.py").write_text('__all__ = ["used", "orphan"]\n\n\ndef used():\n    pass\n\n\ndef orphan():\n    pass\n')
    (tmp_path / "user.py").write_text("from pkm_sim.m import used\n\nused()\n")
    assert unused_exports(tmp_path) == [f"{Path('pkm_sim', 'm.py')}: orphan"]


def test_requirements_in_names_no_unused_pytest_plugin():
    """requirements.in lists what the project uses: no pytest plugin (the suite retries and repeats
    nothing; the pytest-* pins of requirements.txt are colcon-core's own dependencies, said there)."""
    names = [re.split(r"[\s=<>\[#]", ln.strip(), maxsplit=1)[0].lower()
             for ln in (ROOT / "requirements.in").read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    assert "pytest" in names
    assert [n for n in names if n.startswith("pytest-")] == [], names
    where = ["tests", "setup.cfg", "Makefile", "scripts", ":!tests/repo/test_dead_code.py"]
    uses = subprocess.run(["git", "grep", "-n", "-E", r"reruns|flaky|mark\.repeat|--count=", "--", *where],
                          cwd=ROOT, capture_output=True, text=True, timeout=60)
    # git grep: 1 = searched and found nothing; 0 = found; anything else = it could not search
    assert uses.returncode == 1 and uses.stdout == "", (uses.returncode, uses.stdout, uses.stderr)
