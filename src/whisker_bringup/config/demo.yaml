# Parameters of the demo graph (config/graphs.yaml: demo). Only what differs from each
# package's config/defaults.yaml is here. decision.model_path '' (the default) is the reference
# model installed with whisker_perception; the demo command fills in recorder.output and
# sweep.summary_path.
sim:
  ros__parameters:
    rig: g1
    object: hemicylinder_50
    # Twice real time: the 100 s sweep takes about 50 s of wall time.
    real_time_factor: 2.0
    seed: 7
    # The realistic robot (robot seed 0, the reference model's) in a session the model was not
    # trained on (its training sessions are 0, 1000 and 2000): the demo shows perception on new data.
    session_seed: 900

whisk_generator:
  ros__parameters:
    use_sim_time: true
    frequency: 2.0

decision:
  ros__parameters:
    use_sim_time: true
    paradigm: free_response
    # The tracking method's posteriors are tempered to be calibrated, and its threshold is on the
    # shape marginal (the position is reported continuously). With the reference model (1.25 mm
    # classes) 0.5 decided 34 of 43 times within the 10-whisk deadline (5 mm of the sweep), the
    # shape right in 32 of them, the continuous position 0.6 mm from the truth (session 900).
    # The joint (shape, position) posterior with 5 mm classes decided 12 of 25 times.
    threshold: 0.5
    deadline_whisks: 10
    forced: false

recorder:
  ros__parameters:
    use_sim_time: true
    # whiskers/joint_states and arm/pose are what the demo's video is rendered from (render_bag).
    topics: [whiskers/deflection, whisk/cycle, whisk/trajectory, sim/ground_truth, arm/pose,
             arm/command, perception/posterior, perception/percept, sim/variability, /clock,
             whiskers/joint_states]

sweep:
  ros__parameters:
    use_sim_time: true
    # The 100 mm sweep of the reference model's training runs (lepora2012), twice as fast
    # (1 mm/s, 0.5 mm per whisk): 100 s of simulated time, 200 whisks.
    sweep_speed: 0.001
    linger: 1.0
