//! Joint chains and their forward kinematics.

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};

use crate::{IkError, JointBuffer, JointLimits};

/// How a joint may rotate, which decides the Jacobian columns it contributes.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum JointModel {
    /// One column about the axis perpendicular to the plane through the joint, the end
    /// effector and the target: `v = (s - p) x (t - p)` (the CAV coursework's model).
    /// The axis is recomputed every iteration, so the joint swings in whichever plane
    /// brings the effector towards the target.
    #[default]
    Adaptive,
    /// Three columns, one about each axis of the parent's frame: a spherical joint.
    Ball,
    /// One column about a fixed axis given in the joint's own local frame.
    Hinge {
        /// Rotation axis in the joint's local frame (normalised when used).
        axis: Vec3,
    },
}

impl JointModel {
    /// The number of Jacobian columns (degrees of freedom) this model contributes.
    #[inline]
    pub const fn dofs(&self) -> usize {
        match self {
            JointModel::Ball => 3,
            JointModel::Adaptive | JointModel::Hinge { .. } => 1,
        }
    }
}

/// One joint of a chain: its local transform relative to the previous joint (or the
/// chain's base for the first joint) and how it may rotate.
///
/// Only `rotation` is changed by the solver; translations are the bones and never change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// Offset from the parent, in the parent's frame (the bone leading to this joint).
    pub translation: Vec3,
    /// Local rotation, written by the solver.
    pub rotation: Quat,
    /// Local scale (non-uniform scale is supported).
    pub scale: Vec3,
    /// Degrees of freedom of this joint.
    pub model: JointModel,
    /// Angle limits, or `None` for a free joint.
    pub limits: Option<JointLimits>,
}

impl Joint {
    /// A joint at `translation` from its parent with identity rotation and unit scale.
    pub fn new(translation: Vec3, model: JointModel) -> Self {
        Self {
            translation,
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
            model,
            limits: None,
        }
    }

    /// The same joint with the given local rotation.
    pub fn with_rotation(mut self, rotation: Quat) -> Self {
        self.rotation = rotation;
        self
    }

    /// The same joint with angle limits.
    pub fn with_limits(mut self, limits: JointLimits) -> Self {
        self.limits = Some(limits);
        self
    }

    /// The same joint with the given local scale.
    pub fn with_scale(mut self, scale: Vec3) -> Self {
        self.scale = scale;
        self
    }

    /// The joint's local transform as an affine matrix (`T * R * S`, as Bevy composes it).
    #[inline]
    pub fn local_matrix(&self) -> Affine3A {
        Affine3A::from_scale_rotation_translation(self.scale, self.rotation, self.translation)
    }
}

/// A serial chain of joints from the root (first) to the tip (last), with an end effector
/// fixed in the tip joint's frame.
///
/// ```
/// use glam::{Affine3A, Vec3};
/// use jacobian_ik::{Chain, Joint, JointModel};
///
/// // Two 1 m links along +Y, the effector 1 m beyond the second joint.
/// let chain = Chain::new(Affine3A::IDENTITY, Vec3::Y)
///     .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
///     .with_joint(Joint::new(Vec3::Y, JointModel::Ball));
/// assert_eq!(chain.end_effector_position(), Vec3::new(0.0, 2.0, 0.0));
/// ```
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Chain {
    /// World transform of the first joint's parent.
    pub base: Affine3A,
    /// The joints, root first.
    pub joints: Vec<Joint>,
    /// The end effector in the last joint's local frame.
    pub effector: Vec3,
    /// The end effector's rotation in the last joint's local frame (for orientation
    /// goals).
    pub effector_rotation: Quat,
}

impl Chain {
    /// An empty chain on `base` whose effector sits at `effector` in the tip joint's frame.
    pub fn new(base: Affine3A, effector: Vec3) -> Self {
        Self {
            base,
            joints: Vec::new(),
            effector,
            effector_rotation: Quat::IDENTITY,
        }
    }

    /// The chain with one more joint at its tip.
    pub fn with_joint(mut self, joint: Joint) -> Self {
        self.joints.push(joint);
        self
    }

    /// Total number of degrees of freedom (Jacobian columns).
    pub fn dofs(&self) -> usize {
        self.joints.iter().map(|j| j.model.dofs()).sum()
    }

    /// World position of the end effector in the current pose.
    pub fn end_effector_position(&self) -> Vec3 {
        self.tip_matrix().transform_point3(self.effector)
    }

