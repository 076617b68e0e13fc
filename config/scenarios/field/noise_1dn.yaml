# Field scenario: A quiet sensor: 1 DN of noise.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/noise_1dn
seed: 114

render:
  deck: {texture: plain, level_dn: 150}
  noise_sigma_dn: 1.0
