"""Robot descriptions: the four bundled configurations load; bad YAML gives errors that name file, key and value."""
import math

import numpy as np
import pytest
import yaml

import pkm_sim
from pkm_sim.robot import ACTUATOR_IDX, robot_from_dict, robots_dir

CONFIGS = {
    "3rrr": (False, False, False),
    "prrr_2rrr": (True, False, False),
    "2prrr_rrr": (True, True, False),
    "3prrr": (True, True, True),
}


@pytest.mark.parametrize("name,active", CONFIGS.items())
def test_bundled_configurations_load_with_table_values(name, active):
    r = pkm_sim.load_robot(name)
    assert r.name == name
    assert r.prismatic_active == active
    # Table 1 and Table 2 of the paper, in SI units
    assert (r.h, r.a, r.stroke, r.l2, r.l3) == (0.0597, 0.2598, 0.2492, 0.191, 0.232)
    np.testing.assert_allclose(np.degrees(r.gamma), [-180.0, 60.0, -60.0], atol=1e-12)
    assert (r.m1, r.m2, r.m3, r.mn, r.In) == (0.6, 0.16, 0.13, 0.25, 0.002)
    assert r.I2 == pytest.approx(0.16 * 0.191**2 / 12) and r.s3 == pytest.approx(0.116)
    lim = r.zeta_limits
    for i, act in enumerate(active):
        assert tuple(lim[i]) == ((-0.1246, 0.1246) if act else (0.0, 0.0))


def test_robot_names_and_paths():
    assert set(CONFIGS) <= set(pkm_sim.robot_names())
    path = robots_dir() / "3prrr.yaml"
    assert pkm_sim.load_robot(str(path)).name == "3prrr"


def test_orders_are_consistent():
    assert [pkm_sim.Q_NAMES[i] for i in ACTUATOR_IDX] == list(pkm_sim.ACTUATOR_NAMES)
    assert pkm_sim.JOINT_NAMES == pkm_sim.Q_NAMES[:9]


def _base():
    return yaml.safe_load((robots_dir() / "3prrr.yaml").read_text())


def _write(tmp_path, data, text=None):
    p = tmp_path / "robot.yaml"
    p.write_text(text if text is not None else yaml.safe_dump(data))
    return p


@pytest.mark.parametrize(
    "section,key,value,needle",
    [
        ("geometry", "l2", -0.1, "geometry.l2"),
        ("geometry", "l3", 0.0, "geometry.l3"),
        ("geometry", "h", "long", "geometry.h"),
        ("geometry", "gamma", [0.0, 1.0], "geometry.gamma"),
        ("geometry", "gamma", [0.0, 1.0, float("nan")], "geometry.gamma"),
        ("inertia", "slider_mass", -0.6, "inertia.slider_mass"),
        ("inertia", "platform_inertia", 0, "inertia.platform_inertia"),
        ("chains", "stroke", -1.0, "chains.stroke"),
        ("chains", "stroke", 0.7, "chains.stroke"),  # carriages would cross the centre
        ("chains", "prismatic_active", [1, 0, 0], "chains.prismatic_active"),
        ("chains", "default_branches", [1, 0, 1], "chains.default_branches"),
        ("actuators", "rotary_effort_limit", -5.0, "actuators.rotary_effort_limit"),
    ],
)
def test_bad_values_name_file_key_value_and_valid_range(tmp_path, section, key, value, needle):
    data = _base()
    data[section][key] = value
    p = _write(tmp_path, data)
    with pytest.raises(pkm_sim.ConfigError) as exc:
        pkm_sim.load_robot(p)
    msg = str(exc.value)
    assert str(p) in msg and needle in msg and "valid" in msg
    if not (isinstance(value, float) and math.isnan(value)):
        assert repr(value) in msg or str(value) in msg


def test_missing_and_unknown_keys(tmp_path):
    data = _base()
    del data["inertia"]["link3_mass"]
    with pytest.raises(pkm_sim.ConfigError, match="missing key 'inertia.link3_mass'"):
        pkm_sim.load_robot(_write(tmp_path, data))
    data = _base()
    data["geometry"]["l4"] = 0.1
    with pytest.raises(pkm_sim.ConfigError, match=r"unknown key\(s\) \['l4'\]"):
        pkm_sim.load_robot(_write(tmp_path, data))
    data = _base()
    data["colour"] = "red"
    with pytest.raises(pkm_sim.ConfigError, match="unknown key"):
        pkm_sim.load_robot(_write(tmp_path, data))
    data = _base()
    del data["chains"]
    with pytest.raises(pkm_sim.ConfigError, match="missing section 'chains'"):
        pkm_sim.load_robot(_write(tmp_path, data))


def test_not_yaml_and_not_a_mapping(tmp_path):
    with pytest.raises(pkm_sim.ConfigError, match="not valid YAML"):
        pkm_sim.load_robot(_write(tmp_path, None, text="geometry: [1, 2\n"))
    with pytest.raises(pkm_sim.ConfigError, match="expected a mapping"):
        pkm_sim.load_robot(_write(tmp_path, None, text="- 1\n- 2\n"))
    with pytest.raises(pkm_sim.ConfigError, match="valid names"):
        pkm_sim.load_robot("4prrr")
    with pytest.raises(pkm_sim.ConfigError):
        robot_from_dict(42)