    /// World positions of every joint followed by the end effector (`joints.len() + 1`
    /// points).
    pub fn positions(&self) -> impl Iterator<Item = Vec3> + '_ {
        let mut world = self.base;
        self.joints
            .iter()
            .map(move |joint| {
                world *= joint.local_matrix();
                Vec3::from(world.translation)
            })
            .chain(core::iter::once(self.end_effector_position()))
    }

    /// World rotation of the end effector frame (the rotation part of the tip's world
    /// transform, times `effector_rotation`).
    pub fn end_effector_rotation(&self) -> Quat {
        world_rotation(&self.tip_matrix()) * self.effector_rotation
    }

    /// World transform of the tip joint.
    pub fn tip_matrix(&self) -> Affine3A {
        self.joints
            .iter()
            .fold(self.base, |world, joint| world * joint.local_matrix())
    }

    /// Sum of the bone lengths in world units: the distance the effector can reach from
    /// the first joint when the chain is straight.
    pub fn reach(&self) -> f32 {
        let mut points = self.positions();
        let Some(mut previous) = points.next() else {
            return 0.0;
        };
        points
            .map(|p| {
                let length = p.distance(previous);
                previous = p;
                length
            })
            .sum()
    }

    /// Checks that the chain can be solved: at least one joint, finite transforms, a
    /// non-zero scale, and an effector away from the tip joint.
    pub fn validate(&self) -> Result<(), IkError> {
        self.check_transforms()?;
        let mut pose = Pose::default();
        pose.evaluate(self);
        pose.check_bones().map(|_| ())
    }

    /// The checks of [`Chain::validate`] that need no forward kinematics.
    pub(crate) fn check_transforms(&self) -> Result<(), IkError> {
        if self.joints.is_empty() {
            return Err(IkError::EmptyChain);
        }
        if !self.base.is_finite() {
            return Err(IkError::NonFiniteBase);
        }
        if !(self.effector.is_finite()
            && self.effector_rotation.is_finite()
            && self.effector_rotation.length_squared() > 1e-12)
        {
            return Err(IkError::NonFiniteEffector);
        }
        for (index, joint) in self.joints.iter().enumerate() {
            joint.check(index)?;
        }
        Ok(())
    }
}

impl Joint {
    /// Finite transform, non-zero scale and hinge axis, valid limits; `index` names the
    /// joint in the error.
    pub(crate) fn check(&self, index: usize) -> Result<(), IkError> {
        let axis_ok = match self.model {
            JointModel::Hinge { axis } => axis.is_finite() && axis.length_squared() > 1e-12,
            _ => true,
        };
        if !(self.translation.is_finite()
            && self.rotation.is_finite()
            && self.rotation.length_squared() > 1e-12
            && self.scale.is_finite()
            && axis_ok)
        {
            return Err(IkError::NonFiniteJoint { joint: index });
        }
        if self.scale.abs().min_element() < 1e-12 {
            return Err(IkError::DegenerateScale { joint: index });
        }
        if let Some(limits) = &self.limits {
            limits.validate()?;
        }
        Ok(())
    }
}

/// The pose of a chain evaluated for the solver: world matrices of each joint's parent,
/// the effector, and the vectors from each joint to the effector in its parent's frame.
#[derive(Clone, Debug, Default)]
pub(crate) struct Pose {
    /// World transform of each joint's parent (`base` for joint 0).
    pub parent_world: JointBuffer<Affine3A>,
    /// Vector from each joint to the effector, in that joint's parent frame.
    pub to_effector: JointBuffer<Vec3A>,
    /// World position of each joint.
    pub joint_world: JointBuffer<Vec3A>,
    /// World position of the end effector.
    pub effector: Vec3A,
    /// World transform of the tip joint.
    pub tip_world: Affine3A,
}

impl Pose {
    /// Evaluates forward kinematics for `chain` into the buffers (no allocation once
    /// they have grown to the chain's size).
    pub fn evaluate(&mut self, chain: &Chain) {
        let n = chain.joints.len();
        self.parent_world.clear();
        self.joint_world.clear();
        let mut world = chain.base;
        for joint in &chain.joints {
            self.parent_world.push(world);
            world *= joint.local_matrix();
            self.joint_world.push(world.translation);
        }
        self.effector = world.transform_point3a(chain.effector.into());
        self.tip_world = world;

        // Backward pass: the effector expressed in each joint's local frame, turned into
        // the joint-to-effector vector in the parent frame (`R * (S * local)`).
        self.to_effector.clear();
        self.to_effector.resize(n, Vec3A::ZERO);
        let mut local = Vec3A::from(chain.effector);
        for (index, joint) in chain.joints.iter().enumerate().rev() {
            let r = Mat3A::from_quat(joint.rotation) * (local * Vec3A::from(joint.scale));
            self.to_effector[index] = r;
            local = Vec3A::from(joint.translation) + r;
        }
    }

