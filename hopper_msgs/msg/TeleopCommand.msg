# Operator command from the teleop node, 10 Hz while a key/button is held.
# The cycle refuses motion when deadman is false, and aborts a teleoperated motion when no command
# arrived within its timeout (by arrival time: stamps may be on another clock); it drops a message
# whose sequence and stamp are both not newer than the last one (a delayed duplicate).
uint8 ACTION_NONE=0            # heartbeat only: keep the deadman alive
uint8 ACTION_STEER=1           # turn to heading
uint8 ACTION_CHARGE=2          # retract and charge to charge_level, then hold LOCKED
uint8 ACTION_RELEASE=3         # trip the pawl (only when LOCKED)
uint8 ACTION_HOP=4             # steer, charge, release in one go
uint8 ACTION_ABORT=5           # stop the current operation, hold
uint8 ACTION_DISCHARGE=6       # unload the spring safely without jumping
uint8 ACTION_SELF_RIGHT=7

std_msgs/Header header         # stamp: when the operator input was sampled
uint32 sequence                # increments by one per message from one teleop source
uint8 action                   # ACTION_*
float64 heading                # rad, requested yaw in the map frame, counter-clockwise from x
float64 charge_level           # 0..1, requested charge for CHARGE/HOP
bool deadman                   # true while the operator holds the enabling switch
Authenticator auth             # signed by teleop with an operator key (docs/authorisation.md)
