//! Pose conversion, in one place: planar group elements, free-flyer coordinates and flat-output
//! coordinates to and from world poses and twists, as ROS messages, bags, the CLI's JSON and the
//! plots carry them.
//!
//! Conventions: a world pose is a position [x, y, z] (m) and an orientation, the unit quaternion
//! [qx, qy, qz, qw]; a world twist is linear [vx, vy, vz] (m/s) and angular [wx, wy, wz] (rad/s)
//! velocity, both in the world frame. Planar robots move in the world x–z plane: their
//! coordinates are (x, z, angle) with the angle about +y (a positive angle turns +z towards +x,
//! see [`crate::lie`]); a planar pose has y = 0 and a rotation about +y, a planar twist
//! [vx, vz, wy] has vy = wx = wz = 0.

use crate::lie::{Group, Planar};

/// Why a world pose is not one a planar robot can take.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PoseError {
    #[error("orientation quaternion has zero norm")]
    ZeroNorm,
    #[error("orientation {0:?} is not a rotation about +y (planar robots move in the x–z plane)")]
    NotAboutY([f64; 4]),
}

/// A pose in the world frame (also the `base` of a configuration as users write it).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldPose {
    pub position: [f64; 3],
    /// [qx, qy, qz, qw].
    pub orientation: [f64; 4],
}

/// A twist in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTwist {
    pub linear: [f64; 3],
    pub angular: [f64; 3],
}

/// The angle about +y of a quaternion [qx, qy, qz, qw] (any norm) that must be a rotation about +y
/// (to 1e-6 in its normalized x and z components).
pub fn planar_angle(q: &[f64; 4]) -> Result<f64, PoseError> {
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(n >= 1e-9) {
        return Err(PoseError::ZeroNorm);
    }
    let (x, y, z, w) = (q[0] / n, q[1] / n, q[2] / n, q[3] / n);
    if x.abs() > 1e-6 || z.abs() > 1e-6 {
        return Err(PoseError::NotAboutY(*q));
    }
    Ok(2.0 * y.atan2(w))
}

/// The quaternion [qx, qy, qz, qw] of a rotation by `angle` about +y (inverse of [`planar_angle`]).
pub fn about_y(angle: f64) -> [f64; 4] {
    [0.0, (0.5 * angle).sin(), 0.0, (0.5 * angle).cos()]
}

impl WorldPose {
    /// The pose of planar coordinates (x, z, angle).
    pub fn planar([x, z, angle]: [f64; 3]) -> WorldPose {
        WorldPose { position: [x, 0.0, z], orientation: about_y(angle) }
    }

    /// The pose of a planar rigid motion.
    pub fn of_planar(g: &Planar<f64>) -> WorldPose {
        WorldPose::planar([g.t[0], g.t[1], g.angle])
    }

    /// Planar coordinates (x, z, angle) of a pose; y is ignored, the orientation must be a rotation
    /// about +y.
    pub fn to_planar(&self) -> Result<[f64; 3], PoseError> {
        Ok([self.position[0], self.position[2], planar_angle(&self.orientation)?])
    }

    /// The world pose of the flat output y, an element of `group`: groups without rotation leave
    /// the orientation at the identity.
    pub fn of_flat_output(group: &Group, y: &Planar<f64>) -> WorldPose {
        let angle = if group.has_rotation() { y.angle } else { 0.0 };
        WorldPose::planar([y.t[0], y.t[1], angle])
    }

    /// Flat-output coordinates (x, z, angle) of a pose for `group` (inverse of
    /// [`WorldPose::of_flat_output`]): where the group rotates, the orientation must be a rotation
    /// about +y; where it does not, the orientation is ignored and the angle is 0.
    pub fn to_flat_output(&self, group: &Group) -> Result<[f64; 3], PoseError> {
        let angle = if group.has_rotation() { planar_angle(&self.orientation)? } else { 0.0 };
        Ok([self.position[0], self.position[2], angle])
    }
}

impl WorldTwist {
    /// The twist of planar rates (x', z', angle').
    pub fn planar([vx, vz, w]: [f64; 3]) -> WorldTwist {
        WorldTwist { linear: [vx, 0.0, vz], angular: [0.0, w, 0.0] }
    }

    /// Planar rates (x', z', angle') of a twist: its x–z linear and y angular components (the
    /// others are not planar motion and are ignored).
    pub fn to_planar(&self) -> [f64; 3] {
        [self.linear[0], self.linear[2], self.angular[1]]
    }

    /// Flat-output rates (x', z', angle') of a twist for `group`: the angle rate is 0 where the
    /// group does not rotate.
    pub fn to_flat_output(&self, group: &Group) -> [f64; 3] {
        let [vx, vz, w] = self.to_planar();
        [vx, vz, if group.has_rotation() { w } else { 0.0 }]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planar_poses_round_trip_and_non_planar_ones_are_refused() {
        for a in [-3.0, -0.5, 0.0, 1.0, 3.1] {
            let p = WorldPose::planar([1.5, -2.0, a]);
            let back = p.to_planar().unwrap();
            assert!((back[0] - 1.5).abs() < 1e-15 && (back[1] + 2.0).abs() < 1e-15 && (back[2] - a).abs() < 1e-12);
        }
        // R(a) turns +z towards +x: the quaternion about +y rotates (0, 0, 1) to (sin a, 0, cos a)
        let q = about_y(0.3);
        let uq = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
        let v = uq * nalgebra::Vector3::z();
        assert!((v.x - 0.3f64.sin()).abs() < 1e-15 && (v.z - 0.3f64.cos()).abs() < 1e-15);
        assert_eq!(planar_angle(&[0.0; 4]), Err(PoseError::ZeroNorm));
        assert!(matches!(planar_angle(&[0.1, 0.0, 0.0, 1.0]), Err(PoseError::NotAboutY(_))));
        assert!((planar_angle(&[0.0, 2.0, 0.0, 2.0]).unwrap() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        let t = WorldTwist::planar([1.0, 2.0, 3.0]);
        assert_eq!(t.to_planar(), [1.0, 2.0, 3.0]);
        assert_eq!(t.linear[1], 0.0);
    }
}
