# Field scenario: Oil stains and painted lines on a plain deck.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/stains_paint
seed: 110

render:
  deck: {texture: plain, level_dn: 140, stains: 8, stain_level: 0.55, painted_lines: 4, paint_level: 1.5}
