//! Skeletons: joints with parent indices and end effectors fixed to them, and their
//! forward kinematics. A [`Chain`] builds the skeleton of a single path.

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A, Vec4};

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::{Reflect, std_traits::ReflectDefault};
use smallvec::SmallVec;

use crate::{IkError, JointLimits};

/// A skeleton's joints: inline for up to four (a limb), so a skeleton kept per character
/// is read in one piece.
pub type Joints = SmallVec<[Joint; 4]>;
/// A skeleton's effectors: inline for up to two.
pub type Effectors = SmallVec<[Effector; 2]>;

/// How a joint may rotate, which decides the Jacobian columns it contributes.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[cfg_attr(feature = "bevy_reflect", derive(Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Default, Debug, PartialEq))]
pub enum JointModel {
    /// One column about the axis perpendicular to the plane through the joint, the end
    /// effector and the target: `v = (s - p) x (t - p)` (the CAV coursework's model).
    /// The axis is recomputed every iteration, so the joint swings in whichever plane
    /// brings the effector towards the target. With several effectors below it, the
    /// axis that serves their weighted errors best.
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

/// One joint of a [`Skeleton`]: the joint it hangs under, the fixed bones between, its
/// local transform and how it may rotate.
///
/// Only `rotation` is changed by the solver; translations are the bones and never change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// Offset from the parent frame, in the parent frame (the bone leading to this
    /// joint).
    pub translation: Vec3,
    /// Local rotation, written by the solver.
    pub rotation: Quat,
    /// Local scale (non-uniform scale is supported).
    pub scale: Vec3,
    /// Degrees of freedom of this joint.
    pub model: JointModel,
    /// Angle limits, or `None` for a free joint.
    pub limits: Option<JointLimits>,
    /// How much the joint resists turning, in `[0, 1]`: 0 is free, 1 locked. A stiff
    /// joint takes a smaller share of every step (weighted least squares: its Jacobian
    /// columns and its turns are scaled by `1 - stiffness`), so a spine can lean less
    /// than the arms move.
    pub stiffness: f32,
    /// Index of the joint this one hangs under (earlier in the skeleton), or `None` for a
    /// root.
    pub parent: Option<usize>,
    /// This joint's parent frame: relative to the parent joint's frame (bones between
    /// them that do not move; identity when it hangs directly under it), or in world
    /// space for a root (the transform of whatever the skeleton stands on).
    pub frame: Affine3A,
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
            stiffness: 0.0,
            parent: None,
            frame: Affine3A::IDENTITY,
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

    /// The same joint with the given stiffness in `[0, 1]` (0 free, 1 locked).
    pub fn with_stiffness(mut self, stiffness: f32) -> Self {
        self.stiffness = stiffness;
        self
    }

