# Field scenario: Combination: night on the grating, rain, a wet pipe, a noisy sensor.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/rainy_night
seed: 120

render:
  noise_sigma_dn: 4.0
  deck: {texture: grating, level_dn: 150, gap_level: 0.45}
  pipe_finish: {level_to_deck: 0.45, specular_dn: 40}
  light:
    night: {base: 0.35, hot_spot_gain: 1.25, hot_spot: [0.45, 0.4], radius: 0.45}
  rain: {streaks: 80, level_dn: 30}
