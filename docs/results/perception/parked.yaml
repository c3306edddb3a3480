# Test bags of the G1 head PARKED (still, whisking) at places along the lepora2012 sweep: the
# aligned and off-centre protocols of a head that does not move (docs/results/perception/README.md).
# Each place is a head offset [m] from the home pose; the sweep's first whisk is 50.375 mm along +x
# from home and the sweep runs toward -x, so a place d along the sweep is the offset 0.050375 - d.
# Six class ranges of the reference model (2.5 mm classes) at four phases each (0, 1/4, 1/2 and
# 3/4 of a class): the parked protocols use the bags at 1/2 (a class centre) and at 0 (a class
# boundary). The places are the labelled ones (sim/ground_truth is what the experimenter knows);
# as in the training sweeps, each session's object placement and head mounting move the physical
# place by about 0.6 mm (whisker_sim config/variability.yaml). Two sessions (seed 5, role test:
# session seeds 5300 and 5301) that no model was trained on. Made with
#   scripts/run.sh generate docs/results/perception/parked.yaml --out bags/perception/parked
rig: g1
objects: [hemicylinder_30, hemicylinder_40, hemicylinder_50, hemicylinder_60, hemicylinder_70, hemicylinder_80]
positions:
  - [0.037875, 0.0, 0.0]   # 12.500 mm along the sweep: class 5, 0 of a class
  - [0.037250, 0.0, 0.0]   # 13.125 mm along the sweep: class 5, 0.25 of a class
  - [0.036625, 0.0, 0.0]   # 13.750 mm along the sweep: class 5, 0.5 of a class
  - [0.036000, 0.0, 0.0]   # 14.375 mm along the sweep: class 5, 0.75 of a class
  - [0.025375, 0.0, 0.0]   # 25.000 mm along the sweep: class 10, 0 of a class
  - [0.024750, 0.0, 0.0]   # 25.625 mm along the sweep: class 10, 0.25 of a class
  - [0.024125, 0.0, 0.0]   # 26.250 mm along the sweep: class 10, 0.5 of a class
  - [0.023500, 0.0, 0.0]   # 26.875 mm along the sweep: class 10, 0.75 of a class
  - [0.012875, 0.0, 0.0]   # 37.500 mm along the sweep: class 15, 0 of a class
  - [0.012250, 0.0, 0.0]   # 38.125 mm along the sweep: class 15, 0.25 of a class
  - [0.011625, 0.0, 0.0]   # 38.750 mm along the sweep: class 15, 0.5 of a class
  - [0.011000, 0.0, 0.0]   # 39.375 mm along the sweep: class 15, 0.75 of a class
  - [0.000375, 0.0, 0.0]   # 50.000 mm along the sweep: class 20, 0 of a class
  - [-0.000250, 0.0, 0.0]   # 50.625 mm along the sweep: class 20, 0.25 of a class
  - [-0.000875, 0.0, 0.0]   # 51.250 mm along the sweep: class 20, 0.5 of a class
  - [-0.001500, 0.0, 0.0]   # 51.875 mm along the sweep: class 20, 0.75 of a class
  - [-0.012125, 0.0, 0.0]   # 62.500 mm along the sweep: class 25, 0 of a class
  - [-0.012750, 0.0, 0.0]   # 63.125 mm along the sweep: class 25, 0.25 of a class
  - [-0.013375, 0.0, 0.0]   # 63.750 mm along the sweep: class 25, 0.5 of a class
  - [-0.014000, 0.0, 0.0]   # 64.375 mm along the sweep: class 25, 0.75 of a class
  - [-0.024625, 0.0, 0.0]   # 75.000 mm along the sweep: class 30, 0 of a class
  - [-0.025250, 0.0, 0.0]   # 75.625 mm along the sweep: class 30, 0.25 of a class
  - [-0.025875, 0.0, 0.0]   # 76.250 mm along the sweep: class 30, 0.5 of a class
  - [-0.026500, 0.0, 0.0]   # 76.875 mm along the sweep: class 30, 0.75 of a class
sessions: 2
seeds: 1
seed: 5
role: test
profile: realistic
robot_seed: 0
rows: 1
whisks: 20
