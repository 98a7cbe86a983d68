//! Jacobian columns: how fast the end effector moves when each joint rotates.
//!
//! Every column is computed in the joint's parent frame and mapped to world with the
//! parent's linear part, so parents with non-uniform scale are handled exactly:
//! rotating joint `i` by `theta` about a parent-frame axis `b` moves the effector by
//! `L_parent (b x r) theta` to first order, where `r` is the joint-to-effector vector in
//! the parent frame. With a similarity parent this is the textbook `a x (s - p)`
//! (Buss 2004, section 2).

use glam::{Mat3A, Vec3A};

use crate::DofBuffer;
use crate::chain::{Chain, JointModel, Pose};

/// The Jacobian of the end effector position: one column per degree of freedom.
#[derive(Clone, Debug, Default)]
pub(crate) struct Jacobian {
    /// Index of the joint each column belongs to (non-decreasing).
    pub joint: DofBuffer<usize>,
    /// Unit rotation axis of each column, in the joint's parent frame.
    pub axis: DofBuffer<Vec3A>,
    /// World-space column `d s / d theta` (metres per radian).
    pub column: DofBuffer<Vec3A>,
    /// World-space angular column `d omega / d theta` (the world rotation axis), built
    /// only for orientation goals (empty otherwise).
    pub angular: Vec<Vec3A>,
}

/// Cross products below this (relative to the lengths involved) count as zero.
const DEGENERATE: f32 = 1e-6;

impl Jacobian {
    /// Builds the columns for `chain` in `pose`, for a world-space error `error`
    /// (`target - effector`, used by the adaptive axis model only).
    pub fn build(&mut self, chain: &Chain, pose: &Pose, error: Vec3A) {
        self.build_with(chain, pose, error, false);
    }

    /// As [`Jacobian::build`], with the angular rows too when `angular` is set. The
    /// angular column of a rotation about parent-frame axis `b` is the world axis
    /// `normalize(L_parent b)`: exact for parents without shear (rotation and uniform
    /// scale), the nearest rotation otherwise.
    pub fn build_with(&mut self, chain: &Chain, pose: &Pose, error: Vec3A, angular: bool) {
        self.clear();
        for (index, joint) in chain.joints.iter().enumerate() {
            let linear = pose.parent_world[index].matrix3;
            let r = pose.to_effector[index];
            match joint.model {
                JointModel::Adaptive => {
                    // With an orientation goal the adaptive plane still follows the
                    // position error; rotation is taken up by the other joints.
                    self.push(index, linear, r, adaptive_axis(linear, r, error));
                }
                JointModel::Ball => {
                    for axis in [Vec3A::X, Vec3A::Y, Vec3A::Z] {
                        self.push(index, linear, r, axis);
                    }
                }
                JointModel::Hinge { axis } => {
                    let axis = (Mat3A::from_quat(joint.rotation) * Vec3A::from(axis)).normalize();
                    self.push(index, linear, r, axis);
                }
            }
        }
        if angular {
            for (axis, &joint) in self.axis.iter().zip(&self.joint) {
                let world = pose.parent_world[joint].matrix3 * *axis;
                self.angular.push(world.normalize_or_zero());
            }
        }
    }

    /// Removes a joint's degrees of freedom from this Jacobian (zero columns: every
    /// method then leaves that joint still).
    pub fn lock(&mut self, joint: usize) {
        for k in 0..self.column.len() {
            if self.joint[k] == joint {
                self.column[k] = Vec3A::ZERO;
                if let Some(angular) = self.angular.get_mut(k) {
                    *angular = Vec3A::ZERO;
                }
            }
        }
    }

    #[inline]
    fn push(&mut self, joint: usize, linear: Mat3A, r: Vec3A, axis: Vec3A) {
        self.joint.push(joint);
        self.axis.push(axis);
        self.column.push(linear * axis.cross(r));
    }

    /// Number of columns.
    #[inline]
    pub fn len(&self) -> usize {
        self.column.len()
    }

    /// Forgets every column.
    pub fn clear(&mut self) {
        self.joint.clear();
        self.axis.clear();
        self.column.clear();
        self.angular.clear();
    }
}

