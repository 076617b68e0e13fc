# Field scenario: A pipe at 0.45 of the deck's level (oiled steel on a wet deck).
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/level_45
seed: 103

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {level_to_deck: 0.45}
