//! The demo's egui windows: the menu bar, the "Kinematics" window and the inspector.
//!
//! The coursework's Kinematics window (menu CAV -> Kinematics; open at start) is built
//! from one module per section.

mod debug_draw;
mod fk;
mod goals;
mod history;
mod inspector;
mod menu;
mod method;
mod solvers;
mod status;

use bevy::gizmos::config::GizmoConfigStore;
use bevy::prelude::*;
use bevy_egui::{EguiContexts, EguiPrimaryContextPass, egui};
use bevy_jacobian_ik::prelude::*;

use super::FkArm;
use super::mode::DemoMode;

pub use fk::press_rotate;
pub use menu::open_kinematics;

/// The windows, the error history they plot, and their systems.
pub struct UiPlugin;

impl Plugin for UiPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<UiState>()
            .init_resource::<history::ErrorHistory>()
            .add_systems(
                EguiPrimaryContextPass,
                (
                    menu::menu_bar,
                    kinematics_window,
                    inspector::inspector_window,
                )
                    .chain(),
            )
            .add_systems(Update, open_at_start.run_if(run_once))
            .add_systems(Last, history::record_error);
    }
}

/// The Kinematics window, the demo's centre, opens at start (the CAV menu opens it
/// again once closed).
fn open_at_start(mut state: ResMut<UiState>, mut fk: Query<&mut FkController, With<FkArm>>) {
    open_kinematics(&mut state, &mut fk);
}

/// What the windows show, and the parameters of the methods not selected right now (so
/// switching back restores them).
#[derive(Resource, Default)]
pub struct UiState {
    pub kinematics_open: bool,
    pub inspector_open: bool,
    pub inspected: Option<Entity>,
    methods: method::MethodMemory,
    /// Where this frame's Kinematics window drew some of its widgets.
    pub spots: Spots,
}

/// Where the Kinematics window and some of its widgets are on the screen (egui points,
/// which are the page's pixels in a browser), while they are visible: the page's title
/// gives them to the browser test, which clicks them (`web.rs`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Spots {
    /// The whole window.
    pub window: Option<egui::Rect>,
    /// The "Inspect" button beside "IK enabled".
    pub inspect: Option<egui::Rect>,
    /// The terrain's switch.
    pub terrain: Option<egui::Rect>,
}

impl Spots {
    /// Notes `response`'s rectangle in `spot` if the user can see it in `ui`.
    pub fn note(spot: &mut Option<egui::Rect>, ui: &egui::Ui, response: &egui::Response) {
        if ui.clip_rect().contains_rect(response.rect) {
            *spot = Some(response.rect);
        }
    }
}

impl UiState {
    /// Shows `entity` in the inspector, and opens it.
    fn inspect(&mut self, entity: Entity) {
        self.inspected = Some(entity);
        self.inspector_open = true;
    }
}

/// The coursework's "Kinematics" window: the FK angles, the IK method and its
/// parameters, the goals, both hands, the status with the error plot, and the debug
/// drawing.
pub fn kinematics_window(
    mut contexts: EguiContexts,
    mut state: ResMut<UiState>,
    mut mode: ResMut<DemoMode>,
    mut fk: Query<(Entity, &mut FkController), With<FkArm>>,
    mut solvers: solvers::Solvers,
    history: Res<history::ErrorHistory>,
    mut gizmos: ResMut<GizmoConfigStore>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let mut open = state.kinematics_open;
    // Below the menu bar, also in a small browser window (egui would push the window up
    // over it to fit).
    let below_menu = ctx.available_rect();
    state.spots = Spots::default();
    let window = egui::Window::new("Kinematics")
        .open(&mut open)
        .constrain_to(below_menu)
        .default_pos([10.0, 36.0])
        .default_width(320.0)
        .default_height(600.0)
        .resizable(false)
        .vscroll(true)
        .show(ctx, |ui| {
            if let Ok((entity, mut controller)) = fk.single_mut() {
                fk::section(ui, &mut state, entity, &mut controller);
                ui.separator();
            }
            let mut wanted = *mode;
            solvers.show(ui, &mut state, &mut wanted, &history);
            mode.set_if_neq(wanted);
            ui.separator();
            debug_draw::section(ui, &mut gizmos);
        });
    state.spots.window = window.map(|window| window.response.rect);
    state.kinematics_open = open;
    Ok(())
}
