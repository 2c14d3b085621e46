# Spatial aerial manipulator with the tilt limited to [0.2, pi - 0.2].
# G = SE(3) (rigid motions of the world), shape S = S^1 x [0.2, pi - 0.2] (pan_joint, tilt_joint).
# Collective thrust along body +z through the quadrotor COM, body torques about the body axes, and
# the pan and tilt efforts: rank F = 6 = dim G.
gravity: [0, 0, -9.81]
base: {free_flyer: spatial}
symmetry: rigid
actuators:
  - {name: thrust, force: {link: base_link, point: [0, 0, 0], directions: [[0, 0, 1]]}}
  - {name: body_torque, torque: {link: base_link, axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}}
  - {name: pan, joint: pan_joint}
  - {name: tilt, joint: tilt_joint}
solver:
  elements: 8
  cost: {frame: arm_link}
  reference_link: auto
