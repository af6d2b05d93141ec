# Structural parameters of the hopper: the paper's Table 1, reconstructed, then fitted.
# Bai, Ge, Chen, Chen, IJARS 9 (2012), doi 10.5772/51930 lost Table 1. Written by
# hopper-model fit --observations paper.yaml --seed 0 --generations 100 --popsize 8
# (cost 4.25036, design checks pass); see
# docs/dynamics.md. Frames and angle conventions: hopper_core/mechanism/linkage.py.
schema: hopper-params/1
parameters:
  foot:
    sole_length: {value: 0.16, unit: "m", source: "reconstructed: kangaroo-like long hind foot, heel joint H to toe; sized so the robot is ~0.2 m long"}
    ankle_distance: {value: 0.0239347708, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
    ankle_elevation: {value: 13.9473752, unit: "deg", source: "fitted: hopper-model fit (seed 0)"}
    gear_pivot_distance: {value: 0.0374095871, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
    gear_pivot_elevation: {value: 34.4961314, unit: "deg", source: "fitted: hopper-model fit (seed 0)"}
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
    gear_distance: {value: 0.0168373077, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
    total_length: {value: 0.2, unit: "m", source: "reconstructed: trunk carries electronics, battery, solar cells and two 60 g servos (paper \u00a75)"}
    mass: {value: 0.8, unit: "kg", source: "reconstructed: trunk carries electronics, battery, solar cells and two 60 g servos (paper \u00a75); masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.00238523361, unit: "kg*m^2", source: "derived: trunk box second moment shifted to the COM (fit)"}
    com_distance: {value: 0.0860288936, unit: "m", source: "fitted: hopper-model fit (seed 0); COM inside the trunk box"}
    com_angle: {value: 13.2291918, unit: "deg", source: "fitted: hopper-model fit (seed 0); COM inside the trunk box"}
  bar5:
    length_discharged: {value: 0.0647849, unit: "m", source: "reconstructed: the power screw's retracted end, half the charged length; the extension springs keep their preload there"}
    length_charged: {value: 0.12957, unit: "m", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    mass: {value: 0.0909091, unit: "kg", source: "reconstructed: power-screw bar with nut and motor 5'''; masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.000127184, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.038871, unit: "m", source: "reconstructed: power-screw bar with nut and motor 5'''"}
    com_angle: {value: 0, unit: "deg", source: "reconstructed: power-screw bar with nut and motor 5'''"}
  bar6:
    length: {value: 0.0918829494, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
    mass: {value: 0.0727273, unit: "kg", source: "reconstructed: closing bar with the spring extension 6''; masses sum to the prototype's 1.3 kg"}
    inertia: {value: 0.000176589, unit: "kg*m^2", source: "reconstructed: uniform bar/plate of this mass and length"}
    com_distance: {value: 0.085348, unit: "m", source: "reconstructed: closing bar with the spring extension 6''"}
    com_angle: {value: 0, unit: "deg", source: "reconstructed: closing bar with the spring extension 6''"}
    extension_length: {value: 0.118168855, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
    extension_angle: {value: -0.702138372, unit: "deg", source: "fitted: hopper-model fit (seed 0)"}
  gears:
    ratio_2_6: {value: 0.333333, unit: "1", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    ratio_3_5: {value: 3, unit: "1", source: "fitted (kinematics): gear ratios i2 = 1/i1 and bar lengths chosen so the trunk moves in near-translation (paper Fig. 4)"}
    phase_2_6: {value: 50.6718694, unit: "deg", source: "fitted: hopper-model fit (seed 0)"}
    phase_3_5: {value: -494.954831, unit: "deg", source: "fitted: hopper-model fit (seed 0)"}
  pawl:
    lock_angle: {value: 122.518476, unit: "deg", source: "fitted: hopper-model fit (seed 0)"}
  spring:
    count: {value: 2, unit: "1", source: "paper: 'the springs' on both sides of the sagittal plane (two)"}
    stiffness: {value: 250.972838, unit: "N/m", source: "fitted: hopper-model fit (seed 0)"}
    free_length: {value: 0.100119985, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
  assembly:
    shank_hint: {value: 19.5396, unit: "deg", source: "assembly branch: crouch angle guess that selects the linkage's assembly mode"}
    trunk_hint: {value: 41.459, unit: "deg", source: "fitted: chosen with the other 'fitted' entries to reproduce the paper's headline takeoff (see docs/dynamics.md)"}
design:
  spring:
    material: {value: "music_wire", unit: "-", source: "reconstructed: ASTM A228 music wire, the usual small extension-spring wire"}
    wire_diameter: {value: 0.00134867, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
    mean_coil_diameter: {value: 0.0121128, unit: "m", source: "fitted: hopper-model fit (seed 0)"}
  gears:
    material: {value: "steel", unit: "-", source: "reconstructed: hardened-steel gears on the aluminium bars (paper \u00a75 names aluminium for the parts)"}
    face_width_max: {value: 0.008, unit: "m", source: "reconstructed: room between the leg's side plates"}
    pressure_angle: {value: 20, unit: "deg", source: "reconstructed: standard 20 deg full-depth involute"}
  screw:
    lead: {value: 0.002, unit: "m", source: "reconstructed: Tr8x2 trapezoidal power screw"}
    efficiency: {value: 0.35, unit: "1", source: "reconstructed: trapezoidal screw, steel on bronze (Shigley \u00a78-2, f ~ 0.15)"}
  envelope:
    foot_height: {value: 0.03, unit: "m", source: "reconstructed: foot body height above the sole"}
    bar_width: {value: 0.02, unit: "m", source: "reconstructed: width of the leg bars"}
    trunk_height: {value: 0.06, unit: "m", source: "reconstructed: trunk box (battery, controller, servos) across bar 4"}
