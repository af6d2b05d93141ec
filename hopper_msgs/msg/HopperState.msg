# State of the hopping cycle, published by the cycle node at 20 Hz and on every change.
# header.frame_id: "base_link". Phases follow the paper's operation cycle (Section 2.2).

# Phase of the operation cycle.
uint8 PHASE_UNKNOWN=0
uint8 PHASE_IDLE=1             # landed, upright, spring discharged; ready to retract
uint8 PHASE_RETRACT=2          # step (1): nut 5'' moves to motor 5''', linkage crouches
uint8 PHASE_CHARGE=3           # step (2): pawl engaged, nut extends bar 5, spring charges
uint8 PHASE_LOCKED=4           # armed: spring charged and held by the pawl; release allowed
uint8 PHASE_RELEASE=5          # pawl being tripped by motor 4''
uint8 PHASE_TAKEOFF=6          # spring driving, foot on the ground (stick/slide/tilt)
uint8 PHASE_FLIGHT=7           # ballistic, no ground contact
uint8 PHASE_LANDING=8          # touchdown impact until rest
uint8 PHASE_SELF_RIGHTING=9    # righting servo turning the robot onto its foot
uint8 PHASE_STEERING=10        # steering servo pointing the robot to the requested heading
uint8 PHASE_DISCHARGE=11       # safe unload of a charged spring without jumping
uint8 PHASE_FAULT=12           # stopped; fault_code/fault_text say why

# Topology of the mechanism with bar 1 (foot) as frame, and its degrees of freedom.
uint8 TOPOLOGY_UNKNOWN=0
uint8 TOPOLOGY_6R_1P_2G=1      # retract / landed: 2 DOF
uint8 TOPOLOGY_4R_1P_1G=2      # charge: 1 DOF (pawl engaged)
uint8 TOPOLOGY_4R_1G=3         # locked: 0 DOF
uint8 TOPOLOGY_6R_2G=4         # takeoff to landing: 1 DOF (3 DOF of motion with slide and tilt)

# Fault codes (fault_code); 0 = no fault.
uint16 FAULT_NONE=0
uint16 FAULT_SERVO_OFFLINE=1
uint16 FAULT_SERVO_ALARM=2
uint16 FAULT_BOARD_LINK=3
uint16 FAULT_BATTERY_LOW=4
uint16 FAULT_OVERTEMPERATURE=5
uint16 FAULT_CHARGE_TIMEOUT=6
uint16 FAULT_PAWL=7            # pawl state disagrees with the phase
uint16 FAULT_SELF_RIGHTING=8
uint16 FAULT_INTERNAL=99

std_msgs/Header header         # stamp and frame as described at the top of this file
uint8 phase                    # PHASE_*
uint8 topology                 # TOPOLOGY_*
string topology_name           # e.g. "6R-2G"
uint8 dof                      # mechanism DOF with bar 1 as frame
float64 charge_level           # 0..1, fraction of full spring charge (bar-5 length between its stops)
float64 spring_energy          # J stored in the springs
float64 bar5_length            # m, length of bar 5 set by the power screw
bool pawl_engaged              # ratchet pawl 4' engaged (BoardState DI_PAWL_ENGAGED)
bool upright                   # standing on its foot
bool foot_contact              # foot on the ground
float64 heading                # rad, yaw of the robot in the map frame, counter-clockwise from x
float64 heading_reach_min      # rad, lowest heading the steering servo can turn the robot to
                               # from where it stands now (unwrapped about heading; NaN unknown)
float64 heading_reach_max      # rad, highest such heading (a hop goal outside is refused)
float64 range_reach_min        # m, shortest distance a TARGET_RANGE hop goal can ask for (the
                               # stand point after the landing's tumble and righting, or the COM
                               # range without the landing model: Hop.action `range`); NaN until
                               # the cycle knows it (its first range plan, or a kept rest table)
float64 range_reach_max        # m, longest such distance (inside the interval the rest planner
                               # may still refuse a gap between its smooth branches, with words)
uint32 hop_count               # hops since start
uint16 fault_code              # FAULT_*
string fault_text              # human-readable fault, empty when none
