# Overlay of profile "lunar-night" (after lunar.yaml): the lunation shortened to a lunar evening,
# the night and the next morning at the equator (tests/system/test_lunation.py), from two days
# before the sunset of 2026-01-11 to two days after the dawn of 2026-01-25.
/**/sim_node:
  ros__parameters:
    site_epoch_utc: "2026-01-09T00:00:00Z"   # UTC at the start: local 16:18, the lunar afternoon
    duration_s: 1728000.0          # s of sim time: the mission's end and a day more, so the mission ends first

/**/power_monitor:
  ros__parameters:
    site:
      epoch_utc: "2026-01-09T00:00:00Z"   # UTC at the clock's zero: the world's epoch

/**/mission:
  ros__parameters:
    end_after_s: 1641600.0         # s of node clock (19 d), then the mission is over
