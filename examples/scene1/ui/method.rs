//! The Kinematics window's "Options IK": the method, its parameter and solver settings.
//!
//! The coursework's methods and those it did not have, each one's parameter, iterations
//! per frame, tolerance and the joint model; whether the IK is enabled.

use bevy::prelude::*;
use bevy_egui::egui;
use bevy_jacobian_ik::prelude::*;

use super::UiState;

/// The methods the window offers, in order.
const METHODS: [&str; 7] = [
    "Transpose",
    "Adaptive transpose",
    "Pseudo inverse",
    "Damped least squares",
    "Levenberg-Marquardt",
    "Selectively damped (SDLS)",
    "Two-bone (analytic)",
];

fn method_index(method: &IkMethod) -> usize {
    match method {
        IkMethod::JacobianTranspose { .. } => 0,
        IkMethod::AdaptiveTranspose => 1,
        IkMethod::PseudoInverse { .. } => 2,
        IkMethod::DampedLeastSquares { .. } => 3,
        IkMethod::LevenbergMarquardt { .. } => 4,
        IkMethod::SelectivelyDamped { .. } => 5,
        IkMethod::TwoBone { .. } => 6,
    }
}

/// The parameter of each method, kept while another one is selected, so switching back
/// restores it.
pub struct MethodMemory {
    alpha_degrees: f32,
    threshold: f32,
    lambda: f32,
    bias: f32,
    gamma_max_degrees: f32,
    soft: f32,
    stretch: f32,
}

/// The coursework's values, and the plugin's defaults where it had none.
impl Default for MethodMemory {
    fn default() -> Self {
        Self {
            alpha_degrees: 16.0,
            threshold: 0.01,
            lambda: 0.1,
            bias: 0.01,
            gamma_max_degrees: 45.0,
            soft: 0.0,
            stretch: 0.0,
        }
    }
}

impl MethodMemory {
    /// The method at `index` of [`METHODS`], with its remembered parameter.
    fn method(&self, index: usize) -> IkMethod {
        match index {
            0 => IkMethod::JacobianTranspose {
                alpha: self.alpha_degrees.to_radians(),
            },
            1 => IkMethod::AdaptiveTranspose,
            2 => IkMethod::PseudoInverse {
                threshold: self.threshold,
            },
            3 => IkMethod::DampedLeastSquares {
                lambda: self.lambda,
            },
            4 => IkMethod::LevenbergMarquardt { bias: self.bias },
            6 => IkMethod::TwoBone {
                soft: self.soft,
                stretch: self.stretch,
            },
            _ => IkMethod::SelectivelyDamped {
                gamma_max: self.gamma_max_degrees.to_radians(),
            },
        }
    }

    /// Remembers the parameter of `method`.
    fn remember(&mut self, method: &IkMethod) {
        match *method {
            IkMethod::JacobianTranspose { alpha } => self.alpha_degrees = alpha.to_degrees(),
            IkMethod::PseudoInverse { threshold } => self.threshold = threshold,
            IkMethod::DampedLeastSquares { lambda } => self.lambda = lambda,
            IkMethod::LevenbergMarquardt { bias } => self.bias = bias,
            IkMethod::SelectivelyDamped { gamma_max } => {
                self.gamma_max_degrees = gamma_max.to_degrees()
            }
            IkMethod::TwoBone { soft, stretch } => {
                self.soft = soft;
                self.stretch = stretch;
            }
            IkMethod::AdaptiveTranspose => {}
        }
    }
}

/// The section's radio buttons and grid, editing `settings` (the right arm's, which the
/// both-hands tree copies).
pub fn section(ui: &mut egui::Ui, memory: &mut MethodMemory, settings: &mut IkSettings) {
    ui.heading("Options IK");
    let selected = method_index(&settings.method);
    for (index, label) in METHODS.iter().enumerate() {
        let mut radio = ui.radio(selected == index, *label);
        if index == 6 {
            radio = radio.on_hover_text(
                "the law of cosines on two joints: an elbow with a pole and the joint above it (the upper arm and forearm), or without a pole the top two joints that move only that hand",
            );
        }
        if radio.clicked() && selected != index {
            settings.method = memory.method(index);
        }
    }
    egui::Grid::new("ik")
        .num_columns(2)
        .spacing([8.0, 4.0])
        .show(ui, |ui| {
            parameter(ui, &mut settings.method);
            solver_rows(ui, settings);
        });
    memory.remember(&settings.method);
}

