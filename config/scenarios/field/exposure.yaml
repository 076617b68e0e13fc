# Field scenario: Auto-exposure hunting: gain swings by 30 % every 3 s, each camera on its own.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/exposure
seed: 113

render:
  deck: {texture: plain, level_dn: 150}
  light:
    exposure: {amplitude: 0.3, period_s: 3.0}
