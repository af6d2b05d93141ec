# The issue-3 reconstruction of the paper's Table 1: the packaged hopper.yaml until issue 11.
# Kept (unchanged below this header) as the fit's original start, for the integrator's
# regression test (tests/core/test_dynamics_perf.py) and the README's paper-vs-model table.
# It reproduces the paper's range/apex but is not buildable: it fails five design checks
# (hopper-model design-check --params reconstruction.yaml) and takes off at 55.4 deg.
# Structural parameters of the hopper: the paper's Table 1, reconstructed.
# Bai, Ge, Chen, Chen, IJARS 9 (2012), doi 10.5772/51930 lost Table 1; every value below is
# a reconstruction. 'fitted' values were chosen (once, for the whole file) so that the model
# reproduces the paper's headline takeoff (range ~1 m, apex ~0.3 m, slide ~3 mm at mu_s 1.1 /
# mu_d 0.7, s1(0) = 0.087 m); no test tunes them. Frames and angle conventions:
# hopper_core/mechanism/linkage.py. Total mass 1.3 kg (paper §5).
schema: hopper-params/1
parameters:
  foot:
    sole_length: {value: 0.16, unit: "m", source: "reconstructed: kangaroo-like long hind foot, heel joint H to toe; sized so the robot is ~0.2 m long"}
    ankle_distance: {value: 0.032877, unit: "m", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
    ankle_elevation: {value: 16.2501, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
    gear_pivot_distance: {value: 0.0444972, unit: "m", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    gear_pivot_elevation: {value: 21.2612, unit: "deg", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    mass: {value: 0.136364, unit: "kg", source: "reconstructed: kangaroo-like long hind foot, heel joint H to toe; sized so the robot is ~0.2 m long; masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.000290909, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.08, unit: "m", source: "reconstructed: kangaroo-like long hind foot, heel joint H to toe; sized so the robot is ~0.2 m long"}
    com_elevation: {value: 8, unit: "deg", source: "reconstructed: kangaroo-like long hind foot, heel joint H to toe; sized so the robot is ~0.2 m long"}
  shank:
    length: {value: 0.13, unit: "m", source: "reconstructed: kangaroo proportion (shank the longest leg segment, ~0.8 x foot)"}
    mass: {value: 0.109091, unit: "kg", source: "reconstructed: kangaroo proportion (shank the longest leg segment, ~0.8 x foot); masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.000153636, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.065, unit: "m", source: "reconstructed: kangaroo proportion (shank the longest leg segment, ~0.8 x foot)"}
    com_angle: {value: 0, unit: "deg", source: "reconstructed: kangaroo proportion (shank the longest leg segment, ~0.8 x foot)"}
  thigh:
    length: {value: 0.1, unit: "m", source: "reconstructed: kangaroo proportion (thigh ~0.6 x foot)"}
    mass: {value: 0.0909091, unit: "kg", source: "reconstructed: kangaroo proportion (thigh ~0.6 x foot); masses sum to the prototype's 1.3 kg"}
    inertia: {value: 7.57576e-05, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.05, unit: "m", source: "reconstructed: kangaroo proportion (thigh ~0.6 x foot)"}
    com_angle: {value: 0, unit: "deg", source: "reconstructed: kangaroo proportion (thigh ~0.6 x foot)"}
  trunk:
    gear_distance: {value: 0.0120919, unit: "m", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    total_length: {value: 0.2, unit: "m", source: "reconstructed: trunk carries electronics, battery, solar cells and two 60 g servos (paper §5)"}
    mass: {value: 0.8, unit: "kg", source: "reconstructed: trunk carries electronics, battery, solar cells and two 60 g servos (paper §5); masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.00290667, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.0653996, unit: "m", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
    com_angle: {value: -78.5733, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
  bar5:
    length_discharged: {value: 0.0647849, unit: "m", source: "reconstructed: the power screw's retracted end, half the charged length; the extension springs keep their preload there"}
    length_charged: {value: 0.12957, unit: "m", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    mass: {value: 0.0909091, unit: "kg", source: "reconstructed: power-screw bar with nut and motor 5'''; masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.000127184, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.038871, unit: "m", source: "reconstructed: power-screw bar with nut and motor 5'''"}
    com_angle: {value: 0, unit: "deg", source: "reconstructed: power-screw bar with nut and motor 5'''"}
  bar6:
    length: {value: 0.1, unit: "m", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    mass: {value: 0.0727273, unit: "kg", source: "reconstructed: closing bar with the spring extension 6''; masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.000176589, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.085348, unit: "m", source: "reconstructed: closing bar with the spring extension 6''"}
    com_angle: {value: 0, unit: "deg", source: "reconstructed: closing bar with the spring extension 6''"}
    extension_length: {value: 0.0706959, unit: "m", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
    extension_angle: {value: 0.24501, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
  gears:
    ratio_2_6: {value: 0.333333, unit: "1", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    ratio_3_5: {value: 3, unit: "1", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    phase_2_6: {value: 72.8729, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
    phase_3_5: {value: -485.505, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
  pawl:
    lock_angle: {value: 118.541, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
  spring:
    count: {value: 2, unit: "1", source: "paper: 'the springs' on both sides of the sagittal plane (two)"}
    stiffness: {value: 313.741, unit: "N/m", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
    free_length: {value: 0.0897372, unit: "m", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
  assembly:
    shank_hint: {value: 19.5396, unit: "deg", source: "assembly branch: crouch angle guess that selects the linkage's assembly mode"}
    trunk_hint: {value: 41.459, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
# What the model does not need but a design check does (hopper-model design-check): the
# springs' wire and coil, the gears, the power screw and where each body's mass can sit.
design:
  spring:
    material: {value: music_wire, unit: "-", source: "reconstructed: ASTM A228 music wire, the usual small extension-spring wire"}
    wire_diameter: {value: 0.0012, unit: "m", source: "reconstructed: a stock wire size"}
    mean_coil_diameter: {value: 0.01, unit: "m", source: "reconstructed: fits beside the 20 mm bars"}
  gears:
    material: {value: steel, unit: "-", source: "reconstructed: hardened-steel gears on the aluminium bars (paper §5 names aluminium for the parts)"}
    face_width_max: {value: 0.008, unit: "m", source: "reconstructed: room between the leg's side plates"}
    pressure_angle: {value: 20, unit: "deg", source: "reconstructed: standard 20 deg full-depth involute"}
  screw:
    lead: {value: 0.002, unit: "m", source: "reconstructed: Tr8x2 trapezoidal power screw"}
    efficiency: {value: 0.35, unit: "1", source: "reconstructed: trapezoidal screw, steel on bronze (Shigley §8-2, f ~ 0.15)"}
  envelope:
    foot_height: {value: 0.03, unit: "m", source: "reconstructed: foot body height above the sole"}
    bar_width: {value: 0.02, unit: "m", source: "reconstructed: width of the leg bars"}
    trunk_height: {value: 0.06, unit: "m", source: "reconstructed: trunk box (battery, controller, servos) across bar 4"}