/// "IK enabled" (of the `solver` that moves the right hand), and buttons showing the
/// solver and the white sphere (`target`) in the inspector.
pub fn enabled_row(
    ui: &mut egui::Ui,
    state: &mut UiState,
    enabled: &mut bool,
    solver: Entity,
    target: Option<Entity>,
) {
    ui.horizontal(|ui| {
        ui.checkbox(enabled, "IK enabled");
        let inspect = ui.small_button("Inspect");
        super::Spots::note(&mut state.spots.inspect, ui, &inspect);
        if inspect.clicked() {
            state.inspect(solver);
        }
        if let Some(target) = target
            && ui.small_button("Inspect target").clicked()
        {
            state.inspect(target);
        }
    });
}

/// The selected method's parameter, in the units the coursework showed.
fn parameter(ui: &mut egui::Ui, method: &mut IkMethod) {
    match method {
        IkMethod::JacobianTranspose { alpha } => {
            // Shown in the coursework's units: its 16 was applied in degrees.
            let mut degrees = alpha.to_degrees();
            ui.label("alpha (coursework units)");
            ui.add(
                egui::DragValue::new(&mut degrees)
                    .speed(0.2)
                    .range(0.01..=500.0),
            )
            .on_hover_text("d = alpha * J^T e; 16 (deg) = 0.279 rad/m^2");
            set_if_edited(alpha, degrees, f32::to_degrees, f32::to_radians);
        }
        IkMethod::PseudoInverse { threshold } => {
            ui.label("threshold (relative)");
            ui.add(
                egui::DragValue::new(threshold)
                    .speed(0.001)
                    .range(1e-4..=0.5),
            );
        }
        IkMethod::DampedLeastSquares { lambda } => {
            ui.label("lambda (m)");
            ui.add(egui::DragValue::new(lambda).speed(0.005).range(0.001..=2.0));
        }
        IkMethod::LevenbergMarquardt { bias } => {
            ui.label("bias (m)");
            ui.add(egui::DragValue::new(bias).speed(0.001).range(0.0001..=1.0));
        }
        IkMethod::SelectivelyDamped { gamma_max } => {
            let mut degrees = gamma_max.to_degrees();
            ui.label("gamma max (°)");
            ui.add(
                egui::DragValue::new(&mut degrees)
                    .speed(0.5)
                    .range(0.5..=180.0),
            );
            set_if_edited(gamma_max, degrees, f32::to_degrees, f32::to_radians);
        }
        IkMethod::AdaptiveTranspose => {
            ui.label("alpha");
            ui.label("adaptive (Buss)");
        }
        IkMethod::TwoBone { soft, stretch } => {
            ui.label("soft (of the reach)");
            ui.add(egui::DragValue::new(soft).speed(0.005).range(0.0..=0.5))
                .on_hover_text(
                    "the last part of the reach where the arm slows into full extension",
                );
            ui.end_row();
            ui.label("stretch (of the bones)");
            ui.add(egui::DragValue::new(stretch).speed(0.005).range(0.0..=0.5))
                .on_hover_text(
                    "how much longer the limb's two bones (the upper arm and forearm) may get to reach a sphere beyond the arm's reach",
                );
        }
    }
    ui.end_row();
}

/// Iterations per frame, tolerance (shown in millimetres) and the joint model.
fn solver_rows(ui: &mut egui::Ui, settings: &mut IkSettings) {
    ui.label("iterations / frame");
    ui.add(egui::DragValue::new(&mut settings.iterations).range(1..=500));
    ui.end_row();
    let mut tolerance_mm = settings.tolerance * 1000.0;
    ui.label("tolerance (mm)");
    ui.add(
        egui::DragValue::new(&mut tolerance_mm)
            .speed(0.05)
            .range(0.01..=100.0),
    );
    set_if_edited(
        &mut settings.tolerance,
        tolerance_mm,
        |metres| metres * 1000.0,
        |mm| mm / 1000.0,
    );
    ui.end_row();
    ui.label("joints");
    ui.horizontal(|ui| {
        ui.radio_value(
            &mut settings.joint_model,
            IkJointModel::Adaptive,
            "adaptive axis",
        );
        ui.radio_value(&mut settings.joint_model, IkJointModel::Ball, "ball");
    });
    ui.end_row();
}

/// Writes `shown`, a value displayed in other units (`to_shown` of `value`), back to
/// `value` only if the field edited or clamped it: converting back and forth is not exact,
/// and a write every frame would mark the chain changed every frame.
fn set_if_edited(
    value: &mut f32,
    shown: f32,
    to_shown: impl Fn(f32) -> f32,
    from_shown: impl Fn(f32) -> f32,
) {
    if shown != to_shown(*value) {
        *value = from_shown(shown);
    }
}
