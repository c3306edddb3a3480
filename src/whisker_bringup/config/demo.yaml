# Parameters of the demo graph (config/graphs.yaml: demo). Only what differs from each
# package's config/defaults.yaml is here. The demo command fills in decision.model_path,
# recorder.output and sweep.summary_path.
sim:
  ros__parameters:
    rig: g1
    object: hemicylinder_50
    # Twice real time: the 100 s sweep takes about 50 s of wall time.
    real_time_factor: 2.0
    seed: 7

whisk_generator:
  ros__parameters:
    use_sim_time: true
    frequency: 2.0

decision:
  ros__parameters:
    use_sim_time: true
    paradigm: free_response
    # With 120 classes whose neighbouring positions differ little, posteriors spread over
    # adjacent position classes: a low threshold still gives near-perfect unforced decisions
    # (see the lepora2012 report), and the 10-whisk deadline spans 10 mm of the sweep.
    threshold: 0.2
    deadline_whisks: 10
    forced: false

recorder:
  ros__parameters:
    use_sim_time: true
    topics: [whiskers/deflection, whisk/cycle, whisk/trajectory, sim/ground_truth, arm/pose,
             arm/command, perception/posterior, perception/percept, sim/variability, /clock]

sweep:
  ros__parameters:
    use_sim_time: true
    # The 100 mm sweep of the reference model's training runs (lepora2012), twice as fast
    # (1 mm/s, 0.5 mm per whisk): 100 s of simulated time, 200 whisks.
    sweep_speed: 0.001
    linger: 1.0
