# Parameters of the nodes around the real drivers in profile "emulated" (the drivers' own
# settings: servo_driver.yaml, board_link.yaml; their ports come from the profile per run).
# The monitor runs on wall time here: the rates it reports are real rates.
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
      spring_energy_full_j: 9.0    # J in the springs at charge level 1
      charge_efficiency: 0.25      # battery -> spring
      charge_time_s: 60.0          # s at charge level 1
      electronics_power_w: 0.8     # W while charging
      reserve_fraction: 0.2        # state of charge kept for righting and radio
    charge_level: 1.0
    publish_rate_hz: 1.0           # Hz