    /// How freely the joint turns: `1 - stiffness`, the factor of its columns and turns.
    #[inline]
    pub(crate) fn mobility(&self) -> f32 {
        1.0 - self.stiffness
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

    /// Whether every value [`Joint::check`] looks at without `structure` passes (false
    /// for some values that pass it: a sum that overflows).
    pub(crate) fn values_pass(&self) -> bool {
        let frame = &self.frame;
        let finite = Vec3A::from(self.translation).is_finite()
            & Vec4::from(self.rotation).is_finite()
            & Vec3A::from(self.scale).is_finite()
            & frame.matrix3.x_axis.is_finite()
            & frame.matrix3.y_axis.is_finite()
            & frame.matrix3.z_axis.is_finite()
            & frame.translation.is_finite();
        finite & self.ranges_pass()
    }

    /// The checks of [`Joint::values_pass`] beyond finiteness: a rotation, a scale and a
    /// frame that are not degenerate, the stiffness and the limits. (A non-finite value
    /// makes the joint's world transform non-finite, which a solve can check instead.)
    pub(crate) fn ranges_pass(&self) -> bool {
        (self.rotation.length_squared() > 1e-12)
            & (self.scale.abs().min_element() >= 1e-12)
            & (self.frame.matrix3.determinant().abs() >= 1e-24)
            & (0.0..=1.0).contains(&self.stiffness)
            & self.limits.is_none_or(|limits| limits.validate().is_ok())
    }

    /// Finite transform, non-zero scale, valid limits, and with `structure` a non-zero
    /// hinge axis and a parent before the joint; `index` names the joint in the error.
    pub(crate) fn check(&self, index: usize, structure: bool) -> Result<(), IkError> {
        let axis_ok = match self.model {
            JointModel::Hinge { axis } if structure => {
                axis.is_finite() && axis.length_squared() > 1e-12
            }
            _ => true,
        };
        if !self.frame.is_finite() {
            // A root's frame is what the skeleton stands on.
            return Err(match self.parent {
                None => IkError::NonFiniteBase,
                Some(_) => IkError::NonFiniteJoint { joint: index },
            });
        }
        if !(self.translation.is_finite()
            && self.rotation.is_finite()
            && self.rotation.length_squared() > 1e-12
            && self.scale.is_finite())
        {
            return Err(IkError::NonFiniteJoint { joint: index });
        }
        if !axis_ok {
            return Err(IkError::DegenerateAxis { joint: index });
        }
        // A collapsed scale or frame leaves nothing below to move.
        if self.scale.abs().min_element() < 1e-12 || self.frame.matrix3.determinant().abs() < 1e-24
        {
            return Err(IkError::DegenerateScale { joint: index });
        }
        if structure && self.parent.is_some_and(|parent| parent >= index) {
            return Err(IkError::InvalidParameter {
                name: "parent",
                requirement: "a joint earlier in the skeleton",
            });
        }
        if !(0.0..=1.0).contains(&self.stiffness) {
            return Err(IkError::InvalidParameter {
                name: "stiffness",
                requirement: "between 0 (free) and 1 (locked)",
            });
        }
        if let Some(limits) = &self.limits {
            limits.validate()?;
        }
        Ok(())
    }
}

/// An end effector fixed in the frame of one joint of a [`Skeleton`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effector {
    /// Index of the joint the effector is fixed to.
    pub joint: usize,
    /// Position in that joint's local frame.
    pub offset: Vec3,
    /// Rotation in that joint's local frame (for orientation goals).
    pub rotation: Quat,
}

/// Joints, each after the joint it hangs under, with one or several end effectors: a
/// single limb (build it with [`Chain`]), or both arms of a character on a shared spine.
///
/// ```
/// use glam::{Affine3A, Vec3};
/// use jacobian_ik::{Goal, Joint, JointModel, Skeleton, SolveSettings, Solver};
///
/// // A spine with two arms, each ending in a hand.
/// let mut skeleton = Skeleton::default();
/// let spine = skeleton.add_root(Affine3A::IDENTITY, Joint::new(Vec3::ZERO, JointModel::Ball));
/// for side in [-1.0, 1.0] {
///     let shoulder = skeleton.add_joint(spine, Joint::new(Vec3::new(0.2 * side, 0.5, 0.0), JointModel::Ball));
///     let elbow = skeleton.add_joint(shoulder, Joint::new(Vec3::new(0.3 * side, 0.0, 0.0), JointModel::Ball));
///     skeleton.add_effector(elbow, Vec3::new(0.3 * side, 0.0, 0.0));
/// }
/// let goals = [Goal::position(Vec3::new(-0.5, 0.3, 0.3)), Goal::position(Vec3::new(0.6, 0.6, 0.2))];
/// let report = Solver::default()
///     .solve(&mut skeleton, &goals, &SolveSettings { max_iterations: 50, ..Default::default() })
///     .unwrap();
/// assert!(report.error < 1e-3);
/// assert!(skeleton.effector_position(1).distance(goals[1].position) < 1e-3);
/// ```
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Skeleton {
    /// The joints, every one after its parent.
    pub joints: Joints,
    /// The end effectors.
    pub effectors: Effectors,
}

impl Skeleton {
    /// Adds a root joint whose parent frame is `frame` (world) and returns its index.
    pub fn add_root(&mut self, frame: Affine3A, joint: Joint) -> usize {
        self.push(None, frame, joint)
    }

