"""ROS 2 launch file: the hopper stack on the simulator (for robots/desktops with ros2 launch).

The same graph as profiles/sim.yaml, which the rclpy-only launcher runs in CI:
    ros2 launch hopper_bringup sim.launch.py namespace:=hopper1 time_scale:=5.0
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
    params = os.path.join(get_package_share_directory("hopper_bringup"), "config", "sim.yaml")
    namespace = LaunchConfiguration("namespace")
    sim = Node(
        package="hopper_sim",
        executable="sim_node",
        name="sim_node",
        namespace=namespace,
        parameters=[params, {"time_scale": LaunchConfiguration("time_scale")}],
        output="screen",
    )
    monitor = Node(
        package="hopper_control",
        executable="monitor",
        name="monitor",
        namespace=namespace,
        parameters=[params, {"use_sim_time": True}],
        output="screen",
    )
    power_monitor = Node(
        package="hopper_control",
        executable="power_monitor",
        name="power_monitor",
        namespace=namespace,
        parameters=[params, {"use_sim_time": True}],
        output="screen",
    )
    cycle = Node(
        package="hopper_control",
        executable="cycle",
        name="cycle",
        namespace=namespace,
        parameters=[params, {"use_sim_time": True}],
        output="screen",
    )
    recorder = Node(
        package="hopper_bringup",
        executable="recorder",
        name="recorder",
        namespace=namespace,
        parameters=[params, {"use_sim_time": True}],
        output="screen",
    )
    mission = Node(
        package="hopper_bringup",
        executable="mission",
        name="mission",
        namespace=namespace,
        parameters=[params, {"use_sim_time": True}],
        output="screen",
    )
    return LaunchDescription(
        [
            DeclareLaunchArgument("namespace", default_value="", description="robot namespace"),
            DeclareLaunchArgument(
                "time_scale", default_value="1.0", description="simulated seconds per wall second"
            ),
            sim,
            monitor,
            power_monitor,
            cycle,
            recorder,
            mission,
            # The simulator and the mission are required: when either stops, the launch stops
            # (as the rclpy-only launcher does).
            RegisterEventHandler(
                OnProcessExit(target_action=sim, on_exit=[EmitEvent(event=Shutdown())])
            ),
            RegisterEventHandler(
                OnProcessExit(target_action=mission, on_exit=[EmitEvent(event=Shutdown())])
            ),
        ]
    )
