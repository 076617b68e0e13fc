# Field scenario: Low sun from the right: the light rises by 70 % across the image.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/gradient
seed: 112

render:
  deck: {texture: plain, level_dn: 150}
  light: {gradient: 0.35}
