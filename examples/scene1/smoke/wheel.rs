//! The smoke session's wheel check: over the Kinematics window the wheel does not zoom.
//!
//! Turned beside the windows, the wheel zooms the camera; turned in the frame the pointer
//! comes over the Kinematics window, and again while it rests there, it scrolls the
//! window and leaves the camera where it was.

use bevy::prelude::*;

use super::super::camera::OrbitCamera;
use super::mouse::Mouse;
use super::{Script, WHEEL_FRAME};

/// Over the 3D view, beside every window.
const BESIDE_WINDOWS: Vec2 = Vec2::new(800.0, 600.0);
/// Over the Kinematics window.
const OVER_KINEMATICS: Vec2 = Vec2::new(160.0, 400.0);

/// Turns the wheel a line at a time, three frames apart (so each turn has been through
/// the input, egui's pass and the camera before the next), and checks the camera's
/// distance after each, putting it back each time; the window ends scrolled back up.
pub fn turn_wheel(
    mut script: ResMut<Script>,
    mut mouse: Mouse,
    mut camera: Single<&mut OrbitCamera>,
    mut radius: Local<f32>,
) {
    let Some(step) = script.frame.checked_sub(WHEEL_FRAME) else {
        return;
    };
    let mut check = |zoomed: bool, wanted: bool, what: &str| {
        println!("smoke test: the wheel {what}: the camera zoomed: {zoomed}");
        if zoomed != wanted {
            script.failures.push(format!(
                "the wheel {what}: the camera zoomed: {zoomed}, expected {wanted}"
            ));
        }
    };
    match step {
        0 => {
            mouse.move_to(BESIDE_WINDOWS);
            *radius = camera.radius;
        }
        3 => mouse.wheel(1.0),
        6 => {
            check(camera.radius != *radius, true, "beside the windows");
            camera.radius = *radius;
            // The pointer arrives and the wheel turns in the same frame.
            mouse.move_to(OVER_KINEMATICS);
            mouse.wheel(-1.0);
        }
        9 => {
            let what = "as the pointer came over the Kinematics window";
            check(camera.radius != *radius, false, what);
            camera.radius = *radius;
            // Back up, the pointer resting over the window.
            mouse.wheel(1.0);
        }
        12 => {
            let what = "with the pointer resting over the Kinematics window";
            check(camera.radius != *radius, false, what);
            camera.radius = *radius;
        }
        _ => {}
    }
}
