# Field scenario: Wet or oiled pipe: a narrow highlight along the lit side.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/specular
seed: 106

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {level_to_deck: 0.35, specular_dn: 60}
