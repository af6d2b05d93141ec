# Energy budget from the power monitor, 1 Hz: can the robot afford the next hop, and when.
std_msgs/Header header
float64 energy_per_hop         # J drawn from the battery to charge the spring for one hop at charge_level
float64 charge_level           # 0..1, the charge level energy_per_hop is computed for
float64 spring_energy          # J stored in the spring at that charge level
float64 battery_energy         # J available above the battery's reserve
float64 solar_power            # W currently harvested
float64 load_power             # W currently drawn by the electronics (servos, computer, radio)
float64 net_power              # W = solar_power - load_power, positive = battery charging
float64 time_to_next_hop       # s until energy allows a hop; 0 = now; inf = never at current net power
uint32 hops_available          # whole hops the battery above reserve pays for now
bool hop_allowed               # battery above reserve and energy_per_hop available
string reason                  # why a hop is not allowed (empty when allowed)
