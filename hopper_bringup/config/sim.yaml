# Parameters of the simulated robot and the nodes running against it (profile "sim").
/**/sim_node:
  ros__parameters:
    servo_ids: [1, 2, 3, 4]
    servo_names: [screw, pawl, righting, steering]
    servo_modes: [1, 0, 0, 0]      # 0 joint, 1 wheel (the screw motor turns endlessly)
    physics_rate_hz: 1000.0        # Hz, a whole multiple of servo_rate_hz
    servo_rate_hz: 50.0            # Hz of simulated time
    board_rate_hz: 20.0            # Hz of simulated time
    time_scale: 4.0                # simulated seconds per wall second
    duration_s: 0.0                # s of simulated time; 0 = run until stopped
    stroke_time_s: 10.0            # s, nut end stop to end stop at no-load screw speed
    pawl_trip_rad: 0.6             # rad, pawl servo angle that trips the pawl
    righting_angle_rad: 2.0        # rad, righting servo angle that rights the robot
    gravity_mps2: 9.81             # m/s^2
    mu_s: 1.1                      # foot on ground, static (the paper's value)
    mu_d: 0.7                      # dynamic
    initial_soc: 0.8               # battery state of charge at start
    solar_power_w: 1.0             # W from the panel
    params_file: ""                # mechanism parameters; "" = hopper_core's packaged file

/**/monitor:
  ros__parameters:
    servo_rate_hz: 50.0
    board_rate_hz: 20.0
    stale_after_s: 0.5
    diagnostics_period_s: 1.0

/**/power_monitor:
  ros__parameters:
    battery:
      cells: 2                     # 2S LiPo, 7.4 V nominal
      capacity_ah: 1.0             # Ah
      internal_resistance_ohm: 0.06
    solar:
      area_m2: 0.018               # m^2 of cells on the trunk
      efficiency: 0.20
    budget:
      spring_energy_full_j: 0.0    # J in the springs at charge level 1; 0 = from the mechanism model
      charge_efficiency: 0.25      # battery -> spring
      charge_time_s: 60.0          # s at charge level 1
      electronics_power_w: 0.8     # W while charging
      reserve_fraction: 0.2        # state of charge kept for righting and radio
    charge_level: 1.0
    publish_rate_hz: 1.0           # Hz
    params_file: ""                # mechanism parameters (spring energy); "" = packaged

/**/cycle:
  ros__parameters:
    screw_id: 1
    pawl_id: 2
    righting_id: 3
    steering_id: 4
    screw_speed_rad_s: 5.8178      # rad/s, the CDS5500's no-load speed
    stroke_screw_rad: 58.178       # rad of screw for a full nut stroke (= 5.8178 rad/s x sim stroke_time_s)
    pawl_trip_rad: 0.8             # rad, beyond the sim's 0.6 trip angle
    righting_sweep_rad: 2.3        # rad, beyond the sim's 2.0 righting angle
    steering_ratio: 1.0            # robot yaw per rad of steering servo
    control_rate_hz: 50.0          # Hz
    teleop_timeout_s: 0.5          # s, steady clock
    sensor_timeout_s: 2.0          # s of sim time (0.5 s of wall time at time_scale 4): older = offline
    gravity_mps2: 9.81             # for the takeoff prediction
    mu_s: 1.1
    mu_d: 0.7
    params_file: ""

/**/recorder:
  ros__parameters:
    topics: [servo/states, servo/commands, board/state, hopper/state, hopper/takeoff, power/budget]
    types:
      - hopper_msgs/msg/ServoStates
      - hopper_msgs/msg/ServoCommands
      - hopper_msgs/msg/BoardState
      - hopper_msgs/msg/HopperState
      - hopper_msgs/msg/TakeoffReport
      - hopper_msgs/msg/EnergyBudget
    output_dir: out                # relative to the working directory
    prefix: sim

/**/mission:
  ros__parameters:
    headings: [0.0, 0.8]           # rad: straight ahead, then 46 deg to the left
    charge_levels: [1.0, 0.6]      # a full hop, then a shorter one
    server_timeout_s: 30.0
    hop_timeout_s: 300.0           # s of node time for one hop, goal to result
    start_delay_s: 8.0             # s of sim time (2 s of wall time) before the first hop
