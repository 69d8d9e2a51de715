"""ament_python package redundant_pkm: the cores pkm_sim, pkm_planner, pkm_control (each with its
node module), the shared rclpy layer pkm_ros and the user's tools pkm_tools."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "redundant_pkm"

#: pip extras: what only some tools need and rosdep has no key for (``pip install 'redundant_pkm[studies]'``;
#: tests/repo/test_package_xml.py checks the studies' imports against it).
EXTRAS = {
    "studies": ["dask[distributed]", "pyarrow"],  # pkm sweep: the design studies on Dask, results as Parquet
}

NODES = {
    "simulator": "pkm_sim.ros.node:main",
    "planner": "pkm_planner.ros.node:main",
    "controller": "pkm_control.ros.node:main",
}

setup(
    name=PACKAGE,
    version="0.1.0",
    description="Simulation and control of planar kinematically redundant parallel manipulators (ROS 2).",
    license="Apache-2.0",
    packages=find_packages(include=["pkm_sim", "pkm_sim.*", "pkm_planner", "pkm_planner.*",
                                    "pkm_control", "pkm_control.*", "pkm_ros", "pkm_ros.*",
                                    "pkm_tools", "pkm_tools.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
        (f"share/{PACKAGE}/config/robots", glob("config/robots/*.yaml")),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/studies", glob("config/studies/*.yaml")),
        (f"share/{PACKAGE}/config/rviz", glob("config/rviz/*.rviz")),
        (f"share/{PACKAGE}/config/foxglove", glob("config/foxglove/*.json")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
    ],
    install_requires=["setuptools"],
    extras_require=EXTRAS,
    zip_safe=False,
    python_requires=">=3.10",
    entry_points={
        "console_scripts": [
            # `ros2 run redundant_pkm <node>` on a ROS 2 install
            *(f"{name} = {target}" for name, target in NODES.items()),
            # the same nodes and the `pkm` tool on the PATH of the venv
            *(f"pkm-{name} = {target}" for name, target in NODES.items()),
            "pkm = pkm_tools.cli:main",
        ],
    },
)
