# TDH Vision stereo model (thesis chapter 3). Written by tdh-calib; numbers have
# 17 significant digits so the model reloads bit-exactly.
format: 1
method: affine
image: {width: 640, height: 480}
figures:
  samples: 4500
  rms_reproj_px: 5.1790533947414072
  inliers: 4500
  holdout_samples: 3000
  mae_ed_m: 0.015209656925677287
  std_ed_m: 0.0093159387725641508
  max_ed_m: 0.069635006425137758
affine:
  A_left:
    - [358.38914322540279, -26.24406606558556, -27.064403688617524, 456.77411220553506]
    - [0.044122115728018836, 261.12142164190243, -243.97773430229489, 723.70432798802926]
  A_right:
    - [358.35260319359412, 25.983792805212925, 29.00154117654974, 181.95717726826078]
    - [1.9149104761151008, 261.28838666796707, -243.82955550661475, 722.1843648082953]
distortion_correction:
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
