//! The IK components: what to solve ([`IkChain`], [`IkTree`]), how ([`IkSettings`]), and
//! the joints' own ([`IkJoint`], [`IkJointLimits`]). How it went is in `status`.

use bevy_ecs::entity::MapEntities;
use bevy_ecs::prelude::*;
use bevy_math::{Quat, Vec3};
use bevy_reflect::prelude::*;
use jacobian_ik::{DEFAULT_ROTATION_WEIGHT, JointLimits, SolveSettings};

use crate::status::IkStatus;

/// The step method and its parameters: the solver's [`jacobian_ik::Method`] (see there
/// for the formulas and ranges), under the plugin's name.
///
/// With [`IkMethod::TwoBone`] and a pole ([`IkPole`]), the pole's joint is the lower
/// joint (the elbow) and the joint listed before it the upper one; without, the first of
/// the effector's joints that moves it only, and the next (in a tree whose arms start at
/// the clavicles, put a pole on each elbow). Its `stretch` lengthens both bones towards
/// a target beyond reach: the plugin writes the translations of the lower joint and of
/// the next joint on the path (put the wrist or ankle in the chain), and puts them back
/// when the target comes within reach, when another method takes over, and when the
/// solve is disabled, goes invalid or is removed (to the joints still in its list, and
/// which hold what it wrote). What hangs below (the hand, the foot) keeps its size. The
/// bones lengthened are the listed joints' own translations: with an unlisted joint
/// between the lower joint and the next listed one (a twist bone, an ankle left out of a
/// chain that ends at the toes), only the part below it lengthens.
pub use jacobian_ik::Method as IkMethod;

/// How a joint may rotate: the solver's [`jacobian_ik::JointModel`], under the plugin's
/// name.
pub use jacobian_ik::JointModel as IkJointModel;

/// How a chain or a tree is solved: the step method and its parameters, the joint model,
/// the blend weight. [`IkChain`] and [`IkTree`] carry one each; their builders come from
/// [`IkSolverSettings`].
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Default, Debug)]
pub struct IkSettings {
    /// The step method and its parameters.
    pub method: IkMethod,
    /// Degrees of freedom of every joint that has no [`IkJoint`] of its own.
    pub joint_model: IkJointModel,
    /// Largest number of iterations per frame, >= 1. One iteration per frame gives the
    /// coursework's slow, smooth motion.
    pub iterations: u32,
    /// Distance at which an effector counts as on target, in metres, > 0.
    pub tolerance: f32,
    /// With orientation goals, the angle at which an effector counts as on target, in
    /// radians, > 0.
    pub angular_tolerance: f32,
    /// Largest joint rotation per iteration, in radians, > 0.
    pub max_joint_step: f32,
    /// Largest error aimed at per iteration, as a fraction of each effector's reach, or
    /// `None` for the whole error.
    pub error_clamp: Option<f32>,
    /// How much of the IK pose is laid over the joints' input pose, in `[0, 1]`: 1 is
    /// pure IK, 0 the input pose. The input pose is what the joints hold before the
    /// solve: this frame's animation, or, when nothing but the IK wrote a joint since its
    /// last write, the pose it held before IK wrote it (kept by the plugin), so 0.5 stays
    /// the halfway pose frame after frame without animation too. The blend is a slerp
    /// between the two poses, so it respects joint limits only as far as the input pose
    /// does. The status's state is the IK pose's (`Converged` once it reaches), its
    /// errors the blended pose's. See `blend` for a weight per effector.
    pub weight: f32,
    /// What the weights blend: the whole solve by `weight` (the default), or each joint
    /// by the weights of the effectors that move it.
    pub blend: IkBlend,
    /// Solve from the input pose every frame (see `weight`) instead of from the last
    /// frame's result: the same target and input give the same pose whatever happened
    /// before (give it enough `iterations` to converge in one frame). Off by default:
    /// from the last result, a few iterations a frame follow a moving target smoothly.
    pub repeatable: bool,
    /// When false the joints are left alone.
    pub enabled: bool,
}

impl Default for IkSettings {
    fn default() -> Self {
        let settings = SolveSettings::default();
        Self {
            method: settings.method,
            joint_model: IkJointModel::default(),
            iterations: settings.max_iterations,
            tolerance: settings.tolerance,
            angular_tolerance: settings.angular_tolerance,
            max_joint_step: settings.max_joint_step,
            error_clamp: settings.error_clamp,
            weight: 1.0,
            blend: IkBlend::Solve,
            repeatable: false,
            enabled: true,
        }
    }
}

