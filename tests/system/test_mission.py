"""`make run`'s main job end to end: the sim profile flies a hop mission and records an MCAP;
the mission's exit status says whether every hop was flown (against a stand-in hop server)."""

from __future__ import annotations

import itertools
import signal
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from _ros_helpers import spin_until
from mcap_ros2.reader import read_ros2_messages
from rclpy.action import ActionServer
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from hopper_core import names
from hopper_msgs.action import Hop
from hopper_msgs.msg import ErrorCode, HopperState
from hopper_ros import qos


def test_sim_profile_flies_the_mission_and_records_it(tmp_path: Path) -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "hopper_bringup.launcher",
            "--profile",
            "sim",
            "--duration",
            "120",
            "-p",
            "mission.headings:=[0.5]",
            "-p",
            "mission.charge_levels:=[0.9]",
            "-p",
            "sim_node.time_scale:=4.0",
            "-p",
            f"recorder.output_dir:={tmp_path}",
        ],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    text = out.stdout + out.stderr
    assert out.returncode == 0, text[-4000:]
    assert "[mission] 1/1 hops done" in text, text[-4000:]
    assert "mission exited: stopping the rest" in text

    (bag,) = tmp_path.glob("run-*.mcap")
    takeoffs = [m.ros_msg for m in read_ros2_messages(str(bag), topics=[f"/{names.TAKEOFF}"])]
    assert sorted(t.source for t in takeoffs) == [0, 1]  # one predicted, one simulated
    predicted, simulated = sorted(takeoffs, key=lambda t: t.source)
    assert abs(predicted.charge_level - 0.9) < 0.01
    assert abs(simulated.range - predicted.range) < 0.1 * predicted.range
    phases = [
        m.ros_msg.phase for m in read_ros2_messages(str(bag), topics=[f"/{names.HOPPER_STATE}"])
    ]
    # RETRACT, CHARGE, LOCKED, RELEASE, TAKEOFF, FLIGHT, LANDING all seen, in this order.
    seen = [k for k, _ in itertools.groupby(phases)]
    assert all(p in phases for p in (2, 3, 4, 5, 6, 7, 8)), (seen, text[-3000:])
    firsts = [phases.index(p) for p in (2, 3, 4, 5, 6, 7, 8)]
    assert firsts == sorted(firsts)


MISSION = [sys.executable, "-m", "hopper_bringup.mission", "--ros-args"]


class FakeHopServer:
    """A stand-in cycle node: reports IDLE and answers each Hop goal with the next result."""

    def __init__(self, context: Context, results: list[tuple[int, str]]) -> None:
        self.node = Node("fake_cycle", context=context)
        self.results = list(results)
        self.goals = 0
        self._server = ActionServer(self.node, Hop, names.HOP_ACTION, self._execute)
        state = self.node.create_publisher(
            HopperState, names.HOPPER_STATE, qos.of(names.HOPPER_STATE)
        )
        self.node.create_timer(
            0.1, lambda: state.publish(HopperState(phase=HopperState.PHASE_IDLE))
        )

    def _execute(self, handle: Any) -> Hop.Result:
        self.goals += 1
        code, text = self.results.pop(0)
        handle.succeed()
        return Hop.Result(error_code=code, error_msg=text)


def _run_mission(
    spawn: Any, executor: SingleThreadedExecutor, params: list[str]
) -> tuple[int, str]:
    args = [a for p in params for a in ("-p", p)]
    proc = spawn([*MISSION, *args, "-p", "start_delay_s:=0.0"])
    assert spin_until(executor, lambda: proc.poll() is not None, 180.0), "mission never ended"
    assert proc.stdout is not None
    return proc.returncode, proc.stdout.read()


def test_a_refused_hop_ends_the_mission_with_its_reason_and_exit_1(
    spawn: Any, ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    server = FakeHopServer(
        ros_context,
        [(ErrorCode.NONE, ""), (ErrorCode.ENERGY_LOW, "the battery cannot pay for charge 0.9")],
    )
    executor.add_node(server.node)
    rc, text = _run_mission(
        spawn, executor, ["headings:=[0.0, 0.1, 0.2]", "charge_levels:=[0.5, 0.9, 0.5]"]
    )
    assert rc == 1, text
    assert server.goals == 2  # hop 3 never sent
    assert "Logger severity cannot be changed" not in text
    assert (
        "mission failed: hop 2/3 refused or failed: code 5 (energy_low): "
        "the battery cannot pay for charge 0.9"
    ) in text, text
    assert "1/3 hops done" in text and "FAILED" in text, text


def test_a_mission_whose_hops_all_succeed_exits_0(
    spawn: Any, ros_context: Context, executor: SingleThreadedExecutor
) -> None:
    server = FakeHopServer(ros_context, [(ErrorCode.NONE, "")] * 2)
    executor.add_node(server.node)
    rc, text = _run_mission(spawn, executor, ["headings:=[0.0, 0.1]", "charge_levels:=[0.5, 0.5]"])
    assert rc == 0, text
    assert "2/2 hops done" in text and "FAILED" not in text and "INTERRUPTED" not in text


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_mission_interrupted_before_its_hops_are_done_exits_non_zero(
    spawn: Any, ros_context: Context, executor: SingleThreadedExecutor, signum: int
) -> None:
    # No hop server: the mission waits for one (server_timeout_s is long), then is interrupted.
    # Built (its constructor's last line is out): a signal while it is being built is another
    # case (the runner's "stopped while starting", exit 1).
    proc = spawn(
        [*MISSION, "-p", "headings:=[0.0, 0.0]", "-p", "charge_levels:=[0.5, 0.5]"],
        ready_line="waiting for the hop server",
        timeout_s=120.0,
    )
    proc.send_signal(signum)
    assert spin_until(executor, lambda: proc.poll() is not None, 60.0)
    assert proc.stdout is not None
    text = proc.stdout.read()
    assert proc.returncode == 1, text
    assert "mission interrupted after 0/2 hops" in text, text
    assert "0/2 hops done" in text and "INTERRUPTED" in text, text
