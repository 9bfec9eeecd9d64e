//! The link chain: frames, forward kinematics and joint axes (SPEC §2).
//!
//! Tail frame: the body frame before the motor rotation. The crank starts at the attachment point
//! and points along (sin tilt, 0, cos tilt). Link 1's frame is F₁ = F₁⁰·Rx(hφ₁) with F₁⁰ columns
//! x₁ = (0, −cos β, sin β), y₁ = z₁ × x₁, z₁ = t₀ = (0, sin β, cos β); then
//! F_{i+1} = F_i·Rz(hξ_i)·Rx(hφ_{i+1}) and p_{i+1} = p_i + L_i z_i. The handedness sign h is +1
//! for the right-handed design; the left-handed design is the mirror image y → −y (F → MFM with
//! M = diag(1, −1, 1)), which turns Rz(ξ) into Rz(−ξ) and Rx(φ) into Rx(−φ): a positive joint angle
//! curls toward the design helix in both. Universal joints use Rx(ha)·Ry(b), spherical joints
//! Rx(ha)·Ry(b)·Rz(hc). World = body position + body orientation · Rz(−hθ) · tail frame.

use crate::model::{JointKind, Model};
use nalgebra::{Matrix3, Vector3};

/// Rotation about x by `angle` [rad].
pub fn rot_x(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}
/// `frame` · [`rot_x`]`(angle)`, column by column (the first column is unchanged).
fn turn_x(frame: &Matrix3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let (c1, c2) = (frame.column(1), frame.column(2));
    Matrix3::from_columns(&[frame.column(0).into_owned(), c * c1 + s * c2, c * c2 - s * c1])
}
/// `frame` · [`rot_y`]`(angle)`, column by column (the second column is unchanged).
fn turn_y(frame: &Matrix3<f64>, angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    let (c0, c2) = (frame.column(0), frame.column(2));
    Matrix3::from_columns(&[c * c0 - s * c2, frame.column(1).into_owned(), s * c0 + c * c2])
}
/// `frame` · `rz` for a rotation `rz` about z, column by column (the third column is unchanged).
fn turn_by_z(frame: &Matrix3<f64>, rz: &Matrix3<f64>) -> Matrix3<f64> {
    let (c, s) = (rz[(0, 0)], rz[(1, 0)]);
    let (c0, c1) = (frame.column(0), frame.column(1));
    Matrix3::from_columns(&[c * c0 + s * c1, c * c1 - s * c0, frame.column(2).into_owned()])
}
/// Rotation about y by `angle` [rad].
pub fn rot_y(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}
/// Rotation about z by `angle` [rad].
pub fn rot_z(angle: f64) -> Matrix3<f64> {
    let (s, c) = angle.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Constant data of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// +1 right-handed, −1 left-handed.
    pub hand: f64,
    /// Attachment point of the crank, tail frame [m].
    pub attachment: Vector3<f64>,
    /// Crank vector (attachment → joint 1), tail frame [m].
    pub crank: Vector3<f64>,
    /// F₁⁰ (mirrored for left-handed).
    pub base_frame: Matrix3<f64>,
    /// Rz(hξ_i) after link i.
    pub twists: Vec<Matrix3<f64>>,
    /// Link lengths L_i [m].
    pub lengths: Vec<f64>,
    /// Joint kind.
    pub joint: JointKind,
    /// Fixed angles of locked joints [rad].
    pub locked: Vec<f64>,
}

/// One joint coordinate's rotation axis (tail frame) and the joint it belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointAxis {
    /// Unit axis (tail frame).
    pub axis: Vector3<f64>,
    /// Index of the joint (0-based; joint i sits at the base of link i).
    pub joint: usize,
}

/// Chain configuration in the tail frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainPose {
    /// Base of every link p_i (p_0 = crank end = joint 1) and the tip: N + 1 points [m].
    pub points: Vec<Vector3<f64>>,
    /// Frames F_i (columns x, y, z; z along the link).
    pub frames: Vec<Matrix3<f64>>,
    /// Axis of every joint coordinate.
    pub axes: Vec<JointAxis>,
}

impl Chain {
    /// Build from a validated model.
    pub fn new(model: &Model) -> Chain {
        let hand = model.tail.handedness.sign();
        let beta = model.helix().pitch_angle();
        let (sb, cb) = beta.sin_cos();
        let z1 = Vector3::new(0.0, sb, cb);
        let x1 = Vector3::new(0.0, -cb, sb);
        let y1 = z1.cross(&x1);
        let mut base_frame = Matrix3::from_columns(&[x1, y1, z1]);
        let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        if hand < 0.0 {
            base_frame = mirror * base_frame * mirror;
        }
        let attachment = Vector3::from(model.crank.attachment.unwrap_or([0.0, 0.0, model.body.radius()]));
        let (st, ct) = model.crank.tilt.sin_cos();
        let crank = model.crank.length * Vector3::new(st, 0.0, ct);
        let twists = model.joint_twists().iter().map(|x| rot_z(hand * x)).collect();
        Chain {
            hand,
            attachment,
            crank,
            base_frame,
            twists,
            lengths: model.link_lengths(),
            joint: model.tail.joint,
            locked: model.locked_angles(),
        }
    }

    /// Number of links.
    pub fn n_links(&self) -> usize {
        self.lengths.len()
    }

