# Test sweeps of the three hemi-cylinders BETWEEN the paper's diameters (45, 55, 65 mm), recorded
# as the lepora2012 full run records its sweeps (seed 0: the test sweeps are in session 300, the
# session of that run's test sweeps, which no model was trained on). Only the test sweeps are
# used (docs/results/perception/README.md); the run also records training sweeps, as every
# lepora2012 run does. Made with
#   scripts/run.sh experiment lepora2012 --config docs/results/perception/between_shapes.yaml \
#       --bags bags/lepora2012/between_shapes --no-analysis
# The copy of config/experiments/lepora2012.yaml but for `objects`.
# Units: SI (m, m/s, s). See src/whisker_bringup/README.md, section "Experiments".
experiment: lepora2012
defaults:
  seed: 0                   # base seed (>= 0): session seeds and, from them, each sweep's noise seed
  robot_config: ''          # robot description ('' = whisker_sim's config/robot.yaml)
  # The simulated robot: a variability profile (realistic: a robot that varies like the real one;
  # ideal: no variability), which robot instance of it, and the profile's file ('' = whisker_sim's
  # config/variability.yaml).
  variability: {profile: realistic, robot_seed: 0, file: ''}
  # Recording sessions of each role (each its own sensor drift, object placement, head mounting).
  # Training uses every training session's sweeps; the test set is recorded in its own session.
  sessions: {train: 1, test: 1}
  objects: [hemicylinder_45, hemicylinder_55, hemicylinder_65]
  # Whisk waveform; null = the whisk_generator node's default (whisker_sim config/defaults.yaml).
  whisking: {frequency: null, amplitude: null, setpoint: null, protraction_fraction: null}
  sweep:
    whisks: 404             # whisks recorded per sweep (the paper: 404 at 2 Hz over 202 s)
    speed: 0.0005           # head speed along the sweep [m/s] (0.5 mm/s: 0.25 mm per whisk)
    direction: [-1.0, 0.0, 0.0]   # the head travels toward -x: the front whiskers meet the object first
    centre_offset: [0.0, 0.0, 0.0]  # sweep centre relative to the head's home pose [m]
    test_start_shift: 0.000125      # the test sweep starts this much further along [m] (half a whisk spacing)
    approach_speed: 0.05    # to the start of the sweep [m/s], whiskers held retracted, not recorded
    settle: 0.5             # [s] at the start before the sweep begins
  classes:
    position_bin: 0.005     # [m] width of a position group (the paper: 5 mm = 20 whisks)
    n_positions: 20         # position groups per shape (null: as many as the sweeps fill)
  model:
    axes: [0]               # Hall axes used: [0] = x only, one distribution per whisker as in the paper
    bin_width: 0.001        # [V] histogram bins (1 mV)
    smoothing: 0.001        # mixture weight of the uniform floor for empty bins (whisker_perception)
  evaluation:
    sequences_per_point: 2000
    max_whisks: 20          # interrogation up to, and unforced deadline at, this many whisks
    forced_max_whisks: 100  # forced free response: sequences with replacement of this length
    thresholds: [0.05, 0.95, 0.05]   # free-response thresholds: start, stop (inclusive), step
    # Threshold of the null-decisions-by-position map (Fig. 8); null: the threshold whose unforced
    # null-decision rate is nearest the paper's there (about 60 %, at its p = 0.6).
    null_map_threshold: null
    null_map_sequences_per_class: 100
variants:
  full: {}
  quick:
    # 100 whisks at 2 mm/s (1 mm per whisk) per sweep, 10 position groups of 10 whisks, all 6 objects.
    sweep: {whisks: 100, speed: 0.002, test_start_shift: 0.0005}
    classes: {position_bin: 0.010, n_positions: 10}
    evaluation: {sequences_per_point: 500, max_whisks: 10, forced_max_whisks: 50, null_map_sequences_per_class: 50}
