//! Pose conversion, in one place: group elements (any [`LieGroup`]), planar free-flyer
//! coordinates and flat-output coordinates to and from world poses and twists, as ROS messages,
//! bags, the CLI's JSON and the plots carry them.
//!
//! Conventions: a world pose is a position [x, y, z] (m) and an orientation, the unit quaternion
//! [qx, qy, qz, qw]; a world twist is linear [vx, vy, vz] (m/s) and angular [wx, wy, wz] (rad/s)
//! velocity, both in the world frame. Planar robots move in the world x–z plane: their
//! coordinates are (x, z, angle) with the angle about +y (a positive angle turns +z towards +x,
//! see [`crate::lie`]); a planar pose has y = 0 and a rotation about +y, a planar twist
//! [vx, vz, wy] has vy = wx = wz = 0.

use crate::lie::{Group, LieGroup, Motion, Planar};
use crate::lift::MotionSample;
use crate::model::{JointKind, Model};
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

/// Why a world pose is not one the robot's group can take.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// The orientation quaternion is zero (or NaN).
    #[error("orientation quaternion has zero norm")]
    ZeroNorm,
    /// A planar robot's orientation must be a rotation about +y.
    #[error("orientation {0:?} is not a rotation about +y (planar robots move in the x–z plane)")]
    NotAboutY([f64; 4]),
    /// The pose is off the symmetry group (position, orientation, distance).
    #[error("pose (position {0:?}, orientation {1:?}) is not an element of the symmetry group (off it by {2:.2e})")]
    NotInGroup([f64; 3], [f64; 4], f64),
    /// A NaN or infinite position or orientation component.
    #[error("pose (position {0:?}, orientation {1:?}) is not finite")]
    NotFinite([f64; 3], [f64; 4]),
    /// A spatial orientation must be a unit quaternion (within [`QUATERNION_NORM_TOLERANCE`]).
    #[error("orientation {0:?} has norm {1:.4}: a unit quaternion is required (within {QUATERNION_NORM_TOLERANCE:e})")]
    NotUnit([f64; 4], f64),
}

pub use crate::io::plan::QUATERNION_NORM_TOLERANCE;

/// How far a pose may be from the group and still be read as an element of it (normalized
/// quaternion components, metres).
const IN_GROUP: f64 = 1e-6;

/// A pose in the world frame (also the `base` of a configuration as users write it).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldPose {
    /// [x, y, z] (m).
    pub position: [f64; 3],
    /// [qx, qy, qz, qw].
    pub orientation: [f64; 4],
}

/// A twist in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldTwist {
    /// Linear velocity [vx, vy, vz] (m/s).
    pub linear: [f64; 3],
    /// Angular velocity [wx, wy, wz] (rad/s).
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

    /// The world pose of the flat output y (a motion of the world; groups without rotation have
    /// the identity orientation).
    pub fn of_flat_output(y: &Motion<f64>) -> WorldPose {
        WorldPose { position: [y.t.x, y.t.y, y.t.z], orientation: y.quaternion() }
    }

    /// Flat-output coordinates (x, z, angle) of a pose for `group` (inverse of
    /// [`WorldPose::of_flat_output`]): where the group rotates, the orientation must be a rotation
    /// about +y; where it does not, the orientation is ignored and the angle is 0.
    pub fn to_flat_output(&self, group: &Group) -> Result<[f64; 3], PoseError> {
        let angle = if group.has_rotation() { planar_angle(&self.orientation)? } else { 0.0 };
        Ok([self.position[0], self.position[2], angle])
    }
}

impl WorldPose {
    /// The world pose of an element of any symmetry group (its motion (R, t) of the world).
    pub fn of_element<G: LieGroup>(group: &G, g: &G::Element<f64>) -> WorldPose {
        let (r, t) = group.pose(g);
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        WorldPose { position: [t.x, t.y, t.z], orientation: [q.i, q.j, q.k, q.w] }
    }

