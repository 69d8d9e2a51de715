"""The parameter tables of docs/ros.md, generated from the nodes' declarations.

    python -m pkm_tools.ros_doc          # print the tables
    python -m pkm_tools.ros_doc --write  # replace the generated part of docs/ros.md

tests/ros/test_ros_nodes.py checks that docs/ros.md holds exactly what this prints.
"""
from __future__ import annotations

import sys
from pathlib import Path

BEGIN = "<!-- BEGIN GENERATED PARAMETERS (python -m pkm_tools.ros_doc --write) -->"
END = "<!-- END GENERATED PARAMETERS -->"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|")


def parameter_tables() -> str:
    from .launch.node_set import NODE_MODULES
    from .node_parameters import node_parameter_specs

    out = []
    for node in NODE_MODULES:
        specs = node_parameter_specs(node).values()
        out.append(f"### {node}\n")
        out.append("| parameter | default | changes at run time | description |")
        out.append("|---|---|---|---|")
        for s in specs:
            d = s.default
            d = f"{d:g}" if isinstance(d, float) else ("(unset)" if d is None else d)
            extra = ""
            if s.choices:
                extra = " One of: " + ", ".join(s.choices) + "."
            elif s.lo is not None and s.hi is not None:
                extra = f" Range [{s.lo:g}, {s.hi:g}]."
            desc = s.description.rstrip(".") + "." + extra
            out.append(f"| `{s.name}` | `{_cell(d)}` | {'yes' if s.dynamic else 'no'} | {_cell(desc)} |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def doc_path() -> Path:
    return Path(__file__).resolve().parents[1] / "docs" / "ros.md"


def generated_section(text: str) -> str:
    """The part of docs/ros.md between the markers."""
    i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
    return text[i:j].strip("\n") + "\n"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    tables = parameter_tables()
    if "--write" in argv:
        p = doc_path()
        text = p.read_text()
        i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
        p.write_text(text[:i] + "\n" + tables + text[j:])
        print(f"wrote {p}")
    else:
        print(tables, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
