//! The demo's orbit camera: right-drag to orbit, wheel to zoom, middle-drag to pan.
//!
//! It stands down while egui wants the pointer (the wheel over a window scrolls the
//! window) or the transform gizmo has it.

use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll, MouseScrollUnit};
use bevy::prelude::*;
use bevy::transform::TransformSystems;
use bevy_egui::EguiPostUpdateSet;
use bevy_egui::input::EguiWantsInput;
use transform_gizmo_bevy::GizmoTarget;

/// Moves the [`OrbitCamera`] after this frame's egui pass: bevy_egui writes
/// `EguiWantsInput` in `PostUpdate`, in [`EguiPostUpdateSet::ProcessOutput`], once the
/// pass has seen this frame's pointer and wheel. A system in `Update` reads the previous
/// frame's answer, so a wheel turned as the pointer comes over a window zoomed the camera
/// as well as scrolling the window. Before transform propagation, so the camera is drawn
/// where it moved to.
pub struct OrbitCameraPlugin;

impl Plugin for OrbitCameraPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(
            PostUpdate,
            orbit_camera
                .after(EguiPostUpdateSet::ProcessOutput)
                .before(TransformSystems::Propagate),
        );
    }
}

/// A camera looking at `focus` from `radius` away, turned by `yaw` about the vertical
/// and raised by `pitch` (radians).
#[derive(Component)]
pub struct OrbitCamera {
    pub focus: Vec3,
    pub radius: f32,
    pub yaw: f32,
    pub pitch: f32,
}

impl OrbitCamera {
    /// The camera's transform for its orbit.
    pub fn transform(&self) -> Transform {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Transform::from_translation(self.focus + self.radius * Vec3::new(cp * sy, sp, cp * cy))
            .looking_at(self.focus, Vec3::Y)
    }
}

/// Orbits on a right-drag, pans on a middle-drag and zooms on the wheel, unless egui
/// wants the pointer or the gizmo is focused or dragged (a drag that started outside
/// goes on over a window).
fn orbit_camera(
    camera: Single<(&mut Transform, &mut OrbitCamera)>,
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    egui_input: Res<EguiWantsInput>,
    gizmos: Query<&GizmoTarget>,
    mut dragging: Local<Option<MouseButton>>,
) {
    let (mut transform, mut orbit) = camera.into_inner();
    let blocked = egui_input.wants_any_pointer_input()
        || gizmos.iter().any(|g| g.is_focused() || g.is_active());
    for button in [MouseButton::Right, MouseButton::Middle] {
        if buttons.just_pressed(button) && !blocked {
            *dragging = Some(button);
        }
    }
    if dragging.is_some_and(|b| !buttons.pressed(b)) {
        *dragging = None;
    }
    match *dragging {
        Some(MouseButton::Right) => {
            orbit.yaw -= motion.delta.x * 0.005;
            orbit.pitch = (orbit.pitch + motion.delta.y * 0.005).clamp(-0.2, 1.45);
        }
        Some(MouseButton::Middle) => {
            let right = transform.right();
            let up = transform.up();
            let scale = orbit.radius * 0.0015;
            orbit.focus += (-motion.delta.x * right + motion.delta.y * up) * scale;
        }
        _ => {}
    }
    if !blocked && scroll.delta.y != 0.0 {
        let steps = match scroll.unit {
            MouseScrollUnit::Line => scroll.delta.y,
            MouseScrollUnit::Pixel => scroll.delta.y / 100.0,
        };
        orbit.radius = (orbit.radius * (1.0 - 0.1 * steps)).clamp(0.5, 20.0);
    }
    *transform = orbit.transform();
}
