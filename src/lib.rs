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
mod trees;
mod workers;

pub use components::{
    IkChain, IkEffector, IkInvalid, IkJoint, IkJointLimits, IkJointModel, IkJoints, IkMethod,
    IkOrientation, IkPole, IkState, IkStatus, IkTarget, IkTree,
};
#[cfg(feature = "debug-draw")]
pub use debug::{KinematicsDebugDraw, KinematicsDebugPlugin, KinematicsGizmos};
pub use fk::{FkController, FkJoint};
/// The engine-independent solver this plugin runs.
pub use jacobian_ik;
pub use named::{IkChainByName, NAME_WAIT_FRAMES, resolve_chains_by_name};
pub use plugin::{KinematicsPlugin, KinematicsSystems};
pub use systems::{IkSolveCache, IkWorkers, SolveWork, WriteWork, solve_ik_chains, write_ik_poses};
pub use trees::{IkTreeCache, solve_ik_trees, write_ik_trees};

/// The common imports.
pub mod prelude {
    pub use crate::{
        FkController, FkJoint, IkChain, IkChainByName, IkEffector, IkJoint, IkJointLimits,
        IkJointModel, IkJoints, IkMethod, IkOrientation, IkPole, IkState, IkStatus, IkTarget,
        IkTree, KinematicsPlugin, KinematicsSystems,
    };
}
