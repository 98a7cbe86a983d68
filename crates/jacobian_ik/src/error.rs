//! Errors reported by the solver.

use core::fmt;

/// Why a chain or a solve request was rejected. The chain is left unchanged whenever one
/// of these is returned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IkError {
    /// The chain has no joints.
    EmptyChain,
    /// The target position is NaN or infinite.
    NonFiniteTarget,
    /// The base transform is NaN or infinite.
    NonFiniteBase,
    /// The end effector offset is NaN or infinite.
    NonFiniteEffector,
    /// A joint's transform is NaN or infinite (or its rotation is zero).
    NonFiniteJoint {
        /// Index of the joint in the chain.
        joint: usize,
    },
    /// A hinge joint's axis is zero, NaN or infinite.
    DegenerateAxis {
        /// Index of the joint in the chain.
        joint: usize,
    },
    /// A joint has a (near) zero scale on some axis, so the chain below it collapses.
    DegenerateScale {
        /// Index of the joint in the chain.
        joint: usize,
    },
    /// The last bone, from the tip joint to the end effector, has zero length, so the
    /// tip joint cannot move the effector (often: the effector is the tip joint itself),
    /// and its goal is of position only (one that orients or aims it is turned by the
    /// joint).
    ZeroLengthBone {
        /// Index of the tip joint.
        joint: usize,
    },
    /// A solver parameter is out of its range.
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// What the parameter must satisfy.
        requirement: &'static str,
    },
    /// The step became non-finite (should not happen; the pose was restored).
    NumericalFailure,
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkError::EmptyChain => write!(f, "the chain has no joints"),
            IkError::NonFiniteTarget => write!(f, "the target position is not finite"),
            IkError::NonFiniteBase => write!(f, "the chain's base transform is not finite"),
            IkError::NonFiniteEffector => write!(f, "the end effector offset is not finite"),
            IkError::NonFiniteJoint { joint } => {
                write!(f, "joint {joint} has a non-finite transform")
            }
            IkError::DegenerateAxis { joint } => {
                write!(f, "the hinge axis of joint {joint} is zero or not finite")
            }
            IkError::DegenerateScale { joint } => write!(f, "joint {joint} has a zero scale"),
            IkError::ZeroLengthBone { joint } => {
                write!(
                    f,
                    "the bone from joint {joint} to the end effector has zero length"
                )
            }
            IkError::InvalidParameter { name, requirement } => {
                write!(f, "invalid parameter `{name}`: it must be {requirement}")
            }
            IkError::NumericalFailure => write!(f, "the solver step was not finite"),
        }
    }
}

impl std::error::Error for IkError {}

/// `Ok` for a finite `value` above zero, else the parameter `name` is out of range.
pub(crate) fn positive(name: &'static str, value: f32) -> Result<(), IkError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(IkError::InvalidParameter {
            name,
            requirement: "finite and greater than 0",
        })
    }
}
