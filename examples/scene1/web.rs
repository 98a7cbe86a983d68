//! In a browser: the page's title says how the right arm's IK is doing, where the white
//! sphere is, the terrain's and the inspector's state and where some of the Kinematics
//! window's widgets are, for the user and for the browser test (`crates/web_check`),
//! which reads it over the DevTools protocol, drags the sphere by its gizmo and clicks
//! the widgets.

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use super::camera::OrbitCamera;
use super::mode::DemoMode;
use super::terrain::Leg;
use super::ui::UiState;
use super::{IkArm, Target};

/// Writes into the page's title, every frame: the frame, the right arm's state and
/// error, the white sphere's position and where it is on the screen with the direction
/// its gizmo's X arrow points there, whether the terrain is on (and where its switch is,
/// when visible) and the legs' states, whether the inspector is open, where the "Inspect" button is and
/// where the Kinematics window is (egui points, the page's pixels):
/// `scene1 | frame 240 | right arm Converged 0.00003 m | sphere -0.2760 0.9300 0.2200 at 560 347 x 0.99 -0.05 | terrain off at 40 690 | legs Disabled Disabled | inspector closed | inspect at 160 250 | window 10 36 330 710`.
pub struct PageTitlePlugin;

impl Plugin for PageTitlePlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Last, write_title);
    }
}

fn write_title(
    mut frame: Local<u32>,
    mode: Res<DemoMode>,
    ui: Res<UiState>,
    arms: Query<&IkStatus, With<IkArm>>,
    legs: Query<&IkStatus, With<Leg>>,
    sphere: Query<&GlobalTransform, With<Target>>,
    camera: Query<(&Camera, &GlobalTransform), With<OrbitCamera>>,
) {
    *frame += 1;
    let arm = match arms.single() {
        Ok(status) => format!("right arm {:?} {:.5} m", status.state, status.error),
        Err(_) => "right arm missing".to_owned(),
    };
    let mut title = format!("scene1 | frame {} | {arm}", *frame);
    if let (Ok(sphere), Ok((camera, view))) = (sphere.single(), camera.single()) {
        let centre = sphere.translation();
        let screen = |point| camera.world_to_viewport(view, point).ok();
        if let (Some(at), Some(x)) = (screen(centre), screen(centre + 0.01 * Vec3::X)) {
            let along = (x - at).normalize_or_zero();
            title += &format!(
                " | sphere {:.4} {:.4} {:.4} at {:.0} {:.0} x {:.2} {:.2}",
                centre.x, centre.y, centre.z, at.x, at.y, along.x, along.y
            );
        }
    }
    let at = |spot: Option<bevy_egui::egui::Rect>| {
        spot.map_or(String::new(), |rect| {
            format!(" at {:.0} {:.0}", rect.center().x, rect.center().y)
        })
    };
    let on = |on: bool| if on { "on" } else { "off" };
    let legs: Vec<String> = legs.iter().map(|leg| format!("{:?}", leg.state)).collect();
    title += &format!(
        " | terrain {}{} | legs {} | inspector {} | inspect{}",
        on(mode.terrain),
        at(ui.spots.terrain),
        legs.join(" "),
        if ui.inspector_open { "open" } else { "closed" },
        at(ui.spots.inspect)
    );
    if let Some(window) = ui.spots.window {
        title += &format!(
            " | window {:.0} {:.0} {:.0} {:.0}",
            window.min.x, window.min.y, window.max.x, window.max.y
        );
    }
    if let Some(document) = web_sys::window().and_then(|window| window.document()) {
        document.set_title(&title);
    }
}