/// How a solve's pose is laid over the input pose (see [`IkSettings::weight`]).
#[derive(Reflect, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[reflect(Default, Debug, PartialEq)]
pub enum IkBlend {
    /// The whole solve by [`IkSettings::weight`]; each effector's
    /// [`weight`](IkEffector::weight) weighs its errors in the solve (a heavier one gets
    /// closer when they cannot all reach).
    #[default]
    Solve,
    /// Each effector's weight, in `[0, 1]`, is how much of it is laid over the input
    /// pose: every effector with a weight above 0 counts in full in the solve, and then
    /// each joint is blended by the largest weight of the effectors that list it (times
    /// [`IkSettings::weight`]). A tree's hands and head fade in and out each on its own:
    /// an arm by its hand's weight, a shared spine by the largest; at 0 an effector's
    /// own joints keep their input pose, to the bit.
    PerEffector,
}

impl IkSettings {
    /// The solver settings these fields describe.
    pub fn solve_settings(&self) -> SolveSettings {
        SolveSettings {
            method: self.method,
            max_iterations: self.iterations,
            tolerance: self.tolerance,
            angular_tolerance: self.angular_tolerance,
            max_joint_step: self.max_joint_step,
            error_clamp: self.error_clamp,
        }
    }
}

/// The builders of [`IkSettings`], for [`IkChain`] and [`IkTree`] alike.
pub trait IkSolverSettings: Sized {
    /// The settings being built.
    fn settings_mut(&mut self) -> &mut IkSettings;

    /// With the settings as `edit` leaves them.
    fn with_settings(mut self, edit: impl FnOnce(&mut IkSettings)) -> Self {
        edit(self.settings_mut());
        self
    }

    /// With another method.
    fn with_method(self, method: impl Into<IkMethod>) -> Self {
        self.with_settings(|settings| settings.method = method.into())
    }

    /// With another default joint model.
    fn with_joint_model(self, model: IkJointModel) -> Self {
        self.with_settings(|settings| settings.joint_model = model)
    }

    /// With another iteration budget per frame.
    fn with_iterations(self, iterations: u32) -> Self {
        self.with_settings(|settings| settings.iterations = iterations)
    }

    /// With another tolerance in metres.
    fn with_tolerance(self, tolerance: f32) -> Self {
        self.with_settings(|settings| settings.tolerance = tolerance)
    }

    /// Blended over the joints' input pose with `weight` in `[0, 1]`.
    fn with_weight(self, weight: f32) -> Self {
        self.with_settings(|settings| settings.weight = weight)
    }

    /// With another blend (see [`IkBlend`]).
    fn with_blend(self, blend: IkBlend) -> Self {
        self.with_settings(|settings| settings.blend = blend)
    }

    /// Solved from the input pose every frame (see [`IkSettings::repeatable`]).
    fn repeatable(self) -> Self {
        self.with_settings(|settings| settings.repeatable = true)
    }
}

/// An inverse kinematics chain: joints that turn so that an end effector reaches a
/// target, the one-effector form of an [`IkTree`]. Put it on any entity (the demo puts
/// it on the chain's first joint); an [`IkStatus`] is added next to it.
///
/// Joints are entities with a [`Transform`](bevy_transform::components::Transform), each
/// the child of the previous one. The solver only changes their rotations.
#[derive(Component, Reflect, Clone, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
#[require(IkStatus)]
pub struct IkChain {
    /// The joints, the end effector and its goal.
    #[entities]
    pub effector: IkEffector,
    /// How it is solved.
    pub settings: IkSettings,
}

impl IkSolverSettings for IkChain {
    fn settings_mut(&mut self) -> &mut IkSettings {
        &mut self.settings
    }
}

impl IkChain {
    /// A chain over `joints` whose `end_effector` should reach `target`, with the default
    /// method and parameters.
    pub fn new(
        joints: impl Into<IkJoints>,
        end_effector: Entity,
        target: impl Into<IkTarget>,
    ) -> Self {
        Self {
            effector: IkEffector::new(joints, end_effector, target),
            settings: IkSettings::default(),
        }
    }

    /// The same chain with another target.
    pub fn with_target(mut self, target: impl Into<IkTarget>) -> Self {
        self.effector.target = target.into();
        self
    }

    /// The same chain with an offset from the end effector entity (its local frame).
    pub fn with_effector_offset(mut self, offset: Vec3) -> Self {
        self.effector.effector_offset = offset;
        self
    }

    /// The same chain with an orientation goal.
    pub fn with_orientation(mut self, orientation: IkOrientation) -> Self {
        self.effector.orientation = orientation;
        self
    }

