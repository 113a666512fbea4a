# True robot of raw/fixture (never inside the campaign folder).
# Written by: python -m calib.simulate fixture
robot: MedRUE
units: {length: mm, angle: deg}
world:
  x: -115.587
  y: -140.868
  z: 27.452
  gamma: 0.292
  beta: -0.057
  alpha: 0.286
mechanisms:
  m1: {y_O: -153.714, z_O: 305.442, theta: 148.906, l0: 151.58, l1: 400.51, l2: 518.605, l3: 400.656, l4: 523.003, qa_offset: 1.445, qc_offset: -0.73, d_e: 0.3, d_f: 60.25}
  m2: {y_O: -156.169, z_O: 309.001, theta: 150.583, l0: 151.007, l1: 400.401, l2: 523.075, l3: 400.926, l4: 526.285, qa_offset: 1.521, qc_offset: -0.093, d_e: 249.8, d_f: 189.7}
tool:
  q1_offset: 0.0
  q6_offset: 0.15
  d_fw: 65.2
  smr: [0.2, -0.15, 60.3]
  q1_backlash: 0.076
home: {q1: 0.0, q2: -20.0, q3: -45.0, q4: -20.0, q5: -45.0, q6: 0.0}
