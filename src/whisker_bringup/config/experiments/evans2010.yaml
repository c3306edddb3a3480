# Evans et al. 2010: radial distance and speed of a pole contact from one whisker, template classifiers.
# `experiment evans2010` runs the `full` variant, `experiment evans2010 --quick` the `quick` one.
# Units: SI (m, m/s, s). See src/whisker_bringup/README.md, section "Experiments".
experiment: evans2010
defaults:
  seed: 0                   # (>= 0) trial order, per-trial noise seeds, session seeds, train/test split, EM order
  robot_config: ''          # robot description ('' = whisker_sim's config/robot.yaml)
  # The simulated robot: a variability profile (realistic: a robot that varies like the real one;
  # ideal: no variability), which robot instance of it, and the profile's file ('' = whisker_sim's
  # config/variability.yaml). Each repeat of the grid is one recording session (its own Hall
  # drift, pole placement, mounting).
  variability: {profile: realistic, robot_seed: 0, file: ''}
  # Skip the physics where nothing can happen (whisker asleep while the pole moves freely, the
  # rest of a trial once everything has stopped): within the noise floor of the full simulation
  # (test/test_fast_forward.py), about half of a trial's samples skipped. false: every step simulated.
  fast_forward: true
  grid:
    radial_range: [0.080, 0.180]   # [m] contact distance from the whisker base, both ends included
    radial_count: 101              # 1 mm apart
    speed_range: [0.036, 0.216]    # [m/s] approach speed, both ends included
    speed_count: 26                # 7.2 mm/s apart
    directions: [1, -1]            # +x and -x approaches (both simulated; -x deflections converted)
    repeats: 2                     # the experiment was performed twice: two sessions
  protocol:                 # xy_stage.trial.TrialProtocol
    duration: 4.0           # [s] record length per trial
    start_gap: 0.010
    overrun: 0.060
    settle_time: 0.4
    tip_margin: 0.020
  # Stage controller and minimal-impingement settings; null = the xy_stage nodes' defaults.yaml.
  control: {duty_cycle: null, command_latency: null, settle_timeout: null, threshold: null,
            baseline_samples: null, release_fraction: null, release_samples: null, retract_distance: null}
  trials_per_shard: 101     # trials per run (one .npz shard); trials are randomly interleaved over shards
  alignment:                # trial extraction; null: the template_classifier node's default (whisker_perception)
    half_width: 325         # samples either side of the peak (651 in all; the paper says 751, see whisker_perception README)
    peak_search_s: null     # [s] peak searched this long after the MI onset
    baseline_s: null        # [s] baseline: median over this long ...
    baseline_gap_s: null    # [s] ... ending this long before the onset
  templates:
    hand_picked: [[26, 101], [13, 50], [7, 26]]   # (speeds, radial distances) of each template set
    em: {grid: [13, 50], alpha: 9.0, epochs: 1}   # adaptive EM templates
  score: {speed_tol: 0.05, radius_tol: 0.010}     # "within 50 mm/s of speed and 10 mm of radial distance"
  # random: half of each (speed, radial distance) cell at random trains, from both sessions (the paper);
  # sessions: the first session (repeat) trains, the second tests.
  split: random
variants:
  full: {}
  quick:
    # 11 radial distances (10 mm apart) x 6 speeds (36 mm/s apart) x 2 directions x 2 repeats = 264 trials.
    grid: {radial_count: 11, speed_count: 6}
    trials_per_shard: 22
    templates: {hand_picked: [[6, 11], [3, 6], [2, 3]], em: {grid: [3, 6]}}
