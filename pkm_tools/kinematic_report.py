"""A short kinematic report of the four configurations at a few poses.

``python -m pkm_tools.kinematic_report`` prints, per robot and pose: the IK solution
(theta, beta), det(A) normalised by l3^3 h, the type-II margin, the type-I
indicator, the singular values of J and the classification.  Angles are shown
in degrees and lengths in mm (for a person); everything computed is SI.
"""
from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence

import numpy as np

from pkm_sim import kinematics as kin
from pkm_sim.errors import UnreachablePoseError
from pkm_sim.robot import PAPER_END, PAPER_START, load_robot, robot_names

#: (label, pose [m, m, rad]) -- the paper path's start and end and a pose between them.
POSES: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("path start", PAPER_START),
    ("path middle", (-0.020, 0.010, math.radians(31.0))),
    ("path end", PAPER_END),
    ("centre", (0.000, 0.000, 0.0)),
)
#: zeta of the active sliders (m): the constant of docs/model.md that clears the path.
ZETA_ACTIVE = (0.100, -0.050, 0.020)


def _deg(a: np.ndarray) -> str:
    return "[" + ", ".join(f"{math.degrees(v):7.2f}" for v in a) + "]"


def report_lines(names: Sequence[str], poses=POSES) -> list[str]:
    lines: list[str] = []
    for name in names:
        robot = load_robot(name)
        zeta = np.where(robot.prismatic_active, ZETA_ACTIVE, 0.0)
        lines.append(f"== {robot.name}: {robot.description}")
        lines.append(f"   zeta = {np.round(zeta * 1e3, 1).tolist()} mm, branches {robot.default_branches}")
        for label, pose in poses:
            head = (f"   {label:12s} x={pose[0] * 1e3:7.1f} mm y={pose[1] * 1e3:6.1f} mm "
                    f"alpha={math.degrees(pose[2]):5.1f} deg: ")
            try:
                r = kin.singularity_report(robot, pose, zeta, robot.default_branches)
            except UnreachablePoseError as exc:
                lines.append(head + f"unreachable ({exc})")
                continue
            lines.append(head + r.classification)
            lines.append(f"      theta = {_deg(r.theta)} deg   beta = {_deg(r.beta)} deg")
            lines.append(f"      det(A)/(l3^3 h) = {r.det_A_normalized:+.4f}   type-II margin = {r.type2_margin:.4f}"
                         f"   type-I indicator = {r.type1_indicator:.4f}")
            lines.append("      singular values of J = " + ", ".join(f"{s:.4g}" for s in r.sigma_J))
        lines.append("")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pkm_tools.kinematic_report", description=__doc__.splitlines()[0])
    ap.add_argument("robots", nargs="*", default=None, help="robot names (default: all bundled)")
    args = ap.parse_args(argv)
    names = args.robots or ["3rrr", "prrr_2rrr", "2prrr_rrr", "3prrr"]
    unknown = set(names) - set(robot_names())
    if unknown:
        print(f"unknown robot(s) {sorted(unknown)}; valid: {robot_names()}", file=sys.stderr)
        return 2
    print("\n".join(report_lines(names)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
