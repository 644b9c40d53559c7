"""ament_python package abgs_ros (colcon build, or pip install into a venv)."""

import os
from glob import glob

from setuptools import find_packages, setup

package_name = "abgs_ros"
here = os.path.dirname(os.path.abspath(__file__))


def files(pattern):
    """Files matching pattern, relative to this directory (as data_files needs)."""
    return sorted(glob(pattern, root_dir=here))


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    package_data={"abgs_ros.ros.transport": ["fastdds_profile.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        (os.path.join("share", package_name, "launch"), files("launch/*.py")),
        (os.path.join("share", package_name, "config"), files("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="abgs_ros maintainers",
    maintainer_email="abgs-maintainers@example.com",
    description="Braking simulator with integrated antilock braking and guided "
    "steering (AB-GS) as ROS 2 nodes in lockstep.",
    license="Apache-2.0",
    python_requires=">=3.10",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "abgs = abgs_ros.cli:main",
            "plant = abgs_ros.ros.nodes.plant_node:main",
            "slip_controller = abgs_ros.ros.nodes.slip_controller_node:main",
            "steering_controller = abgs_ros.ros.nodes.steering_controller_node:main",
            "recorder = abgs_ros.ros.nodes.recorder_node:main",
            "graph = abgs_ros.ros.nodes.graph_node:main",
            "replay = abgs_ros.ros.tools.replay_node:main",
        ],
    },
)
