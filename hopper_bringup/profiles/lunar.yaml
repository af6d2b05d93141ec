# rclpy-only launch profile: the sim profile's graph flying a whole lunation at a lunar site
# (docs/lunar-day.md). The simulator leaps while the robot rests and plays each hop in full.
#   scripts/lunar.sh (make lunar)
extends: sim
description: hopper stack on the simulator, a lunation at the lunar equator
parameter_files: [common.yaml, mission.yaml, sim.yaml, lunar.yaml]  # in hopper_bringup/config
parameters:
  cycle.event_log: out/lunar/events.jsonl
