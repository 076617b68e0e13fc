# Field scenario: The field baseline: the default world's pipe and clutter before a plain
# deck instead of the sky backdrop.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/plain_deck
seed: 101

render:
  deck: {texture: plain, level_dn: 150}
