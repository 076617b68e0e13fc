# Field scenario: Night: a floodlight's hot spot and dark corners.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/night
seed: 118

render:
  deck: {texture: plain, level_dn: 150}
  light:
    night: {base: 0.3, hot_spot_gain: 1.3, hot_spot: [0.55, 0.35], radius: 0.4}
