# Field scenario: Combination, the worst we expect: planks, shadow, gradient, rain, blur,
# noise, a light pipe with mud.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/storm
seed: 122

render:
  noise_sigma_dn: 4.0
  motion_blur_px: 4.0
  deck: {texture: planks, level_dn: 150, stains: 4}
  pipe_finish: {level_to_deck: 0.5, patches: 4, specular_dn: 30}
  light:
    gradient: 0.3
    shadow: {factor: 0.5, width_m: 0.4, angle_deg: 35.0, offset_m: 2.1}
  rain: {streaks: 60, level_dn: 30}
