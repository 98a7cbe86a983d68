#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod components;
#[cfg(feature = "debug-draw")]
mod debug;
pub mod fk;
pub mod kyle;
mod named;
mod plugin;
mod systems;
mod workers;

pub use components::{
    IkChain, IkInvalid, IkJoint, IkJointLimits, IkJointModel, IkJoints, IkMethod, IkOrientation,
    IkPole, IkState, IkStatus, IkTarget,
};
#[cfg(feature = "debug-draw")]
pub use debug::{KinematicsDebugDraw, KinematicsDebugPlugin, KinematicsGizmos};
pub use fk::{FkController, FkJoint};
/// The engine-independent solver this plugin runs.
pub use jacobian_ik;
pub use named::{IkChainByName, NAME_WAIT_FRAMES, resolve_chains_by_name};
pub use plugin::{KinematicsPlugin, KinematicsSystems};
pub use systems::{IkSolveCache, IkWorkers, SolveWork, WriteWork, solve_ik_chains, write_ik_poses};

/// The common imports.
pub mod prelude {
    pub use crate::{
        FkController, FkJoint, IkChain, IkChainByName, IkJoint, IkJointLimits, IkJointModel,
        IkJoints, IkMethod, IkOrientation, IkPole, IkState, IkStatus, IkTarget, KinematicsPlugin,
        KinematicsSystems,
    };
}
