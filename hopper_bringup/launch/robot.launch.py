"""ROS 2 launch file: the hopper on its hardware (for robots with ros2 launch).

The same graph as profiles/robot.yaml, which the rclpy-only launcher runs:
    ros2 launch hopper_bringup robot.launch.py namespace:=hopper1
The drivers are lifecycle nodes that configure and activate themselves (autostart).
"""

from __future__ import annotations

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    config = os.path.join(get_package_share_directory("hopper_bringup"), "config")
    params = [
        os.path.join(config, "servo_driver.yaml"),
        os.path.join(config, "board_link.yaml"),
        os.path.join(config, "robot.yaml"),
    ]
    namespace = LaunchConfiguration("namespace")
    servo_driver = Node(
        package="hopper_control",
        executable="servo_driver",
        name="servo_driver",
        namespace=namespace,
        parameters=params,
        output="screen",
    )
    board_link = Node(
        package="hopper_control",
        executable="board_link",
        name="board_link",
        namespace=namespace,
        parameters=params,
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
    cycle = Node(
        package="hopper_control",
        executable="cycle",
        name="cycle",
        namespace=namespace,
        parameters=params,
        output="screen",
    )
    # The drivers are required (as in the profile): when one exits, the whole launch stops.
    stop_all = [EmitEvent(event=Shutdown())]
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="robot namespace"),
            servo_driver,
            board_link,
            monitor,
            power_monitor,
            cycle,
            RegisterEventHandler(OnProcessExit(target_action=servo_driver, on_exit=stop_all)),
            RegisterEventHandler(OnProcessExit(target_action=board_link, on_exit=stop_all)),
        ]
    )
