# Field scenario: Combination: a muddy, rusty stand with a tool joint on a stained, painted
# deck, auto-exposure hunting.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/worn_pipe
seed: 121

render:
  noise_sigma_dn: 3.0
  deck: {texture: plain, level_dn: 145, stains: 6, painted_lines: 3}
  pipe_finish:
    level_to_deck: 0.4
    patches: 6
    patch_level: 2.0
    tool_joint: {height_m: 0.45, length_m: 0.3, diameter_scale: 1.3}
  light:
    exposure: {amplitude: 0.25, period_s: 4.0}
