//! Motion-capture datagrams, sans-IO: OptiTrack NatNet frames ([`natnet`]) and Vicon Tracker's
//! UDP object stream ([`vicon`]), and their conversion to the SI world-frame pose.
//!
//! The world frame (drift-model's) has x and y horizontal and z up, with yaw counter-clockwise
//! from +x. A mocap system streams either Y-up (Motive's default) or Z-up axes ([`UpAxis`]);
//! the rigid body's own axes are taken as x forward and its up axis the stream's up axis, as
//! when the body is created in Motive/Tracker with the car pointing along the stream's +x.

pub mod natnet;
pub mod udp;
pub mod vicon;

use serde::{Deserialize, Serialize};

/// Which axis of the mocap stream points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UpAxis {
    /// Y up (Motive's default): world (x, y, z) = stream (x, −z, y).
    #[default]
    YUp,
    /// Z up (Vicon, Motive's Z-up option): world = stream.
    ZUp,
}

impl std::fmt::Display for UpAxis {
    /// The configuration's name (`y_up`, `z_up`).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match serde_json::to_value(self) {
            Ok(serde_json::Value::String(name)) => f.write_str(&name),
            _ => write!(f, "{self:?}"),
        }
    }
}

/// A unit quaternion in the stream's axes (x, y, z, w) \[1\].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Quaternion {
    /// x component.
    pub x: f64,
    /// y component.
    pub y: f64,
    /// z component.
    pub z: f64,
    /// w (scalar) component.
    pub w: f64,
}

impl Quaternion {
    /// How far a streamed orientation's norm may be from 1 and still count as a rotation [-]:
    /// the streams carry `f32` components, normalised to about 1e-7; a zero, scaled or NaN
    /// quaternion is no orientation at all.
    pub const UNIT_TOLERANCE: f64 = 1e-3;

    /// The Euclidean norm √(x² + y² + z² + w²) [-].
    #[must_use]
    pub fn norm(&self) -> f64 {
        let Self { x, y, z, w } = *self;
        (x * x + y * y + z * z + w * w).sqrt()
    }

    /// Whether this is a rotation: finite, with a norm within [`Self::UNIT_TOLERANCE`] of 1
    /// (q and −q are the same rotation; both pass).
    #[must_use]
    pub fn is_unit(&self) -> bool {
        (self.norm() - 1.0).abs() <= Self::UNIT_TOLERANCE
    }

    /// The rotation of Euler angles (rx, ry, rz) \[rad\] composed as R = Rx(rx)·Ry(ry)·Rz(rz)
    /// (rotations about the moving x, then y, then z axes).
    #[must_use]
    pub fn from_euler_xyz(rx: f64, ry: f64, rz: f64) -> Self {
        let (sx, cx) = (rx / 2.0).sin_cos();
        let (sy, cy) = (ry / 2.0).sin_cos();
        let (sz, cz) = (rz / 2.0).sin_cos();
        // qx ⊗ qy ⊗ qz.
        Self {
            w: cx * cy * cz - sx * sy * sz,
            x: sx * cy * cz + cx * sy * sz,
            y: cx * sy * cz - sx * cy * sz,
            z: cx * cy * sz + sx * sy * cz,
        }
    }

    /// The body's forward axis (its local +x) in the stream's axes.
    #[must_use]
    pub fn forward(&self) -> [f64; 3] {
        let Self { x, y, z, w } = *self;
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ]
    }
}

/// A planar pose in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// Position x \[m\].
    pub x: f64,
    /// Position y \[m\].
    pub y: f64,
    /// Heading, counter-clockwise from +x, in [−π, π] \[rad\].
    pub yaw: f64,
}

impl UpAxis {
    /// The world-frame pose of a body at `position` \[m\] with orientation `q`, both in the
    /// stream's axes. The yaw is the heading of the body's forward axis projected on the
    /// ground plane, so roll and pitch do not leak into it.
    #[must_use]
    pub fn pose(self, position: [f64; 3], q: &Quaternion) -> Pose2 {
        let f = q.forward();
        match self {
            // world x = x, world y = −z; heading from the forward axis likewise.
            UpAxis::YUp => Pose2 {
                x: position[0],
                y: -position[2],
                yaw: (-f[2]).atan2(f[0]),
            },
            UpAxis::ZUp => Pose2 {
                x: position[0],
                y: position[1],
                yaw: f[1].atan2(f[0]),
            },
        }
    }
}

impl UpAxis {
    /// The up axis a level body on the floor at `position` \[m\] with orientation `q` (stream
    /// axes) suggests, if it tells: a yaw of more than 0.3 rad turns about the up axis, and
    /// otherwise the body's height (under 0.5 m) is the one coordinate near zero while the
    /// other candidate is more than 1 m away from it. `None` when neither test decides.
    #[must_use]
    pub fn suggested_by(position: [f64; 3], q: &Quaternion) -> Option<Self> {
        let half_sin = (q.x * q.x + q.y * q.y + q.z * q.z).sqrt();
        let angle = 2.0 * half_sin.atan2(q.w.abs());
        if angle > 0.3 {
            let (ay, az) = ((q.y / half_sin).abs(), (q.z / half_sin).abs());
            if ay > 0.95 {
                return Some(Self::YUp);
            }
            if az > 0.95 {
                return Some(Self::ZUp);
            }
            return None;
        }
        let (y, z) = (position[1].abs(), position[2].abs());
        if y < 0.5 && z > 1.0 {
            Some(Self::YUp)
        } else if z < 0.5 && y > 1.0 {
            Some(Self::ZUp)
        } else {
            None
        }
    }

