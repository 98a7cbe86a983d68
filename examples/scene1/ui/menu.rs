//! The menu bar: CAV -> Kinematics, CAV -> Inspector, and how to use the mouse.

use bevy::prelude::*;
use bevy_egui::{EguiContexts, egui};
use bevy_jacobian_ik::prelude::*;

use super::super::FkArm;
use super::UiState;

pub fn menu_bar(
    mut contexts: EguiContexts,
    mut state: ResMut<UiState>,
    mut fk: Query<&mut FkController, With<FkArm>>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let state = &mut *state;
    egui::TopBottomPanel::top("menu").show(ctx, |ui| {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("CAV", |ui| {
                if ui.button("Kinematics").clicked() {
                    open_kinematics(state, &mut fk);
                    ui.close();
                }
                if ui.button("Inspector").clicked() {
                    state.inspector_open = true;
                    ui.close();
                }
            });
            ui.separator();
            ui.label("Left-click the white sphere and drag the gizmo's arrows - right-drag to orbit, wheel to zoom, middle-drag to pan");
        });
    });
    Ok(())
}

/// Opens the Kinematics window showing the FK joints' current angles, as the
/// coursework's window did (so opening it does not move the arm).
pub fn open_kinematics(state: &mut UiState, fk: &mut Query<&mut FkController, With<FkArm>>) {
    state.kinematics_open = true;
    for mut controller in fk.iter_mut() {
        controller.capture = true;
    }
}