    /// Adds a joint directly under joint `parent` and returns its index.
    pub fn add_joint(&mut self, parent: usize, joint: Joint) -> usize {
        self.push(Some(parent), Affine3A::IDENTITY, joint)
    }

    /// Adds a joint under joint `parent` with fixed bones between them (`frame`, from the
    /// parent joint's frame to this joint's parent frame) and returns its index.
    pub fn add_joint_in(&mut self, parent: usize, frame: Affine3A, joint: Joint) -> usize {
        self.push(Some(parent), frame, joint)
    }

    fn push(&mut self, parent: Option<usize>, frame: Affine3A, joint: Joint) -> usize {
        self.joints.push(Joint {
            parent,
            frame,
            ..joint
        });
        self.joints.len() - 1
    }

    /// Adds an end effector at `offset` in joint `joint`'s frame and returns its index.
    pub fn add_effector(&mut self, joint: usize, offset: Vec3) -> usize {
        self.effectors.push(Effector {
            joint,
            offset,
            rotation: Quat::IDENTITY,
        });
        self.effectors.len() - 1
    }

    /// Total number of degrees of freedom (Jacobian columns).
    pub fn dofs(&self) -> usize {
        self.joints.iter().map(|j| j.model.dofs()).sum()
    }

    /// World transform of every joint (forward kinematics). Assumes valid parents.
    pub fn world_transforms(&self) -> Vec<Affine3A> {
        let mut world: Vec<Affine3A> = Vec::with_capacity(self.joints.len());
        for joint in &self.joints {
            let parent = match joint.parent {
                Some(parent) => world[parent] * joint.frame,
                None => joint.frame,
            };
            world.push(parent * joint.local_matrix());
        }
        world
    }

    /// World position of every joint, in skeleton order.
    pub fn joint_positions(&self) -> Vec<Vec3> {
        self.world_transforms()
            .iter()
            .map(|world| world.translation.into())
            .collect()
    }

    /// World position of effector `index`. Assumes a valid skeleton.
    pub fn effector_position(&self, index: usize) -> Vec3 {
        let effector = self.effectors[index];
        self.world_transforms()[effector.joint].transform_point3(effector.offset)
    }

    /// World rotation of effector `index`'s frame. Assumes a valid skeleton.
    pub fn effector_rotation(&self, index: usize) -> Quat {
        let effector = self.effectors[index];
        world_rotation(&self.world_transforms()[effector.joint]) * effector.rotation
    }

