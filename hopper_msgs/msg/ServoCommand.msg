# One command to one servo. Angles in the calibrated joint frame (see ServoState).
# A command is refused, with a reason on the driver's log and diagnostics, when the id is not
# configured, a value is NaN/inf, or a goal lies outside the calibrated limits.

uint8 MODE_JOINT=0             # goal = position (rad), speed = max speed (rad/s, 0 = no speed control)
uint8 MODE_WHEEL=1             # goal = signed velocity (rad/s, clipped to the no-load speed), speed ignored

uint8 id                       # bus ID, 0..253
uint8 mode                     # MODE_*; a change of mode is an EEPROM write (the driver allows ~30 ms)
float64 goal                   # rad (joint) or rad/s (wheel)
float64 speed                  # rad/s, joint mode only; 0 = full speed
float64 torque_limit           # fraction 0..1 of max torque; NaN = leave unchanged
bool torque_enable             # false = free the servo (goal ignored)