/// The coursework's adaptive axis, generalised to any parent frame: the unit axis `b`
/// that maximises `e . L (b x r)`, which is `normalize(r x L^T e)`. For a rotation
/// parent this is the world axis `(s - p) x (t - p)`, perpendicular to the plane through
/// joint, effector and target.
///
/// When joint, effector and target are collinear (or the target is reached) the plane is
/// undefined; a fixed perpendicular of `r` is used so the column stays well defined.
#[inline]
fn adaptive_axis(linear: Mat3A, r: Vec3A, error: Vec3A) -> Vec3A {
    let pulled = linear.transpose() * error;
    let axis = r.cross(pulled);
    let scale = r.length() * pulled.length();
    let length = axis.length();
    if length > DEGENERATE * scale && length > 0.0 {
        axis / length
    } else if let Some(direction) = r.try_normalize() {
        direction.any_orthonormal_vector()
    } else {
        Vec3A::X
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chain::Joint;
    use glam::{Affine3A, Quat, Vec3};

    /// Applies a rotation of `h` about column `k`'s axis and returns the effector.
    fn rotated_effector(chain: &Chain, jacobian: &Jacobian, k: usize, h: f32) -> Vec3 {
        let mut moved = chain.clone();
        let joint = &mut moved.joints[jacobian.joint[k]];
        joint.rotation = Quat::from_axis_angle(jacobian.axis[k].into(), h) * joint.rotation;
        moved.end_effector_position()
    }

    fn check_against_finite_differences(chain: &Chain, target: Vec3) {
        let mut pose = Pose::default();
        pose.evaluate(chain);
        let mut jacobian = Jacobian::default();
        jacobian.build(chain, &pose, Vec3A::from(target) - pose.effector);
        assert_eq!(jacobian.len(), chain.dofs());
        let h = 1e-3;
        for k in 0..jacobian.len() {
            // Central difference: error O(h^2).
            let plus = rotated_effector(chain, &jacobian, k, h);
            let minus = rotated_effector(chain, &jacobian, k, -h);
            let numeric = (plus - minus) / (2.0 * h);
            let analytic = Vec3::from(jacobian.column[k]);
            let scale = analytic.length().max(1.0);
            assert!(
                (numeric - analytic).length() < 2e-3 * scale,
                "column {k}: analytic {analytic:?}, numeric {numeric:?}"
            );
        }
    }

    fn arm(model: JointModel, base: Affine3A) -> Chain {
        Chain::new(base, Vec3::new(-0.09, -0.10, 0.01))
            .with_joint(Joint::new(Vec3::ZERO, model).with_rotation(Quat::from_rotation_z(0.3)))
            .with_joint(
                Joint::new(Vec3::new(-0.17, -0.17, -0.06), model)
                    .with_rotation(Quat::from_rotation_x(-0.5)),
            )
            .with_joint(
                Joint::new(Vec3::new(-0.17, -0.25, 0.04), model)
                    .with_rotation(Quat::from_rotation_y(0.8)),
            )
    }

    /// Chain bases: a translation, a rotated 0.01 scale, and a non-uniform scale.
    fn bases() -> [Affine3A; 3] {
        [
            Affine3A::from_translation(Vec3::new(-0.19, 1.39, -0.03)),
            Affine3A::from_scale_rotation_translation(
                Vec3::splat(0.01),
                Quat::from_rotation_y(1.0),
                Vec3::new(1.0, 2.0, 3.0),
            ),
            Affine3A::from_scale_rotation_translation(
                Vec3::new(1.0, 2.5, 0.4),
                Quat::from_euler(glam::EulerRot::XYZ, 0.2, -0.7, 0.4),
                Vec3::ZERO,
            ),
        ]
    }

    #[test]
    fn columns_match_finite_differences_for_every_joint_model() {
        let models = [
            JointModel::Adaptive,
            JointModel::Ball,
            JointModel::Hinge {
                axis: Vec3::new(0.3, 1.0, -0.2),
            },
        ];
        for base in bases() {
            for model in models {
                let chain = arm(model, base);
                let target = base.transform_point3(Vec3::new(-0.3, -0.2, 0.3));
                check_against_finite_differences(&chain, target);
            }
        }
    }

    #[test]
    fn angular_columns_match_finite_differences_of_the_effector_rotation() {
        // Parents without shear (rotation and uniform scale), where the angular column
        // is exact: all but the last of `bases`.
        let models = [
            JointModel::Ball,
            JointModel::Hinge {
                axis: Vec3::new(0.3, 1.0, -0.2),
            },
        ];
        for base in &bases()[..2] {
            for model in models {
                let mut chain = arm(model, *base);
                chain.effector_rotation = Quat::from_rotation_x(0.4);
                let mut pose = Pose::default();
                pose.evaluate(&chain);
                let mut jacobian = Jacobian::default();
                jacobian.build_with(&chain, &pose, Vec3A::X, true);
                assert_eq!(jacobian.angular.len(), jacobian.len());
                let h = 1e-3;
                for k in 0..jacobian.len() {
                    let turned = |h: f32| {
                        let mut moved = chain.clone();
                        let joint = &mut moved.joints[jacobian.joint[k]];
                        joint.rotation =
                            Quat::from_axis_angle(jacobian.axis[k].into(), h) * joint.rotation;
                        moved.end_effector_rotation()
                    };
                    let numeric = (turned(h) * turned(-h).inverse()).to_scaled_axis() / (2.0 * h);
                    let analytic = Vec3::from(jacobian.angular[k]);
                    assert!(
                        (numeric - analytic).length() < 2e-3,
                        "column {k}: analytic {analytic:?}, numeric {numeric:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn columns_match_with_scaled_joints() {
        let mut chain = arm(JointModel::Ball, Affine3A::IDENTITY);
        chain.joints[1].scale = Vec3::new(1.5, 0.5, 2.0);
        check_against_finite_differences(&chain, Vec3::new(0.2, -0.4, 0.1));
    }

    #[test]
    fn adaptive_axis_is_the_coursework_axis_for_rigid_parents() {
        let chain = arm(JointModel::Adaptive, Affine3A::from_rotation_y(0.4));
        let target = Vec3A::new(-0.3, -0.2, 0.3);
        let mut pose = Pose::default();
        pose.evaluate(&chain);
        let mut jacobian = Jacobian::default();
        jacobian.build(&chain, &pose, target - pose.effector);
        for k in 0..jacobian.len() {
            let world_axis = pose.parent_world[k].matrix3 * jacobian.axis[k];
            let p = pose.joint_world[k];
            let s = pose.effector;
            let coursework = (target - p).cross(target - s).normalize();
            assert!(
                world_axis.distance(coursework) < 1e-5,
                "{world_axis:?} vs {coursework:?}"
            );
        }
    }

    #[test]
    fn collinear_fallback_axis_is_a_unit_perpendicular() {
        // A diagonal bone in a centimetre-scaled rig, the target on its line.
        let chain = Chain::new(
            Affine3A::from_scale(Vec3::splat(0.01)),
            Vec3::new(30.0, 30.0, 0.0),
        )
        .with_joint(Joint::new(Vec3::ZERO, JointModel::Adaptive));
        let mut pose = Pose::default();
        pose.evaluate(&chain);
        let mut jacobian = Jacobian::default();
        jacobian.build(&chain, &pose, pose.effector * 0.5);
        let axis = jacobian.axis[0];
        assert!((axis.length() - 1.0).abs() < 1e-5, "{axis:?}");
        assert!(axis.dot(pose.to_effector[0]).abs() < 1e-4);
    }

    #[test]
    fn collinear_target_gives_a_finite_axis() {
        // A straight chain along +X with the target on the same line.
        let chain = Chain::new(Affine3A::IDENTITY, Vec3::X)
            .with_joint(Joint::new(Vec3::ZERO, JointModel::Adaptive))
            .with_joint(Joint::new(Vec3::X, JointModel::Adaptive));
        let mut pose = Pose::default();
        pose.evaluate(&chain);
        let mut jacobian = Jacobian::default();
        for target in [
            Vec3A::new(3.0, 0.0, 0.0),
            Vec3A::new(2.0, 0.0, 0.0),
            Vec3A::X,
        ] {
            jacobian.build(&chain, &pose, target - pose.effector);
            for k in 0..jacobian.len() {
                assert!(jacobian.axis[k].is_finite());
                assert!((jacobian.axis[k].length() - 1.0).abs() < 1e-5);
                assert!(jacobian.column[k].is_finite());
            }
        }
    }
}
