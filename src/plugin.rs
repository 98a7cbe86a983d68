//! The plugin and its system sets.

use bevy_app::AnimationSystems;
use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_transform::TransformSystems;

use crate::components::{
    IkChain, IkEffector, IkInvalid, IkJoint, IkJointLimits, IkJointModel, IkJoints, IkMethod,
    IkOrientation, IkPole, IkState, IkStatus, IkTarget, IkTree,
};
use crate::fk::{FkController, FkJoint, apply_fk_controllers};
use crate::named::{IkChainByName, resolve_chains_by_name};
use crate::systems::{IkWorkers, solve_ik_chains, write_ik_poses};
use crate::trees::{solve_ik_trees, write_ik_trees};

/// Adds forward and inverse kinematics: [`FkController`]s are applied, then
/// [`IkChain`]s are solved and written, then [`IkTree`]s, in `PostUpdate` after animation and before
/// transform propagation, so the pose is rendered the same frame.
///
/// ```
/// use bevy_app::App;
/// use bevy_jacobian_ik::KinematicsPlugin;
///
/// App::new().add_plugins(KinematicsPlugin);
/// ```
#[derive(Default, Debug, Clone, Copy)]
pub struct KinematicsPlugin;

/// The plugin's system sets, run in this order in `PostUpdate`.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KinematicsSystems {
    /// Applies and captures [`FkController`] angles.
    ForwardKinematics,
    /// Solves every [`IkChain`] (in parallel) and writes the joints' rotations, then
    /// every [`IkTree`] (in parallel) and writes theirs.
    InverseKinematics,
}

impl Plugin for KinematicsPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<IkWorkers>()
            .register_type::<IkChain>()
            .register_type::<IkJoints>()
            .register_type::<IkTarget>()
            .register_type::<IkMethod>()
            .register_type::<IkJointModel>()
            .register_type::<IkJoint>()
            .register_type::<IkJointLimits>()
            .register_type::<IkOrientation>()
            .register_type::<IkPole>()
            .register_type::<IkChainByName>()
            .register_type::<IkTree>()
            .register_type::<IkEffector>()
            .register_type::<IkStatus>()
            .register_type::<IkState>()
            .register_type::<IkInvalid>()
            .register_type::<FkController>()
            .register_type::<FkJoint>()
            .configure_sets(
                PostUpdate,
                (
                    KinematicsSystems::ForwardKinematics,
                    KinematicsSystems::InverseKinematics,
                )
                    .chain()
                    .after(AnimationSystems)
                    .before(TransformSystems::Propagate),
            )
            .add_systems(
                PostUpdate,
                (
                    apply_fk_controllers.in_set(KinematicsSystems::ForwardKinematics),
                    (
                        resolve_chains_by_name,
                        solve_ik_chains,
                        write_ik_poses,
                        solve_ik_trees,
                        write_ik_trees,
                    )
                        .chain()
                        .in_set(KinematicsSystems::InverseKinematics),
                ),
            );
    }
}
