# Soft PLC against `tdh-vision link-test` (integration test). link-test's
# synthetic set-points are polar (d2 = distance of the grab point, up to
# 1.95 m, theta3 = 0), so this robot's radial joint reaches 2.0 m; everything
# else is the default rig. link-test publishes a result every 100 ms, so the
# counter-stall limit is 30 scans. The approach tolerance cannot be met, so
# the trip-out keeps tracking the moving grab point (no grab attempts).
name: linktest
seed: 3
world:
  robot:
    limits: {theta1_deg: [-90.0, 90.0], d2_m: [0.3, 2.0], theta3_deg: [-180.0, 0.0]}
plc:
  scan_period_s: 0.010
  link:
    stale_scans: 30
    heartbeat_timeout_s: 0.35
    connect_timeout_s: 1.0
    response_timeout_s: 0.05
    link_lost_abort_s: 1.5
  tripout:
    approach_tolerance_m: 0.0005
    settle_scans: 1000
