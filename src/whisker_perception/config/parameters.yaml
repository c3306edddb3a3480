# What each parameter of the whisker_perception nodes means and which values it accepts (the
# values are in defaults.yaml). Read by whisker_common.parameters; `ros2 param describe` shows them.

decision:
  model_path:
    description: Histogram model file written by train or train_tracking_model (.npz; '' = the installed reference model)
  method:
    description: "'tracking' (position-tracking Bayes filter moved by arm/pose) or 'lepora2012' (the paper's stationary method)"
    choices: [tracking, lepora2012]
  motion_noise:
    description: Tracking, the standard deviation of the head's position change per whisk as the filter models it
    unit: m
    range: [0.0, 0.05]
  position_axis:
    description: Tracking, world-frame direction along which the model's positions increase ([0, 0, 0] = the model's own)
    range: [-1.0, 1.0]
    length: 3
  paradigm:
    description: "'free_response' (stop when a posterior exceeds threshold) or 'interrogation' (stop after interrogation_whisks)"
    choices: [free_response, interrogation]
  threshold:
    description: Posterior threshold of the free-response paradigm
    range: [0.0, 0.999999]
  interrogation_whisks:
    description: Whisks per decision in the interrogation paradigm
    range: [1, 10000]
  deadline_whisks:
    description: Free response, end a decision after this many whisks (0 = no deadline)
    range: [0, 10000]
  forced:
    description: At the deadline, true = the MAP class (forced choice), false = a null decision
  buffer_s:
    description: Samples older than this behind the newest one are dropped when no whisk claims them
    unit: s
    range: [0.1, 600.0]

template_classifier:
  template_path:
    description: Template file written by train_templates (.npz); required
    read_only: true
  peak_search_s:
    description: Window after a contact onset in which the deflection peak is searched
    unit: s
    range: [0.01, 10.0]
    read_only: true
  baseline_s:
    description: Window whose median is the whisker's resting output ...
    unit: s
    range: [0.001, 10.0]
    read_only: true
  baseline_gap_s:
    description: ... ending this long before the onset
    unit: s
    range: [0.0, 10.0]
    read_only: true
  whisker:
    description: Whisker to classify ('' = the whisker named in the ContactEvent)
    read_only: true
  buffer_s:
    description: Samples older than this behind the newest one are dropped
    unit: s
    range: [0.1, 600.0]
    read_only: true
  estimator:
    description: "'nearest' (the winning template, the paper's) or 'interpolated' (refined between neighbouring templates)"
    choices: [nearest, interpolated]
    read_only: true
