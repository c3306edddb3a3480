# The smallest G1 dataset (test/test_generate.py): 1 object, 2 head positions, 1 session, 1 seed, 2 whisks.
rig: g1
objects: [hemicylinder_50]
positions: [[0.0, 0.0, 0.0], [-0.004, 0.0, 0.0]]
sessions: 1
seeds: 1
profile: realistic
whisks: 2
