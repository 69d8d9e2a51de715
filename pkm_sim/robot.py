"""Robot descriptions: the YAML files of ``config/robots`` and their validation.

A :class:`RobotDescription` holds Table 1 (geometry) and Table 2 (inertia) of the
paper, which chains carry an active slider, the stroke, the default working
mode and the actuator effort limits.  All values are SI and radians.

Coordinate orders (keep both, they differ):

* ``q`` (eq. 14): ``[zeta1 theta1 beta1 | zeta2 theta2 beta2 | zeta3 theta3 beta3 | x y alpha]``
* actuators (eq. 8): ``[theta1 theta2 theta3 zeta1 zeta2 zeta3]``
"""
from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .config_files import load_config_yaml
from .errors import ConfigError

#: Start pose [x, y, alpha] (m, m, rad) of the paper's pick-and-place path: (0.150 m, 0 m, 25 deg).
PAPER_START: tuple[float, float, float] = (0.150, 0.000, math.radians(25.0))
#: End pose of that path: (-0.190 m, 0.020 m, 37 deg).
PAPER_END: tuple[float, float, float] = (-0.190, 0.020, math.radians(37.0))

#: Names of the 12 coordinates of q, in the order of eq. 14.
Q_NAMES: tuple[str, ...] = (
    "zeta_1", "theta_1", "beta_1",
    "zeta_2", "theta_2", "beta_2",
    "zeta_3", "theta_3", "beta_3",
    "x", "y", "alpha",
)
#: Names of the 9 joints of the three chains (``/joint_states``), in q order.
JOINT_NAMES: tuple[str, ...] = Q_NAMES[:9]
#: Names of the 6 actuators, in the order of eq. 8.
ACTUATOR_NAMES: tuple[str, ...] = ("theta_1", "theta_2", "theta_3", "zeta_1", "zeta_2", "zeta_3")

#: Index in q of each chain's zeta, theta, beta and of the platform pose.
ZETA_IDX = np.array([0, 3, 6])
THETA_IDX = np.array([1, 4, 7])
BETA_IDX = np.array([2, 5, 8])
POSE_IDX = np.array([9, 10, 11])
#: Index in q of each actuator (eq. 8 order): q[ACTUATOR_IDX] = Theta.
ACTUATOR_IDX = np.array([1, 4, 7, 0, 3, 6])
#: Passive rows k^c of eq. 20 (0-based): beta_1, beta_2, beta_3, x, y, alpha.
PASSIVE_IDX = np.array([2, 5, 8, 9, 10, 11])

_SCHEMA: dict[str, dict[str, str]] = {
    "geometry": {"h": "length", "a": "length", "l2": "length", "l3": "length", "gamma": "angles3"},
    "inertia": {
        "slider_mass": "positive",
        "link2_mass": "positive",
        "link3_mass": "positive",
        "platform_mass": "positive",
        "platform_inertia": "positive",
    },
    "chains": {"prismatic_active": "bools3", "stroke": "stroke", "default_branches": "branches3"},
    "actuators": {"rotary_effort_limit": "positive", "linear_effort_limit": "positive"},
}
_TOP_KEYS = {"name", "description", *_SCHEMA}


@dataclass(frozen=True)
class RobotDescription:
    """Geometry, inertia and actuation of one planar (P)RRR configuration (SI, rad)."""

    name: str
    h: float  #: m, platform centre to C_i
    a: float  #: m, base centre to the middle of each linear actuator
    l2: float  #: m, link A_i B_i
    l3: float  #: m, link B_i C_i
    gamma: np.ndarray  #: rad, (3,) directions of the linear actuators
    m1: float  #: kg, point mass at A_i (slider + rotary actuator)
    m2: float  #: kg, rod A_i B_i
    m3: float  #: kg, rod B_i C_i
    mn: float  #: kg, platform
    In: float  #: kg m^2, platform inertia about its centre
    prismatic_active: tuple[bool, bool, bool]
    stroke: float  #: m, zeta_max of Table 1: zeta_i in [-stroke/2, stroke/2]
    default_branches: tuple[int, int, int]
    rotary_effort_limit: float  #: N m
    linear_effort_limit: float  #: N
    description: str = ""
    source: str = ""

    # Derived inertia of uniform rods (paper section 4: "simple rods").
    @property
    def s2(self) -> float:
        """m, A_i to the centre of mass of link 2."""
        return 0.5 * self.l2

    @property
    def s3(self) -> float:
        """m, B_i to the centre of mass of link 3."""
        return 0.5 * self.l3

    @property
    def I2(self) -> float:
        """kg m^2, link 2 about its centre of mass."""
        return self.m2 * self.l2**2 / 12.0

    @property
    def I3(self) -> float:
        """kg m^2, link 3 about its centre of mass."""
        return self.m3 * self.l3**2 / 12.0

    @property
    def zeta_limits(self) -> np.ndarray:
        """(3, 2) m, [lower, upper] per chain; [0, 0] for a locked chain."""
        half = 0.5 * self.stroke
        return np.array([[-half, half] if act else [0.0, 0.0] for act in self.prismatic_active])

    @property
    def locked(self) -> np.ndarray:
        """(3,) bool, chains whose slider is locked at zeta = 0."""
        return ~np.asarray(self.prismatic_active, dtype=bool)

    @property
    def effort_limits(self) -> np.ndarray:
        """(6,) |effort| bounds in actuator order (N m for theta, N for zeta)."""
        return np.array([self.rotary_effort_limit] * 3 + [self.linear_effort_limit] * 3)

    @property
    def det_scale(self) -> float:
        """m^3 rad^-1, l3^3 h: det(A) / det_scale is unit-free."""
        return self.l3**3 * self.h

    def base_point(self, i: int) -> np.ndarray:
        """Middle of the linear actuator of chain i (0-based): a e(gamma_i + pi/2)."""
        g = self.gamma[i] + 0.5 * math.pi
        return self.a * np.array([math.cos(g), math.sin(g)])