    /// The element of `group` this pose is (inverse of [`WorldPose::of_element`]); the quaternion
    /// may have any non-zero norm. A pose off the group (a rotation the group does not have, a
    /// translation off its axes) by more than 1e-6 is refused rather than projected, whatever
    /// the group: translations refuse any rotation.
    pub fn to_element<G: LieGroup>(&self, group: &G) -> Result<G::Element<f64>, PoseError> {
        let o = self.orientation;
        let n = o.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(n >= 1e-9) {
            return Err(PoseError::ZeroNorm);
        }
        let q = UnitQuaternion::from_quaternion(Quaternion::new(o[3], o[0], o[1], o[2]));
        let (r, t): (Matrix3<f64>, Vector3<f64>) = (q.to_rotation_matrix().into_inner(), Vector3::from(self.position));
        let g = group.project(&r, &t);
        let (rg, tg) = group.pose(&g);
        let off = (rg - r).amax().max((tg - t).amax());
        if off > IN_GROUP {
            return Err(PoseError::NotInGroup(self.position, self.orientation, off));
        }
        Ok(g)
    }
}

impl WorldPose {
    /// This pose with a finite position and a unit quaternion (norm within
    /// [`QUATERNION_NORM_TOLERANCE`]), normalized: how spatial poses are read from messages.
    pub fn unit(&self) -> Result<WorldPose, PoseError> {
        let (p, o) = (self.position, self.orientation);
        if p.iter().chain(o.iter()).any(|x| !x.is_finite()) {
            return Err(PoseError::NotFinite(p, o));
        }
        let n = o.iter().map(|x| x * x).sum::<f64>().sqrt();
        if (n - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
            return Err(PoseError::NotUnit(o, n));
        }
        Ok(WorldPose { position: p, orientation: o.map(|x| x / n) })
    }

    /// The rotation matrix (world from body) of the orientation, normalized.
    pub fn rotation(&self) -> Matrix3<f64> {
        let o = self.orientation;
        UnitQuaternion::from_quaternion(Quaternion::new(o[3], o[0], o[1], o[2])).to_rotation_matrix().into_inner()
    }

    /// Writes this pose as the free-flyer base's coordinates into `q`: a spatial free-flyer
    /// (floating joint) takes the position and the unit quaternion ([`WorldPose::unit`]), a planar
    /// one (x, z, pitch) with the orientation a rotation about +y of any non-zero norm
    /// ([`planar_angle`]). Nothing is written for a robot without a free-flyer.
    pub fn write_base(&self, model: &Model, q: &mut [f64]) -> Result<(), PoseError> {
        if let Some(j) = model.joints.iter().find(|j| j.kind == JointKind::Floating) {
            let p = self.unit()?;
            q[j.idx_q..j.idx_q + 3].copy_from_slice(&p.position);
            q[j.idx_q + 3..j.idx_q + 7].copy_from_slice(&p.orientation);
        } else if let Some(ff) = model.free_flyer_coords() {
            let a = planar_angle(&self.orientation)?;
            for (c, v) in ff.into_iter().zip([self.position[0], self.position[2], a]) {
                q[c] = v;
            }
        }
        Ok(())
    }

    /// A spatial flat-output sample at time `t` from this world pose (a unit quaternion, see
    /// [`WorldPose::unit`]) and its world-frame derivatives: `derivatives[k]` the (k+1)-th time
    /// derivative, linear of the origin, angular the k-th derivative of the world angular
    /// velocity ω (the convention of [`MotionSample::from_world_derivatives`]).
    pub fn motion_sample(&self, t: f64, derivatives: &[WorldTwist; 4]) -> Result<MotionSample, PoseError> {
        let p = self.unit()?;
        let position = [
            Vector3::from(p.position),
            Vector3::from(derivatives[0].linear),
            Vector3::from(derivatives[1].linear),
            Vector3::from(derivatives[2].linear),
            Vector3::from(derivatives[3].linear),
        ];
        let angular = derivatives.map(|d| Vector3::from(d.angular));
        Ok(MotionSample::from_world_derivatives(t, &position, &p.rotation(), &angular))
    }

