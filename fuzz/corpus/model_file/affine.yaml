# TDH Vision stereo model (thesis chapter 3). Written by tdh-calib; numbers have
# 17 significant digits so the model reloads bit-exactly.
format: 1
method: affine
image: {width: 640, height: 480}
figures:
  samples: 4500
  rms_reproj_px: 5.1847050851703695
  inliers: 4500
  holdout_samples: 0
  mae_ed_m: 0
  std_ed_m: 0
  max_ed_m: 0
affine:
  A_left:
    - [358.73258280603454, -26.319398398326875, -27.129004716670341, 456.94296387061422]
    - [0.024190747382137546, 261.26388125313065, -244.09848941510293, 723.94755542442613]
  A_right:
    - [358.74901897600637, 26.072689895714515, 29.076013977396837, 181.7658261012557]
    - [1.9427620000243817, 261.45314899171967, -243.96674704179748, 722.46015425212181]
