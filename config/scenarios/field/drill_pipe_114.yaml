# Field scenario: Drill pipe, 4 1/2 in (114.3 mm), with the job set to it.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/drill_pipe_114
seed: 123

pipes:
  diameter_m: 0.1143

detect:
  pipe: {diameter_m: 0.1143}

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {level_to_deck: 0.4}
