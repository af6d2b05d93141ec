# Solar panel state from the power monitor, 1 Hz. header.frame_id: "solar_panel".
std_msgs/Header header
float64 voltage                # V at the panel terminals
float64 current                # A into the charger, >= 0
float64 power                  # W = voltage * current
float64 irradiance             # W/m^2, estimated from power and panel model; NaN when unknown
float64 temperature            # degC, panel (or board) temperature; NaN when unknown
float64 harvested_energy       # J harvested since the monitor started
bool charging                  # the panel currently delivers power to the battery