    /// The same chain with a pole: joint number `joint` (counted from 0 at the first
    /// joint, so at least 1: the elbow of a shoulder-elbow-wrist chain) bends towards the
    /// entity `pole`.
    pub fn with_pole(mut self, pole: Entity, joint: u32) -> Self {
        self.effector.pole = Some(IkPole {
            entity: pole,
            joint,
        });
        self
    }
}

/// Several end effectors on joints they may share, solved together in one solve: both
/// hands of a character on one spine, or a hand and a look-at on one neck. Put it on any
/// entity; an [`IkStatus`] is added next to it, with the largest error of its effectors
/// (each one's is in [`IkCache::effector_errors`]).
///
/// Each [`IkEffector`] lists its own joints, root first, as an [`IkChain`] does; a joint
/// listed by several effectors is shared by them, and its rotation serves all of them
/// (a weighted least-squares compromise when they pull apart, the `weight`s saying which
/// matters more). The lists may start at different depths: an arm listed without its
/// shoulder still hangs under the ribs another effector lists (the unlisted bones in
/// between do not move), and an effector moves with every listed joint above it.
/// Effectors whose joints hang under different roots share nothing and are solved one
/// after the other, so one that cannot reach its target does not hold up the others.
///
/// ```
/// use bevy_ecs::prelude::*;
/// use bevy_jacobian_ik::{IkEffector, IkJoints, IkTree};
///
/// # let mut world = World::new();
/// # let [wrist_r, wrist_l, hand_r, hand_l, ball_r, ball_l] =
/// #     core::array::from_fn(|_| world.spawn_empty().id());
/// // Both wrists and four ancestors each (forearm, upper arm, shoulder and the ribs
/// // they share); the left hand counts half as much as the right.
/// let tree = IkTree::new([
///     IkEffector::new(IkJoints::TipAndAncestors { tip: wrist_r, ancestors: 4 }, hand_r, ball_r),
///     IkEffector::new(IkJoints::TipAndAncestors { tip: wrist_l, ancestors: 4 }, hand_l, ball_l)
///         .with_weight(0.5),
/// ]);
/// assert_eq!(tree.effectors.len(), 2);
/// ```
///
/// [`IkCache::effector_errors`]: crate::IkCache::effector_errors
#[derive(Component, Reflect, Clone, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
#[require(IkStatus)]
pub struct IkTree {
    /// The effectors, each with its joints and goal.
    #[entities]
    pub effectors: Vec<IkEffector>,
    /// How it is solved.
    pub settings: IkSettings,
}

impl IkSolverSettings for IkTree {
    fn settings_mut(&mut self) -> &mut IkSettings {
        &mut self.settings
    }
}

impl IkTree {
    /// A tree with these effectors and the default method and parameters.
    pub fn new(effectors: impl IntoIterator<Item = IkEffector>) -> Self {
        Self {
            effectors: effectors.into_iter().collect(),
            settings: IkSettings::default(),
        }
    }
}

/// One end effector of an [`IkChain`] or [`IkTree`]: its joints, the entity that should
/// reach the target, the target, how it should face it, and how much it counts.
#[derive(Reflect, MapEntities, Clone, Debug, PartialEq)]
#[reflect(Default)]
pub struct IkEffector {
    /// This effector's joints, root first; in a tree, joints also listed by another
    /// effector are shared with it.
    #[entities]
    pub joints: IkJoints,
    /// The entity whose position (plus `effector_offset`) should reach the target: the
    /// last joint or any of its descendants (a fingertip, a tool).
    #[entities]
    pub end_effector: Entity,
    /// Offset from the end effector entity, in its local frame.
    pub effector_offset: Vec3,
    /// Where the effector should go.
    #[entities]
    pub target: IkTarget,
    /// Whether the effector's rotation should match a rotation too, or aim.
    pub orientation: IkOrientation,
    /// A pole (hint) entity the limb's elbow bends towards, or `None`.
    #[entities]
    pub pole: Option<IkPole>,
    /// Weight of this effector's errors (position, and rotation on top of the
    /// orientation's own weight), >= 0: when the effectors cannot all reach their
    /// targets, a heavier one gets closer. 0 takes it out of the solve. With
    /// [`IkBlend::PerEffector`] it is the effector's blend instead, in `[0, 1]`.
    pub weight: f32,
}

impl Default for IkEffector {
    fn default() -> Self {
        Self {
            joints: IkJoints::Listed(Vec::new()),
            end_effector: Entity::PLACEHOLDER,
            effector_offset: Vec3::ZERO,
            target: IkTarget::Point(Vec3::ZERO),
            orientation: IkOrientation::Free,
            pole: None,
            weight: 1.0,
        }
    }
}

