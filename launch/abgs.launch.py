"""ros2 launch abgs_ros abgs.launch.py scenario:=brake_in_turn_dry mode:=integrated out:=/tmp/run

The same four executables and parameter files that `abgs run --engine graph` starts
(abgs_ros/ros/tools/launcher.py), for machines with ros2 launch.  The run ends when the
recorder has written the bag; then everything is shut down.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

CONFIG_FILES = ("vehicle.yaml", "surfaces.yaml", "controllers.yaml", "scenarios.yaml")


def generate_launch_description():
    config_dir = os.path.join(get_package_share_directory("abgs_ros"), "config")
    params = [os.path.join(config_dir, name) for name in CONFIG_FILES]
    run = {
        "run.scenario": LaunchConfiguration("scenario"),
        "run.mode": LaunchConfiguration("mode"),
        "use_sim_time": True,
    }

    def node(executable, extra=None):
        return Node(
            package="abgs_ros",
            executable=executable,
            name=executable,
            output="screen",
            parameters=[*params, {**run, **(extra or {})}],
        )

    recorder = node("recorder", {"recorder.output_dir": LaunchConfiguration("out")})
    return LaunchDescription(
        [
            DeclareLaunchArgument("scenario", default_value="brake_in_turn_dry"),
            DeclareLaunchArgument("mode", default_value="integrated"),
            DeclareLaunchArgument("out", default_value="runs/launch"),
            recorder,
            node("slip_controller"),
            node("steering_controller"),
            node("plant"),
            RegisterEventHandler(
                OnProcessExit(target_action=recorder, on_exit=[EmitEvent(event=Shutdown())])
            ),
        ]
    )
