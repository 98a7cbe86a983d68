//! The smoke session's gizmo check: the dragged sphere is reached in the same frame.
//!
//! The white sphere is dragged by the X arrow of its transform gizmo, out and back to
//! where it was. In every frame the gizmo moves it, that frame's solve aimed at where the
//! gizmo put it (the fingertip is as far from there as the solver says, on it when the
//! solver converged), and the sphere is drawn there.

use bevy::input::ButtonState;
use bevy::prelude::*;

use super::super::Target;
use super::super::camera::OrbitCamera;
use super::super::ui::UiState;
use super::mouse::Mouse;
use super::{DRAG_FRAME, RightHand, Script};

/// Frames the cursor moves out, and as many back.
const STEPS: u32 = 8;
/// How far along the X arrow, from the sphere's centre, the cursor grabs it (pixels; the
/// arrow is about 60 long).
const GRAB: f32 = 35.0;
/// How far the cursor moves along the arrow each frame, in pixels (about 12 mm at the
/// sphere).
const STEP: f32 = 4.5;
/// Frames after [`DRAG_FRAME`]: the left button is pressed at `PRESS` (the cursor rests
/// on the arrow until then, so picking sees it there), the cursor moves from `FIRST_MOVE`.
const PRESS: u32 = 4;
const FIRST_MOVE: u32 = 6;

/// What the drag has seen so far.
#[derive(Default)]
pub struct Drag {
    /// Where the cursor grabbed the sphere, and the X arrow's direction on the screen.
    grab: Vec2,
    along: Vec2,
    /// Where the sphere was when it was grabbed.
    start: Vec3,
    /// Where the sphere was at the end of the last frame.
    last: Vec3,
    /// Frames in which the gizmo moved the sphere.
    moved: u32,
    /// In those frames, in metres: the farthest the fingertip was from where the gizmo
    /// put the sphere, the most that differed from the distance the solver reported, and
    /// the farthest the drawn sphere was from there.
    worst_reach: f32,
    worst_aim: f32,
    worst_drawn: f32,
    /// What the inspector showed (the click that ends the drag selects the sphere).
    inspected: Option<Entity>,
}

/// Grabs the sphere, drags it out and back a few pixels a frame, and at the start of each
/// frame checks the last frame's pose; the transform gizmo moves the sphere in `Last`.
pub fn drag_sphere(
    mut script: ResMut<Script>,
    mut mouse: Mouse,
    mut drag: Local<Drag>,
    camera: Single<(&Camera, &GlobalTransform), With<OrbitCamera>>,
    sphere: Single<(&Transform, &GlobalTransform), With<Target>>,
    hand: RightHand,
    mut state: ResMut<UiState>,
) {
    let Some(step) = script.frame.checked_sub(DRAG_FRAME) else {
        return;
    };
    let (transform, global) = *sphere;
    let release = FIRST_MOVE + 2 * STEPS;
    if (FIRST_MOVE + 1..=release + 1).contains(&step) {
        drag.look_at_last_frame(transform, global, &hand);
    }
    match step {
        0 => {
            let (camera, view) = *camera;
            let centre = global.translation();
            let screen = |point| camera.world_to_viewport(view, point).ok();
            let (Some(from), Some(to)) = (screen(centre), screen(centre + 0.01 * Vec3::X)) else {
                script.failures.push("the sphere is not in view".into());
                return;
            };
            drag.along = (to - from).normalize();
            drag.grab = (from + GRAB * drag.along).round();
            drag.start = transform.translation;
            drag.last = transform.translation;
            drag.inspected = state.inspected;
            mouse.move_to(drag.grab);
        }
        PRESS => mouse.left(ButtonState::Pressed),
        s if (FIRST_MOVE..release).contains(&s) => {
            // Out for STEPS frames, then back to the grab.
            let i = s - FIRST_MOVE;
            let out = if i < STEPS { i + 1 } else { 2 * STEPS - i - 1 };
            let cursor = drag.grab + STEP * out as f32 * drag.along;
            mouse.move_to(cursor.round());
        }
        s if s == release => mouse.left(ButtonState::Released),
        s if s == release + 2 => {
            state.inspected = drag.inspected;
            drag.report(&mut script.failures, transform.translation);
        }
        _ => {}
    }
}

impl Drag {
    /// If the gizmo moved the sphere in the last frame, how far the fingertip and the
    /// drawn sphere were from where it put it, and how far the solver found the
    /// fingertip from its target.
    fn look_at_last_frame(
        &mut self,
        transform: &Transform,
        global: &GlobalTransform,
        hand: &RightHand,
    ) {
        let placed = transform.translation;
        if placed == self.last {
            return;
        }
        self.last = placed;
        self.moved += 1;
        let reach = hand
            .fingertip()
            .map_or(f32::INFINITY, |tip| tip.distance(placed));
        let solved = hand.solved_distance().unwrap_or(f32::INFINITY);
        self.worst_reach = self.worst_reach.max(reach);
        self.worst_aim = self.worst_aim.max((reach - solved).abs());
        self.worst_drawn = self.worst_drawn.max(global.translation().distance(placed));
    }

    /// Reports what the drag saw, the sphere now back at `end`.
    fn report(&self, failures: &mut Vec<String>, end: Vec3) {
        let back = end.distance(self.start);
        println!(
            "smoke test: the gizmo moved the sphere in {} frames; in those frames the fingertip was at most {:.6} m from where it put it (at most {:.6} m off the solver's own distance), the drawn sphere at most {:.6} m; back {back:.6} m from where it started",
            self.moved, self.worst_reach, self.worst_aim, self.worst_drawn
        );
        if self.moved < STEPS {
            failures.push(format!(
                "the gizmo moved the sphere in {} frames of {}",
                self.moved,
                2 * STEPS
            ));
        }
        if self.worst_aim > 1e-4 || self.worst_drawn > 1e-5 {
            failures.push(format!(
                "in the frames the gizmo moved the sphere, the solve aimed up to {} m off it, the drawn sphere was up to {} m off",
                self.worst_aim, self.worst_drawn
            ));
        }
        if back > 1e-4 {
            failures.push(format!(
                "the dragged sphere ended {back} m from where it started"
            ));
        }
    }
}