def robots_dir() -> Path:
    """Folder holding the bundled robot descriptions.

    Searched in order: ``$PKM_CONFIG_DIR/robots``, the source tree
    (``<repo>/config/robots``, editable installs), the ament share folder
    (``<prefix>/share/redundant_pkm/config/robots``, colcon installs).
    """
    candidates = []
    if os.environ.get("PKM_CONFIG_DIR"):
        candidates.append(Path(os.environ["PKM_CONFIG_DIR"]) / "robots")
    candidates.append(Path(__file__).resolve().parents[1] / "config" / "robots")
    candidates.append(Path(sys.prefix) / "share" / "redundant_pkm" / "config" / "robots")
    try:  # a normal ROS 2 install
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("redundant_pkm")) / "config" / "robots")
    except Exception:  # noqa: BLE001 - ament index absent or package not installed
        pass
    for c in candidates:
        if c.is_dir():
            return c
    raise ConfigError(f"no robot description folder found; looked in {[str(c) for c in candidates]}")


def robot_names() -> list[str]:
    """Names of the bundled robot descriptions (e.g. ``3rrr``, ``3prrr``)."""
    return sorted(p.stem for p in robots_dir().glob("*.yaml"))


def load_robot(name_or_path: str | os.PathLike) -> RobotDescription:
    """Read and validate a robot description: a bundled name (``"3prrr"``) or a YAML path."""
    if isinstance(name_or_path, RobotDescription):
        return name_or_path
    p = Path(name_or_path)
    if not (p.suffix in (".yaml", ".yml") or p.exists()):
        p = robots_dir() / f"{name_or_path}.yaml"
        if not p.exists():
            raise ConfigError(
                f"robot {str(name_or_path)!r}: no such description; valid names: {robot_names()} or a path to a .yaml file"
            )
    # a regular file of at most 1 MiB; errors quote nothing of it (pkm_sim.config_files)
    data = load_config_yaml(p, "robot description")
    return robot_from_dict(data, source=str(p))


#: rad, the smallest angle between two rail directions gamma_i (modulo 2 pi): 10 deg.  Two rails
#: closer than this nearly coincide (and three nearly parallel rails have two that do): two legs
#: grip the platform at nearly one point, and the type-II margin |det A| / (l3^3 h) falls
#: linearly to 0 as the rails meet (with the Table 1 lengths, at the centred pose: 2.04 for
#: the paper's 120 deg, 0.27 at 10 deg, 0.027 at 1 deg, exactly 0 for gamma = [0, 0, 0]).
MIN_RAIL_SEPARATION = math.radians(10.0)
#: characters of a value's repr shown in an error (a long string is cut: no file is quoted at length)
_SHOWN = 60


def _shown(value: Any) -> str:
    r = repr(value)
    return r if len(r) <= _SHOWN else r[: _SHOWN - 5] + "...'"


