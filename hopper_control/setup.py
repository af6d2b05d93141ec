"""ament_python package hopper_control."""

from glob import glob

from setuptools import find_packages, setup

package_name = "hopper_control"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Hopper developers",
    maintainer_email="dev@hopper.example",
    description="Onboard nodes of the hopper (thin adapters around hopper_core).",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "monitor = hopper_control.monitor:main",
            "power_monitor = hopper_control.power_monitor:main",
            "cycle = hopper_control.cycle:main",
            "teleop = hopper_control.teleop:main",
            "servo_driver = hopper_control.servo_driver:main",
            "board_link = hopper_control.board_link:main",
        ],
    },
)
