"""ros2 launch abgs_ros abgs.launch.py scenario:=brake_in_turn_dry mode:=integrated out:=/tmp/run

The same executables and parameter files that `abgs run --engine graph` starts
(abgs_ros/ros/tools/launcher.py), for machines with ros2 launch.  ``layout:=`` picks
how the four nodes share processes:

* ``composed`` (default): one process, ``graph``, the four nodes on one thread;
* ``split``: ``graph --nodes plant,slip_controller,steering_controller`` and ``recorder``;
* ``processes``: the four executables, one process each.

The run ends when the process holding the recorder has written the bag; then
everything is shut down (the other nodes leave with status 130, SIGINT's, which
``ros2 launch`` reports as "process has died").  The exit status of ``ros2 launch``
does not say whether the run succeeded: metrics.json in ``out`` does (the recorder
writes it last, and only for a complete run).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import EqualsSubstitution, LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue

from launch import LaunchDescription

CONFIG_FILES = (
    "vehicle.yaml",
    "surfaces.yaml",
    "controllers.yaml",
    "scenarios.yaml",
    "sensors.yaml",
)
LOCKSTEP = "plant,slip_controller,steering_controller"


def generate_launch_description():
    config_dir = os.path.join(get_package_share_directory("abgs_ros"), "config")
    params = [os.path.join(config_dir, name) for name in CONFIG_FILES]
    # value_type=str: launch_ros reads a substituted value as YAML, and out:=2024 would
    # become an integer that the string parameter refuses
    run = {
        "run.scenario": ParameterValue(LaunchConfiguration("scenario"), value_type=str),
        "run.mode": ParameterValue(LaunchConfiguration("mode"), value_type=str),
        "recorder.output_dir": ParameterValue(LaunchConfiguration("out"), value_type=str),
        "use_sim_time": True,
    }

    def node(executable, layout, arguments=(), named=True):
        # a process of several nodes keeps their own names: no name remapping for it
        return Node(
            package="abgs_ros",
            executable=executable,
            name=executable if named else None,
            arguments=list(arguments),
            output="screen",
            parameters=[*params, run],
            condition=IfCondition(EqualsSubstitution(LaunchConfiguration("layout"), layout)),
        )

    composed = node("graph", "composed", named=False)
    split_recorder = node("recorder", "split")
    split_lockstep = node("graph", "split", ["--nodes", LOCKSTEP], named=False)
    recorder = node("recorder", "processes")
    processes = [
        recorder,
        node("slip_controller", "processes"),
        node("steering_controller", "processes"),
        node("plant", "processes"),
    ]
    # the bag is written when the process holding the recorder ends
    ends = [
        RegisterEventHandler(
            OnProcessExit(target_action=action, on_exit=[EmitEvent(event=Shutdown())])
        )
        for action in (composed, split_recorder, recorder)
    ]
    return LaunchDescription(
        [
            DeclareLaunchArgument("scenario", default_value="brake_in_turn_dry"),
            DeclareLaunchArgument("mode", default_value="integrated"),
            DeclareLaunchArgument("out", default_value="runs/launch"),
            DeclareLaunchArgument(
                "layout",
                default_value="composed",
                choices=["composed", "split", "processes"],
                description="how the four nodes share processes",
            ),
            composed,
            split_recorder,
            split_lockstep,
            *processes,
            *ends,
        ]
    )