def _check(src: str, key: str, value: Any, kind: str) -> Any:
    def bad(valid: str) -> ConfigError:
        return ConfigError(f"{src}: key {key!r} has value {_shown(value)}; valid: {valid}")

    def number(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise bad("a finite number")
        return float(v)

    if kind in ("length", "positive"):
        v = number(value)
        if v <= 0.0:
            raise bad("a number > 0" + (" (m)" if kind == "length" else ""))
        return v
    if kind == "stroke":
        v = number(value)
        if v < 0.0 or v > 10.0:
            raise bad("a stroke in [0, 10] m (zeta in [-stroke/2, stroke/2])")
        return v
    if kind in ("angles3", "bools3", "branches3"):
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise bad("a list of 3 values, one per chain")
        if kind == "angles3":
            vals = [number(v) for v in value]
            if any(abs(v) > 2 * math.pi for v in vals):
                raise bad("angles in radians within [-2 pi, 2 pi]")
            return np.array(vals)
        if kind == "bools3":
            if not all(isinstance(v, bool) for v in value):
                raise bad("three booleans (true/false)")
            return tuple(value)
        if not all(v in (1, -1) and not isinstance(v, bool) for v in value):
            raise bad("three branch signs, each +1 or -1")
        return tuple(int(v) for v in value)
    raise AssertionError(kind)


def _check_geometry(src: str, vals: dict[str, Any]) -> None:
    """Refuse a degenerate layout: coinciding (or all parallel) rails, legs too short for any pose."""
    g = vals["gamma"]
    for i in range(3):
        for j in range(i + 1, 3):
            d = abs(math.remainder(float(g[i] - g[j]), 2 * math.pi))  # angle between the two directions, [0, pi]
            if d < MIN_RAIL_SEPARATION:
                raise ConfigError(
                    f"{src}: key 'geometry.gamma' has value {g.tolist()!r}; valid: three rail directions at least "
                    f"{math.degrees(MIN_RAIL_SEPARATION):g} deg ({MIN_RAIL_SEPARATION:.4f} rad) apart modulo 2 pi "
                    f"(rails {i + 1} and {j + 1} are {math.degrees(d):.3g} deg apart: the platform would be "
                    "type-II singular or nearly so everywhere)")
    # Rails that surround the base centre (every gap between consecutive directions < pi): the
    # radial unit vectors u_i = e(gamma_i + pi/2) have positive weights w_i with sum w_i u_i = 0,
    # and u_i . (A_i - C_i) = a - h cos(alpha) - u_i . [x, y], so the longest leg of any pose is at
    # least a - h (reached at the centred pose). Legs shorter than that reach no pose at all.
    s = np.sort(np.mod(g, 2 * math.pi))
    gaps = np.diff(np.append(s, s[0] + 2 * math.pi))
    reach = vals["l2"] + vals["l3"]
    if gaps.max() < math.pi and reach < vals["a"] - vals["h"]:
        raise ConfigError(
            f"{src}: keys 'geometry.l2' + 'geometry.l3' have value {reach!r} m; valid: >= a - h = "
            f"{vals['a'] - vals['h']!r} m (shorter legs cannot reach the platform at any pose)")


def robot_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> RobotDescription:
    """Validate a parsed robot description (see ``config/robots/*.yaml`` for the schema)."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{source}: expected a mapping with keys {sorted(_TOP_KEYS)}, got {type(data).__name__}")
    if not any(section in data for section in _SCHEMA):  # some other file: its keys are not listed
        raise ConfigError(f"{source}: not a robot description: none of the sections {list(_SCHEMA)}")
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"{source}: unknown key(s) {_shown(sorted(map(str, unknown)))}; "
                          f"valid top-level keys: {sorted(_TOP_KEYS)}")
    vals: dict[str, Any] = {}
    for section, keys in _SCHEMA.items():
        if section not in data:
            raise ConfigError(f"{source}: missing section {section!r} (keys {sorted(keys)})")
        sec = data[section]
        if not isinstance(sec, Mapping):
            raise ConfigError(f"{source}: section {section!r} must be a mapping with keys {sorted(keys)}")
        unknown = set(sec) - set(keys)
        if unknown:
            raise ConfigError(f"{source}: unknown key(s) {_shown(sorted(map(str, unknown)))} in {section!r}; "
                              f"valid: {sorted(keys)}")
        for key, kind in keys.items():
            if key not in sec:
                raise ConfigError(f"{source}: missing key '{section}.{key}'")
            vals[key] = _check(source, f"{section}.{key}", sec[key], kind)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{source}: key 'name' has value {_shown(name)}; valid: a non-empty string")
    _check_geometry(source, vals)
    if any(vals["prismatic_active"]) and vals["stroke"] <= 0.0:
        raise ConfigError(
            f"{source}: key 'chains.stroke' has value {vals['stroke']!r}; valid: > 0 when a chain has an active slider"
        )
    if vals["stroke"] / 2 >= vals["a"]:
        raise ConfigError(
            f"{source}: key 'chains.stroke' has value {vals['stroke']!r}; valid: < 2 a = {2 * vals['a']!r} m "
            "(the carriages would cross the base centre)"
        )
    return RobotDescription(
        name=name,
        h=vals["h"], a=vals["a"], l2=vals["l2"], l3=vals["l3"], gamma=vals["gamma"],
        m1=vals["slider_mass"], m2=vals["link2_mass"], m3=vals["link3_mass"],
        mn=vals["platform_mass"], In=vals["platform_inertia"],
        prismatic_active=vals["prismatic_active"], stroke=vals["stroke"],
        default_branches=vals["default_branches"],
        rotary_effort_limit=vals["rotary_effort_limit"], linear_effort_limit=vals["linear_effort_limit"],
        description=str(data.get("description", "")), source=source,
    )
