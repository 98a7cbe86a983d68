//! The inspector window: `DemoMode` and the selected entity's components, editable.

use bevy::prelude::*;
use bevy_egui::{EguiContext, PrimaryEguiContext, egui};
use bevy_inspector_egui::bevy_inspector;

use super::super::mode::DemoMode;
use super::UiState;

/// The inspector window (an exclusive system, as bevy-inspector-egui needs the world).
pub fn inspector_window(world: &mut World) {
    let (open, inspected) = {
        let state = world.resource::<UiState>();
        (state.inspector_open, state.inspected)
    };
    if !open {
        return;
    }
    let Ok(context) = world
        .query_filtered::<&mut EguiContext, With<PrimaryEguiContext>>()
        .single(world)
    else {
        return;
    };
    let mut context = context.clone();
    let mut still_open = true;
    let below_menu = context.get_mut().available_rect();
    egui::Window::new("Inspector")
        .open(&mut still_open)
        .constrain_to(below_menu)
        .default_pos([985.0, 36.0])
        .default_width(290.0)
        .default_height(560.0)
        .show(context.get_mut(), |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                egui::CollapsingHeader::new("Demo mode")
                    .id_salt("demo mode")
                    .show(ui, |ui| bevy_inspector::ui_for_resource::<DemoMode>(world, ui));
                match inspected {
                    Some(entity) => bevy_inspector::ui_for_entity(world, entity, ui),
                    None => {
                        ui.label("Click a part of the robot or the sphere, or press Inspect in the Kinematics window.");
                    }
                }
            });
        });
    world.resource_mut::<UiState>().inspector_open = still_open;
}
