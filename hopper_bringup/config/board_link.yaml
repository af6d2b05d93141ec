/**/board_link:
  ros__parameters:
    autostart: true
    port: /dev/serial/by-id/usb-hopper-multiflex2   # the board's USB serial, by id
    baud: 115200                 # bps
    step_rate_hz: 100.0          # Hz, link poll on a port without a descriptor (else on bytes and timers)
    publish_rate_hz: 10.0        # Hz, board/state; a switch, output or link change also at once
    heartbeat_period_s: 0.1      # s
    hello_period_s: 0.2          # s
    link_timeout_s: 0.3          # s without a frame from the board -> link down
    ack_timeout_s: 0.05          # s per try of an acknowledged command
    retries: 3
    reconnect_min_s: 0.1         # s
    reconnect_max_s: 0.5         # s
    diagnostics_period_s: 1.0    # s
    frame_id: board
