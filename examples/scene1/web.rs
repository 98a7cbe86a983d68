//! In a browser: the page's title says how the right arm's IK is doing, for the user
//! and for the browser test (`crates/web_check`), which reads it over the DevTools
//! protocol.

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use super::IkArm;

/// Writes the frame count and the right arm's state and error into the page's title,
/// every 30 frames: `scene1 | frame 240 | right arm Converged 0.00012 m`.
pub struct PageTitlePlugin;

impl Plugin for PageTitlePlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(Last, write_title);
    }
}

fn write_title(mut frame: Local<u32>, arms: Query<&IkStatus, With<IkArm>>) {
    *frame += 1;
    if !frame.is_multiple_of(30) {
        return;
    }
    let arm = match arms.single() {
        Ok(status) => format!("right arm {:?} {:.5} m", status.state, status.error),
        Err(_) => "right arm missing".to_owned(),
    };
    let title = format!("scene1 | frame {} | {arm}", *frame);
    if let Some(document) = web_sys::window().and_then(|window| window.document()) {
        document.set_title(&title);
    }
}
