# Commands for several servos, sent together (one SYNC_WRITE on the bus where possible).
# Published on change by the cycle and steering nodes. header.stamp: when the command was made.
# Invariant: each id appears at most once.
std_msgs/Header header
ServoCommand[] commands
Authenticator auth             # signed by the publishing node's key (docs/authorisation.md)
