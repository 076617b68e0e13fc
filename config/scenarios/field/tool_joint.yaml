# Field scenario: A tool joint: a section 30 % wider, 35 cm long, 0.3 m above the gripper plane.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/tool_joint
seed: 105

render:
  deck: {texture: plain, level_dn: 150}
  pipe_finish: {tool_joint: {height_m: 0.3, length_m: 0.35, diameter_scale: 1.3}}