def test_zero_stroke_with_an_active_chain_is_rejected(tmp_path):
    data = _base()
    data["chains"]["stroke"] = 0.0
    with pytest.raises(pkm_sim.ConfigError, match="chains.stroke"):
        pkm_sim.load_robot(_write(tmp_path, data))


# ----------------------------------------------------------------------------- degenerate geometry
def _start_margin(robot, pose=(0.0, 0.0, 0.0)):
    from pkm_sim import kinematics as kin

    th, be = kin.inverse_kinematics(robot, pose, [0.0, 0.0, 0.0])
    A, _ = kin.jacobian_matrices(robot, pose, th, be, [0.0, 0.0, 0.0])
    return float(kin.type2_margin(A, robot))


@pytest.mark.parametrize("gamma,pair,apart", [
    ([0.0, 0.0, 0.0], (1, 2), 0.0),                                 # the case: three coinciding rails
    ([-math.pi, math.pi, 1.0], (1, 2), 0.0),                         # equal modulo 2 pi
    ([0.0, 2.0, 2.0 + math.radians(5.0)], (2, 3), 5.0),              # two rails 5 deg apart
    ([-3.1, -3.1 + 2 * math.pi - math.radians(3.0), 0.5], (1, 2), 3.0),  # 3 deg apart across 2 pi
])
def test_coinciding_rails_are_refused_naming_the_key(tmp_path, gamma, pair, apart):
    data = _base()
    data["geometry"]["gamma"] = gamma
    p = _write(tmp_path, data)
    with pytest.raises(pkm_sim.ConfigError) as exc:
        pkm_sim.load_robot(p)
    msg = str(exc.value)
    assert msg.startswith(f"{p}: key 'geometry.gamma' has value {gamma!r}; valid: three rail directions at least "
                          "10 deg (0.1745 rad) apart modulo 2 pi"), msg
    assert f"rails {pair[0]} and {pair[1]} are {apart:.3g} deg apart" in msg, msg


def test_the_refused_layouts_are_singular_and_the_accepted_ones_are_not():
    # the truth behind the rule, from the Jacobian A of eq. 7: coinciding rails give a margin of
    # exactly 0 at the centred pose; the margin grows with the separation (linearly, ~0.027 per deg
    # with the Table 1 lengths), so 10 deg keeps the centre well clear of the 0.05 threshold
    base = pkm_sim.load_robot("3prrr")
    import dataclasses

    def margin(g):
        return _start_margin(dataclasses.replace(base, gamma=np.array(g)))

    assert margin([0.0, 0.0, 0.0]) == 0.0
    assert margin([-math.pi, -math.pi, 0.0]) < 1e-15
    at_limit = margin([-math.pi, -math.pi + math.radians(10.0), math.radians(5.0)])
    assert 0.2 < at_limit < margin(base.gamma)
    assert margin([-math.pi, -math.pi + math.radians(1.0), math.radians(0.5)]) < 0.05


def test_rails_just_far_enough_apart_load(tmp_path):
    data = _base()
    data["geometry"]["gamma"] = [0.0, math.radians(10.0) + 1e-9, math.pi]
    r = pkm_sim.load_robot(_write(tmp_path, data))
    assert r.gamma[1] == pytest.approx(math.radians(10.0) + 1e-9)
    data["geometry"]["gamma"] = [0.0, math.pi, -math.pi / 2]  # two antiparallel rails on opposite sides: fine
    pkm_sim.load_robot(_write(tmp_path, data))


def test_legs_too_short_for_any_pose_are_refused(tmp_path):
    data = _base()
    g = data["geometry"]
    # a - h = 0.2001 m; with l2 + l3 below it no pose is reachable (the centred pose needs exactly a - h)
    g["l2"], g["l3"] = 0.1, 0.1
    p = _write(tmp_path, data)
    with pytest.raises(pkm_sim.ConfigError) as exc:
        pkm_sim.load_robot(p)
    assert str(exc.value) == (f"{p}: keys 'geometry.l2' + 'geometry.l3' have value 0.2 m; valid: >= a - h = "
                              f"{0.2598 - 0.0597!r} m (shorter legs cannot reach the platform at any pose)")
    from pkm_sim import kinematics as kin

    robot_ok = pkm_sim.load_robot("3prrr")
    import dataclasses

    short = dataclasses.replace(robot_ok, l2=0.1, l3=0.1)
    with pytest.raises(pkm_sim.UnreachablePoseError):  # the independent truth: inverse kinematics
        kin.inverse_kinematics(short, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    # legs of exactly a - h reach the centred pose (stretched): accepted
    g["l2"], g["l3"] = 0.1, 0.2598 - 0.0597 - 0.1 + 1e-12
    r = pkm_sim.load_robot(_write(tmp_path, data))
    assert r.l2 + r.l3 >= r.a - r.h
