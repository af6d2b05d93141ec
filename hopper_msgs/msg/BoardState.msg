# Raw sensor report of the MultiFLEX2-AVR board (or the simulator standing in for it), ~20 Hz.
# Values are what the board measures; the power monitor turns them into battery/solar state.
# header.stamp: when the host received the report; header.frame_id: "board".

# Digital input bits (digital_inputs).
uint32 DI_PAWL_ENGAGED=1       # ratchet pawl 4' engaged (spring can only be compressed)
uint32 DI_NUT_RETRACTED=2      # nut 5'' at its end stop near motor 5''' (step 1 done)
uint32 DI_NUT_EXTENDED=4       # nut 5'' at its far end stop (full charge)
uint32 DI_FOOT_CONTACT=8       # foot switch: bar 1 on the ground
uint32 DI_UPRIGHT=16           # tilt switch: robot standing on its foot

# Digital output bits (digital_outputs).
uint32 DO_CAMERA_POWER=1
uint32 DO_LED_STATUS=2
uint32 DO_LED_FAULT=4
uint32 DO_POWER_CUT=8          # companion computer and servos switched off: the board hibernates (set by the board only, HIBERNATE)
uint32 DO_HEATER=16            # battery heater, switched by the board's thermostat (set by the board only)

# Standard ADC channel names (adc_names); a board may report more.
string ADC_SOLAR_VOLTAGE="solar_voltage"        # V
string ADC_SOLAR_CURRENT="solar_current"        # A
string ADC_BATTERY_VOLTAGE="battery_voltage"    # V
string ADC_BATTERY_CURRENT="battery_current"    # A, positive = charging
string ADC_BATTERY_TEMPERATURE="battery_temperature"  # degC
string ADC_BOARD_TEMPERATURE="board_temperature"      # degC

std_msgs/Header header         # stamp and frame as described at the top of this file
# ADC channels. Invariant: adc_names, adc_raw, adc_values and adc_units have equal length.
string[] adc_names
uint16[] adc_raw               # counts, 10-bit (0..1023), as sampled
float64[] adc_values           # SI value by the board's calibration, in adc_units
string[] adc_units             # "V", "A", "degC"
uint32 digital_inputs          # DI_* bits; they say something only while link_up is true
uint32 digital_outputs         # DO_* bits as last acknowledged by the board
uint32 board_uptime_ms         # board's own clock, ms since its reset
# Link (hopper-link) statistics, counted by the host since the driver started.
bool link_up                   # handshake done and heartbeats arriving
uint8 protocol_version         # negotiated hopper-link version
string firmware_version
uint32 frames_received
uint32 frames_sent
uint32 crc_errors
uint32 timeouts
uint32 retries
uint32 reconnects
float64 round_trip_time        # s, latest heartbeat round trip; NaN before the first
Authenticator auth             # signed by the publishing node's key (docs/authorisation.md)
