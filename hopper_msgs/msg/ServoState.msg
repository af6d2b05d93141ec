# State of one CDS5500 smart servo, read from its control table and converted to SI units.
# Angles are in the servo's calibrated joint frame (offset and direction from the calibration
# YAML applied): 0 rad = calibrated zero, positive = the joint's positive direction.

# Operating mode (CW/CCW angle limits): joint = position control, wheel = endless rotation.
uint8 MODE_JOINT=0
uint8 MODE_WHEEL=1

# Status error bits, as in the CDS5500/protocol 1.0 status packet error byte.
uint8 ERROR_INPUT_VOLTAGE=1
uint8 ERROR_ANGLE_LIMIT=2
uint8 ERROR_OVERHEATING=4
uint8 ERROR_RANGE=8
uint8 ERROR_CHECKSUM=16
uint8 ERROR_OVERLOAD=32
uint8 ERROR_INSTRUCTION=64

uint8 id                       # bus ID, 0..253
string name                    # joint name from the configuration, e.g. "screw", "pawl", "righting", "steering"
uint8 mode                     # MODE_*
bool online                    # false when the servo did not answer its latest poll (fields below are stale)
bool torque_enabled            # torque enable register (24); false after a brownout until re-applied
bool moving                    # moving register (46)
float64 position               # rad, calibrated joint angle; NaN in wheel mode (not addressable) or offline
float64 velocity               # rad/s, calibrated direction; NaN when unknown
float64 load                   # fraction of max torque, -1..1, sign = direction; NaN when unknown
float64 voltage                # V, supply voltage at the servo; NaN when unknown
float64 temperature            # degC, internal temperature; NaN when unknown
uint16 raw_position            # ticks 0..1023 over 0..300 deg, as read (before calibration)
uint8 error                    # latest status error byte, ERROR_* bits; 0 = no alarm
builtin_interfaces/Time stamp  # when the fast fields (position, velocity, load) were read
builtin_interfaces/Time slow_stamp  # when the slow fields (voltage, temperature) were read
