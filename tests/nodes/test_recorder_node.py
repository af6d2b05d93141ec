"""The recorder writes a rosbag2-style MCAP that decodes back to what the simulator published."""

from __future__ import annotations

from pathlib import Path

from _ros_helpers import spin_until
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from hopper_bringup.recorder import RecorderNode
from hopper_msgs.msg import ServoStates
from hopper_sim.sim_node import SimNode


def test_records_decodable_mcap(
    ros_context: Context, executor: SingleThreadedExecutor, tmp_path: Path
) -> None:
    sim = SimNode(context=ros_context, parameter_overrides=[Parameter("time_scale", value=2.0)])
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("output_dir", value=str(tmp_path)),
            Parameter("prefix", value="t"),
        ],
    )
    probe = Node("probe", context=ros_context)
    seen: list[ServoStates] = []
    probe.create_subscription(ServoStates, "servo/states", seen.append, 50)
    for n in (sim, recorder, probe):
        executor.add_node(n)
    assert spin_until(executor, lambda: len(seen) >= 40, 10.0)
    recorder.close()
    path = recorder.path
    assert path.parent == tmp_path and path.suffix == ".mcap"

    with path.open("rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == "ros2"
    assert summary is not None
    schemas = {s.name: s.encoding for s in summary.schemas.values()}
    assert schemas == {"hopper_msgs/ServoStates": "ros2msg", "hopper_msgs/BoardState": "ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}

    decoded = list(read_ros2_messages(str(path), topics=["/servo/states"]))
    assert len(decoded) >= 30  # ~1 s at 50 Hz (the first ones may predate discovery)
    first = decoded[0].ros_msg
    assert [s.name for s in first.servos] == ["screw", "pawl", "righting", "steering"]
    log_times = [m.log_time_ns for m in decoded]
    assert log_times == sorted(log_times)
    # Byte for byte what crossed DDS: the decoded stamps are ones the probe also received.
    probe_stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in seen}
    recorded_stamps = {
        (m.ros_msg.header.stamp.sec, m.ros_msg.header.stamp.nanosec) for m in decoded
    }
    assert len(recorded_stamps & probe_stamps) >= 30
