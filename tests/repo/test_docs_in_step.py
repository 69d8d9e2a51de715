"""What the docs say about the code, checked against the code: the ``pkm`` synopses (docs/ros.md and
the ``pkm`` docstring) name every option of the parser, every ``python -m MODULE`` the docs name
runs a module that exists, docs/install.md lists every stage of the set-up script, and the
constants the docs quote are those of the code.
"""
from __future__ import annotations

import argparse
import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "bench" / "README.md"]


def _synopsis(text: str) -> dict[str, str]:
    """Top-level verb -> its synopsis (the indented lines ``pkm VERB ...`` and their continuations)."""
    out: dict[str, str] = {}
    verb = None
    for line in text.splitlines():
        m = re.match(r"^ {4}pkm ([a-z]+)\b(.*)$", line)
        if m:
            verb = m.group(1)
            out[verb] = (out.get(verb, "") + " " + m.group(2).strip()).strip()
        elif verb is not None and re.match(r"^ {8,}\S", line):
            out[verb] += " " + line.strip()
        else:
            verb = None
    return out


def _options(parser: argparse.ArgumentParser) -> dict[str, set[tuple[str, ...]]]:
    """Top-level verb -> the options of it and its sub-verbs a user sees (not --help, --namespace),
    each as its spellings (``("-n", "--count")``: a synopsis names one of them)."""
    out: dict[str, set[tuple[str, ...]]] = {}

    def walk(p: argparse.ArgumentParser, into: set[tuple[str, ...]]) -> None:
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for child in a.choices.values():
                    walk(child, into)
            elif a.help != argparse.SUPPRESS and a.option_strings and "--help" not in a.option_strings \
                    and "--namespace" not in a.option_strings:
                into.add(tuple(a.option_strings))

    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            for verb, child in a.choices.items():
                walk(child, out.setdefault(verb, set()))
    return out


@pytest.mark.parametrize("where", ["docs/ros.md", "pkm_tools/cli.py"])
def test_the_synopses_name_every_option(where):
    from pkm_tools import cli

    text = (ROOT / where).read_text() if where.endswith(".md") else cli.__doc__
    synopsis = _synopsis(text)
    for verb, options in _options(cli.build_parser()).items():
        if verb in ("experiment", "sweep"):  # their own parsers, their own synopses
            continue
        assert verb in synopsis, f"{where}: no synopsis of pkm {verb}"
        words = set(re.findall(r"-{1,2}[\w-]+", synopsis[verb]))
        missing = sorted(o[-1] for o in options if not set(o) & words)
        assert not missing, f"{where}: the synopsis of pkm {verb} lacks {missing}"


def test_the_synopsis_check_sees_a_missing_option():
    assert _synopsis("    pkm launch [--until S]\n               [--record B]\ntext\n") == {"launch": "[--until S] [--record B]"}
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    s = sub.add_parser("launch")
    s.add_argument("--until")
    s.add_argument("--keep-running", action="store_true")
    s.add_argument("--hidden", help=argparse.SUPPRESS)
    assert _options(parser) == {"launch": {("--until",), ("--keep-running",)}}


def test_every_python_m_module_the_docs_name_exists():
    """A command a reader copies runs: every ``python -m MODULE`` of the docs names a module that
    exists (a moved or renamed module fails here)."""
    named = {(doc.relative_to(ROOT), m) for doc in DOCS
             for m in re.findall(r"python3? -m ([A-Za-z_][\w.]*)", doc.read_text())}
    assert named
    missing = sorted((str(d), m) for d, m in named if importlib.util.find_spec(m.split(" ")[0]) is None)
    assert not missing, f"modules the docs run that do not exist: {missing}"


