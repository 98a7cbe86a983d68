//! Jacobian inverse kinematics for joint skeletons, independent of any engine.
//!
//! A [`Skeleton`] is a list of [`Joint`]s (local transforms, each after the joint it
//! hangs under) with one or several [`Effector`]s fixed to them; a [`Chain`] builds the
//! skeleton of a single limb. A [`Solver`] turns the joints so the effectors reach their
//! [`Goal`]s (a position, optionally the effector's rotation or an aim, a [`Pole`] for
//! the elbow, weights), with one of the [`Method`]s of Buss (2004) and Buss & Kim (2005):
//! Jacobian transpose (fixed or adaptive step), pseudo-inverse by SVD, damped least
//! squares, Levenberg-Marquardt and selectively damped least squares; or, for arms and
//! legs, the analytic two-bone limb ([`Method::TwoBone`]: the law of cosines in one step,
//! with soft reach and stretch). Joints may carry [`JointLimits`]. One effector or several, the iteration loop is the same. Units are
//! metres and radians; [`fk`] converts the degrees typed in a forward kinematics window.
//! Types are `glam`'s (0.30, as in Bevy 0.18); `nalgebra` does the decompositions.
//!
//! # Quick start
//!
//! Build a skeleton, then solve it towards a goal, once a frame or until it converges:
//!
//! ```
//! use glam::{Affine3A, Vec3};
//! use jacobian_ik::{Chain, Goal, Joint, JointModel, Method, SolveSettings, Solver};
//!
//! // A shoulder, elbow and wrist hanging down from (0, 1.4, 0), effector in the hand.
//! let mut arm = Chain::new(Affine3A::from_translation(Vec3::new(0.0, 1.4, 0.0)), -Vec3::Y * 0.11)
//!     .with_joint(Joint::new(Vec3::ZERO, JointModel::Adaptive))
//!     .with_joint(Joint::new(-Vec3::Y * 0.24, JointModel::Adaptive))
//!     .with_joint(Joint::new(-Vec3::Y * 0.31, JointModel::Adaptive))
//!     .build();
//! let settings = SolveSettings { method: Method::COURSEWORK_DLS, ..Default::default() };
//! let goal = Goal::position(Vec3::new(0.3, 1.2, 0.3));
//! let mut solver = Solver::default();
//! for _frame in 0..5 {
//!     solver.solve(&mut arm, &[goal], &settings).unwrap();
//! }
//! assert!(arm.effector_position(0).distance(goal.position) < settings.tolerance);
//! ```
//!
//! Several effectors on one skeleton (two hands on a shared spine) are solved in one call,
//! one [`Goal`] per effector: the [`SolveReport`] has the largest errors,
//! [`Solver::effector_errors`] each effector's.
//!
//! # Features
//!
//! - `rigs`: [`rigs`], the Kyle-like robot of the CAV coursework's Scene1 (its skeleton
//!   table, arms and two-hand tree), a 7-joint arm, and seeded random reachable targets,
//!   as the tests, the benchmarks and the Bevy plugin's demo use them.
//! - `bevy_reflect`: `Reflect` on [`Method`], [`JointModel`] and [`JointLimits`], so an
//!   engine's inspector edits them (the Bevy plugin's components hold them as they are).
//!
// Without the feature there is no module to link to: the link points at this list.
#![cfg_attr(not(feature = "rigs"), doc = "[`rigs`]: crate#features")]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![cfg_attr(docsrs, feature(doc_cfg))]

mod error;
pub mod fk;
mod goal;
mod jacobian;
mod limits;
mod methods;
#[cfg(feature = "rigs")]
#[cfg_attr(docsrs, doc(cfg(feature = "rigs")))]
pub mod rigs;
mod skeleton;
mod solver;
mod two_bone;

pub use error::IkError;
pub use goal::{DEFAULT_ROTATION_WEIGHT, Goal, GoalKind, Pole};
pub use limits::JointLimits;
pub use methods::{DAMPING_REACH, Method};
pub use skeleton::{Chain, Effector, Effectors, Joint, JointModel, Joints, Skeleton};
pub use solver::{SolveOutcome, SolveReport, SolveSettings, Solver};

/// The README's code blocks, tested with the crate's docs.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
