# What each parameter of the whisker_sim nodes means and which values it accepts (the values
# themselves are in defaults.yaml). Read by whisker_common.parameters; `ros2 param describe`
# shows them. Keys: description, unit, range [low, high], choices, read_only, allow_zero, note.

sim:
  robot_config:
    description: Robot description file ('' = the package's config/robot.yaml)
    read_only: true
  rig:
    description: "The rig: 'g1' (whisker head on an arm) or 'stage' (one whisker on a table, a pole on an XY stage)"
    choices: [g1, stage]
    read_only: true
    note: sim/set_scene changes the rig at run time
  object:
    description: "Object in the scene ('' = the rig's default: hemicylinder_50 or pole; 'none' = empty scene; else an object of robot.yaml)"
    read_only: true
    note: sim/set_scene changes the object at run time
  rows:
    description: G1 rows of 4 whiskers
    range: [1, 6]
    read_only: true
    note: sim/set_scene changes the rows at run time
  segments:
    description: Rigid segments per whisker N (0 = robot.yaml simulation.segments)
    range: [2, 100]
    allow_zero: true
    read_only: true
  timestep:
    description: Physics step (0 = robot.yaml simulation.timestep)
    unit: s
    range: [1.0e-5, 0.001]
    allow_zero: true
    read_only: true
  seed:
    description: Hall-effect noise seed
    range: [0, 4294967295]
    read_only: true
    note: sim/reset starts again with another seed
  variability_profile:
    description: "How the simulated robot varies (a profile of variability_file): 'realistic' or 'ideal' (the nominal robot)"
    read_only: true
  robot_seed:
    description: Which robot instance of the variability profile
    range: [0, 4294967295]
    read_only: true
  session_seed:
    description: Which session of that robot
    range: [0, 4294967295]
    read_only: true
    note: sim/reset with a session seed starts another session
  variability_file:
    description: Variability file ('' = the package's config/variability.yaml)
    read_only: true
  fast_forward:
    description: Skip the physics where nothing can happen (a resting whisker asleep, batches at rest not simulated); within the noise floor of the full simulation, not bit for bit
    read_only: true
  real_time_factor:
    description: Simulated seconds per wall-clock second (steady clock); 0 = as fast as possible
    range: [0.0, 1000.0]
  start_paused:
    description: Start paused (sim/set_pause and sim/step go on)
    read_only: true
  samples_per_message:
    description: 1 kHz samples per whiskers/deflection message (a /clock tick follows each message)
    range: [1, 1000]
    read_only: true
  unthrottled_messages_per_batch:
    description: At real_time_factor 0, messages' worth of samples stepped in one physics call
    range: [1, 1000]
    read_only: true
  joint_state_rate:
    description: Rate of whiskers/joint_states in simulated time (0 = off; above the message rate = every message)
    unit: Hz
    range: [0.0, 1000000.0]
    read_only: true
  arm_pose_rate:
    description: Rate of arm/pose in simulated time (0 = off)
    unit: Hz
    range: [0.0, 1000000.0]
    read_only: true
  stage_pose_rate:
    description: Rate of xy_stage/pose in simulated time (0 = off)
    unit: Hz
    range: [0.0, 1000000.0]
    read_only: true
  ground_truth_rate:
    description: Rate of sim/ground_truth in simulated time (0 = off)
    unit: Hz
    range: [0.0, 1000000.0]
    read_only: true
  marker_rate:
    description: Rate of whiskers/markers for RViz / Foxglove in wall-clock time (0 = off)
    unit: Hz
    range: [0.0, 1000.0]
    read_only: true
  world_frame:
    description: frame_id of world-frame poses and markers
    read_only: true
  diagnostics_period:
    description: Period of /diagnostics (real-time factor, physics warnings, rejected commands) in wall-clock time (0 = off)
    unit: s
    range: [0.1, 60.0]
    allow_zero: true
    read_only: true

whisk_generator:
  mode:
    description: "'open_loop' or 'contact_modulated' (a protraction ends on an mi/contact onset)"
    choices: [open_loop, contact_modulated]
  frequency:
    description: Whisking frequency
    unit: Hz
    range: [0.01, 50.0]
  amplitude:
    description: Whisk amplitude, peak to peak (setpoint +- amplitude/2 must lie in robot.yaml g1_rig.whisking.angle_range)
    unit: rad
    range: [0.0, 1.6]
  setpoint:
    description: Mean protraction angle (0 = undeflected tips on the object's top plane)
    unit: rad
    range: [-0.8, 0.8]
  protraction_fraction:
    description: Share of the cycle spent protracting
    range: [0.05, 0.95]
  start_delay:
    description: From the first /clock tick to the start of cycle 0
    unit: s
    range: [0.0, 3600.0]
    read_only: true
  trajectory_point_period:
    description: Time between way-points of whisk/trajectory
    unit: s
    range: [0.001, 0.1]
    read_only: true
