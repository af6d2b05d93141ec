"""Constants the core mirrors from hopper_msgs stay numerically equal to the messages'."""

from __future__ import annotations

from hopper_core.cycle import PHASE_TOPOLOGY, ErrorCode, Phase, Topology
from hopper_msgs.msg import ErrorCode as ErrorCodeMsg
from hopper_msgs.msg import HopperState


def test_numbers_match_hopper_msgs() -> None:
    for phase in Phase:
        assert getattr(HopperState, f"PHASE_{phase.name}") == phase.value
    names = {
        Topology.UNKNOWN: "UNKNOWN",
        Topology.R6_P1_G2: "6R_1P_2G",
        Topology.R4_P1_G1: "4R_1P_1G",
        Topology.R4_G1: "4R_1G",
        Topology.R6_G2: "6R_2G",
    }
    for topology, name in names.items():
        assert getattr(HopperState, f"TOPOLOGY_{name}") == topology.value
    for code in ErrorCode:
        assert getattr(ErrorCodeMsg, code.name) == code.value
    assert set(PHASE_TOPOLOGY) == set(Phase)
