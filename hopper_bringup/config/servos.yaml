# CDS5500 calibration of the hopper's servo bus (read by servo_driver, parameter
# calibration_file). Angles in rad in the calibrated joint frame: raw = offset + direction * joint,
# raw measured about the servo's centre tick 512 (counter-clockwise positive). Limits are the
# calibrated joint limits; the driver writes them as the EEPROM angle limits (joint mode) and
# refuses goals outside them. Settings the driver keeps applied (re-applied after a brownout):
# compliance margin/slope, acceleration/deceleration, punch (RAM); return delay, temperature
# and voltage limits, max torque, alarm shutdown (EEPROM, written only when they differ).
servos:
  - id: 1
    name: screw            # power-screw motor 5''' charging the spring: endless rotation
    mode: wheel
    direction: 1
    max_speed: 5.8         # rad/s, no-load speed at 7.4 V
    max_torque: 1.0
    acceleration: 40
    deceleration: 40
    compliance_margin: 1
    return_delay_us: 20
  - id: 2
    name: pawl             # pawl trip 4'': 0 = pawl engaged, positive = tripping
    mode: joint
    offset: 0.0
    direction: 1
    min_angle: -0.35
    max_angle: 0.9
    max_speed: 5.8
    compliance_margin: 1
    acceleration: 0        # unlimited: the trip must be fast
    deceleration: 0
    return_delay_us: 20
  - id: 3
    name: righting         # self-righting arm
    mode: joint
    offset: 0.0
    direction: -1
    min_angle: -2.5
    max_angle: 2.5
    max_speed: 4.0
    compliance_margin: 1
    return_delay_us: 20
  - id: 4
    name: steering         # steering (yaw before a takeoff)
    mode: joint
    offset: 0.0
    direction: 1
    min_angle: -1.2
    max_angle: 1.2
    max_speed: 3.0
    compliance_margin: 1
    return_delay_us: 20
