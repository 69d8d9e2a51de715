"""The layers of docs/architecture.md hold: the import contracts of ``.importlinter`` (run by
import-linter's ``lint-imports``) and no import cycle, imports inside functions included.

    pkm_sim core  <-  pkm_planner, pkm_control cores  <-  pkm_ros  <-  */ros (the nodes)  <-  pkm_tools

Both checks are also shown to fail: on a copy of the packages with one offending import
added, ``lint-imports`` names the broken contract and the cycle search finds the cycle.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("pkm_sim", "pkm_planner", "pkm_control", "pkm_ros", "pkm_tools")
#: The subpackages that hold the nodes, one per core package: the only ones of the cores that import ROS.
ROS_PACKAGES = ("pkm_sim.ros", "pkm_planner.ros", "pkm_control.ros")


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """``lint-imports`` (the venv's, beside this interpreter) on the tree at ``root``."""
    exe = Path(sys.executable).with_name("lint-imports")
    cmd = [str(exe)] if exe.is_file() else [shutil.which("lint-imports") or "lint-imports"]
    env = {**os.environ, "PYTHONPATH": str(root)}  # the packages of this tree, not an installed copy
    return subprocess.run(cmd + ["--config", str(root / ".importlinter"), "--no-cache"], cwd=root, env=env,
                          capture_output=True, text=True, timeout=300)


#: Run in a child interpreter so that the packages of ``root`` are analysed, not the ones this
#: process has imported: ``{importer: {imported: [line, ...]}}`` as JSON on stdout.
_GRAPH_SCRIPT = """
import json, sys
import grimp
g = grimp.build_graph(*sys.argv[1:], cache_dir=None)
print(json.dumps({m: {t: sorted({d["line_number"] for d in g.get_import_details(importer=m, imported=t)})
                      for t in g.find_modules_directly_imported_by(m)} for m in g.modules}))
"""


def import_graph(root: Path = ROOT) -> dict[str, dict[str, list[int]]]:
    """The import graph of the five packages at ``root``, built by grimp (import-linter's
    engine: every import statement, also inside functions and under ``if``), with the line
    numbers of each import."""
    env = {**os.environ, "PYTHONPATH": str(root)}
    res = subprocess.run([sys.executable, "-c", _GRAPH_SCRIPT, *PACKAGES], cwd=root, env=env,
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    graph = json.loads(res.stdout)
    assert all(m.split(".")[0] in PACKAGES for m in graph)
    return graph


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges.get(w, ())))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return found


def module_edges(graph: dict[str, dict[str, list[int]]]) -> dict[str, set[str]]:
    return {m: set(targets) for m, targets in graph.items()}


def package_edges(graph: dict[str, dict[str, list[int]]]) -> dict[str, set[str]]:
    """Imports between the layers of packages: the top-level packages, with the ``ros``
    subpackages as a layer of their own (``nodes``: they sit in their core's package but above
    pkm_ros, which itself uses pkm_sim)."""
    def layer(m: str) -> str:
        return "nodes" if m.split(".")[1:2] == ["ros"] else m.split(".")[0]

    out: dict[str, set[str]] = {p: set() for p in (*PACKAGES, "nodes")}
    for m, targets in module_edges(graph).items():
        out[layer(m)] |= {layer(t) for t in targets} - {layer(m)}
    return out


def _describe(graph: dict[str, dict[str, list[int]]], comp: list[str]) -> str:
    return "\n".join(f"  {a} -> {b} (line {', '.join(map(str, graph[a][b]))})"
                     for a in comp for b in comp if b in graph[a])


def test_the_import_contracts_hold():
    res = lint_imports(ROOT)
    assert res.returncode == 0, f"lint-imports: a contract of .importlinter is broken:\n{res.stdout}\n{res.stderr}"
    assert "6 kept, 0 broken" in res.stdout, res.stdout


def test_no_import_cycle_between_modules_or_packages():
    graph = import_graph()
    assert {"pkm_sim.kinematics", "pkm_tools.cli", "pkm_ros.wait_set_loop", *ROS_PACKAGES} <= set(graph)
    assert graph["pkm_tools.cli.ros_session"]["pkm_ros.names"]  # imported inside functions only: they count
    found = cycles(module_edges(graph))
    assert not found, "import cycles (imports inside functions count):\n" + "\n".join(
        _describe(graph, c) for c in found)
    assert not cycles(package_edges(graph)), package_edges(graph)


def test_only_the_tools_import_the_node_modules():
    """The ros subpackages sit at the top of their core's package: no core, and not pkm_ros,
    imports one (a core module importing its node would pull rclpy into the core)."""
    graph = import_graph()
    for pkg in ROS_PACKAGES:
        inside = {m for m in graph if m == pkg or m.startswith(pkg + ".")}
        importers = {m for m, targets in graph.items() if inside & set(targets)} - inside
        assert inside and all(m.startswith("pkm_tools.") for m in importers), (pkg, sorted(importers))


def _copy_tree(tmp: Path) -> Path:
    for p in PACKAGES:
        shutil.copytree(ROOT / p, tmp / p, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / ".importlinter", tmp / ".importlinter")
    return tmp


def test_the_checks_fail_on_an_offending_import(tmp_path):
    """Function-level imports in the model of rclpy, of pkm_ros and of the planner break four
    contracts (ROS-free cores, the ros layer, pkm_sim at the bottom, and the planner's independence
    of the controller, which now reaches it through pkm_sim) and make a cycle
    (pkm_planner.trajectory imports nothing of pkm_sim, so the cycle goes through setpoints)."""
    tree = _copy_tree(tmp_path)
    kin = tree / "pkm_sim" / "kinematics" / "ik.py"
    kin.write_text(kin.read_text() + "\n\ndef _probe():\n    import rclpy  # noqa: F401\n"
                   "    from pkm_ros import stamps  # noqa: F401\n"
                   "    from pkm_planner import setpoints  # noqa: F401\n")
    res = lint_imports(tree)
    assert res.returncode != 0
    assert "2 kept, 4 broken" in res.stdout, res.stdout
    assert "pkm_sim.kinematics.ik -> rclpy" in res.stdout and "pkm_sim.kinematics.ik -> pkm_ros.stamps" in res.stdout, res.stdout
    graph = import_graph(tree)
    found = cycles(module_edges(graph))
    assert any({"pkm_sim.kinematics.ik", "pkm_planner.setpoints"} <= set(c) for c in found), found
    assert any({"pkm_planner", "pkm_sim"} <= set(c) for c in cycles(package_edges(graph)))


def test_the_cycle_search_on_a_known_graph():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": {"e"}, "e": {"d"}, "f": {"a"}, "g": set()}
    assert sorted(cycles(edges)) == [["a", "b", "c"], ["d", "e"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
