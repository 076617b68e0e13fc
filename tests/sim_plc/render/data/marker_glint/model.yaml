# TDH Vision stereo model (thesis chapter 3). Written by tdh-calib; numbers have
# 17 significant digits so the model reloads bit-exactly.
format: 1
method: refined
image: {width: 640, height: 480}
figures:
  samples: 0
  rms_reproj_px: 0
  inliers: 0
  holdout_samples: 0
  mae_ed_m: 0
  std_ed_m: 0
  max_ed_m: 0
refined:
  left:
    fx: 875
    fy: 875
    cx: 319.5
    cy: 239.5
    k1: 0.017999999999999999
    k2: 0
    R:
      - [1, 0, 0]
      - [0, 0.71933980033865119, -0.69465837045899725]
      - [0, 0.69465837045899725, 0.71933980033865119]
    t: [0.26500000000000001, 1.3667456206434372, 1.3198509038720947]
  right:
    fx: 875
    fy: 875
    cx: 322
    cy: 241
    k1: 0.02
    k2: 0
    R:
      - [0.99998591148089577, -0.0031490653731079247, 0.0042731986845950132]
      - [0.0052359618377124653, 0.71751207300326592, -0.6965263884435321]
      - [-0.00087266451523514957, 0.69653894972343933, 0.71751845270683579]
    t: [-0.27097949075134248, 1.3618854088192114, 1.3236552605710721]
  arm_sag: {reference_d2_m: 1.3999999999999999, drop_per_m: 0.0090909090909090922}
