# Cart-pole: G = R^1 (cart translation along x), shape S = S^1 (pole_joint), one input (the push).
gravity: [0, 0, -9.81]
base: {joints: [base_x]}
symmetry: [base_x]
actuators:
  - {name: push, joint: base_x}
