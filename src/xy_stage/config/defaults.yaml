# Parameter defaults of the xy_stage package's nodes (the one source of truth: the nodes
# declare their parameters from this file; what each one allows is in parameters.yaml). The stage's physical limits (range, speed,
# acceleration, repeatability) are NOT here: they belong to the robot and are read from the
# stage-rig section of whisker_sim/config/robot.yaml.
xy_stage:
  ros__parameters:
    # [s] Controller duty cycle: the controller acts on commands and streams a setpoint to
    # the drives (xy_stage/command) once per duty cycle.
    duty_cycle: 0.01
    # [s] Latency from a command (a move_to goal's acceptance, a retraction's contact stamp,
    # a cancel) to its taking effect. Evans et al. 2010: about 300 ms from contact to retraction.
    command_latency: 0.3
    # [s] How long after its profile's end a goal may take to get within the repeatability
    # of its target before it is aborted.
    settle_timeout: 1.0
    # Publish move_to feedback every this many duty cycles.
    feedback_every: 5

mi_controller:
  ros__parameters:
    # Whisker to watch, by name (WhiskerDeflection.whisker_names); "" = the first one.
    whisker: ""
    # [V] Threshold on the deflection magnitude sqrt(dx^2 + dy^2) relative to the resting output.
    threshold: 0.05
    # Number of samples at start (or after a sim reset) averaged as the resting output.
    baseline_samples: 200
    # Release when the magnitude stays below release_fraction * threshold for release_samples samples.
    release_fraction: 0.5
    release_samples: 20
    # Command a stage retraction on contact onset (stage rig). False: only publish mi/contact
    # (whisking rigs: the whisk generator ends the protraction on it).
    retract: true
    # "reverse": retract by retract_distance against the stage's direction of motion at contact;
    # "target": retract to (retract_target_x, retract_target_y).
    retract_mode: reverse
    # [m]
    retract_distance: 0.03
    retract_target_x: 0.0
    retract_target_y: 0.0

trial_runner:
  ros__parameters:
    # The radial-distance x speed grid run over ROS topics (xy_stage.trial_ros); the nodes
    # xy_stage and mi_controller must run with the same parameters file. Values are evenly
    # spaced, both ends included. The paper's grid: [0.08, 0.18] x 101, [0.036, 0.216] x 26, 2 repeats.
    radial_range: [0.08, 0.18]     # [m]
    radial_count: 3
    speed_range: [0.036, 0.216]    # [m/s]
    speed_count: 3
    directions: [1, -1]
    repeats: 1
    seed: 0
    shuffle: true
    # [s] record length per trial
    duration: 4.0
    # Trial records (.npz, xy_stage.trial.save_records)
    output: trials.npz
    # [s] wall-clock limit on each wait for the other nodes
    timeout: 60.0
