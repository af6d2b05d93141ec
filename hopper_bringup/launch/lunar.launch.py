"""ROS 2 launch file of profile ``lunar`` (profiles/lunar.yaml is its one description).

ros2 launch hopper_bringup lunar.launch.py [namespace:=NS] [run_dir:=DIR]
"""

from hopper_bringup.launch_profile import describe


def generate_launch_description():
    return describe("lunar")
