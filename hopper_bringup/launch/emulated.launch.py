"""ROS 2 launch file: the real drivers against the wire-level emulators (ros2 launch).

The same graph as profiles/emulated.yaml, which the rclpy-only launcher runs:
    ros2 launch hopper_bringup emulated.launch.py run_dir:=/tmp/hopper-emulated
The emulators serve pseudo-terminals behind links in ``run_dir``; the drivers open those
links and retry with backoff until the emulators are up, so no start ordering is needed.
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory("hopper_bringup"), "config")
    params = [
        os.path.join(config, "servo_driver.yaml"),
        os.path.join(config, "board_link.yaml"),
        os.path.join(config, "emulated.yaml"),
    ]
    namespace = LaunchConfiguration("namespace")
    run_dir = LaunchConfiguration("run_dir")
    servo_link = PathJoinSubstitution([run_dir, "servo"])
    board_link_path = PathJoinSubstitution([run_dir, "board"])
    servo_bus_emulator = ExecuteProcess(
        name="servo_bus_emulator",
        cmd=["hopper-emulate", "servo-bus", "--ids", "1,2,3,4", "--link", servo_link],
        output="screen",
    )
    board_emulator = ExecuteProcess(
        name="board_emulator",
        cmd=["hopper-emulate", "board", "--link", board_link_path],
        output="screen",
    )
    servo_driver = Node(
        package="hopper_control",
        executable="servo_driver",
        name="servo_driver",
        namespace=namespace,
        parameters=[*params, {"port": servo_link}],
        output="screen",
    )
    board_link = Node(
        package="hopper_control",
        executable="board_link",
        name="board_link",
        namespace=namespace,
        parameters=[*params, {"port": board_link_path}],
        output="screen",
    )
    monitor = Node(
        package="hopper_control",
        executable="monitor",
        name="monitor",
        namespace=namespace,
        parameters=params,
        output="screen",
    )
    power_monitor = Node(
        package="hopper_control",
        executable="power_monitor",
        name="power_monitor",
        namespace=namespace,
        parameters=params,
        output="screen",
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="robot namespace"),
            DeclareLaunchArgument(
                "run_dir",
                default_value="/tmp/hopper-emulated",
                description="existing directory for the emulators' pty links",
            ),
            servo_bus_emulator,
            board_emulator,
            servo_driver,
            board_link,
            monitor,
            power_monitor,
        ]
    )
