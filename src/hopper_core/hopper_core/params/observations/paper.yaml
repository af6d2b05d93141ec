# The paper's own figures as observations (Bai, Ge, Chen, Chen, IJARS 9, 2012,
# doi 10.5772/51930). A lab replaces this with what it measures on its own robot: any hop
# (charge 0..1, gravity m/s^2, mu_s, mu_d) and any metric of hopper_core.dynamics.fit.METRICS
# as a value +- tolerance and/or lower/upper bounds (SI units, angles in deg).
# Fig. 8's friction sweep is read at the paper's friction ratio mu_d/mu_s = 0.7/1.1.
# The total mass (1.3 kg, paper §5) is a design check, not an observation.
# hard_lower/hard_upper are limits, not targets: outside them a candidate is infeasible (like a
# failed design check). They are the figures tests/core asserts of the shipped file (paper
# bands, Fig. 5's force shapes, the trunk's near-translation, Fig. 8's threshold); the soft
# bounds sit inside them so the optimum keeps a margin.
schema: hopper-observations/1
hops:
  - name: paper (Earth, mu_s 1.1, mu_d 0.7)
    charge: 1.0
    gravity: 9.81
    mu_s: 1.1
    mu_d: 0.7
    observed:
      range_m: {value: 1.0, tolerance: 0.1, hard_lower: 0.9, hard_upper: 1.1, source: "abstract, §5: 'about 1 m'"}
      apex_m: {value: 0.3, tolerance: 0.03, hard_lower: 0.27, hard_upper: 0.33, source: "abstract, §5: 'about 0.3 m'"}
      takeoff_angle_deg: {value: 50.2, tolerance: 2.0, hard_lower: 48.0, hard_upper: 52.0, source: "atan(4 apex / range) of the two figures above"}
      slide_m: {value: 0.003, tolerance: 0.001, lower: 0.001, upper: 0.004, hard_lower: 0.001, hard_upper: 0.004, source: "§5: prototype slide about 3 mm; model Fig. 7"}
      s1_initial_m: {value: 0.087, tolerance: 0.00435, hard_lower: 0.0827, hard_upper: 0.0913, source: "§4.2, Fig. 6: s1 falls from 0.087 m to 0 (then the foot tilts)"}
      trunk_rotation_deg: {upper: 4.5, tolerance: 0.5, hard_upper: 5.0, source: "Figs. 4, 10: the trunk moves in near-translation (hard: < 5 deg; soft 4.5 for a margin)"}
      normal_force_rise: {lower: 1.2, tolerance: 0.1, source: "Fig. 5: Fn low at the onset, rising to the end of takeoff (read: peak at least 20 % above the onset)"}
      tangential_force_onset: {upper: 0.2, tolerance: 0.05, hard_upper: 0.25, source: "Fig. 5: the driving force rises nonlinearly from a low onset (read: Ft at the onset below 25 % of its peak; soft 20 %)"}
      tangential_force_peak_time: {lower: 0.65, tolerance: 0.05, hard_lower: 0.6, source: "Fig. 5: the driving force peaks late in the takeoff (read: after 60 % of the stance; soft 65 %)"}
      liftoff_tilt_deg: {lower: 1.0, tolerance: 0.5, hard_lower: 0.6, source: "§4.2, §5, Figs. 4, 6, 10: the foot 'experiences obvious sliding and tilting near the end of takeoff' and 'tilts up when the prototype is about to leave the ground' (read: at least 1 deg; hard: 0.6 deg, a foot clearly tilted)"}
      landing_x_m: {lower: 0.8, tolerance: 0.1, hard_lower: 0.7, source: "abstract, §5, Fig. 10: the prototype jumps about 1 m, so its foot first touches down a hop away (not right after liftoff)"}
      scuffs: {upper: 0, tolerance: 1, hard_upper: 0, source: "abstract, §5, Fig. 10: a clean hop, the foot does not strike the ground again on the way up (the model's legs swing freely after liftoff; such a strike is a scuff, LandingState.scuffs)"}
  - name: Fig. 8 threshold, slide within 4 mm at mu_s 1.0
    charge: 1.0
    gravity: 9.81
    mu_s: 1.0
    mu_d: 0.63636
    observed:
      slide_m: {upper: 0.0038, tolerance: 0.0005, hard_upper: 0.004, source: "Fig. 8: max slide <= 4 mm needs mu_s >= 1 (hard: 4 mm; soft 3.8 mm for a margin)"}
  - name: Fig. 8 threshold, slide beyond 4 mm at mu_s 0.97
    charge: 1.0
    gravity: 9.81
    mu_s: 0.97
    mu_d: 0.61727
    observed:
      slide_m: {lower: 0.0042, tolerance: 0.001, hard_lower: 0.004, source: "Fig. 8 threshold at mu_s = 1 (within 0.03): beyond 4 mm below about 0.97 (soft 4.2 mm)"}
