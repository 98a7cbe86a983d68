//! How a solve went: [`IkStatus`] beside every chain and tree, its [`IkState`], and why a
//! solve cannot run ([`IkInvalid`]).

use core::fmt;

use bevy_ecs::prelude::*;
use bevy_reflect::prelude::*;

/// How the chain's last solve went. Added with every [`IkChain`](crate::IkChain) and [`IkTree`](crate::IkTree) (for a
/// tree: its effectors' largest errors, and the iterations of all its subtrees).
#[derive(Component, Reflect, Clone, Copy, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
pub struct IkStatus {
    /// Distance from the effector to the target after this frame's solve, in metres
    /// (for a tree the largest of its effectors'). When the solve did not run
    /// ([`IkState::Disabled`], [`IkState::Invalid`]), the distance where the effector
    /// stands this frame; `NaN` when that cannot be measured either (a missing effector
    /// or target, a non-finite transform). Never a leftover from an earlier frame.
    pub error: f32,
    /// With an orientation goal, the angle between effector and target rotations after
    /// this frame's solve, in radians (0 otherwise), measured as [`IkStatus::error`] is.
    pub angle_error: f32,
    /// Iterations used this frame.
    pub iterations: u32,
    /// What the solver concluded.
    pub state: IkState,
}

/// What the solver concluded this frame.
#[derive(Reflect, Clone, Copy, Debug, PartialEq, Default)]
#[reflect(Default)]
pub enum IkState {
    /// Not solved yet.
    #[default]
    Pending,
    /// The effector is within tolerance of the target.
    Converged,
    /// The error is still shrinking; the next frames continue.
    Moving,
    /// The error stopped shrinking: the target is out of reach. The chain holds the
    /// closest pose it found.
    Unreachable,
    /// `IkChain::enabled` is false.
    Disabled,
    /// Nothing to solve: the blend weight, or every effector's weight, is 0. The joints
    /// hold their input pose (see [`IkSettings::weight`](crate::IkSettings::weight)); the errors are the effectors'
    /// real distances and angles to their targets.
    Idle,
    /// The chain cannot be solved; its joints were left as they were.
    Invalid(IkInvalid),
}

/// Why a chain cannot be solved.
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
pub enum IkInvalid {
    /// The chain lists no joints.
    NoJoints,
    /// A joint entity does not exist (or has no `Transform`).
    MissingJoint(Entity),
    /// This joint is not the child of the joint listed before it.
    NotAnAncestorLine(Entity),
    /// The tip has fewer ancestors than asked for.
    TooFewAncestors(Entity),
    /// The end effector entity does not exist (or has no `Transform`).
    MissingEffector(Entity),
    /// The end effector is neither the last joint nor one of its descendants.
    EffectorNotBelowChain(Entity),
    /// The target entity does not exist (or has no `Transform`).
    MissingTarget(Entity),
    /// The pole entity does not exist (or has no `Transform`).
    MissingPole(Entity),
    /// The target position is NaN or infinite.
    NonFiniteTarget,
    /// This joint (or its ancestors, or the effector offset) has a NaN or infinite
    /// transform, or a zero scale.
    BadTransform(Entity),
    /// This joint's hinge axis ([`IkJointModel::Hinge`](crate::IkJointModel::Hinge)) is zero, NaN or infinite.
    DegenerateAxis(Entity),
    /// This joint's parent changed, so the component now names other joints than the
    /// ones it was solving (a tip-and-ancestors chain would turn the new parent). Edit
    /// the component (or touch it with `set_changed`) to solve the joints it now names.
    HierarchyChanged(Entity),
    /// The end effector sits on this tip joint, which therefore cannot move it (a goal of
    /// position only: one that orients or aims the effector is turned by the joint).
    ZeroLengthBone(Entity),
    /// A parameter is out of range.
    InvalidParameter {
        /// The field.
        name: &'static str,
        /// What it must satisfy.
        requirement: &'static str,
    },
    /// The solver produced a non-finite step (the pose was kept).
    NumericalFailure,
    /// This joint is also turned by another chain or tree (the second entity), which
    /// keeps it; solve both sets of effectors in one [`IkTree`](crate::IkTree) instead.
    SharedJoint(Entity, Entity),
}

impl fmt::Display for IkInvalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkInvalid::NoJoints => write!(f, "the chain lists no joints"),
            IkInvalid::MissingJoint(e) => write!(f, "joint {e} does not exist or has no Transform"),
            IkInvalid::NotAnAncestorLine(e) => {
                write!(
                    f,
                    "joint {e} is not the child of the joint listed before it"
                )
            }
            IkInvalid::TooFewAncestors(e) => write!(f, "tip {e} has fewer ancestors than asked"),
            IkInvalid::MissingEffector(e) => {
                write!(f, "end effector {e} does not exist or has no Transform")
            }
            IkInvalid::EffectorNotBelowChain(e) => {
                write!(f, "end effector {e} is not the last joint or below it")
            }
            IkInvalid::MissingTarget(e) => {
                write!(f, "target {e} does not exist or has no Transform")
            }
            IkInvalid::MissingPole(e) => {
                write!(f, "pole {e} does not exist or has no Transform")
            }
            IkInvalid::NonFiniteTarget => {
                write!(f, "the target position, rotation or pole is not finite")
            }
            IkInvalid::BadTransform(e) => {
                write!(f, "{e} has a non-finite or degenerate transform")
            }
            IkInvalid::HierarchyChanged(e) => write!(
                f,
                "the parent of joint {e} changed, so the component names other joints now; edit it to solve them"
            ),
            IkInvalid::DegenerateAxis(e) => {
                write!(f, "the hinge axis of joint {e} is zero or not finite")
            }
            IkInvalid::ZeroLengthBone(e) => {
                write!(
                    f,
                    "the end effector sits on tip joint {e} (zero-length bone)"
                )
            }
            IkInvalid::InvalidParameter { name, requirement } => {
                write!(
                    f,
                    "`{name}` must be {requirement}; the chain is left as it is"
                )
            }
            IkInvalid::NumericalFailure => write!(f, "the solver step was not finite"),
            IkInvalid::SharedJoint(joint, other) => write!(
                f,
                "joint {joint} is already turned by {other}; put both sets of effectors in one IkTree"
            ),
        }
    }
}
