# Field scenario: The mast's hard shadow: a band across the deck and the pipe.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/mast_shadow
seed: 111

render:
  deck: {texture: plain, level_dn: 150}
  light:
    shadow: {factor: 0.45, width_m: 0.4, angle_deg: 25.0, offset_m: 2.3}
