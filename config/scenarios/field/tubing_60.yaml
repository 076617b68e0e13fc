# Field scenario: Tubing, 2 3/8 in (60.3 mm), with the job set to it.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/tubing_60
seed: 124

pipes:
  diameter_m: 0.0603

detect:
  pipe: {diameter_m: 0.0603}

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {level_to_deck: 0.4}
