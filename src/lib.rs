#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod cache;
mod components;
#[cfg(feature = "debug-draw")]
mod debug;
pub mod fk;
mod gather;
mod hierarchy;
pub mod kyle;
mod named;
mod plugin;
mod systems;

pub use cache::{IkCache, IkDriven};
pub use components::{
    IkChain, IkEffector, IkInvalid, IkJoint, IkJointLimits, IkJointModel, IkJoints, IkMethod,
    IkOrientation, IkPole, IkSettings, IkSolverSettings, IkState, IkStatus, IkTarget, IkTree,
};
#[cfg(feature = "debug-draw")]
pub use debug::{KinematicsDebugPlugin, KinematicsGizmos};
pub use fk::{FkController, FkJoint};
pub use hierarchy::IkHierarchy;
/// The engine-independent solver this plugin runs.
pub use jacobian_ik;
pub use named::{IkChainByName, NAME_WAIT_FRAMES, resolve_chains_by_name};
pub use plugin::{KinematicsPlugin, KinematicsSystems};

/// The common imports.
pub mod prelude {
    pub use crate::{
        FkController, FkJoint, IkChain, IkChainByName, IkEffector, IkJoint, IkJointLimits,
        IkJointModel, IkJoints, IkMethod, IkOrientation, IkPole, IkSettings, IkSolverSettings,
        IkState, IkStatus, IkTarget, IkTree, KinematicsPlugin, KinematicsSystems,
    };
}
