# Parameter defaults of the whisker_bringup nodes (the one source of truth: nodes declare their
# parameters from this file through whisker_common.node_parameters; what each one allows is in
# parameters.yaml beside it).

recorder:
  ros__parameters:
    # Bag directory to create (must not exist); '' gives rosbag2_YYYY_MM_DD-HH_MM_SS in the
    # working directory. The first positional argument, if any, takes precedence.
    output: ''
    # Topics to record by name (relative names resolve in the node's namespace). [''] lists none.
    topics: ['']
    # Topics to record by regular expression (re.search); '' matches none.
    # With neither topics nor regex, every topic is recorded.
    regex: ''
    # Topics never recorded (re.search); the logging and parameter-event topics by default.
    exclude_regex: '^/(rosout|parameter_events)$'
    # Also record hidden topics (a name token starting with '_') when recording all or by regex.
    include_hidden_topics: false
    # [s] How often the ROS graph is polled for new topics to record.
    discovery_period_s: 0.5
    # Split into a new .mcap file when the current one reaches this size (0: never).
    max_bag_size_bytes: 0
    # [s] Split into a new .mcap file after this much message time (0: never).
    max_bag_duration_s: 0.0
    # MCAP chunk size before compression: a chunk is closed when it reaches this size...
    chunk_size_bytes: 262144
    # [s] ...or at least this often, and flushed to the OS: what a SIGKILL can lose at most.
    flush_period_s: 0.5
    # MCAP chunk compression: zstd, lz4 or none.
    compression: zstd
    # JSON object of string values stored as the bag's custom_data, e.g. '{"seed": "1"}'.
    custom_data: ''
    # Latched topic of the simulator's session variability (whisker_interfaces/SessionVariability):
    # the latest message's draws_json is stored as custom_data 'variability', whatever topics are
    # recorded. '' stores none.
    variability_topic: sim/variability
    # Start with recording paused (call ~/resume to start writing).
    start_paused: false
    # [s] /diagnostics period (wall-clock): messages written, lag, free disk; 0 disables.
    diagnostics_period: 1.0

player:
  ros__parameters:
    # Bag directory (or .mcap file) to play; the first positional argument takes precedence.
    bag: ''
    # Playback speed factor; 0 publishes as fast as possible.
    rate: 1.0
    # Start over from start_offset_s when the bag ends.
    loop: false
    # Topics to play by name ([''] lists none) and/or regex ('' matches none); neither: all topics.
    topics: ['']
    regex: ''
    # Topics never played (re.search).
    exclude_regex: ''
    # [s] Skip this much of the bag's beginning.
    start_offset_s: 0.0
    # Start paused (~/resume or ~/play_next to go on).
    start_paused: false
    # [s] Wait after creating the publishers before the first message, so subscribers can match.
    delay_s: 0.0
    # [Hz] Rate of /clock from the bag's timeline (also published before every message);
    # 0 publishes /clock only before messages. Ignored when the bag itself has /clock and it is played.
    clock_rate_hz: 100.0
    # Publish /clock at all.
    publish_clock: true
    # Start even though another node publishes /clock (the simulator must not run during replay).
    allow_other_clock: false
    # [s] How long to look for other /clock publishers before starting.
    clock_check_s: 2.0
    # Keep-last depth of the replay publishers of volatile topics (1 kHz streams need it deep).
    qos_depth: 5000
    # Exit when the bag has been played (false: stay up, e.g. for services, until shut down).
    exit_when_done: true
    # [s] At the end, how long to wait for subscribers to acknowledge every reliable message.
    ack_timeout_s: 10.0

sweep:
  ros__parameters:
    # [m] Head (arm end effector) positions of the sweep's start and end, world frame. The
    # defaults sweep 100 mm toward -x, centred on the head's home pose of robot.yaml, as the
    # lepora2012 experiment does (so percept positions mean the same displacement).
    start: [-0.095, 0.0, 0.130]
    end: [-0.195, 0.0, 0.130]
    # [m/s] Speed along the sweep (Lepora et al. 2012: 0.5 mm/s) and to its start.
    sweep_speed: 0.0005
    approach_speed: 0.05
    # [m] How close the head must be to a target to count as there.
    position_tolerance: 0.0005
    # [s] Simulated time to wait after the sweep for the last decisions before exiting.
    linger: 1.0
    # JSON file to write the percepts and the summary to ('' : none).
    summary_path: ''

viewer_bridge:
  ros__parameters:
    # Address and port of the Foxglove WebSocket server (Foxglove: Open connection ->
    # ws://localhost:8765). 127.0.0.1 serves this machine only; port 0 takes any free port (logged).
    host: 127.0.0.1
    port: 8765
    # Server name shown by Foxglove.
    server_name: whisker
    # MarkerArray the 3D scene is built from (channel viewer/scene, foxglove.SceneUpdate); '' = none.
    scene_topic: whiskers/markers
    # WhiskerDeflection stream shown as Hall output per whisker (channel viewer/hall, JSON); '' = none.
    deflection_topic: whiskers/deflection
    # [Hz of simulated time] Blocks per second of the Hall channel: block mean and min/max of
    # round(1 / (rate * sample period)) samples each (100 Hz: 10 samples of the 1 kHz stream).
    deflection_rate: 100.0
    # Topics forwarded unchanged (CDR with their ros2msg schema), every message. [''] lists none.
    topics: [perception/posterior, perception/percept, perception/contact_percept, mi/contact, whisk/cycle]
    # High-rate state topics forwarded unchanged, at most state_rate messages per simulated second.
    state_topics: [sim/ground_truth, arm/pose, xy_stage/pose, xy_stage/state, whiskers/joint_states]
    # [Hz of simulated time] Rate limit of the state topics; 0 forwards every message.
    state_rate: 30.0
    # [s] How often the ROS graph is looked at for the forwarded topics (they may start later).
    discovery_period_s: 1.0
