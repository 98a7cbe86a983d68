//! Mouse input for the smoke session, as the windowing backend delivers it.
//!
//! Cursor moves, wheel turns and left-button presses go out as the primary window's
//! input messages (which bevy_egui, picking and Bevy's input resources read), and the
//! cursor position is set on the window (which the transform gizmo reads).

use bevy::ecs::system::SystemParam;
use bevy::input::ButtonState;
use bevy::input::mouse::{MouseButtonInput, MouseScrollUnit, MouseWheel};
use bevy::prelude::*;
use bevy::window::{CursorMoved, PrimaryWindow};

#[derive(SystemParam)]
pub struct Mouse<'w, 's> {
    window: Single<'w, 's, (Entity, &'static mut Window), With<PrimaryWindow>>,
    moves: MessageWriter<'w, CursorMoved>,
    wheels: MessageWriter<'w, MouseWheel>,
    buttons: MessageWriter<'w, MouseButtonInput>,
}

impl Mouse<'_, '_> {
    /// Moves the cursor to `position` (logical pixels from the window's top left).
    pub fn move_to(&mut self, position: Vec2) {
        let (window, state) = &mut *self.window;
        let delta = state.cursor_position().map(|from| position - from);
        state.set_cursor_position(Some(position));
        self.moves.write(CursorMoved {
            window: *window,
            position,
            delta,
        });
    }

    /// Turns the wheel by `lines` (positive away from the user).
    pub fn wheel(&mut self, lines: f32) {
        self.wheels.write(MouseWheel {
            unit: MouseScrollUnit::Line,
            x: 0.0,
            y: lines,
            window: self.window.0,
        });
    }

    /// Presses or releases the left button.
    pub fn left(&mut self, state: ButtonState) {
        self.buttons.write(MouseButtonInput {
            button: MouseButton::Left,
            state,
            window: self.window.0,
        });
    }
}
