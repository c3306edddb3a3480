# What each parameter of the whisker_bringup nodes means and which values it accepts (the values
# are in defaults.yaml). Read by whisker_common.parameters; `ros2 param describe` shows them.

recorder:
  output:
    description: Bag directory to create (must not exist; '' = rosbag2_YYYY_MM_DD-HH_MM_SS); the first positional argument takes precedence
    read_only: true
  topics:
    description: Topics to record by name (relative names resolve in the node's namespace; [''] lists none)
    read_only: true
  regex:
    description: Topics to record by regular expression (re.search; '' matches none); neither topics nor regex = all
    read_only: true
  exclude_regex:
    description: Topics never recorded (re.search)
    read_only: true
  include_hidden_topics:
    description: Also record hidden topics when recording all or by regex
    read_only: true
  discovery_period_s:
    description: How often the ROS graph is polled for new topics to record
    unit: s
    range: [0.01, 60.0]
    read_only: true
  max_bag_size_bytes:
    description: Split into a new .mcap file at this size (0 = never)
    range: [0, 1000000000000]
    read_only: true
  max_bag_duration_s:
    description: Split into a new .mcap file after this much message time (0 = never)
    unit: s
    range: [0.0, 1000000.0]
    read_only: true
  chunk_size_bytes:
    description: MCAP chunk size before compression
    range: [1024, 1073741824]
    read_only: true
  flush_period_s:
    description: A chunk is closed and flushed at least this often (what a SIGKILL can lose at most)
    unit: s
    range: [0.01, 60.0]
    read_only: true
  compression:
    description: MCAP chunk compression
    choices: [zstd, lz4, none]
    read_only: true
  custom_data:
    description: JSON object of string values stored as the bag's custom_data
    read_only: true
  variability_topic:
    description: Latched topic of the simulator's session variability, stored as custom_data 'variability' ('' = none)
    read_only: true
  start_paused:
    description: Start with recording paused (~/resume starts writing)
    read_only: true
  diagnostics_period:
    description: Period of /diagnostics (messages written, lag, free disk) in wall-clock time (0 = off)
    unit: s
    range: [0.1, 60.0]
    allow_zero: true
    read_only: true

player:
  bag:
    description: Bag directory (or .mcap file) to play; the first positional argument takes precedence
    read_only: true
  rate:
    description: Playback speed factor (0 = as fast as possible)
    range: [0.0, 1000.0]
    read_only: true
  loop:
    description: Start over from start_offset_s when the bag ends
    read_only: true
  topics:
    description: Topics to play by name ([''] lists none)
    read_only: true
  regex:
    description: Topics to play by regular expression ('' matches none); neither topics nor regex = all
    read_only: true
  exclude_regex:
    description: Topics never played (re.search)
    read_only: true
  start_offset_s:
    description: Skip this much of the bag's beginning
    unit: s
    range: [0.0, 1000000000.0]
    read_only: true
  start_paused:
    description: Start paused (~/resume or ~/play_next to go on)
    read_only: true
  delay_s:
    description: Wait after creating the publishers before the first message, so subscribers can match
    unit: s
    range: [0.0, 3600.0]
    read_only: true
  clock_rate_hz:
    description: Rate of /clock from the bag's timeline (0 = /clock only before messages)
    unit: Hz
    range: [0.0, 100000.0]
    read_only: true
  publish_clock:
    description: Publish /clock
    read_only: true
  allow_other_clock:
    description: Start even though another node publishes /clock
    read_only: true
  clock_check_s:
    description: How long to look for other /clock publishers before starting
    unit: s
    range: [0.0, 60.0]
    read_only: true
  qos_depth:
    description: Keep-last depth of the replay publishers of volatile topics
    range: [1, 1000000]
    read_only: true
  exit_when_done:
    description: Exit when the bag has been played (after every reliable message is acknowledged)
    read_only: true
  ack_timeout_s:
    description: At the end, how long to wait for subscribers to acknowledge every reliable message
    unit: s
    range: [0.0, 600.0]
    read_only: true

sweep:
  start:
    description: Head position at the sweep's start, world frame
    unit: m
    range: [-1.0, 1.0]
    length: 3
    read_only: true
  end:
    description: Head position at the sweep's end, world frame
    unit: m
    range: [-1.0, 1.0]
    length: 3
    read_only: true
  sweep_speed:
    description: Speed along the sweep (Lepora et al. 2012, 0.5 mm/s)
    unit: m/s
    range: [1.0e-6, 1.0]
    read_only: true
  approach_speed:
    description: Speed to the sweep's start
    unit: m/s
    range: [1.0e-6, 1.0]
    read_only: true
  position_tolerance:
    description: How close the head must be to a target to count as there
    unit: m
    range: [1.0e-6, 0.1]
    read_only: true
  linger:
    description: Simulated time to wait after the sweep for the last decisions before exiting
    unit: s
    range: [0.0, 3600.0]
    read_only: true
  summary_path:
    description: JSON file of the percepts and the summary ('' = none)
    read_only: true

viewer_bridge:
  host:
    description: Address the Foxglove WebSocket server listens on (127.0.0.1 = this machine only)
    read_only: true
  port:
    description: Port of the Foxglove WebSocket server (0 = any free port, named in the log)
    range: [1, 65535]
    allow_zero: true
    read_only: true
  server_name:
    description: Server name shown by Foxglove
    read_only: true
  scene_topic:
    description: MarkerArray the 3D scene (viewer/scene, foxglove.SceneUpdate) is built from ('' = none)
    read_only: true
  deflection_topic:
    description: WhiskerDeflection stream shown as Hall output per whisker (viewer/hall, JSON; '' = none)
    read_only: true
  deflection_rate:
    description: Blocks per simulated second of viewer/hall (mean and min/max of each block of samples)
    unit: Hz
    range: [0.1, 100000.0]
    read_only: true
  topics:
    description: Topics forwarded unchanged, every message ([''] lists none)
    read_only: true
  state_topics:
    description: State topics forwarded unchanged at most state_rate times per simulated second ([''] lists none)
    read_only: true
  state_rate:
    description: Rate limit of the state topics in simulated time (0 = every message)
    unit: Hz
    range: [0.01, 100000.0]
    allow_zero: true
    read_only: true
  discovery_period_s:
    description: How often the ROS graph is looked at for the forwarded topics
    unit: s
    range: [0.05, 60.0]
    read_only: true
