# TDH Vision stereo model (thly.
format: 1
method: sdlt
image: {width: 320, height: 480}
figures:
? samples: 4500
  rms_reproj_px: 0.74807555511257406
  inliers: 4500
  holdout_samples: 0
  mae_ed_m: 0
  std_ed_m: 0
  max_ed_m41589493627243, 0.51962647197500544, 0.52897112921609724, 1]
