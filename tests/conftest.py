"""Test-run isolation shared by every tier.

DDS discovery stays on loopback and every pytest run gets a ROS domain of its own, set here
before anything imports rclpy, so tests never hear (or talk to) another run or the LAN.
"""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _pick_domain_id() -> int:
    # 1..100 are valid on every host; the pid spreads concurrent runs across them.
    return 1 + (os.getpid() % 100)


os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("HOPPER_TEST_DOMAIN_ID", str(_pick_domain_id()))
os.environ["ROS_DOMAIN_ID"] = os.environ["HOPPER_TEST_DOMAIN_ID"]
os.environ.pop("ROS_STATIC_PEERS", None)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
os.environ.setdefault("MPLBACKEND", "Agg")
