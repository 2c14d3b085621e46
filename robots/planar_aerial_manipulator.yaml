# Planar aerial manipulator: G = SE(2) (rigid motions of the x–z plane), shape S = S^1 (arm_joint).
# Collective thrust along the body +z axis through the quadrotor COM, a body torque about +y, and the
# arm joint's torque: rank F = 3 = dim G.
gravity: [0, 0, -9.81]
base: {free_flyer: planar}
symmetry: rigid
actuators:
  - {name: thrust, force: {link: base_link, point: [0, 0, 0], directions: [[0, 0, 1]]}}
  - {name: body_torque, torque: {link: base_link, axes: [[0, 1, 0]]}}
  - {name: arm, joint: arm_joint}
solver:
  elements: 8
  quadrature: 6
  cost: momentum
  reference_link: auto