impl IkEffector {
    /// An effector over `joints` whose `end_effector` should reach `target`, weight 1.
    pub fn new(
        joints: impl Into<IkJoints>,
        end_effector: Entity,
        target: impl Into<IkTarget>,
    ) -> Self {
        Self {
            joints: joints.into(),
            end_effector,
            target: target.into(),
            ..Self::default()
        }
    }

    /// The same effector with another target.
    pub fn with_target(mut self, target: impl Into<IkTarget>) -> Self {
        self.target = target.into();
        self
    }

    /// The same effector with another weight.
    pub fn with_weight(mut self, weight: f32) -> Self {
        self.weight = weight;
        self
    }

    /// The same effector with an offset from the end effector entity (its local frame).
    pub fn with_effector_offset(mut self, offset: Vec3) -> Self {
        self.effector_offset = offset;
        self
    }

    /// The same effector with an orientation goal.
    pub fn with_orientation(mut self, orientation: IkOrientation) -> Self {
        self.orientation = orientation;
        self
    }

    /// The same effector with a pole: the joint at index `joint` of its joint list (the
    /// elbow) bends towards the entity `pole`. The joint listed before it turns (see
    /// [`IkPole`]), and must move this effector only.
    pub fn with_pole(mut self, pole: Entity, joint: u32) -> Self {
        self.pole = Some(IkPole {
            entity: pole,
            joint,
        });
        self
    }
}

/// Whether the end effector's rotation is part of the goal.
#[derive(Reflect, Clone, Copy, Debug, PartialEq, Default)]
#[reflect(Default)]
pub enum IkOrientation {
    /// Position only.
    #[default]
    Free,
    /// The effector's world rotation should match the target entity's (identity for a
    /// point target).
    MatchTarget {
        /// Metres of position error one radian of orientation error is worth, >= 0.
        weight: f32,
    },
    /// The effector's world rotation should be `rotation`.
    Fixed {
        /// The world rotation.
        rotation: Quat,
        /// Metres of position error one radian of orientation error is worth, >= 0.
        weight: f32,
    },
    /// Aim instead of reach: `axis` (in the end effector's frame, from the effector
    /// point) should point at the target, wherever the effector is (a head looking at
    /// something). Solved as reaching the point on that axis at the target's distance,
    /// so the error is in metres at the target (an aim error of one radian counts as
    /// that distance). Needs joints that can turn the axis: ball or hinge joints (an
    /// adaptive joint's plane follows the reaching point, which works too).
    LookAt {
        /// The axis that points at the target, in the end effector's frame.
        axis: Vec3,
    },
}

impl IkOrientation {
    /// Match the target entity's rotation with the default weight.
    pub const MATCH_TARGET: IkOrientation = IkOrientation::MatchTarget {
        weight: DEFAULT_ROTATION_WEIGHT,
    };
}

/// A pole (hint) target: at the start of each solve the joint listed before `joint` (the
/// shoulder above the elbow; when that one is locked, the nearest one above it that may
/// turn) turns about the line from it to the effector so that `joint` points towards
/// `entity`; the iterations then restore whatever else the goal asks for.
/// With [`IkMethod::TwoBone`], those two joints are the limb.
#[derive(Reflect, MapEntities, Clone, Copy, Debug, PartialEq)]
pub struct IkPole {
    /// The entity whose world position is the pole.
    #[entities]
    pub entity: Entity,
    /// Index in the effector's joint list of the joint that points at the pole (the
    /// elbow), >= 1.
    pub joint: u32,
}

/// Angle limits of the joint entity it is on: the solver's [`JointLimits`] as a
/// component (a hinge's angle stays in `[min, max]`; a ball or adaptive joint's
/// `twist_axis` swings at most `swing` from `rest` and twists in `[min, max]`; radians).
/// For a rig whose rest rotations are not identity, measure them from the joint's rest
/// `Transform::rotation` with [`IkJointLimits::with_rest`]. It derefs to the limits.
///
/// ```
/// use bevy_jacobian_ik::IkJointLimits;
/// use bevy_math::Vec3;
///
/// // An elbow hinge from straight to 150 degrees; a shoulder cone of 80 degrees.
/// let elbow = IkJointLimits::hinge(0.0, 150f32.to_radians());
/// let shoulder = IkJointLimits::cone(Vec3::NEG_Y, 80f32.to_radians(), -1.0, 1.0);
/// assert!(elbow.max > elbow.min && shoulder.swing > 1.0);
/// ```
#[derive(Component, Reflect, Clone, Copy, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
pub struct IkJointLimits(pub JointLimits);

