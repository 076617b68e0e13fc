# Field scenario: Steel grating: bars along x0 with dark gaps, rods across.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/grating
seed: 109

render:
  deck: {texture: grating, level_dn: 150, grating_pitch_m: 0.035, grating_gap_m: 0.012, gap_level: 0.4}
