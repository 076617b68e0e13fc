# Field scenario: Rain: bright slanted streaks before the lens.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/rain
seed: 117

render:
  deck: {texture: plain, level_dn: 150}
  rain: {streaks: 120, level_dn: 40}
