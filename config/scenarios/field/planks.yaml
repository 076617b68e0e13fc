# Field scenario: A plank deck: boards 20 cm wide along y0 with dark seams.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/planks
seed: 108

render:
  deck: {texture: planks, level_dn: 150, plank_width_m: 0.2, seam_width_m: 0.015, seam_level: 0.35}
