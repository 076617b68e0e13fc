# TDH Vision service configuration: one section per component.
# Camera, model and filter sections are added by their components.

# The PLC contract: which register map is served and the handshake timings.
plc_contract:
  register_map: register_map.yaml   # relative to this file
  handshake:
    results_max_age_s: 0.5          # results_valid is cleared when the result is older
    plc_heartbeat_timeout_s: 1.0    # plc_link_ok is cleared when the PLC heartbeat stops changing this long
    vision_heartbeat_period_s: 0.1  # vision_heartbeat increments at this period
    calib_min_samples: 20           # CALIB_START parameter range (0 = configured count)
    calib_max_samples: 100000

# Modbus TCP server (the PLC is the client). 502 needs CAP_NET_BIND_SERVICE (systemd unit).
modbus_tcp:
  enabled: true
  bind: 0.0.0.0
  port: 1502
  max_clients: 8
  idle_timeout_s: 60
  frame_timeout_s: 1.0

# Modbus RTU server on a serial line (the thesis' RS-232 link), the same map.
modbus_rtu:
  enabled: false
  device: /dev/ttyS0
  baud: 19200
  parity: E        # N, E or O
  data_bits: 8
  stop_bits: 1
  unit_id: 1
