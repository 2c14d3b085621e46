# Planar aerial manipulator with a two-link arm: G = SE(2), shape S = T^2 (shoulder, elbow).
# Collective thrust along the body +z axis through the quadrotor COM, a body torque about +y and
# the shoulder's torque: rank F = 3 = dim G, so the elbow is passive (d = 2 unactuated equations).
# geoflat's verdict is `none`: Δ has rank 4 almost everywhere (the sideways translation, its
# covariant derivative — the other translation — and the passive elbow's field with its covariant
# derivatives), so only one direction of TQ is orthogonal to Δ and no 2-D section can be. The
# elbow's equation is a pendulum's on an accelerating pivot: it keeps the forearm's angular
# acceleration, which no function of the configuration removes.
gravity: [0, 0, -9.81]
base: {free_flyer: planar}
symmetry: rigid
actuators:
  - {name: thrust, force: {link: base_link, point: [0, 0, 0], directions: [[0, 0, 1]]}}
  - {name: body_torque, torque: {link: base_link, axes: [[0, 1, 0]]}}
  - {name: shoulder, joint: shoulder}
solver:
  elements: 4
  quadrature: 6
  cost: momentum
  reference_link: auto
