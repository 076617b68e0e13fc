# Field scenario: Combination: a plank deck in low sun, the mast's shadow across it, an oiled
# pipe with a highlight.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/sunny_afternoon
seed: 119

render:
  noise_sigma_dn: 3.0
  deck: {texture: planks, level_dn: 165, seam_level: 0.4}
  pipe_finish: {level_to_deck: 0.35, specular_dn: 50}
  light:
    gradient: 0.25
    shadow: {factor: 0.5, width_m: 0.5, angle_deg: -20.0, offset_m: 2.0}
