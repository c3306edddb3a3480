# The smallest stage-rig dataset (test/test_generate.py): one radial distance and speed, both directions.
rig: stage
objects: [pole]
positions: {radial_range: [0.12, 0.12], radial_count: 1, speed_range: [0.108, 0.108], speed_count: 1, directions: [1, -1]}
sessions: 1
seeds: 1
profile: realistic
protocol: {duration: 1.5}
