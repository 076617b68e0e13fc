# Field scenario: A noisy sensor (high gain): 5 DN of noise.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/noise_5dn
seed: 115

render:
  deck: {texture: plain, level_dn: 150}
  noise_sigma_dn: 5.0
