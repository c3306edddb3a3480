# Parameter defaults of the whisker_sim nodes: the one place they are defined. Nodes declare
# their parameters from here (whisker_common.node_parameters; what each one allows is in
# parameters.yaml beside it); a parameters file of yours only needs the values that differ.
# Physical parameters live in robot.yaml.

sim:
  ros__parameters:
    # Robot description file; '' = the package's config/robot.yaml.
    robot_config: ''
    rig: g1                    # 'g1' (head on an arm) or 'stage' (whisker on a table, pole on an XY stage)
    object: ''                 # '' = the rig's default object (hemicylinder_50 / pole); 'none' = empty scene
    rows: 1                    # G1 rows of 4 whiskers (1..6)
    segments: 0                # rigid segments per whisker N; 0 = robot.yaml simulation.segments
    timestep: 0.0              # physics step [s]; 0 = robot.yaml simulation.timestep
    seed: 0                    # Hall-effect noise seed
    # How the simulated robot varies (config/variability.yaml): 'realistic' (manufacturing
    # spread, session drift and placement, per-trial jitter, 1/f noise) or 'ideal' (the nominal
    # robot); another profile of variability_file by its name.
    variability_profile: realistic
    robot_seed: 0              # which robot instance of the profile (integer 0 .. 2^32-1)
    session_seed: 0            # which session of that robot (integer 0 .. 2^32-1); sim/reset starts others
    # Variability file; '' = the package's config/variability.yaml.
    variability_file: ''
    # Skip the physics where nothing can happen (WhiskerSimulator fast_forward: a resting
    # whisker asleep, batches at rest not simulated); within the noise floor, not bit for bit.
    fast_forward: false
    # Simulated seconds per wall-clock second (steady clock); <= 0: as fast as possible.
    real_time_factor: 1.0
    start_paused: false
    # 1 kHz samples per whiskers/deflection message (a /clock tick follows each message).
    samples_per_message: 10
    # At real_time_factor <= 0, messages' worth of samples stepped in one physics call (and
    # handed to the publisher thread together); commands then take effect every
    # samples_per_message * this samples. At real_time_factor > 0, one message per call.
    unthrottled_messages_per_batch: 5
    # Rates of the ancillary topics [Hz of simulated time]; a rate above the deflection
    # message rate means every message; 0 disables the topic.
    joint_state_rate: 100.0
    arm_pose_rate: 100.0
    stage_pose_rate: 1000.0
    ground_truth_rate: 100.0
    # whiskers/markers for RViz / Foxglove [Hz of wall-clock time]; 0 disables.
    marker_rate: 30.0
    world_frame: world
    # [s] /diagnostics period (wall-clock); 0 disables.
    diagnostics_period: 1.0

whisk_generator:
  ros__parameters:
    mode: open_loop            # 'open_loop' or 'contact_modulated' (protraction ends on mi/contact onsets)
    frequency: 2.0             # [Hz]
    amplitude: 0.5             # [rad] peak to peak
    setpoint: 0.0              # [rad] mean protraction angle (0: undeflected tips on the object's top plane)
    protraction_fraction: 0.5  # share of the cycle spent protracting
    start_delay: 0.2           # [s] from the first /clock tick to the start of cycle 0
    trajectory_point_period: 0.005  # [s] between way-points of whisk/trajectory