    /// Rejects a zero-length last bone (the effector on the tip joint, which then cannot
    /// move it) and returns the chain's reach: the sum of its bone lengths in world
    /// units. Consecutive joints may coincide (a ball joint split into hinges, a twist
    /// bone): their columns stay well defined.
    pub fn check_bones(&self) -> Result<f32, IkError> {
        let points = || self.joint_world.iter().copied().chain([self.effector]);
        let reach: f32 = points()
            .zip(points().skip(1))
            .map(|(a, b)| a.distance(b))
            .sum();
        let last = self.joint_world.len() - 1;
        if self.effector.distance(self.joint_world[last]) > 1e-6 * reach {
            Ok(reach)
        } else {
            Err(IkError::ZeroLengthBone { joint: last })
        }
    }
}

/// The rotation part of an affine transform (its columns normalised; exact without
/// shear).
pub(crate) fn world_rotation(transform: &Affine3A) -> Quat {
    let m = transform.matrix3;
    let columns = [m.x_axis, m.y_axis, m.z_axis].map(|c| c.normalize_or_zero());
    let mut rotation = Mat3A::from_cols(columns[0], columns[1], columns[2]);
    if rotation.determinant() < 0.0 {
        // A mirrored frame: flip one axis so the rest is a rotation.
        rotation.x_axis = -rotation.x_axis;
    }
    Quat::from_mat3a(&rotation).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn two_link() -> Chain {
        Chain::new(
            Affine3A::from_translation(Vec3::new(1.0, 0.0, 0.0)),
            Vec3::X,
        )
        .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
        .with_joint(Joint::new(Vec3::X * 2.0, JointModel::Ball))
    }

    #[test]
    fn forward_kinematics_by_hand() {
        let mut chain = two_link();
        // Rotate the root 90 degrees about Z: the links now point along +Y.
        chain.joints[0].rotation = Quat::from_rotation_z(core::f32::consts::FRAC_PI_2);
        let points: Vec<Vec3> = chain.positions().collect();
        assert_relative_eq!(
            points[0].to_array()[..],
            [1.0, 0.0, 0.0][..],
            epsilon = 1e-6
        );
        assert_relative_eq!(
            points[1].to_array()[..],
            [1.0, 2.0, 0.0][..],
            epsilon = 1e-6
        );
        assert_relative_eq!(
            points[2].to_array()[..],
            [1.0, 3.0, 0.0][..],
            epsilon = 1e-6
        );
        assert_relative_eq!(chain.reach(), 3.0, epsilon = 1e-6);
    }

    #[test]
    fn pose_vectors_point_from_joints_to_effector() {
        let mut chain = two_link();
        chain.joints[1].rotation = Quat::from_rotation_y(0.7);
        chain.joints[1].scale = Vec3::new(2.0, 0.5, 1.0);
        let mut pose = Pose::default();
        pose.evaluate(&chain);
        assert_relative_eq!(
            Vec3::from(pose.effector).to_array()[..],
            chain.end_effector_position().to_array()[..],
            epsilon = 1e-6
        );
        for i in 0..chain.joints.len() {
            // to_effector is in the parent frame: map it to world with the parent's
            // linear part and compare with the world difference.
            let world = pose.parent_world[i].matrix3 * pose.to_effector[i];
            let expected = pose.effector - pose.joint_world[i];
            assert_relative_eq!(
                Vec3::from(world).to_array()[..],
                Vec3::from(expected).to_array()[..],
                epsilon = 1e-5
            );
        }
    }

    #[test]
    fn validation_reports_bad_chains() {
        assert_eq!(
            Chain::new(Affine3A::IDENTITY, Vec3::X).validate(),
            Err(IkError::EmptyChain)
        );
        // Coinciding joints are fine (a ball joint split into hinges)...
        let mut coinciding = two_link();
        coinciding.joints[1].translation = Vec3::ZERO;
        assert_eq!(coinciding.validate(), Ok(()));
        // ...an effector on the tip joint is not: that joint could never move it.
        let mut zero_effector = two_link();
        zero_effector.effector = Vec3::ZERO;
        assert_eq!(
            zero_effector.validate(),
            Err(IkError::ZeroLengthBone { joint: 1 })
        );
        let mut nan = two_link();
        nan.joints[1].rotation = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
        assert_eq!(nan.validate(), Err(IkError::NonFiniteJoint { joint: 1 }));
        assert_eq!(two_link().validate(), Ok(()));
    }
}
