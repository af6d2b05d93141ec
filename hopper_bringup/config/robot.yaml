# Overlay of profile "robot" (after common.yaml, servo_driver.yaml, board_link.yaml): the
# devices by udev id, so a replug (or another USB port) finds them again (docs/hardware-io.md).
/**/servo_driver:
  ros__parameters:
    port: /dev/serial/by-id/usb-hopper-servo-bus   # the half-duplex CDS5500 adapter
    auth:                        # docs/authorisation.md: the robot's own keys, never the dev ones
      key_table: ~/.config/hopper/keys/robot-table.yaml   # the keys this robot accepts (0600)
      key_file: ~/.config/hopper/keys/servo_driver.yaml   # this node's own key (role node, 0600)
      counter_dir: ~/.ros/hopper/auth     # counters that survive a restart
/**/board_link:
  ros__parameters:
    port: /dev/serial/by-id/usb-hopper-multiflex2   # the board's USB serial
    auth:                        # docs/authorisation.md: the robot's own keys, never the dev ones
      key_table: ~/.config/hopper/keys/robot-table.yaml   # the keys this robot accepts (0600)
      key_file: ~/.config/hopper/keys/board_link.yaml   # this node's own key (role node, 0600)
      counter_dir: ~/.ros/hopper/auth     # counters that survive a restart
/**/cycle:
  ros__parameters:
    state_file: ~/.ros/hopper/cycle_state.json   # survives a restart (docs/supervision.md)
    event_log: ~/.ros/hopper/events.jsonl        # fsync'd JSON lines, rotated
    auth:                        # docs/authorisation.md: the robot's own keys, never the dev ones
      key_table: ~/.config/hopper/keys/robot-table.yaml   # the keys this robot accepts (0600)
      key_file: ~/.config/hopper/keys/cycle.yaml   # this node's own key (role node, 0600)
      counter_dir: ~/.ros/hopper/auth     # counters that survive a restart
/**/power_monitor:
  ros__parameters:
    state_file: ~/.ros/hopper/power_state.json   # the harvest total survives a restart
    site:
      epoch_utc: "1970-01-01T00:00:00Z"   # the robot's clock is UTC (Unix time): its zero
    auth:                        # docs/authorisation.md: the robot's own keys, never the dev ones
      key_table: ~/.config/hopper/keys/robot-table.yaml   # the keys this robot accepts (0600)
      key_file: ~/.config/hopper/keys/power_monitor.yaml   # this node's own key (role node, 0600)
      counter_dir: ~/.ros/hopper/auth     # counters that survive a restart
/**/monitor:
  ros__parameters:
    auth:                        # docs/authorisation.md: the robot's own keys, never the dev ones
      key_table: ~/.config/hopper/keys/robot-table.yaml   # the keys this robot accepts (0600)
      counter_dir: ~/.ros/hopper/auth     # counters that survive a restart
