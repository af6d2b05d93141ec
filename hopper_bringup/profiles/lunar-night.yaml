# rclpy-only launch profile: the lunar profile shortened to an evening, a night and a morning at
# the lunar equator (19 of the lunation's 29.5 days); tests/system/test_lunation.py.
extends: lunar
description: hopper stack on the simulator, a lunar night at the equator
parameter_files: [common.yaml, mission.yaml, sim.yaml, lunar.yaml, lunar-night.yaml]
