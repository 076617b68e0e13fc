modbus_tcp:
  write_clients: [10.20.0.5, 127.0.0.0/8]
  read_clients: [10.20.1.0/24]
  max_clients: 6
  max_clients_per_address: 2
modbus_rtu: {enabled: true, device: /dev/ttyUSB0, parity: N, baud: 115200}
plc_contract: {register_map: register_map.yaml, handshake: {plc_heartbeat_timeout_s: 0.3}}
camera: {source: replay, replay: {dir: /tmp/rec}}
can: {enabled: false, iface: vcan0}
