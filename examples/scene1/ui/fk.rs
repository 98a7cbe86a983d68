//! The Kinematics window's "Options FK": typed joint angles for the left arm, and Rotate.
//!
//! The shoulder's, elbow's and wrist's X, Y and Z angles are typed in degrees and applied
//! by Rotate, as in the coursework's window.

use bevy::prelude::*;
use bevy_egui::egui;
use bevy_jacobian_ik::prelude::*;

use super::UiState;

/// What the Rotate button does: apply the typed angles to the FK arm.
pub fn press_rotate(controller: &mut FkController) {
    controller.apply = true;
}

/// The angles grid, Rotate, Read current (the arm's pose into the fields) and Inspect
/// (the controller of `entity` in the inspector).
pub fn section(
    ui: &mut egui::Ui,
    state: &mut UiState,
    entity: Entity,
    controller: &mut FkController,
) {
    ui.heading("Options FK");
    egui::Grid::new("fk")
        .num_columns(4)
        .spacing([6.0, 4.0])
        .show(ui, |ui| {
            ui.label("");
            for axis in ["X", "Y", "Z"] {
                ui.label(axis);
            }
            ui.end_row();
            for (label, joint) in ["Shoulder", "Elbow", "Wrist"]
                .iter()
                .zip(controller.joints.iter_mut())
            {
                ui.label(*label);
                for value in [
                    &mut joint.angles.x,
                    &mut joint.angles.y,
                    &mut joint.angles.z,
                ] {
                    ui.add(
                        egui::DragValue::new(value)
                            .speed(1.0)
                            .range(-180.0..=180.0)
                            .suffix("°"),
                    );
                }
                ui.end_row();
            }
        });
    ui.horizontal(|ui| {
        if ui.button("Rotate").clicked() {
            press_rotate(controller);
        }
        if ui.button("Read current").clicked() {
            controller.capture = true;
        }
        if ui.small_button("Inspect").clicked() {
            state.inspect(entity);
        }
    });
}
