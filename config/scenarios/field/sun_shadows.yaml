# Field scenario: Low sun behind the cameras, to the right: every pipe, stand and bar casts a
# hard shadow across the deck, as dark as a light pipe and about as wide; the
# shadows cross the pipe's band and meet it where it reaches the deck.
# The default world's rig, robot and clutter (absent sections keep the
# defaults); `tdh-vision detect-report` renders it and judges the detector.
name: field/sun_shadows
seed: 131

render:
  deck: {texture: plain, level_dn: 160}
  light:
    sun: {shadow_factor: 0.45, elevation_deg: 35.0, azimuth_deg: -70.0}
