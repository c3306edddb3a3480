# How the simulated robot varies: the ONE source of every variability magnitude
# (whisker_sim.variability reads and validates it). A real robot is never the same twice:
#
#   robot   drawn once per robot seed: the manufacturing spread of each whisker module
#   session drawn once per session seed: what changes between two recording sessions
#           (sensor drift, where the object was put, how the head was mounted)
#   trial   drawn per whisk, per arm move or per stage trial
#   noise   sensor noise beside the white part (robot.yaml <rig>.hall.noise_std)
#
# Every magnitude is the standard deviation of a zero-mean Gaussian unless its unit says
# otherwise, and is {value, unit, source}. The unit must be the one the code expects (checked
# at load). source says where the number comes from:
#   paper: ...       stated in one of the two papers (shared/papers)
#   datasheet: ...   typical for the class of part (Hall ICs, industrial arms)
#   estimate: ...    our judgement for hand-made plastic whiskers; not fitted
#   calibrated       scaled by calibration.<rig>.scale, the one number per rig that the
#                    `calibrate` command fits against the paper's headline result
#
# Profiles: `ideal` is the robot without variability (every magnitude 0: the physics
# validation uses it and it reproduces the outputs of a simulator without this file);
# `realistic` is the default of the sim node, the demo and the experiments.

profiles:
  ideal:
    robot: {whisker_length: 0.0, whisker_diameter: 0.0, youngs_modulus: 0.0, rest_curvature: 0.0,
            follicle_stiffness: 0.0, hall_gain: 0.0, hall_offset: 0.0, hall_coupling: 0.0,
            magnet_misalignment: 0.0}
    session: {hall_gain_drift: 0.0, hall_offset_drift: 0.0, hall_offset_walk: 0.0, object_position: 0.0,
              object_height: 0.0, object_yaw: 0.0, head_mounting: 0.0}
    trial: {whisk_amplitude: 0.0, whisk_phase: 0.0, arm_repeatability: 0.0, stage_repeatability: 0.0,
            stage_latency: 0.0, stage_duty_cycle_phase: 0.0, stage_follicle_creep: 0.0, friction: 0.0}
    noise: {pink: 0.0}
    calibration: {g1: {scale: 1.0}, stage: {scale: 1.0}}

  realistic:
    robot:
      whisker_length: {value: 0.01, unit: relative, source: 'estimate: hand-cut plastic whiskers, about 1 mm on 115 mm'}
      whisker_diameter: {value: 0.03, unit: relative, source: 'estimate: moulded taper, +/-3 % of 1.5 mm'}
      youngs_modulus: {value: 0.05, unit: relative, source: 'estimate: batch spread of ABS-like plastics'}
      rest_curvature: {value: 0.5, unit: 1/m, source: 'estimate: residual bend of a straight-moulded whisker (about 6 mm at the tip of 160 mm)'}
      follicle_stiffness: {value: 0.10, unit: relative, source: 'estimate: rubber-filled follicle cases (Evans 2010 Fig. 3) set by hand'}
      hall_gain: {value: 0.05, unit: relative, source: 'datasheet: programmable linear Hall IC sensitivity tolerance with magnet spacing'}
      hall_offset: {value: 0.02, unit: V, source: 'datasheet: quiescent output tolerance of a programmed Hall IC'}
      hall_coupling: {value: 0.02, unit: '1', source: 'estimate: cross-axis sensitivity of a tri-axis Hall IC'}
      magnet_misalignment: {value: 0.05, unit: rad, source: 'estimate: about 3 deg of magnet rotation on the whisker base'}
    session:
      hall_gain_drift: {value: 0.01, unit: relative, source: calibrated}
      hall_offset_drift: {value: 0.002, unit: V, source: calibrated}
      hall_offset_walk: {value: 1.0e-5, unit: V/sqrt(s), source: 'datasheet: thermal drift of Hall quiescent output (about 0.15 mV over a 200 s sweep)'}
      object_position: {value: 0.0005, unit: m, source: calibrated}
      object_height: {value: 0.0002, unit: m, source: calibrated}
      object_yaw: {value: 0.005, unit: rad, source: 'estimate: object set square to the sweep by eye'}
      head_mounting: {value: 0.0003, unit: m, source: calibrated}
    trial:
      whisk_amplitude: {value: 0.01, unit: relative, source: 'estimate: whisking motor servo error per whisk'}
      whisk_phase: {value: 0.001, unit: s, source: 'estimate: timing jitter of the whisk pattern per whisk'}
      arm_repeatability: {value: 0.0001, unit: m, source: 'datasheet: repeatability of a 7-dof industrial arm, about 0.1 mm'}
      stage_repeatability: {value: 1.0e-5, unit: m, source: 'paper: Evans 2010, repeatability of the XY robot +/-0.01 mm'}
      stage_latency: {value: 0.02, unit: s, source: 'paper: Evans 2010, latency "about 300 ms" due to the controller duty cycle; spread estimated'}
      stage_duty_cycle_phase: {value: 1.0, unit: duty cycles, source: 'paper: Evans 2010, latency from the controller duty cycle; contact uniform within a cycle'}
      # The stage whisker's rubber-filled follicle case (Evans 2010 Fig. 3) softens under load and
      # recovers between trials; the paper interleaved trials "to limit any effects of changing
      # whisker properties". Log-normal factor on the follicle stiffness, drawn per trial.
      stage_follicle_creep: {value: 0.1, unit: relative, source: calibrated}
      friction: {value: 0.10, unit: relative, source: 'estimate: plastic on plastic, surface state per trial'}
    noise:
      pink: {value: 0.0003, unit: V, source: 'datasheet: 1/f noise of Hall ICs and the ADC input, 0.05-500 Hz'}
    # One fitted number per rig: every magnitude whose source is `calibrated` is multiplied by it.
    # Written by `calibrate` (whisker_bringup); target and fit in docs/results/calibration/.
    calibration:
      g1: {scale: 0.1867, target: 'lepora2012 interrogation minimum shape error, 4 mm', fitted: 'calibrate lepora2012 (full), scales [0.1, 0.2, 0.25, 0.5], 1 session seed(s), code df2b71d'}
      stage: {scale: 2.5, target: 'evans2010 13 x 50 template score, 65 %', fitted: 'calibrate evans2010 (full), scales [2.5], 3 session seed(s), code 81e0ce3'}

# The band of the 1/f part of the sensor noise [Hz] (all profiles).
pink_band: [0.05, 500.0]
