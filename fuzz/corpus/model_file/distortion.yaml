# Radial lens distortion per camera, measured separately (thesis 3.7):
# principal point cx, cy and focal lengths fx, fy in px; k1, k2 of Brown's model.
format: 1
left:
  fx: 875
  fy: 875
  cx: 319.5
  cy: 239.5
  k1: 0.017999999999999999
  k2: 0
right:
  fx: 875
  fy: 875
  cx: 322
  cy: 241
  k1: 0.02
  k2: 0