    /// The spatial free-flyer's base pose in `q` (None without a floating joint).
    pub fn of_floating_base(model: &Model, q: &[f64]) -> Option<WorldPose> {
        let j = model.joints.iter().find(|j| j.kind == JointKind::Floating)?;
        let (a, b) = (j.idx_q, j.idx_q + 3);
        Some(WorldPose { position: [q[a], q[a + 1], q[a + 2]], orientation: [q[b], q[b + 1], q[b + 2], q[b + 3]] })
    }
}

impl WorldTwist {
    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.linear.iter().chain(self.angular.iter()).all(|x| x.is_finite())
    }

    /// The world-frame twist of a body at `pose` moving with body twist `body` = (linear, angular)
    /// in its own frame (a floating joint's velocity coordinates): ṗ = R v, ω = R ω_b.
    pub fn of_body(pose: &WorldPose, body: &[f64]) -> WorldTwist {
        let r = pose.rotation();
        let (v, w) = (Vector3::new(body[0], body[1], body[2]), Vector3::new(body[3], body[4], body[5]));
        WorldTwist { linear: (r * v).into(), angular: (r * w).into() }
    }

    /// The world-frame acceleration of that body given the body twist's time derivative `dbody`:
    /// p̈ = R (v̇ + ω_b × v), ω̇ = R ω̇_b.
    pub fn of_body_acceleration(pose: &WorldPose, body: &[f64], dbody: &[f64]) -> WorldTwist {
        let r = pose.rotation();
        let (v, w) = (Vector3::new(body[0], body[1], body[2]), Vector3::new(body[3], body[4], body[5]));
        let (dv, dw) = (Vector3::new(dbody[0], dbody[1], dbody[2]), Vector3::new(dbody[3], dbody[4], dbody[5]));
        WorldTwist { linear: (r * (dv + w.cross(&v))).into(), angular: (r * dw).into() }
    }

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

    #[test]
    fn group_elements_round_trip_through_world_poses_and_poses_off_the_group_are_refused() {
        use crate::lie::{Se2, Se3, So3, Translations};
        let xi = [0.3, -1.2, 0.8, 2.0, -0.4, 1.1];
        let g = Se3.exp::<f64>(&xi);
        let back = WorldPose::of_element(&Se3, &g).to_element(&Se3).unwrap();
        assert!((back.to_homogeneous() - g.to_homogeneous()).amax() < 1e-14);
        let r = So3.exp::<f64>(&xi[3..]);
        assert!(WorldPose::of_element(&So3, &r).to_element(&So3).unwrap().angle_to(&r) < 1e-14);
        // SE(2) is the x–z plane: its world pose equals the planar one, and back
        let p = Se2.exp::<f64>(&xi[..3]);
        let w = WorldPose::of_element(&Se2, &p);
        let planar = WorldPose::of_planar(&p);
        assert!(w.position.iter().zip(planar.position).all(|(a, b)| (a - b).abs() < 1e-14));
        assert!(w.orientation.iter().zip(planar.orientation).all(|(a, b)| (a - b).abs() < 1e-14));
        let b = w.to_element(&Se2).unwrap();
        assert!((b.angle - p.angle).abs() < 1e-14 && (b.t[0] - p.t[0]).abs() < 1e-14 && (b.t[1] - p.t[1]).abs() < 1e-14);
        // off the group: a pose out of the x–z plane for SE(2), any rotation for translations
        let spatial = WorldPose::of_element(&Se3, &g);
        assert!(matches!(spatial.to_element(&Se2), Err(PoseError::NotInGroup(..))));
        assert!(matches!(spatial.to_element(&Translations::spatial()), Err(PoseError::NotInGroup(..))));
        let moved = WorldPose { position: [1.0, 2.0, 3.0], orientation: [0.0, 0.0, 0.0, 2.0] };
        assert_eq!(moved.to_element(&Translations::spatial()).unwrap(), Vector3::new(1.0, 2.0, 3.0));
        assert!(matches!(moved.to_element(&Translations::planar()), Err(PoseError::NotInGroup(..))));
        assert_eq!(WorldPose { position: [0.0; 3], orientation: [0.0; 4] }.to_element(&Se3), Err(PoseError::ZeroNorm));
    }
}