    /// The stream's position \[m\] and orientation of a level body at world-frame `pose` and
    /// `height` \[m\] above the ground: the inverse of [`pose`](Self::pose), for the simulated
    /// car's mocap stream.
    #[must_use]
    pub fn stream(self, pose: Pose2, height: f64) -> ([f64; 3], Quaternion) {
        let (s, c) = (pose.yaw / 2.0).sin_cos();
        match self {
            UpAxis::YUp => (
                [pose.x, height, -pose.y],
                Quaternion {
                    x: 0.0,
                    y: s,
                    z: 0.0,
                    w: c,
                },
            ),
            UpAxis::ZUp => (
                [pose.x, pose.y, height],
                Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: s,
                    w: c,
                },
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::FRAC_PI_4;

    fn axis_angle(axis: [f64; 3], angle: f64) -> Quaternion {
        let (s, c) = (angle / 2.0).sin_cos();
        Quaternion {
            x: axis[0] * s,
            y: axis[1] * s,
            z: axis[2] * s,
            w: c,
        }
    }

    #[test]
    fn yaw_about_the_up_axis_in_both_conventions() {
        for yaw in [-3.0, -1.0, 0.0, 0.5, 2.0, 3.1] {
            let p = UpAxis::ZUp.pose([1.0, 2.0, 3.0], &axis_angle([0.0, 0.0, 1.0], yaw));
            assert!((p.yaw - yaw).abs() < 1e-12 && p.x == 1.0 && p.y == 2.0);
            let p = UpAxis::YUp.pose([1.0, 2.0, 3.0], &axis_angle([0.0, 1.0, 0.0], yaw));
            assert!(
                (p.yaw - yaw).abs() < 1e-12 && p.x == 1.0 && p.y == -3.0,
                "{p:?}"
            );
        }
    }

    #[test]
    fn stream_inverts_pose() {
        for up in [UpAxis::YUp, UpAxis::ZUp] {
            for yaw in [-3.0, -0.7, 0.0, 1.3, 3.1] {
                let pose = Pose2 {
                    x: 1.5,
                    y: -2.5,
                    yaw,
                };
                let (position, q) = up.stream(pose, 0.1);
                let back = up.pose(position, &q);
                assert!((back.x - 1.5).abs() < 1e-12 && (back.y + 2.5).abs() < 1e-12);
                assert!((back.yaw - yaw).abs() < 1e-12, "{up:?} {yaw} {back:?}");
            }
        }
    }

    #[test]
    fn the_stream_suggests_its_up_axis() {
        for up in [UpAxis::YUp, UpAxis::ZUp] {
            // Turned: the rotation's axis tells, wherever the body is.
            let pose = Pose2 {
                x: 0.2,
                y: 0.1,
                yaw: 1.2,
            };
            let (p, q) = up.stream(pose, 0.1);
            assert_eq!(UpAxis::suggested_by(p, &q), Some(up));
            // Facing +x (no turn): its height tells, away from the origin.
            let (p, q) = up.stream(
                Pose2 {
                    x: -1.0,
                    y: -11.0,
                    yaw: 0.0,
                },
                0.1,
            );
            assert_eq!(UpAxis::suggested_by(p, &q), Some(up));
            // Facing +x near the origin: nothing tells.
            let (p, q) = up.stream(
                Pose2 {
                    x: 0.2,
                    y: 0.3,
                    yaw: 0.0,
                },
                0.1,
            );
            assert_eq!(UpAxis::suggested_by(p, &q), None);
        }
    }

    #[test]
    fn only_unit_quaternions_are_rotations() {
        let q = axis_angle([0.0, 0.0, 1.0], 1.571);
        let flipped = Quaternion {
            x: -q.x,
            y: -q.y,
            z: -q.z,
            w: -q.w,
        };
        assert!(q.is_unit() && flipped.is_unit());
        let scaled = Quaternion {
            w: 2.0 * q.w,
            z: 2.0 * q.z,
            ..q
        };
        let nan = Quaternion { x: f64::NAN, ..q };
        for bad in [Quaternion::default(), scaled, nan] {
            assert!(!bad.is_unit(), "{bad:?}");
        }
    }

    #[test]
    fn roll_does_not_change_yaw() {
        // Yaw π/4 about z, then a roll of 0.3 rad about the body's x axis (Z-up).
        let yaw = axis_angle([0.0, 0.0, 1.0], FRAC_PI_4);
        let roll = axis_angle([1.0, 0.0, 0.0], 0.3);
        // q = yaw ⊗ roll.
        let q = Quaternion {
            w: yaw.w * roll.w,
            x: yaw.w * roll.x + yaw.x * roll.w,
            y: yaw.z * roll.x,
            z: yaw.z * roll.w,
        };
        assert!((UpAxis::ZUp.pose([0.0; 3], &q).yaw - FRAC_PI_4).abs() < 1e-12);
    }

    #[test]
    fn euler_xyz_matches_single_rotations() {
        let q = Quaternion::from_euler_xyz(0.0, 0.0, 1.2);
        assert!((UpAxis::ZUp.pose([0.0; 3], &q).yaw - 1.2).abs() < 1e-12);
        let q = Quaternion::from_euler_xyz(0.7, 0.0, 0.0);
        assert!(UpAxis::ZUp.pose([0.0; 3], &q).yaw.abs() < 1e-12);
    }
}