def test_install_md_lists_every_stage_of_the_set_up():
    script = (ROOT / "scripts" / "setup_venv.sh").read_text()
    stages = re.findall(r"^stage_(\w+)\(\)", script, flags=re.MULTILINE)
    runnable = [w for ws in re.findall(r"^ {4}([\w|]+)\) stage_\w+ ;;", script, flags=re.MULTILINE)
                for w in ws.split("|") if w != "all"]
    doc = (ROOT / "docs" / "install.md").read_text()
    listed = re.findall(r"^\d+\. \*\*`(\w+)`", doc, flags=re.MULTILINE)
    assert listed == stages, (listed, stages)  # in the order they run
    alone = re.search(r"`scripts/setup_venv\.sh (\w+(?:\|\w+)+)`", doc).group(1).split("|")
    assert alone == runnable, (alone, runnable)


def test_the_constants_the_docs_quote_are_the_codes():
    from pkm_ros import live_nodes, realtime, wait_set_loop
    from pkm_tools.bag import REALTIME_RECORDER_NICE, Recorder

    ros = (ROOT / "docs" / "ros.md").read_text()
    quoted = {
        f"waits up to {live_nodes.DISCOVERY_WAIT_S:g} s (`DISCOVERY_WAIT_S`": True,
        f"within {live_nodes.ANSWER_TIMEOUT_S:g} s (`ANSWER_TIMEOUT_S`)": True,
        f"wakes once every {Recorder(None, {}).batch_s * 1e3:g} ms (`Recorder.batch_s`)": True,
        f"nice +{REALTIME_RECORDER_NICE}\n(`REALTIME_RECORDER_NICE`)": True,
        f"until {wait_set_loop._SLEEP_MARGIN_NS * 1e-6:g} ms before each period": True,
        f"GIL switch interval to {realtime.REALTIME_SWITCH_INTERVAL * 1e3:g} ms": True,
    }
    missing = [q for q in quoted if q not in ros]
    assert not missing, f"docs/ros.md does not say (any more) what the code does: {missing}"


def test_the_readme_says_keep_running_before_a_second_terminal():
    """A newcomer follows "Using it": ``pkm launch`` ends with the scenario (1.2 s of sim time), so
    the ``pkm topic`` commands for a second terminal come after a ``pkm launch --keep-running``."""
    text = (ROOT / "README.md").read_text()
    block = text[text.index("## Using it"):]
    block = block[block.index("```bash"):block.index("```", block.index("```bash") + 7)]
    lines = [ln.strip() for ln in block.splitlines()]
    first_topic = next(i for i, ln in enumerate(lines) if ln.startswith("pkm topic"))
    assert any(ln.startswith("pkm launch") and "--keep-running" in ln for ln in lines[:first_topic]), lines


def test_security_md_names_every_place_the_nodes_write():
    """docs/security.md's table of what the nodes read and write names each environment variable
    the code takes a cache folder from."""
    import inspect

    from pkm_planner import optimized
    from pkm_sim.compiled import cache

    text = (ROOT / "docs" / "security.md").read_text()
    code = inspect.getsource(optimized.default_cache_dir) + inspect.getsource(cache.default_cache_dir)
    for var in sorted(set(re.findall(r"\b(PKM_CACHE_DIR|XDG_CACHE_HOME|NUMBA_CACHE_DIR)\b", code)) | {"NUMBA_CACHE_DIR"}):
        assert f"${var}" in text, var
    for where in ("/dev/shm/fastdds_*", "~/.ros/log", "var/numba-cache", "cache/redundant_pkm"):
        assert where in text, where


def test_scaling_md_carries_what_its_bench_measured():
    """docs/scaling.md's figures are those bench/bench_sweep_scale.py wrote there: every section it
    writes is present, names the command that made it and holds figures (none typed in its place)."""
    src = (ROOT / "bench" / "bench_sweep_scale.py").read_text()
    names = re.search(r"sections = \{(.*?)\}", src, re.S).group(1)
    names = re.findall(r'"(\w+)":', names)
    assert names, "bench_sweep_scale.py names no section"
    doc = (ROOT / "docs" / "scaling.md").read_text()
    for n in names:
        m = re.search(rf"<!-- scale:{n}:start -->\n(.*?)<!-- scale:{n}:end -->", doc, re.S)
        assert m, f"docs/scaling.md: no section {n} (python bench/bench_sweep_scale.py --doc docs/scaling.md writes it)"
        body = m.group(1)
        assert body.startswith("*Generated by `python bench/bench_sweep_scale.py"), f"section {n} is not generated"
        assert re.search(r"\d", body.split("\n", 1)[1]), f"section {n} holds no figure"


