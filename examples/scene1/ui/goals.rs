//! The Kinematics window's "Goals", "Both hands" and "Terrain": the demo's switches, and
//! weights.
//!
//! The switches are `DemoMode`'s; the weights are the orientation goal's and each hand's.

use bevy_egui::egui;
use bevy_jacobian_ik::prelude::*;

use super::super::mode::DemoMode;

/// The switches in `mode`, the orientation goal's weight in `orientation` while it
/// matches the sphere's rotation, and the hands' weights (right, left) while both hands
/// are on. With the `two_bone` method the orientation switch is off and greyed: the
/// closed form takes position goals only.
pub fn section(
    ui: &mut egui::Ui,
    mode: &mut DemoMode,
    orientation: &mut IkOrientation,
    weights: &mut [f32; 2],
    two_bone: bool,
    spots: &mut super::Spots,
) {
    ui.heading("Goals");
    ui.checkbox(&mut mode.limits, "joint limits")
        .on_hover_text("both arms: shoulder 100°, elbow 130°, wrist 70° cones, with twist ranges");
    ui.horizontal(|ui| {
        ui.add_enabled(
            !two_bone,
            egui::Checkbox::new(&mut mode.orientation, "match the sphere's rotation"),
        )
        .on_hover_text("the gizmo rotates the sphere too; switches the arm to ball joints")
        .on_disabled_hover_text(
            "the two-bone method reaches for positions only: pick an iterative method for a rotation",
        );
        if let IkOrientation::MatchTarget { weight } = orientation {
            ui.add(
                egui::DragValue::new(weight)
                    .speed(0.005)
                    .range(0.0..=2.0)
                    .suffix(" m/rad"),
            )
            .on_hover_text("metres of position error one radian is worth");
        }
    });
    let label = if mode.both_hands {
        "elbow poles (orange spheres)"
    } else {
        "elbow pole (orange sphere)"
    };
    let mut pole = mode.pole;
    if ui
        .checkbox(&mut pole, label)
        .on_hover_text("click an orange sphere to drag it; with both hands each elbow has its own")
        .changed()
    {
        mode.pole = pole;
    }
    ui.checkbox(&mut mode.look, "the head looks at the white sphere")
        .on_hover_text(
            "IkOrientation::LookAt on the neck and head (the tree's third effector with both hands)",
        );

    ui.separator();
    ui.heading("Both hands");
    ui.checkbox(
        &mut mode.both_hands,
        "left hand reaches for the blue sphere",
    )
    .on_hover_text("both arms in one IkTree, with the method above");
    if mode.both_hands {
        ui.checkbox(
            &mut mode.lean,
            "lean with the ribs (a joint both hands share)",
        )
        .on_hover_text("the ribs lean at most 20° and twist at most 20° (not with the two-bone method, whose limbs are the arms)");
        ui.horizontal(|ui| {
            for (label, weight) in ["right weight", "left weight"].iter().zip(weights) {
                ui.label(*label);
                ui.add(egui::DragValue::new(weight).speed(0.01).range(0.0..=1.0))
                    .on_hover_text("when both cannot reach, the heavier hand gets closer");
            }
        });
    }

    ui.separator();
    ui.heading("Terrain");
    let terrain = ui
        .checkbox(&mut mode.terrain, "feet on the steps and the slope")
        .on_hover_text("arrow keys walk the robot; IkGrounding plants the feet (mesh ray casts)");
    super::Spots::note(&mut spots.terrain, ui, &terrain);
}