    /// The joints from effector `index`'s joint up to its root, deepest first.
    pub fn path(&self, index: usize) -> impl Iterator<Item = usize> + '_ {
        let mut joint = self.effectors.get(index).map(|e| e.joint);
        core::iter::from_fn(move || {
            let current = joint?;
            joint = self.joints[current].parent;
            Some(current)
        })
    }

    /// Sum of the bone lengths from effector `index`'s root joint to it, in world units:
    /// how far it reaches from the root when its path is straight.
    pub fn reach(&self, index: usize) -> f32 {
        let world = self.world_transforms();
        let mut previous = self.effector_position(index);
        let mut reach = 0.0;
        for joint in self.path(index) {
            let position: Vec3 = world[joint].translation.into();
            reach += position.distance(previous);
            previous = position;
        }
        reach
    }

    /// Checks that the skeleton can be solved: at least one joint and one effector,
    /// parents before children, finite transforms, non-zero scales, valid limits, and
    /// effectors on joints of the skeleton with finite offsets.
    pub fn validate(&self) -> Result<(), IkError> {
        self.check(true)
    }

    /// [`Skeleton::validate`] for a skeleton whose structure (joint and effector counts,
    /// parents, joint models, effector joints) is that of one that passed it: the
    /// values only, in the same order, so the same error is reported. (The solver makes
    /// the joints' pass in its own pass over them.)
    #[cfg(test)]
    pub(crate) fn validate_values(&self) -> Result<(), IkError> {
        // Every value at once, without early exits; a failure is then named by the
        // checks in order.
        let joints = self
            .joints
            .iter()
            .fold(true, |ok, joint| ok & joint.values_pass());
        self.validate_values_with(joints)
    }

    /// [`Skeleton::validate`] for a skeleton whose structure is that of one that passed
    /// it, once every joint went through [`Joint::values_pass`] (`joints`: whether all
    /// passed): the effectors' values are checked the same way, and a failure is named
    /// by the full checks in order, so the same error is reported.
    pub(crate) fn validate_values_with(&self, joints: bool) -> Result<(), IkError> {
        let effectors = self.effectors.iter().fold(true, |ok, effector| {
            ok & Vec3A::from(effector.offset).is_finite()
                & Vec4::from(effector.rotation).is_finite()
                & (effector.rotation.length_squared() > 1e-12)
        });
        if joints & effectors & !self.joints.is_empty() & !self.effectors.is_empty() {
            return Ok(());
        }
        self.check(false)
    }

    fn check(&self, structure: bool) -> Result<(), IkError> {
        if self.joints.is_empty() {
            return Err(IkError::EmptyChain);
        }
        if self.effectors.is_empty() {
            return Err(IkError::InvalidParameter {
                name: "effectors",
                requirement: "at least one",
            });
        }
        for (index, joint) in self.joints.iter().enumerate() {
            joint.check(index, structure)?;
        }
        for effector in &self.effectors {
            if structure && effector.joint >= self.joints.len() {
                return Err(IkError::InvalidParameter {
                    name: "effector joint",
                    requirement: "a joint of the skeleton",
                });
            }
            if !(effector.offset.is_finite()
                && effector.rotation.is_finite()
                && effector.rotation.length_squared() > 1e-12)
            {
                return Err(IkError::NonFiniteEffector);
            }
        }
        Ok(())
    }
}

/// The builder of a single path: a base transform, joints root first (each under the
/// one before), and an end effector in the last joint's frame.
///
/// ```
/// use glam::{Affine3A, Vec3};
/// use jacobian_ik::{Chain, Joint, JointModel};
///
/// // Two 1 m links along +Y, the effector 1 m beyond the second joint.
/// let arm = Chain::new(Affine3A::IDENTITY, Vec3::Y)
///     .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
///     .with_joint(Joint::new(Vec3::Y, JointModel::Ball))
///     .build();
/// assert_eq!(arm.effector_position(0), Vec3::new(0.0, 2.0, 0.0));
/// assert_eq!(arm.reach(0), 2.0);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    base: Affine3A,
    joints: Vec<Joint>,
    effector: Vec3,
    effector_rotation: Quat,
}

impl Chain {
    /// An empty chain on `base` (the world transform of the first joint's parent) whose
    /// effector sits at `effector` in the tip joint's frame.
    pub fn new(base: Affine3A, effector: Vec3) -> Self {
        Self {
            base,
            joints: Vec::new(),
            effector,
            effector_rotation: Quat::IDENTITY,
        }
    }

    /// The chain with one more joint at its tip (its `parent` and `frame` are set by
    /// the chain).
    pub fn with_joint(mut self, joint: Joint) -> Self {
        self.joints.push(joint);
        self
    }

    /// The chain with the effector frame turned by `rotation` in the tip joint's frame
    /// (for orientation goals).
    pub fn with_effector_rotation(mut self, rotation: Quat) -> Self {
        self.effector_rotation = rotation;
        self
    }

    /// The skeleton: each joint under the one before, the first on the base, and one
    /// effector (index 0) on the last joint.
    pub fn build(self) -> Skeleton {
        let mut skeleton = Skeleton::default();
        for (index, joint) in self.joints.into_iter().enumerate() {
            match index {
                0 => skeleton.add_root(self.base, joint),
                _ => skeleton.add_joint(index - 1, joint),
            };
        }
        let tip = skeleton.joints.len().saturating_sub(1);
        skeleton.add_effector(tip, self.effector);
        skeleton.effectors[0].rotation = self.effector_rotation;
        skeleton
    }
}

