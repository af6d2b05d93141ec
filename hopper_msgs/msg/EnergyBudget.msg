# Energy budget from the power monitor, 1 Hz: can the robot afford the next hop, and when.
# The verdict (hop_allowed, reason, time_to_next_hop) is the onboard energy planner's
# (hopper_core.lunar.gate.HopGate: the pack's temperature limits, this per-hop budget, then hop /
# wait / hibernate from the sun at the site); the energies are the per-hop budget's.
uint8 DECISION_UNKNOWN=0       # the planner was not asked (the charge unknown, the pack too cold)
uint8 DECISION_HOP=1
uint8 DECISION_WAIT=2
uint8 DECISION_HIBERNATE=3     # the cycle discharges a held spring and asks the board to hibernate
std_msgs/Header header
float64 energy_per_hop         # J drawn from the battery to charge the spring for one hop at charge_level
float64 charge_level           # 0..1, the charge level energy_per_hop is computed for
float64 spring_energy          # J stored in the spring at that charge level
float64 battery_energy         # J available above the battery's reserve
float64 solar_power            # W currently harvested
float64 load_power             # W currently drawn by the electronics (servos, computer, radio)
float64 net_power              # W = solar_power - load_power, positive = battery charging
float64 time_to_next_hop       # s of the node clock until a hop is allowed (the planner's until); 0 = now; inf = not foreseen
uint32 hops_available          # whole hops the battery above reserve pays for now
bool hop_allowed               # the planner says hop and the battery above reserve pays energy_per_hop
uint8 decision                 # DECISION_*: the planner's hop / wait / hibernate
string reason                  # why not, in words (the planner's decision or the pack's limit); empty when allowed
Authenticator auth             # signed by the publishing node's key (docs/authorisation.md)
