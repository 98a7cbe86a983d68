//! The plugin and its system sets.

use bevy_app::AnimationSystems;
use bevy_app::prelude::*;
use bevy_ecs::intern::Interned;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use bevy_transform::TransformSystems;

use crate::cache::{IkCache, IkKeepSkeletons};
use crate::claims::{claim_ik_joints, forget_removed, has_unclaimed};
use crate::components::{
    IkBlend, IkChain, IkEffector, IkJoint, IkJointLimits, IkJointModel, IkJoints, IkMethod,
    IkOrientation, IkPole, IkSettings, IkTarget, IkTree,
};
use crate::events::IkStateChanged;
use crate::events::{announce_state_changes, state_changed};
use crate::fk::{FkController, FkJoint, apply_fk_controllers};
use crate::named::{
    IkChainByName, IkNamedEffector, IkNamedLimits, IkTreeByName, resolve_by_name, waiting_for_names,
};
use crate::sets::KinematicsSystems;
use crate::solve::{IkFrame, has_dependents, solve_dependent_ik, solve_ik};
use crate::status::{IkInvalid, IkState, IkStatus};
use crate::twist::{IkTwist, IkTwistAxis, IkTwistBone, capture_twist_rests, distribute_twist};

/// Adds forward and inverse kinematics: [`FkController`]s are applied, then every
/// [`IkChain`] and [`IkTree`] is solved (in parallel) and written, by default in
/// `PostUpdate` after animation and before transform propagation, so the pose is
/// rendered the same frame.
///
/// ```
/// use bevy_app::{App, Update};
/// use bevy_jacobian_ik::KinematicsPlugin;
///
/// App::new().add_plugins(KinematicsPlugin::default());
/// // Or somewhere else, when the game needs the IK pose earlier:
/// App::new().add_plugins(KinematicsPlugin::in_schedule(Update));
/// ```
#[derive(Debug, Clone, Copy)]
pub struct KinematicsPlugin {
    /// The schedule the systems run in (`PostUpdate` by default). There they are ordered
    /// after `AnimationSystems` and before `TransformSystems::Propagate`, which exist in
    /// `PostUpdate`; in another schedule, order [`KinematicsSystems`] as the game needs.
    pub schedule: Interned<dyn ScheduleLabel>,
}

impl Default for KinematicsPlugin {
    fn default() -> Self {
        Self::in_schedule(PostUpdate)
    }
}

impl KinematicsPlugin {
    /// The plugin with its systems in `schedule`.
    pub fn in_schedule(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
        }
    }
}

impl Plugin for KinematicsPlugin {
    fn build(&self, app: &mut App) {
        app.register_required_components::<IkChain, IkCache>()
            .register_required_components::<IkTree, IkCache>()
            .init_resource::<IkFrame>()
            .init_resource::<IkKeepSkeletons>()
            .add_observer(forget_removed::<IkChain>)
            .add_observer(forget_removed::<IkTree>)
            .add_observer(capture_twist_rests);
        register_types(app);
        self.configure_sets(app);
        crate::humanoid::add_systems(app, self.schedule);
        app.add_systems(
            self.schedule,
            (
                // Each system that has nothing to do in most frames runs only when it
                // has: a system the executor skips costs no task (and no allocation).
                apply_fk_controllers
                    .run_if(any_with_component::<FkController>)
                    .in_set(KinematicsSystems::ApplyFk),
                resolve_by_name
                    .run_if(waiting_for_names)
                    .in_set(KinematicsSystems::FindByName),
                solve_ik.in_set(KinematicsSystems::Solve),
                solve_dependent_ik
                    .run_if(has_dependents)
                    .in_set(KinematicsSystems::SolveDependents),
                claim_ik_joints
                    .run_if(has_unclaimed)
                    .in_set(KinematicsSystems::Claim),
                // After the claims, so a solve's first frame is told of the split.
                distribute_twist
                    .run_if(any_with_component::<IkTwist>)
                    .in_set(KinematicsSystems::Twist),
                announce_state_changes
                    .run_if(state_changed)
                    .in_set(KinematicsSystems::Announce),
            ),
        );
    }
}

impl KinematicsPlugin {
    /// The sets in their order, in `PostUpdate` after animation and before transform
    /// propagation.
    fn configure_sets(&self, app: &mut App) {
        let sets = (
            KinematicsSystems::Prepare,
            KinematicsSystems::Solve,
            KinematicsSystems::Write,
        )
            .chain();
        app.configure_sets(
            self.schedule,
            (
                KinematicsSystems::ApplyFk,
                KinematicsSystems::FindByName,
                KinematicsSystems::Humanoid,
                KinematicsSystems::Ground,
            )
                .chain()
                .in_set(KinematicsSystems::Prepare),
        )
        .configure_sets(
            self.schedule,
            (
                KinematicsSystems::SolveDependents,
                KinematicsSystems::Claim,
                KinematicsSystems::Twist,
                KinematicsSystems::Announce,
            )
                .chain()
                .in_set(KinematicsSystems::Write),
        );
        if self.schedule == PostUpdate.intern() {
            app.configure_sets(
                self.schedule,
                sets.after(AnimationSystems)
                    .before(TransformSystems::Propagate),
            );
        } else {
            app.configure_sets(self.schedule, sets);
        }
    }
}

/// The reflected types, for inspectors and scenes.
fn register_types(app: &mut App) {
    app.register_type::<IkChain>()
        .register_type::<IkTree>()
        .register_type::<IkEffector>()
        .register_type::<IkSettings>()
        .register_type::<IkBlend>()
        .register_type::<IkJoints>()
        .register_type::<IkTarget>()
        .register_type::<IkMethod>()
        .register_type::<IkJointModel>()
        .register_type::<IkJoint>()
        .register_type::<IkJointLimits>()
        .register_type::<IkOrientation>()
        .register_type::<IkPole>()
        .register_type::<IkChainByName>()
        .register_type::<IkTreeByName>()
        .register_type::<IkNamedEffector>()
        .register_type::<IkNamedLimits>()
        .register_type::<IkStatus>()
        .register_type::<IkState>()
        .register_type::<IkInvalid>()
        .register_type::<IkStateChanged>()
        .register_type::<IkTwist>()
        .register_type::<IkTwistBone>()
        .register_type::<IkTwistAxis>()
        .register_type::<FkController>()
        .register_type::<FkJoint>();
}
