//! Debug drawing of IK chains with Bevy gizmos (feature `debug-draw`).

use bevy_app::prelude::*;
use bevy_color::Color;
use bevy_color::palettes::css;
use bevy_ecs::prelude::*;
use bevy_gizmos::config::{GizmoConfig, GizmoConfigGroup, GizmoLineConfig};
use bevy_gizmos::prelude::{AppGizmoBuilder, Gizmos};
use bevy_math::Vec3;
use bevy_reflect::prelude::*;
use bevy_transform::TransformSystems;
use bevy_transform::components::GlobalTransform;

use jacobian_ik::Solver;

use crate::cache::{IkCache, IkKeepSkeletons};
use crate::components::IkOrientation;
use crate::hierarchy::line_of_sight;
use crate::solve::IkDefinition;
use crate::status::{IkState, IkStatus};

/// Draws every [`IkChain`](crate::IkChain) and [`IkTree`](crate::IkTree): its bones, each
/// joint's rotation axes, and each effector's error vector from effector to target (for
/// a look-at, the line of sight, and the error from where it looks to the target). What is drawn, and how, is
/// the [`KinematicsGizmos`] config group's, in Bevy's `GizmoConfigStore`.
#[derive(Default, Debug, Clone, Copy)]
pub struct KinematicsDebugPlugin;

/// The gizmo config group of the debug drawing: which parts [`KinematicsDebugPlugin`]
/// draws, beside the group's `GizmoConfig` (drawn on top of the meshes, as the chain runs
/// inside the limbs, with thicker lines; `enabled: false` turns all of it off). Change
/// both at any time through `GizmoConfigStore`:
///
/// ```
/// use bevy_ecs::system::ResMut;
/// use bevy_gizmos::config::GizmoConfigStore;
/// use bevy_jacobian_ik::KinematicsGizmos;
///
/// fn show_axes(mut store: ResMut<GizmoConfigStore>) {
///     let (_, draw) = store.config_mut::<KinematicsGizmos>();
///     draw.axes = true;
///     draw.axis_length = 0.2;
/// }
/// ```
#[derive(Reflect, GizmoConfigGroup, Clone, Copy, Debug, PartialEq)]
#[reflect(Default)]
pub struct KinematicsGizmos {
    /// Lines through the joints to the effector (on by default).
    pub chain: bool,
    /// Each degree of freedom's rotation axis at its joint (off by default).
    pub axes: bool,
    /// The error vector from the effector to the target (on by default).
    pub error: bool,
    /// Length of the drawn axes, in metres (0.1 by default).
    pub axis_length: f32,
}

impl Default for KinematicsGizmos {
    fn default() -> Self {
        Self {
            chain: true,
            axes: false,
            error: true,
            axis_length: 0.1,
        }
    }
}

impl Plugin for KinematicsDebugPlugin {
    fn build(&self, app: &mut App) {
        app.insert_gizmo_config(
            KinematicsGizmos::default(),
            GizmoConfig {
                depth_bias: -1.0,
                line: GizmoLineConfig {
                    width: 3.0,
                    ..Default::default()
                },
                ..Default::default()
            },
        )
        .register_type::<KinematicsGizmos>()
        .add_systems(PostUpdate, draw.after(TransformSystems::Propagate));
    }
}

/// Draws every chain and tree from its [`IkCache`]: the bones of the last solve, each
/// degree of freedom's rotation axis in the pose drawn (the Jacobian of that pose, not
/// of the last iteration), and each effector's error vector, as far as the group's
/// [`KinematicsGizmos`] asks.
fn draw(
    solves: Query<(&IkStatus, &IkCache, IkDefinition)>,
    globals: Query<&GlobalTransform>,
    mut solver: Local<Solver>,
    mut gizmos: Gizmos<KinematicsGizmos>,
    mut keep: ResMut<IkKeepSkeletons>,
) {
    let parts = *gizmos.config_ext;
    // The axes are the Jacobian of the pose solved: the solves keep their skeletons
    // for it from the next frame on, while the axes are drawn.
    let axes = parts.axes && gizmos.config.enabled;
    if keep.0 != axes {
        keep.0 = axes;
    }
    for (status, cache, definition) in &solves {
        if matches!(
            status.state,
            IkState::Invalid(_) | IkState::Disabled | IkState::Pending
        ) {
            continue;
        }
        let Ok((effectors, _)) = definition.get() else {
            continue;
        };
        let position = |entity: Entity| globals.get(entity).ok().map(|g| g.translation());
        if parts.chain {
            for (parent, child) in cache.bones() {
                if let (Some(p), Some(q)) = (position(parent), position(child)) {
                    gizmos.line(p, q, css::GOLD);
                    gizmos.sphere(q, 0.015, css::GOLD);
                }
            }
            if let Some(root) = cache.joints().first().and_then(|root| position(*root)) {
                gizmos.sphere(root, 0.015, css::GOLD);
            }
        }
        for ((effector, tip), target) in effectors.iter().zip(cache.tips()).zip(cache.targets()) {
            let Ok(global) = globals.get(effector.end_effector) else {
                continue;
            };
            let point = sight_point(
                global,
                effector.effector_offset,
                effector.orientation,
                target,
            );
            if parts.chain
                && let Some(tip) = position(*tip)
            {
                gizmos.line(tip, point, css::GOLD);
            }
            if parts.error {
                gizmos.line(point, target, error_color(status.state));
            }
        }
        if parts.axes {
            // Kept while this system asks for them (see above).
            let Some((skeleton, goals)) = cache.skeleton() else {
                continue;
            };
            let Ok(axes) = solver.axes(skeleton, goals) else {
                continue;
            };
            for (joint, axis, _) in axes {
                if let Some(p) = cache.joints().get(joint).and_then(|e| position(*e)) {
                    gizmos.arrow(p, p + axis * parts.axis_length, css::DEEP_SKY_BLUE);
                }
            }
        }
    }
}

/// Where the effector is drawn: the point at `offset`, or for a look-at the point on
/// the actual line of sight at the target's distance (so the chain's last line is the
/// line of sight, and the error vector runs from where it looks to the target).
fn sight_point(
    global: &GlobalTransform,
    offset: Vec3,
    orientation: IkOrientation,
    target: Vec3,
) -> Vec3 {
    match orientation {
        IkOrientation::LookAt { axis } => {
            let (eye, sight) = line_of_sight(&global.affine(), offset, axis);
            eye + Vec3::from(sight.normalize_or_zero()) * eye.distance(target)
        }
        _ => global.transform_point(offset),
    }
}

/// The colour of an error vector in `state`.
fn error_color(state: IkState) -> Color {
    match state {
        IkState::Converged => css::LIME.into(),
        IkState::Unreachable => css::ORANGE_RED.into(),
        _ => css::YELLOW.into(),
    }
}
