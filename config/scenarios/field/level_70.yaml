# Field scenario: A light pipe (new, galvanised or frosted): 0.7 of the deck's level.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/level_70
seed: 102

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {level_to_deck: 0.7}
