//! The Kinematics window's "Debug drawing": the plugin's gizmo config group, switched.

use bevy::gizmos::config::GizmoConfigStore;
use bevy::prelude::*;
use bevy_egui::egui;
use bevy_jacobian_ik::KinematicsGizmos;

/// Checkboxes for the chain, the rotation axes and the error vector, in
/// [`KinematicsGizmos`] (written back only when one is clicked, so the store is not
/// marked changed every frame).
pub fn section(ui: &mut egui::Ui, store: &mut ResMut<GizmoConfigStore>) {
    ui.heading("Debug drawing");
    let (_, current) = store.config::<KinematicsGizmos>();
    let mut draw = *current;
    ui.horizontal(|ui| {
        ui.checkbox(&mut draw.chain, "chain");
        ui.checkbox(&mut draw.axes, "rotation axes");
        ui.checkbox(&mut draw.error, "error vector");
    });
    if draw != *current {
        *store.config_mut::<KinematicsGizmos>().1 = draw;
    }
}