impl From<Chain> for Skeleton {
    fn from(chain: Chain) -> Self {
        chain.build()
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

    fn two_link() -> Skeleton {
        Chain::new(
            Affine3A::from_translation(Vec3::new(1.0, 0.0, 0.0)),
            Vec3::X,
        )
        .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
        .with_joint(Joint::new(Vec3::X * 2.0, JointModel::Ball))
        .build()
    }

    #[test]
    fn the_values_check_gives_the_full_checks_error_for_every_bad_value() {
        let bad: [fn(&mut Skeleton); 12] = [
            |s| s.joints[1].translation.y = f32::NAN,
            |s| s.joints[0].rotation = Quat::from_xyzw(0.0, f32::INFINITY, 0.0, 1.0),
            |s| s.joints[1].rotation = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0),
            |s| s.joints[1].scale.z = f32::NEG_INFINITY,
            |s| s.joints[1].scale = Vec3::new(1.0, 0.0, 1.0),
            |s| s.joints[0].frame.translation.x = f32::NAN,
            |s| s.joints[1].frame.matrix3.y_axis = glam::Vec3A::ZERO,
            |s| s.joints[1].stiffness = 1.5,
            |s| s.joints[1].stiffness = f32::NAN,
            |s| s.joints[0].limits = Some(JointLimits::hinge(1.0, -1.0)),
            |s| s.effectors[0].offset.x = f32::INFINITY,
            |s| s.effectors[0].rotation = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0),
        ];
        for (case, spoil) in bad.iter().enumerate() {
            let mut skeleton = two_link();
            spoil(&mut skeleton);
            let full = skeleton.validate();
            assert!(full.is_err(), "case {case}");
            assert_eq!(skeleton.validate_values(), full, "case {case}");
        }
        // Huge finite values pass both.
        let mut skeleton = two_link();
        skeleton.joints[1].translation = Vec3::splat(f32::MAX);
        skeleton.joints[1].frame.translation = glam::Vec3A::splat(f32::MAX);
        assert_eq!(skeleton.validate(), Ok(()));
        assert_eq!(skeleton.validate_values(), Ok(()));
    }

    #[test]
    fn forward_kinematics_by_hand() {
        let mut chain = two_link();
        // Rotate the root 90 degrees about Z: the links now point along +Y.
        chain.joints[0].rotation = Quat::from_rotation_z(core::f32::consts::FRAC_PI_2);
        let points = chain.joint_positions();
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
        let effector = chain.effector_position(0);
        assert_relative_eq!(effector.to_array()[..], [1.0, 3.0, 0.0][..], epsilon = 1e-6);
        assert_relative_eq!(chain.reach(0), 3.0, epsilon = 1e-6);
        assert_eq!(chain.path(0).collect::<Vec<_>>(), [1, 0]);
    }

    #[test]
    fn a_chain_is_a_one_path_skeleton() {
        let chain = two_link();
        assert_eq!(chain.joints[0].parent, None);
        assert_eq!(chain.joints[1].parent, Some(0));
        assert_eq!(chain.joints[1].frame, Affine3A::IDENTITY);
        assert_eq!(chain.effectors.len(), 1);
        assert_eq!(chain.effectors[0].joint, 1);
    }

    #[test]
    fn validation_reports_bad_skeletons() {
        assert_eq!(
            Chain::new(Affine3A::IDENTITY, Vec3::X).build().validate(),
            Err(IkError::EmptyChain)
        );
        let mut nan = two_link();
        nan.joints[1].rotation = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
        assert_eq!(nan.validate(), Err(IkError::NonFiniteJoint { joint: 1 }));
        let mut collapsed = two_link();
        collapsed.joints[0].frame = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
        assert_eq!(
            collapsed.validate(),
            Err(IkError::DegenerateScale { joint: 0 })
        );
        let mut loop_back = two_link();
        loop_back.joints[0].parent = Some(1);
        assert!(matches!(
            loop_back.validate(),
            Err(IkError::InvalidParameter { name: "parent", .. })
        ));
        assert_eq!(two_link().validate(), Ok(()));
    }
}
