//! The demo's kinematics, run after the transform gizmo moves the sphere.
//!
//! transform-gizmo-bevy moves its targets in `Last`, in systems of its own that no set
//! names, after `PostUpdate` where `KinematicsPlugin::default()` solves. The demo solves
//! in a schedule of its own that runs after `Last` instead, and propagates transforms
//! there once more, so what is drawn this frame is the sphere where the gizmo put it and
//! the arm's pose that reaches it.

use bevy::app::MainScheduleOrder;
use bevy::ecs::schedule::ScheduleLabel;
use bevy::prelude::*;
use bevy::transform::TransformSystems;
use bevy::transform::systems::{
    mark_dirty_trees, propagate_parent_transforms, sync_simple_transforms,
};
use bevy_jacobian_ik::prelude::*;

/// The schedule after `Last` where the demo's kinematics run.
#[derive(ScheduleLabel, Clone, Debug, PartialEq, Eq, Hash)]
pub struct AfterGizmo;

/// [`KinematicsPlugin`] in [`AfterGizmo`], followed by transform propagation (Bevy's
/// own systems, in its set), so the solved pose is drawn the same frame.
pub struct KinematicsAfterGizmoPlugin;

impl Plugin for KinematicsAfterGizmoPlugin {
    fn build(&self, app: &mut App) {
        app.init_schedule(AfterGizmo);
        app.world_mut()
            .resource_mut::<MainScheduleOrder>()
            .insert_after(Last, AfterGizmo);
        app.add_plugins(KinematicsPlugin::in_schedule(AfterGizmo))
            .configure_sets(
                AfterGizmo,
                TransformSystems::Propagate.after(KinematicsSystems::Write),
            )
            .add_systems(
                AfterGizmo,
                (
                    mark_dirty_trees,
                    propagate_parent_transforms,
                    sync_simple_transforms,
                )
                    .chain()
                    .in_set(TransformSystems::Propagate),
            );
    }
}
