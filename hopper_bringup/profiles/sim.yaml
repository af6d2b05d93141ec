# rclpy-only launch profile: the simulator standing in for the hardware, the onboard nodes, and
# a mission of hops. Used by `make run` and CI; launch/sim.launch.py starts the same graph.
description: hopper stack on the simulator
use_sim_time: true          # every node but the clock source runs on the sim's /clock
parameter_files: [common.yaml, mission.yaml, sim.yaml]  # in hopper_bringup/config (or absolute paths)
parameters:                 # applied after the parameter files
  cycle.state_file: "{run_dir}/cycle_state.json"  # a fresh robot per run
  power_monitor.state_file: "{run_dir}/power_state.json"
  cycle.event_log: out/events.jsonl  # beside the run's bag (relative to the working directory)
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
  - name: cycle
    package: hopper_control
    executable: cycle
    class: hopper_control.cycle:CycleNode
  - name: recorder
    package: hopper_bringup
    executable: recorder
    class: hopper_bringup.recorder:RecorderNode
  - name: mission
    package: hopper_bringup
    executable: mission
    class: hopper_bringup.mission:MissionNode
    required: true          # the main job: when the hops are done, the run ends
