# Field scenario: The torso turning during the exposure: 6 px of horizontal blur.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/motion_blur
seed: 116

render:
  deck: {texture: plain, level_dn: 150}
  motion_blur_px: 6.0
