# Field scenario: Mud and rust patches along the pipe, some around it, some on one side.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/mud_rust
seed: 107

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {level_to_deck: 0.3, patches: 8, patch_level: 2.2}