def _block(text: str, name: str) -> str:
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    assert text.count(start) == 1 and text.count(end) == 1, f"block {name}: one start and one end marker"
    return text[text.index(start) + len(start):text.index(end)].strip("\n")


def test_the_readme_is_a_newcomers_page():
    """README.md holds the two commands, the first commands of "Using it" with the goal interface,
    the layout and one control period; the generated sections live in docs/ (README carries only
    their headline blocks)."""
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    for heading in ("## Two commands", "## Using it", "## Layout", "## One control period through the modules"):
        assert heading in text, heading
    assert "make test" in text and "make demo" in text
    for goal_word in ("pkm launch goals_3prrr", "pkm move", "`goal_pose`", "`pkm/move_to`"):
        assert goal_word in text, goal_word
    for generated in ("results", "sweep", "bench"):
        assert f"<!-- {generated}:start -->" not in text, f"README carries the generated section {generated}"


def _bench_side_by_side():
    spec = importlib.util.spec_from_file_location("side_by_side", ROOT / "bench" / "side_by_side.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("doc, block, target", [
    ("docs/results.md", "results", "make demo"),
    ("docs/studies.md", "sweep", "make study"),
    ("docs/performance.md", "bench", "make bench"),
])
def test_the_generated_docs_and_their_headlines_in_the_readme(doc, block, target):
    """Each generated section is in its page, written by the command the Makefile runs, and the
    README's headline block of it is what the same generator writes from the same figures (the
    summaries of results/, the tables of the page), so no headline figure is typed by hand."""
    import json

    page = (ROOT / doc).read_text()
    body = _block(page, block)
    assert re.search(r"\d", body), f"{doc}: no figure in its block"
    make = (ROOT / "Makefile").read_text()
    if block != "results":  # make demo writes docs/results.md and README.md by default
        assert f"--doc {doc} --headline README.md" in make, f"the Makefile's {target} does not write {doc}"
    headline = _block((ROOT / "README.md").read_text(), f"{block}-headline")
    assert f"]({doc})" in headline and target in headline
    if block == "results":
        from pkm_tools.experiment.results_doc import results_headline
        from pkm_tools.experiment.summary import load_summary

        expected = results_headline(load_summary(ROOT / "results" / "summary.json"), doc)
    elif block == "sweep":
        from pkm_tools.sweep.study_doc import studies_headline

        studies = [json.loads((ROOT / "results" / "studies" / s / "summary.json").read_text())
                   for s in ("random_moves", "model_errors")]
        expected = studies_headline(studies, doc)
    else:
        expected = _bench_side_by_side().headline(body, doc)
    assert headline == expected, f"README's {block} headline is not what its generator writes"


def test_the_results_default_targets():
    """`make demo` (the whole experiment into results/) writes docs/results.md and README.md's
    headline; a subset or another folder writes neither unless asked."""
    from pkm_tools.experiment.app import _doc_targets, build_parser

    def targets(*argv):
        return _doc_targets(build_parser().parse_args(list(argv)))

    assert targets("--out", "results") == ("docs/results.md", "README.md")
    assert targets("--out", "elsewhere") == (None, None)
    assert targets("--runs", "3prrr_*") == (None, None)
    assert targets("--out", "x", "--doc", "x/r.md") == ("x/r.md", None)
    assert targets("--out", "x", "--doc", "x/r.md", "--headline", "x/README.md") == ("x/r.md", "x/README.md")
    assert targets("--doc", "") == (None, None)
