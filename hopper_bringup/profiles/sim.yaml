# rclpy-only launch profile: the simulator standing in for the hardware, plus the onboard nodes.
# Used by `make run` and CI; launch/sim.launch.py starts the same graph with ros2 launch.
description: hopper stack on the simulator
use_sim_time: true          # every node but the clock source runs on the sim's /clock
parameter_files: [sim.yaml] # in hopper_bringup/config (or absolute paths)
nodes:
  - name: sim_node
    package: hopper_sim
    executable: sim_node
    class: hopper_sim.sim_node:SimNode
    clock_source: true      # publishes /clock, so it keeps wall time itself
    required: true          # when it exits (duration_s reached), the launcher stops the rest
  - name: monitor
    package: hopper_control
    executable: monitor
    class: hopper_control.monitor:MonitorNode
  - name: power_monitor
    package: hopper_control
    executable: power_monitor
    class: hopper_control.power_monitor:PowerMonitorNode
