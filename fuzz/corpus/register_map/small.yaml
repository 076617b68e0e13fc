register_map:
  version: 3
  input:
    - {name: st, address: 0, type: bits, update: x, description: d, bits: [{bit: 0, name: a, description: d}]}
    - {name: big, address: 1, type: i32, scale: 0.001, unit: m, range: [-10, 10], update: x, description: d}
    - {name: e, address: 4, type: enum, update: x, description: d, enum: [{value: 0, name: A, description: d}]}
  holding:
    - {name: h, address: 0, type: u16, access: RW, range: [0, 100], update: x, description: d}
    - {name: f, address: 2, type: f32, access: RW, range: [-1, 1], update: x, description: d}
