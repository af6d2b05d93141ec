# Parameters of the hopper on its hardware (profile "robot"), after servo_driver.yaml and
# board_link.yaml. Devices by udev id, so a replug (or another USB port) finds them again.
/**/servo_driver:
  ros__parameters:
    port: /dev/serial/by-id/usb-hopper-servo-bus   # the half-duplex CDS5500 adapter
/**/board_link:
  ros__parameters:
    port: /dev/serial/by-id/usb-hopper-multiflex2   # the board's USB serial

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
      spring_energy_full_j: 0.0    # J at charge level 1; 0 = from the mechanism model
      charge_efficiency: 0.25      # battery -> spring
      charge_time_s: 60.0          # s at charge level 1
      electronics_power_w: 0.8     # W while charging
      reserve_fraction: 0.2        # state of charge kept for righting and radio
    charge_level: 1.0
    publish_rate_hz: 1.0           # Hz

/**/cycle:
  ros__parameters:
    screw_id: 1
    pawl_id: 2
    righting_id: 3
    steering_id: 4
    screw_speed_rad_s: 5.8178      # rad/s
    # CALIBRATE ON THE ROBOT: screw rotation for the nut's full stroke (end stop to end stop).
    # The value here is the simulator's (10 s at no-load speed); a wrong value misreports the
    # charge level, although the end stops still bound it.
    stroke_screw_rad: 58.178
    pawl_trip_rad: 0.8             # rad, calibrate: past the angle that lifts the pawl
    righting_sweep_rad: 2.3        # rad, calibrate: past the angle that rights the robot
    steering_ratio: 1.0            # robot yaw per rad of steering servo
    control_rate_hz: 50.0
    teleop_timeout_s: 0.5
    sensor_timeout_s: 1.0          # s: board/state or servo/states older than this = offline
    gravity_mps2: 9.81             # 1.62 on the Moon, 3.71 on Mars
    mu_s: 1.1
    mu_d: 0.7
    params_file: ""
