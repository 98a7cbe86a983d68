#![doc = include_str!("../README.md")]
#![warn(missing_docs)]

mod components;
#[cfg(feature = "debug-draw")]
mod debug;
pub mod fk;
pub mod kyle;
mod plugin;
mod systems;

pub use components::{
    IkChain, IkInvalid, IkJoint, IkJointModel, IkJoints, IkMethod, IkState, IkStatus, IkTarget,
};
#[cfg(feature = "debug-draw")]
pub use debug::{KinematicsDebugDraw, KinematicsDebugPlugin, KinematicsGizmos};
pub use fk::{FkController, FkJoint};
/// The engine-independent solver this plugin runs.
pub use jacobian_ik;
pub use plugin::{KinematicsPlugin, KinematicsSystems};
pub use systems::{IkSolveCache, solve_ik_chains, write_ik_poses};

/// The common imports.
pub mod prelude {
    pub use crate::{
        FkController, FkJoint, IkChain, IkJoint, IkJointModel, IkJoints, IkMethod, IkState,
        IkStatus, IkTarget, KinematicsPlugin, KinematicsSystems,
    };
}
