# Parameters of the simulated robot and the nodes running against it (profile "sim").
sim_node:
  ros__parameters:
    servo_ids: [1, 2, 3, 4]
    servo_names: [screw, pawl, righting, steering]
    servo_modes: [1, 0, 0, 0]      # 0 joint, 1 wheel (the screw motor turns endlessly)
    physics_rate_hz: 1000.0        # Hz, a whole multiple of servo_rate_hz
    servo_rate_hz: 50.0            # Hz of simulated time
    board_rate_hz: 20.0            # Hz of simulated time
    time_scale: 1.0                # simulated seconds per wall second
    duration_s: 0.0                # s of simulated time; 0 = run until stopped

monitor:
  ros__parameters:
    servo_rate_hz: 50.0
    board_rate_hz: 20.0
    stale_after_s: 0.5
    diagnostics_period_s: 1.0
