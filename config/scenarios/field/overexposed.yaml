# Field scenario: noon sun on a light deck, the auto-exposure swinging over
# it: most frames clip the deck white (more than 30 % of the samples
# saturated, the `overexposed` verdict), the dark pipe plain against it.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/overexposed
seed: 127

render:
  noise_sigma_dn: 2.0
  deck: {texture: plain, level_dn: 245}
  light:
    exposure: {amplitude: 0.2, period_s: 3.0}