impl IkJointLimits {
    /// Hinge limits `[min, max]` from the identity rotation ([`JointLimits::hinge`]).
    pub fn hinge(min: f32, max: f32) -> Self {
        Self(JointLimits::hinge(min, max))
    }

    /// A swing cone of half-angle `swing` about the rest direction of `twist_axis`, and a
    /// twist in `[min, max]`, from the identity rotation ([`JointLimits::cone`]).
    pub fn cone(twist_axis: Vec3, swing: f32, min: f32, max: f32) -> Self {
        Self(JointLimits::cone(twist_axis, swing, min, max))
    }

    /// The same limits measured from `rest`.
    pub fn with_rest(self, rest: Quat) -> Self {
        Self(self.0.with_rest(rest))
    }
}

impl core::ops::Deref for IkJointLimits {
    type Target = JointLimits;

    fn deref(&self) -> &JointLimits {
        &self.0
    }
}

impl core::ops::DerefMut for IkJointLimits {
    fn deref_mut(&mut self) -> &mut JointLimits {
        &mut self.0
    }
}

impl From<JointLimits> for IkJointLimits {
    fn from(limits: JointLimits) -> Self {
        Self(limits)
    }
}

impl From<IkJointLimits> for JointLimits {
    fn from(limits: IkJointLimits) -> Self {
        limits.0
    }
}

/// Which entities form the chain.
#[derive(Reflect, MapEntities, Clone, Debug, PartialEq)]
pub enum IkJoints {
    /// These joints, root first; each must be the child of the one before.
    Listed(#[entities] Vec<Entity>),
    /// The `tip` joint and its `ancestors` nearest ancestors, as the coursework chose
    /// "the wrist and its links".
    TipAndAncestors {
        /// The last joint of the chain.
        #[entities]
        tip: Entity,
        /// How many of its ancestors also belong to the chain.
        ancestors: u32,
    },
}

impl From<Vec<Entity>> for IkJoints {
    fn from(joints: Vec<Entity>) -> Self {
        IkJoints::Listed(joints)
    }
}

impl<const N: usize> From<[Entity; N]> for IkJoints {
    fn from(joints: [Entity; N]) -> Self {
        IkJoints::Listed(joints.to_vec())
    }
}

/// Where the end effector should go.
#[derive(Reflect, MapEntities, Clone, Copy, Debug, PartialEq)]
pub enum IkTarget {
    /// The world position of this entity, computed from its and its ancestors'
    /// `Transform`s of this frame (moving it in `Update` takes effect the same frame).
    Entity(#[entities] Entity),
    /// A fixed point in world space.
    Point(Vec3),
}

impl From<Entity> for IkTarget {
    fn from(entity: Entity) -> Self {
        IkTarget::Entity(entity)
    }
}

impl From<Vec3> for IkTarget {
    fn from(point: Vec3) -> Self {
        IkTarget::Point(point)
    }
}

/// On a joint entity: how that joint turns, overriding [`IkSettings::joint_model`], and
/// how stiff it is.
///
/// ```
/// use bevy_jacobian_ik::{IkJoint, IkJointModel};
///
/// // A knee that bends about its local X axis.
/// let knee = IkJoint::new(IkJointModel::Hinge { axis: bevy_math::Vec3::X });
/// // A spine joint of the settings' model that takes a fifth of the share it would.
/// let spine = IkJoint::default().with_stiffness(0.8);
/// assert_eq!(spine.model, None);
/// # let _ = knee;
/// ```
#[derive(Component, Reflect, Clone, Copy, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
pub struct IkJoint {
    /// The joint's model, or `None` for the chain's or tree's [`IkSettings::joint_model`].
    pub model: Option<IkJointModel>,
    /// How much the joint resists turning, in `[0, 1]`: 0 is free (the default), 1
    /// locked. A stiff joint takes a smaller share of every step (weighted least
    /// squares: its Jacobian columns and its turns are scaled by `1 - stiffness`), so
    /// a spine can lean less than the arms move while the hands still reach.
    pub stiffness: f32,
}

impl IkJoint {
    /// A free joint of `model`.
    pub fn new(model: IkJointModel) -> Self {
        Self {
            model: Some(model),
            stiffness: 0.0,
        }
    }

    /// The same joint with `stiffness` in `[0, 1]` (0 free, 1 locked).
    pub fn with_stiffness(mut self, stiffness: f32) -> Self {
        self.stiffness = stiffness;
        self
    }
}

impl From<IkJointModel> for IkJoint {
    fn from(model: IkJointModel) -> Self {
        IkJoint::new(model)
    }
}
