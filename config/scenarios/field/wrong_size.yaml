# Field scenario: A stand of 88.9 mm tubing while the job is set to 73.0 mm: every frame must
# be "no pipe", naming both diameters.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/wrong_size
seed: 125

pipes:
  diameter_m: 0.0889

detect:
  pipe: {diameter_m: 0.073}

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {level_to_deck: 0.4}