    /// Forward kinematics for joint coordinates `q` (empty for locked joints).
    pub fn pose(&self, q: &[f64]) -> ChainPose {
        self.pose_in(q, &Matrix3::identity(), &Vector3::zeros())
    }

    /// [`Chain::pose`] carried by the rigid motion x ↦ `origin` + `rotation` x: points, frames
    /// and axes in those (world) axes, without a second pass over them.
    pub fn pose_in(&self, q: &[f64], rotation: &Matrix3<f64>, origin: &Vector3<f64>) -> ChainPose {
        let n = self.n_links();
        let mut pose = ChainPose {
            points: Vec::with_capacity(n + 1),
            frames: Vec::with_capacity(n),
            axes: Vec::with_capacity(q.len()),
        };
        self.pose_into(q, rotation, origin, &mut pose);
        pose
    }

    /// [`Chain::pose_in`] into the buffers of `pose` (cleared first).
    pub fn pose_into(&self, q: &[f64], rotation: &Matrix3<f64>, origin: &Vector3<f64>, pose: &mut ChainPose) {
        let n = self.n_links();
        let h = self.hand;
        let ChainPose { points, frames, axes } = pose;
        points.clear();
        frames.clear();
        axes.clear();
        let mut p = origin + rotation * (self.attachment + self.crank);
        let mut parent = rotation * self.base_frame;
        for i in 0..n {
            points.push(p);
            let frame = match self.joint {
                JointKind::Locked => turn_x(&parent, h * self.locked[i]),
                JointKind::Revolute => {
                    axes.push(JointAxis { axis: h * parent.column(0).into_owned(), joint: i });
                    turn_x(&parent, h * q[i])
                }
                JointKind::Universal => {
                    let (a, b) = (q[2 * i], q[2 * i + 1]);
                    axes.push(JointAxis { axis: h * parent.column(0).into_owned(), joint: i });
                    let fa = turn_x(&parent, h * a);
                    axes.push(JointAxis { axis: fa.column(1).into_owned(), joint: i });
                    turn_y(&fa, b)
                }
                JointKind::Spherical => {
                    let (a, b, c) = (q[3 * i], q[3 * i + 1], q[3 * i + 2]);
                    axes.push(JointAxis { axis: h * parent.column(0).into_owned(), joint: i });
                    let fa = turn_x(&parent, h * a);
                    axes.push(JointAxis { axis: fa.column(1).into_owned(), joint: i });
                    let fb = turn_y(&fa, b);
                    axes.push(JointAxis { axis: h * fb.column(2).into_owned(), joint: i });
                    turn_by_z(&fb, &rot_z(h * c))
                }
            };
            p += self.lengths[i] * frame.column(2);
            parent = turn_by_z(&frame, &self.twists[i]);
            frames.push(frame);
        }
        points.push(p);
    }

    /// Bending magnitude of each joint [rad]: |φ| (revolute), the angle between the link axis and
    /// its parent's axis (universal, spherical), the locked angle (locked).
    pub fn bending_angles(&self, q: &[f64]) -> Vec<f64> {
        let n = self.n_links();
        match self.joint {
            JointKind::Locked => self.locked.clone(),
            JointKind::Revolute => q.to_vec(),
            JointKind::Universal | JointKind::Spherical => {
                let k = self.joint.coordinates();
                (0..n)
                    .map(|i| {
                        let (a, b) = (q[k * i], q[k * i + 1]);
                        // z of Rx(a)Ry(b) is (sin b, −sin a cos b, cos a cos b): angle from e_z.
                        (a.cos() * b.cos()).clamp(-1.0, 1.0).acos()
                    })
                    .collect()
            }
        }
    }
}

/// Rotation matrix of a unit quaternion [w, x, y, z].
pub fn quaternion_matrix(q: &[f64]) -> Matrix3<f64> {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    Matrix3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::presets::preset;

    #[test]
    fn design_angles_trace_the_helix() {
        // SPEC §2: radius 0.47–0.56 mm, tip at z ≈ 5.9 mm. The tip is 5.91 mm beyond the body
        // surface (z = R = 0.5 mm), i.e. at z = 6.41 mm from the body centre: SPEC's 5.9 mm is
        // read as measured from the surface, where the crank starts.
        let model = preset("thesis-rigid").unwrap();
        let chain = Chain::new(&model);
        let pose = chain.pose(&[]);
        for p in &pose.points {
            let r = (p.x * p.x + p.y * p.y).sqrt();
            assert!(r > 0.465e-3 && r < 0.565e-3, "radius {r}");
        }
        let tip = pose.points.last().unwrap();
        assert!((tip.z - 0.5e-3 - 5.9e-3).abs() < 0.05e-3, "tip z {}", tip.z);
        // Frames stay orthonormal.
        for f in &pose.frames {
            assert!((f.transpose() * f - Matrix3::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn mirrored_chain_is_the_mirror_image() {
        let mut model = preset("thesis-flex").unwrap();
        let q: Vec<f64> = (0..8).map(|i| 0.1 + 0.02 * i as f64).collect();
        let right = Chain::new(&model).pose(&q);
        model.tail.handedness = crate::analytic::rft::Handedness::Left;
        let left = Chain::new(&model).pose(&q);
        for (a, b) in right.points.iter().zip(&left.points) {
            assert!((a.x - b.x).abs() < 1e-15 && (a.y + b.y).abs() < 1e-15 && (a.z - b.z).abs() < 1e-15);
        }
    }
}
