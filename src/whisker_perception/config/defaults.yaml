# Default parameters of the whisker_perception nodes (the one source of truth; nodes declare
# their parameters from this file; what each one allows is in parameters.yaml beside it).
decision:
  ros__parameters:
    # Histogram model file written by `train` or `train_tracking_model` (.npz). Required.
    model_path: ''
    # Perception method: 'tracking' (position-tracking Bayes filter moved by the head's
    # displacement from arm/pose, smoothed and tempered likelihoods of the model file) or
    # 'lepora2012' (the paper's: eq. 5 mean log-likelihoods, stationary update).
    method: 'tracking'
    # [m] Tracking: standard deviation of the head's position change per whisk as the filter
    # models it (>= 0; arm repeatability and slack for an imperfect position axis).
    motion_noise: 0.0005
    # [1] Tracking: world-frame direction [x, y, z] along which the model's positions increase
    # (normalised). [0, 0, 0]: the model's own (its training sweeps' direction), or [-1, 0, 0]
    # (the lepora2012 and sweep-node direction) for model files that have none.
    position_axis: [0.0, 0.0, 0.0]
    # 'free_response' (stop when any posterior > threshold) or 'interrogation' (stop after
    # interrogation_whisks whisks).
    paradigm: 'free_response'
    # Posterior threshold p of the free-response paradigm, in [0, 1).
    threshold: 0.9
    # Whisks per decision in the interrogation paradigm (>= 1).
    interrogation_whisks: 10
    # Free response: end a decision after this many whisks (0: no deadline).
    deadline_whisks: 20
    # At the deadline: true -> the MAP class (forced choice); false -> a null decision.
    forced: false
    # [s] Samples older than this behind the newest one are dropped when no whisk claims them.
    buffer_s: 10.0

template_classifier:
  ros__parameters:
    # Template file written by `train_templates` (.npz). Required.
    template_path: ''
    # [s] Window after a contact onset in which the deflection peak is searched (the same
    # window xy_stage's trial records use: xy_stage.trial.PEAK_SEARCH_S).
    peak_search_s: 0.5
    # [s] Window whose median is the whisker's resting output ...
    baseline_s: 0.1
    # [s] ... ending this long before the onset: a slow pole bends the whisker up to ~0.27 s
    # before the deflection crosses the MI threshold (36 mm/s at 180 mm, 50 mV).
    baseline_gap_s: 0.3
    # Whisker to classify ('' : the whisker named in the ContactEvent).
    whisker: ''
    # [s] Samples older than this behind the newest one are dropped.
    buffer_s: 10.0
    # "nearest": the winning template's speed and radial distance (the paper's); "interpolated":
    # refined between the winner's neighbouring templates (continuous; templates.TemplateSet.interpolate).
    estimator: nearest
