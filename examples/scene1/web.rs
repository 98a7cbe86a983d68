//! In a browser: the page's title says how the right arm's IK is doing and where the
//! white sphere is, for the user and for the browser test (`crates/web_check`), which
//! reads it over the DevTools protocol and drags the sphere by its gizmo.

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use super::camera::OrbitCamera;
use super::{IkArm, Target};

/// Writes into the page's title, every frame: the frame, the right arm's state and
/// error, the white sphere's position, and where it is on the screen with the direction
/// its gizmo's X arrow points there:
/// `scene1 | frame 240 | right arm Converged 0.00003 m | sphere -0.2760 0.9300 0.2200 at 560 347 x 0.99 -0.05`.
pub struct PageTitlePlugin;

impl Plugin for PageTitlePlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Last, write_title);
    }
}

fn write_title(
    mut frame: Local<u32>,
    arms: Query<&IkStatus, With<IkArm>>,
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
    if let Some(document) = web_sys::window().and_then(|window| window.document()) {
        document.set_title(&title);
    }
}
