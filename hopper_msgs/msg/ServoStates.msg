# All servos on one bus, published by the servo driver (or the simulator) at about 50 Hz.
# header.stamp: time of the poll cycle; header.frame_id: the bus name (e.g. "servo_bus").
# Invariant: servos are sorted by id and each id appears once.
std_msgs/Header header
ServoState[] servos
Authenticator auth             # signed by the publishing node's key (docs/authorisation.md)
