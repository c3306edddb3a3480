# What each parameter of the xy_stage nodes means and which values it accepts (the values are in
# defaults.yaml). Read by whisker_common.parameters; `ros2 param describe` shows them.

xy_stage:
  duty_cycle:
    description: Controller duty cycle (acts on commands and streams a setpoint once per cycle)
    unit: s
    range: [0.001, 1.0]
    read_only: true
  command_latency:
    description: Latency from a command (goal acceptance, retraction contact, cancel) to its effect
    unit: s
    range: [0.0, 10.0]
    read_only: true
  settle_timeout:
    description: How long after its profile's end a goal may take to settle within the repeatability before it is aborted
    unit: s
    range: [0.0, 600.0]
    read_only: true
  feedback_every:
    description: Publish move_to feedback every this many duty cycles
    range: [1, 10000]
    read_only: true

mi_controller:
  whisker:
    description: Whisker to watch by name ('' = the first one of whiskers/deflection)
    read_only: true
  threshold:
    description: Threshold on the deflection magnitude relative to the resting output
    unit: V
    range: [0.0001, 5.0]
    read_only: true
  baseline_samples:
    description: Samples at start (or after a sim reset) averaged as the resting output
    range: [1, 100000]
    read_only: true
  release_fraction:
    description: Release when the magnitude stays below release_fraction * threshold ...
    range: [0.0, 1.0]
    read_only: true
  release_samples:
    description: ... for this many samples
    range: [1, 100000]
    read_only: true
  retract:
    description: Command a stage retraction on contact onset (false = only publish mi/contact)
    read_only: true
  retract_mode:
    description: "'reverse' (by retract_distance against the stage's motion) or 'target' (to retract_target_x, retract_target_y)"
    choices: [reverse, target]
    read_only: true
  retract_distance:
    description: Retraction distance in reverse mode
    unit: m
    range: [0.0, 1.0]
    read_only: true
  retract_target_x:
    description: Retraction target x in target mode
    unit: m
    range: [-1.0, 1.0]
    read_only: true
  retract_target_y:
    description: Retraction target y in target mode
    unit: m
    range: [-1.0, 1.0]
    read_only: true

trial_runner:
  radial_range:
    description: Radial distances of the trial grid, first and last (evenly spaced, both included)
    unit: m
    range: [0.0, 1.0]
    length: 2
    read_only: true
  radial_count:
    description: Radial distances of the grid
    range: [1, 10000]
    read_only: true
  speed_range:
    description: Stage speeds of the trial grid, first and last
    unit: m/s
    range: [0.0001, 2.0]
    length: 2
    read_only: true
  speed_count:
    description: Speeds of the grid
    range: [1, 10000]
    read_only: true
  directions:
    description: Directions of approach (+1, -1)
    range: [-1, 1]
    read_only: true
  repeats:
    description: Repeats of every grid point
    range: [1, 1000]
    read_only: true
  seed:
    description: Seed of the trial order
    range: [0, 4294967295]
    read_only: true
  shuffle:
    description: Run the trials in a random order
    read_only: true
  duration:
    description: Record length per trial
    unit: s
    range: [0.1, 600.0]
    read_only: true
  output:
    description: Trial records file (.npz, xy_stage.trial.save_records)
    read_only: true
  timeout:
    description: Wall-clock limit on each wait for the other nodes
    unit: s
    range: [0.1, 3600.0]
    read_only: true
