# A dataset for learning shape and position from the G1 head: `generate example.yaml`.
# Each shard (object x position x session x seed) becomes one bag under OUT/bags/<shard>/, and
# OUT/index.csv / index.json list every bag with its labels. Units: SI (m, m/s, s).
# See src/whisker_bringup/README.md, section "Datasets: generate".
rig: g1                     # g1 (whisker head on an arm) or stage (one whisker, pole on an XY stage)
objects: [hemicylinder_30, hemicylinder_50, hemicylinder_80]   # of the rig's objects (robot.yaml); 'none': no object
# G1: head offsets [m] from the head's home pose (over the object's axis), either a list
#   positions: [[0.0, 0.0, 0.0], [-0.01, 0.0, 0.0]]
# or a grid, each axis [start, stop, step] (stop included) or one number; a missing axis is 0.
positions:
  x: [-0.02, 0.02, 0.005]   # 9 positions along the object, 5 mm apart
sessions: 2                 # recording sessions of the robot (each its own drift, placement, mounting)
seeds: 2                    # Hall noise seeds per object, position and session
seed: 0                     # base seed (>= 0): session seeds seed * 1000 + role offset + index
role: train                 # session role (train, test, repeat): a test set with the same seed gets other sessions
profile: realistic          # variability profile: realistic or ideal (whisker_sim config/variability.yaml)
robot_seed: 0               # which robot instance of the profile
rows: 1                     # G1 rows of 4 whiskers (1..6)
whisks: 20                  # whisks recorded per bag, at the whisk generator's default pattern (2 Hz)
# The stage rig instead (one trial per shard, evans2010's protocol):
#   rig: stage
#   objects: [pole]
#   positions: {radial_range: [0.08, 0.18], radial_count: 11, speed_range: [0.036, 0.216], speed_count: 6,
#               directions: [1, -1]}
#   protocol: {duration: 4.0}   # overrides of the evans2010 trial protocol (duration, start_gap, overrun,
#                               # settle_time, tip_margin); no rows or whisks
