# How the simulated robot of this session varies: the profile, the seeds and every draw.
# Published latched (transient local, depth 1) by the sim node on sim/variability at start
# and whenever the session or the scene changes (sim/reset with a session seed,
# sim/set_scene); the recorder stores the latest one in the bag's custom metadata
# (custom_data key "variability"), so a run can be regenerated exactly.

# header.stamp: simulation time at which this session (or scene) took effect (0 after a
# reset or scene change: the simulation restarts at t = 0). header.frame_id: empty.
std_msgs/Header header

# Variability profile name of the variability file ("ideal": the nominal robot,
# "realistic": the default of the sim node).
string profile

# Which robot instance of the profile (the per-module manufacturing spread).
uint32 robot_seed

# Which session of that robot (sensor drift, object placement, mounting).
uint32 session_seed

# Rig the draws apply to: "g1" (whisker head on an arm) or "stage" (whisker on a table).
string rig

# The draws as JSON (whisker_sim.simulator.WhiskerSimulator.describe_variability()): profile,
# rig, seeds, calibration scale, per-whisker robot draws, session draws and every magnitude,
# each in the unit of config/variability.yaml (relative factors, m, rad, V, s).
string draws_json
