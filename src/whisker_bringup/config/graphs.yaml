# Node graphs of the whisker stack: which nodes each job runs and the parameters file they
# read. The launch files (launch/*.launch.py) and the pip-based launcher both read this file.
# A node marked required ends the whole graph when it exits.

demo:
  description: G1 head sweeping over a hemi-cylinder, whisking; Bayesian perception; recording.
  params: demo.yaml
  nodes:
    - {package: whisker_sim, executable: sim, name: sim}
    - {package: whisker_sim, executable: whisk_generator, name: whisk_generator}
    - {package: whisker_perception, executable: decision, name: decision}
    - {package: whisker_bringup, executable: recorder, name: recorder}
    - {package: whisker_bringup, executable: sweep, name: sweep, required: true}

g1:
  description: The G1 rig alone (sim + whisk generator), for your own perception or control nodes.
  params: g1.yaml
  nodes:
    - {package: whisker_sim, executable: sim, name: sim}
    - {package: whisker_sim, executable: whisk_generator, name: whisk_generator}

stage:
  description: The stage rig of Evans et al. 2010 (sim + XY stage controller + minimal impingement; the template classifier needs a template file, see whisker_perception).
  params: stage.yaml
  nodes:
    - {package: whisker_sim, executable: sim, name: sim}
    - {package: xy_stage, executable: xy_stage, name: xy_stage}
    - {package: xy_stage, executable: mi_controller, name: mi_controller}
