# Planar rocket: G = R^2 (translations of the x–z plane), shape S = S^1 (base_pitch).
# A gimballed thruster: force in the body x–z plane at the thrust point (link-frame vectors).
gravity: [0, 0, -9.81]
base: {joints: [base_x, base_z, base_pitch]}
symmetry: [base_x, base_z]
actuators:
  - {name: thrust, force: {link: base_link, point: [0, 0, -0.3], directions: [[1, 0, 0], [0, 0, 1]]}}
solver:
  elements: 8
  quadrature: 6
  cost: momentum
  reference_link: auto
