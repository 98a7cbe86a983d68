//! Jacobian inverse kinematics for joint chains, independent of any engine.
//!
//! A [`Chain`] is a base transform, a list of [`Joint`]s (local transforms, root first)
//! and an end effector fixed in the last joint's frame. A [`Solver`] turns the joints so
//! the effector reaches a target, with one of the [`Method`]s of Buss (2004) and
//! Buss & Kim (2005): Jacobian transpose (fixed or adaptive step), pseudo-inverse by SVD,
//! damped least squares, Levenberg-Marquardt and selectively damped least squares.
//! [`Solver::solve_goal`] takes a [`Goal`]: a position, optionally the effector's
//! rotation (a 6-row Jacobian) and a [`Pole`] for the elbow; joints may carry
//! [`JointLimits`]. A [`Tree`] carries several effectors on shared joints (both hands
//! on one spine), solved together by a [`TreeSolver`] with per-effector weights. Units are metres and radians; [`fk`] converts the degrees typed in a
//! forward kinematics window.
//!
//! ```
//! use glam::{Affine3A, Vec3};
//! use jacobian_ik::{Chain, Joint, JointModel, Method, SolveSettings, Solver};
//!
//! // A shoulder, elbow and wrist hanging down from (0, 1.4, 0), effector in the hand.
//! let mut arm = Chain::new(Affine3A::from_translation(Vec3::new(0.0, 1.4, 0.0)), -Vec3::Y * 0.11)
//!     .with_joint(Joint::new(Vec3::ZERO, JointModel::Adaptive))
//!     .with_joint(Joint::new(-Vec3::Y * 0.24, JointModel::Adaptive))
//!     .with_joint(Joint::new(-Vec3::Y * 0.31, JointModel::Adaptive));
//! let settings = SolveSettings { method: Method::COURSEWORK_DLS, ..Default::default() };
//! let target = Vec3::new(0.3, 1.2, 0.3);
//! let mut solver = Solver::default();
//! for _frame in 0..5 {
//!     solver.solve(&mut arm, target, &settings).unwrap();
//! }
//! assert!(arm.end_effector_position().distance(target) < settings.tolerance);
//! ```
#![warn(missing_docs)]

mod chain;
mod error;
pub mod fk;
mod jacobian;
mod limits;
mod methods;
pub mod rigs;
mod solver;
mod tree;

/// A buffer with one entry per joint, inline for chains of up to 4 joints.
pub(crate) type JointBuffer<T> = smallvec::SmallVec<[T; 4]>;
/// A buffer with one entry per degree of freedom, inline for up to 8.
pub(crate) type DofBuffer<T> = smallvec::SmallVec<[T; 8]>;

pub use chain::{Chain, Joint, JointModel};
pub use error::IkError;
pub use limits::JointLimits;
pub use methods::Method;
pub use solver::{
    DEFAULT_ROTATION_WEIGHT, Goal, Pole, SolveOutcome, SolveReport, SolveSettings, Solver,
};
pub use tree::{Effector, Tree, TreeJoint, TreeSolver};
