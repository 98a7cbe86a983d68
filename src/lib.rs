//! Forward and inverse kinematics for [Bevy](https://bevyengine.org) 0.18: Jacobian IK
//! for joint chains ([`IkChain`]) and for trees of several effectors on shared joints
//! ([`IkTree`]), solved by Levenberg-Marquardt by default, or by damped or selectively
//! damped least squares, the pseudo-inverse or the Jacobian transpose ([`IkMethod`]);
//! with joint limits ([`IkJointLimits`]), orientation and look-at goals
//! ([`IkOrientation`]), poles ([`IkPole`]), blending that keeps the input pose
//! ([`IkSettings::weight`]), chains and trees found by name in glTF rigs
//! ([`IkChainByName`], [`IkTreeByName`]) and joints posed by typed angles
//! ([`FkController`]). For characters: the analytic two-bone limb
//! ([`IkMethod::TwoBone`]), feet on uneven ground ([`IkGrounding`]), stiff joints
//! ([`IkJoint::stiffness`]), twist spread over twist bones ([`IkTwist`]) and events when a
//! solve's state changes ([`IkStateChanged`]). The solver is the engine-independent
//! [`jacobian_ik`] crate, re-exported here.
//!
//! # Quick start
//!
//! Add [`KinematicsPlugin`] and put an [`IkChain`] on any entity: it names the joints
//! that turn (root first), the end effector and the target. The chain is solved every
//! frame from that frame's transforms, and its [`IkStatus`] says how close it got.
//!
//! ```
//! use bevy::prelude::*;
//! use bevy::transform::TransformPlugin;
//! use bevy_jacobian_ik::prelude::*;
//!
//! fn setup(mut commands: Commands) {
//!     // A two-bone arm hanging from (0, 1.4, 0), and a target to reach.
//!     let shoulder = commands.spawn(Transform::from_xyz(0.0, 1.4, 0.0)).id();
//!     let elbow = commands
//!         .spawn((Transform::from_xyz(0.0, -0.3, 0.0), ChildOf(shoulder)))
//!         .id();
//!     let hand = commands
//!         .spawn((Transform::from_xyz(0.0, -0.3, 0.0), ChildOf(elbow)))
//!         .id();
//!     let target = commands.spawn(Transform::from_xyz(0.3, 1.2, 0.2)).id();
//!     // The shoulder and elbow turn so the hand reaches the target, every frame.
//!     commands.spawn(
//!         IkChain::new([shoulder, elbow], hand, target).with_method(IkMethod::COURSEWORK_DLS),
//!     );
//! }
//!
//! let mut app = App::new();
//! // In a game: DefaultPlugins instead of these two.
//! app.add_plugins((MinimalPlugins, TransformPlugin, KinematicsPlugin::default()))
//!     .add_systems(Startup, setup);
//! for _ in 0..5 {
//!     app.update();
//! }
//! let mut chains = app.world_mut().query::<(&IkChain, &IkStatus)>();
//! let (chain, status) = chains.single(app.world()).unwrap();
//! assert_eq!(status.state, IkState::Converged);
//! assert!(status.error < chain.settings.tolerance);
//! ```
//!
//! The [README](https://github.com/bevy-jacobian-ik/bevy_jacobian_ik#readme) starts the
//! same way, then shows a tree with two hands on a shared spine, the tables of
//! components, fields and methods, the examples and the demo.
//!
//! # Where to go next
//!
//! - [`IkEffector`] and [`IkSettings`]: what a chain or a tree reaches for, and how it is
//!   solved; [`IkSolverSettings`] has the builders for both.
//! - [`KinematicsPlugin::in_schedule`] and [`KinematicsSystems`]: when the IK runs.
//! - [`IkState::Invalid`]: what happens with bad input (nothing panics; the joints stay
//!   put).
//! - `kyle` (feature `rigs`): the demo's Kyle-like robot as entities, for tests and
//!   examples.
//!
//! # Features
//!
//! - `debug-draw`: [`KinematicsDebugPlugin`] draws chains, joint axes and errors with
//!   Bevy's gizmos.
//! - `mesh-ground`: `MeshGround`, feet grounded on Bevy meshes by a ray cast.
//! - `rigs`: `kyle`, the demo's Kyle-like robot as entities, `mannequin`, a humanoid in
//!   the common naming schemes, and the solver's rigs (`jacobian_ik::rigs`): for tests,
//!   examples and benchmarks, not games.
//!
// Without the feature there is no plugin to link to: the link points at this list.
#![cfg_attr(
    not(feature = "debug-draw"),
    doc = "[`KinematicsDebugPlugin`]: crate#features"
)]
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![cfg_attr(docsrs, feature(doc_cfg))]

mod cache;
mod claims;
mod components;
#[cfg(feature = "debug-draw")]
mod debug;
mod events;
pub mod fk;
mod ground;
mod hierarchy;
mod humanoid;
#[cfg(feature = "rigs")]
#[cfg_attr(docsrs, doc(cfg(feature = "rigs")))]
pub mod kyle;
#[cfg(feature = "rigs")]
#[cfg_attr(docsrs, doc(cfg(feature = "rigs")))]
pub mod mannequin;
mod named;
mod plugin;
mod sets;
mod solve;
mod status;
mod twist;

pub use cache::{IkCache, IkDriven, IkKeepSkeletons};
pub use components::{
    IkBlend, IkChain, IkEffector, IkJoint, IkJointLimits, IkJointModel, IkJoints, IkMethod,
    IkOrientation, IkPole, IkSettings, IkSolverSettings, IkTarget, IkTree,
};
#[cfg(feature = "debug-draw")]
#[cfg_attr(docsrs, doc(cfg(feature = "debug-draw")))]
pub use debug::{KinematicsDebugPlugin, KinematicsGizmos};
pub use events::IkStateChanged;
pub use fk::{FkController, FkJoint};
#[cfg(feature = "mesh-ground")]
#[cfg_attr(docsrs, doc(cfg(feature = "mesh-ground")))]
pub use ground::MeshGround;
pub use ground::{GroundCast, GroundHit, IkFoot, IkGrounding, IkGroundingPlugin, IkGroundingState};
pub use hierarchy::IkHierarchy;
pub use humanoid::{
    HumanoidBone, HumanoidBones, IkHumanoid, IkHumanoidBoneName, IkHumanoidError, IkHumanoidGoal,
    IkHumanoidPart, IkHumanoidState, IkHumanoidStepping,
};
/// The engine-independent solver this plugin runs.
pub use jacobian_ik;
pub use named::{
    IkChainByName, IkNamedEffector, IkNamedLimits, IkTreeByName, NAME_WAIT_FRAMES, ResolveByName,
    resolve_by_name, waiting_for_names,
};
pub use plugin::KinematicsPlugin;
pub use sets::KinematicsSystems;
pub use status::{IkInvalid, IkState, IkStatus};
pub use twist::{IkTwist, IkTwistAxis, IkTwistBone};

/// The common imports.
pub mod prelude {
    pub use crate::{
        FkController, FkJoint, IkBlend, IkChain, IkChainByName, IkEffector, IkJoint, IkJointLimits,
        IkJointModel, IkJoints, IkMethod, IkNamedEffector, IkNamedLimits, IkOrientation, IkPole,
        IkSettings, IkSolverSettings, IkState, IkStateChanged, IkStatus, IkTarget, IkTree,
        IkTreeByName, KinematicsPlugin, KinematicsSystems,
    };
}

/// The README's code blocks, tested with the crate's docs.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
struct ReadmeDoctests;
