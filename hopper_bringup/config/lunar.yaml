# Overlay of profile "lunar" (after common.yaml, mission.yaml, sim.yaml): a whole lunation at a
# lunar site on the real nodes (docs/lunar-day.md, "A lunation on the real nodes"). The site and
# its epoch are the same for the world (sim_node.site_*) and the planner (power_monitor.site.*).
/**/sim_node:
  ros__parameters:
    time_scale: 20.0               # simulated seconds per wall second while a hop plays (at 50x the mission, fed 1000 hopper/state a wall second, fell 30 s behind its clock)
    leap_step_s: 1800.0            # s: at rest, with the next hop (or the wake) a while away, sim time leaps in steps of this
    leap_min_s: 120.0              # s: shorter waits are played at full rate
    rest_step_s: 60.0              # s, the world's rest step inside a leap (pack, panel, heat)
    sample_period_s: 1800.0        # s of sim time between the world's ledger rows
    world_log: out/lunar/world.jsonl   # the world's ledger rows, for scripts/lunar_report.py
    duration_s: 2678400.0          # s of sim time (31 d): the mission's end and a day more, so the mission (end_after_s) ends first
    gravity_mps2: 1.62             # m/s^2, the Moon
    site_body: moon                # the site: the lunar equator at 0 E
    site_latitude_deg: 0.0         # deg north
    site_longitude_deg: 0.0        # deg east
    site_epoch_utc: "2026-01-01T00:00:00Z"   # UTC at the start: local 09:50 on a lunar morning
    initial_soc: 0.8               # battery state of charge at start
    initial_temperature_c: 20.0    # degC of the pack and the shell at the start
    # The landing model is off on the Moon (the cycle's odometry_from_rest below agrees): at
    # 1.62 m/s^2 its rest is chaotic in the charge at the scale of the cycle's charge error,
    # so the cycle's predicted rest and the world's differ, in pose and in whether the arm can
    # right it. With it on, a lunation at charge 0.9 (the widest stretch the model rights
    # throughout) faulted on an unrightable rest at hop 12 (docs/dynamics.md, "The Moon").
    tumble_to_rest: false

/**/power_monitor:
  ros__parameters:
    battery:
      max_dt_s: 1800.0             # s: the leap's one board report per step is integrated (constant current)
    solar:
      max_dt_s: 1800.0             # s, as battery.max_dt_s
    site:
      body: moon
      latitude_deg: 0.0            # deg north
      longitude_deg: 0.0           # deg east
      epoch_utc: "2026-01-01T00:00:00Z"   # UTC at the clock's zero: the world's epoch
    planner:
      min_hop_interval_s: 43200.0  # s: a hop every 12 h at most (a lunar day holds some 28)
      awake_power_w: 3.4           # W: what the simulated robot draws awake at rest, the electronics' 0.10 A and four servos holding torque (0.09 A each) at 7.4 V; the planner's own default (0.8 W) counts the electronics alone, and a lunation planned on it emptied the pack by day and charged a spring it could not release

/**/cycle:
  ros__parameters:
    gravity_mps2: 1.62             # for the takeoff prediction, the Moon's
    odometry_from_rest: false      # as the world's tumble_to_rest above: by the COM range
    sensor_timeout_s: 10.0         # s of wall time (steady clock), its most: a month of leaps on a shared machine starves the cycle for seconds now and then (5 s faulted it at a dawn)

/**/mission:
  ros__parameters:
    # A goal some 60 hops east, hopped toward as the sun allows until the lunation ends.
    headings: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
               0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    charge_levels: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
                    1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
                    1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    energy_wait_max_s: 2600000.0   # s of node clock (30 d): above the night and the empty afternoon before it (hop 16 waited 20 d, day 7.6 to 27.6)
    end_after_s: 2592000.0         # s of node clock (30 d): the lunation (29.53 d) and half a day, then the mission is over (the pack, empty in the night, charges asleep after dawn: the first hop came at day 29.44 in one run)

/**/recorder:
  ros__parameters:
    output_dir: out/lunar          # relative to the working directory
    prefix: lunar
