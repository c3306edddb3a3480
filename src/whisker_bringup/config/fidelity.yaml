# What each experiment is judged on against its paper: the quantities, the paper's values and the
# tolerances, fixed here BEFORE the full runs (whisker_bringup.experiments.fidelity reads it).
#
# Per quantity:
#   value      where the number is in the run's summary.json (dotted; results[i] indexes a list)
#   paper      the paper's value (a number, or true for a finding the paper states)
#   tolerance  |simulation - paper| allowed (same unit), or
#   range      [low, high] the simulation must lie in (for the paper's bounds, e.g. "> 60 %"), or
#   min_fraction  for a finding (paper: true): share of the session seeds in which it must hold (0.6: two of three)
#   fitted     true for the ONE quantity per paper that `calibrate` fits (calibration.<rig>.scale
#              in whisker_sim config/variability.yaml); every other quantity is a prediction
#   explanation  written AFTER the full runs, for a quantity outside its tolerance: why it misses
#              (the tolerance itself is never changed after the runs)
# The simulation value is the mean over the replicates (independent session seeds of one robot).

lepora2012:
  replicates: {full: 3, quick: 1}
  rig: g1
  quantities:
    - {quantity: 'interrogation: minimum shape error', unit: mm, value: paper_comparison.interrogation_min_shape_error_mm,
       paper: 4.0, tolerance: 0.6, fitted: true, note: 'Fig. 4A: "the minimum error of 4 mm for shape"'}
    - {quantity: 'interrogation: minimum position error', unit: mm, value: paper_comparison.interrogation_min_position_error_mm,
       paper: 0.2, tolerance: 0.5, note: 'Fig. 4B, about 0.2 mm'}
    - {quantity: 'interrogation: whisks to reach the minimum', unit: whisks, value: paper_comparison.interrogation_plateau_whisks,
       paper: 15, tolerance: 5, note: '"reaching a steady minimum after about 15 whisks"'}
    - {quantity: 'forced free response, threshold >= 0.5: shape error', unit: mm,
       value: paper_comparison.forced_shape_error_above_0.5_mm, paper: 4.0, tolerance: 2.0, note: 'Fig. 5A, black'}
    - {quantity: 'forced free response, threshold >= 0.5: position error', unit: mm,
       value: paper_comparison.forced_position_error_above_0.5_mm, paper: 2.0, tolerance: 1.5, note: 'Fig. 5B, black',
       explanation: 'the simulated robot tells neighbouring 5 mm position groups apart almost perfectly at every
         threshold (0.1 mm, as in interrogation), where the real robot''s forced decisions erred by 2 mm. Within a
         sweep the simulated head moves on a smooth, repeatable path (arm error 0.1 mm per move; after calibration
         object placement and head mounting errors of 0.06-0.09 mm), so the order in which the four whiskers meet
         the object pins the position down; the real robot probably had variability along the sweep (arm path,
         whisker slip) that blurs neighbouring groups. Only the shape error was fitted; the profile has no
         within-sweep source that could be fitted to the position error as well.'}
    - {quantity: 'unforced, threshold >= 0.6: class accuracy', unit: '1',
       value: paper_comparison.unforced_class_accuracy_above_0.6, paper: 'near-perfect', range: [0.9, 1.0],
       note: 'Fig. 5, red: near-perfect'}
    - {quantity: 'unforced, threshold >= 0.6: null-decision rate', unit: '1',
       value: paper_comparison.unforced_null_rate_above_0.6, paper: '> 0.60', range: [0.6, 1.0], note: 'Fig. 7'}
    - {quantity: 'unforced, threshold >= 0.6: mean reaction time', unit: whisks,
       value: paper_comparison.unforced_mean_reaction_above_0.6, paper: '>= 12', range: [12.0, 20.0],
       note: 'Fig. 6B, red (20 whisks: the deadline)'}
    - {quantity: 'forced reaction time rises with threshold', value: trends.reaction_time_rises_with_threshold,
       paper: true, min_fraction: 0.6, note: 'Fig. 6A: the reaction-time distribution widens and moves right'}
    - {quantity: 'forced errors fall with threshold', value: trends.forced_error_falls_with_threshold,
       paper: true, min_fraction: 0.6, note: 'Fig. 5'}
    - {quantity: 'unforced at least as accurate as forced', value: trends.unforced_at_least_as_accurate_as_forced,
       paper: true, min_fraction: 0.6, note: 'Fig. 5, red below black'}
    - {quantity: 'null rate rises with threshold', value: trends.null_rate_rises_with_threshold,
       paper: true, min_fraction: 0.6, note: 'Fig. 7'}
    - {quantity: 'more null decisions at the extreme head positions', value: trends.null_rate_higher_at_extreme_positions,
       paper: true, min_fraction: 0.6, note: 'Fig. 8'}

evans2010:
  replicates: {full: 3, quick: 1}
  rig: stage
  quantities:
    - {quantity: 'template classifier, 13 x 50 templates: score', unit: '1', value: 'results[1].score',
       paper: 0.65, tolerance: 0.0975, fitted: true,
       note: '"65 % of inputs within 50 mm/s of speed and 10 mm of radial distance" (quick: its middle set)'}
    - {quantity: 'adaptive EM templates: score', unit: '1', value: 'results[-1].score', paper: 0.66, tolerance: 0.10,
       note: '"66 % of inputs"'}
    - {quantity: 'score falls as templates are removed', value: trends.accuracy_falls_as_templates_are_removed,
       paper: true, min_fraction: 0.6, note: '"This performance decreases as the number of templates used is reduced"'}
    - {quantity: 'EM close to hand-picked templates of the same size', value: trends.em_close_to_hand_picked_same_size,
       paper: true, min_fraction: 0.6, note: '66 % against 65 %'}
    - {quantity: 'peak deflection depends on speed at a fixed radial distance', value: trends.speed_confounds_peak_deflection,
       paper: true, min_fraction: 0.6, note: 'Fig. 2: "a given radial distance results in differing deflection magnitudes depending on movement speed"'}
