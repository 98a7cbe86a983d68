//! The coursework's "Kinematics" window (menu CAV -> Kinematics), the inspector window,
//! and the error plot.

use std::collections::VecDeque;

use bevy::prelude::*;
use bevy_egui::{EguiContext, EguiContexts, PrimaryEguiContext, egui};
use bevy_inspector_egui::bevy_inspector;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{IkCache, IkInvalid, KinematicsDebugDraw};
use egui_plot::{Line, Plot, PlotPoints};

use super::goals::GoalSwitches;
use super::hands::{BothHands, HandSwitches, HeadLook, LookAtSphere};
use super::{FkArm, IkArm, Target};

/// What the windows show, and the parameters of the methods not selected right now (so
/// switching back restores them).
#[derive(Resource)]
pub struct UiState {
    pub kinematics_open: bool,
    pub inspector_open: bool,
    pub inspected: Option<Entity>,
    alpha_degrees: f32,
    threshold: f32,
    lambda: f32,
    bias: f32,
    gamma_max_degrees: f32,
}

impl Default for UiState {
    fn default() -> Self {
        Self {
            kinematics_open: false,
            inspector_open: false,
            inspected: None,
            alpha_degrees: 16.0,
            threshold: 0.01,
            lambda: 0.1,
            bias: 0.01,
            gamma_max_degrees: 45.0,
        }
    }
}

/// The IK chain's error over the last seconds, for the plot.
#[derive(Resource, Default)]
pub struct ErrorHistory {
    samples: VecDeque<[f64; 2]>,
}

const HISTORY_SECONDS: f64 = 6.0;

pub fn record_error(
    time: Res<Time>,
    chains: Query<&IkStatus, With<IkArm>>,
    trees: Query<&IkStatus, With<BothHands>>,
    hands: HandSwitches,
    mut history: ResMut<ErrorHistory>,
) {
    // The solver moving the right hand: the tree with both hands on, else the chain.
    let status = if hands.active() {
        trees.single()
    } else {
        chains.single()
    };
    let Ok(status) = status else {
        return;
    };
    if matches!(status.state, IkState::Pending | IkState::Invalid(_)) {
        return;
    }
    let now = time.elapsed_secs_f64();
    history
        .samples
        .push_back([now, f64::from(status.error) * 1000.0]);
    while history
        .samples
        .front()
        .is_some_and(|s| s[0] < now - HISTORY_SECONDS)
    {
        history.samples.pop_front();
    }
}

/// The methods the window offers, in order.
const METHODS: [&str; 6] = [
    "Transpose",
    "Adaptive transpose",
    "Pseudo inverse",
    "Damped least squares",
    "Levenberg-Marquardt",
    "Selectively damped (SDLS)",
];

fn method_index(method: &IkMethod) -> usize {
    match method {
        IkMethod::JacobianTranspose { .. } => 0,
        IkMethod::AdaptiveTranspose => 1,
        IkMethod::PseudoInverse { .. } => 2,
        IkMethod::DampedLeastSquares { .. } => 3,
        IkMethod::LevenbergMarquardt { .. } => 4,
        IkMethod::SelectivelyDamped { .. } => 5,
    }
}

impl UiState {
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
            _ => IkMethod::SelectivelyDamped {
                gamma_max: self.gamma_max_degrees.to_radians(),
            },
        }
    }

    /// Remembers the parameter of `method`, so switching away and back keeps it.
    fn remember(&mut self, method: &IkMethod) {
        match *method {
            IkMethod::JacobianTranspose { alpha } => self.alpha_degrees = alpha.to_degrees(),
            IkMethod::PseudoInverse { threshold } => self.threshold = threshold,
            IkMethod::DampedLeastSquares { lambda } => self.lambda = lambda,
            IkMethod::LevenbergMarquardt { bias } => self.bias = bias,
            IkMethod::SelectivelyDamped { gamma_max } => {
                self.gamma_max_degrees = gamma_max.to_degrees()
            }
            IkMethod::AdaptiveTranspose => {}
        }
    }
}

/// What the Rotate button does: apply the typed angles to the FK arm.
pub fn press_rotate(controller: &mut FkController) {
    controller.apply = true;
}

pub fn menu_bar(
    mut contexts: EguiContexts,
    mut state: ResMut<UiState>,
    mut fk: Query<&mut FkController, With<FkArm>>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let state = &mut *state;
    egui::TopBottomPanel::top("menu").show(ctx, |ui| {
        egui::MenuBar::new().ui(ui, |ui| {
            ui.menu_button("CAV", |ui| {
                if ui.button("Kinematics").clicked() {
                    open_kinematics(state, &mut fk);
                    ui.close();
                }
                if ui.button("Inspector").clicked() {
                    state.inspector_open = true;
                    ui.close();
                }
            });
            ui.separator();
            ui.label("Left-click the white sphere and drag the gizmo's arrows - right-drag to orbit, wheel to zoom, middle-drag to pan");
        });
    });
    Ok(())
}

/// Opens the Kinematics window showing the FK joints' current angles, as the
/// coursework's window did (so opening it does not move the arm).
pub fn open_kinematics(state: &mut UiState, fk: &mut Query<&mut FkController, With<FkArm>>) {
    state.kinematics_open = true;
    for mut controller in fk.iter_mut() {
        controller.capture = true;
    }
}

#[allow(clippy::too_many_arguments)]
pub fn kinematics_window(
    mut contexts: EguiContexts,
    mut switches: GoalSwitches,
    mut hands: HandSwitches,
    mut state: ResMut<UiState>,
    mut debug: ResMut<KinematicsDebugDraw>,
    history: Res<ErrorHistory>,
    mut ik: Query<(Entity, &mut IkChain, &IkStatus), With<IkArm>>,
    trees: Query<(Entity, &IkStatus, &IkCache), With<BothHands>>,
    heads: Query<&IkStatus, With<HeadLook>>,
    mut look: ResMut<LookAtSphere>,
    mut fk: Query<(Entity, &mut FkController), With<FkArm>>,
    target: Query<Entity, With<Target>>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    let state = &mut *state;
    let mut open = state.kinematics_open;
    egui::Window::new("Kinematics")
        .open(&mut open)
        .default_pos([10.0, 36.0])
        .default_width(320.0)
        .default_height(600.0)
        .resizable(false)
        .vscroll(true)
        .show(ctx, |ui| {
            if let Ok((entity, mut controller)) = fk.single_mut() {
                ui.heading("Options FK");
                egui::Grid::new("fk")
                    .num_columns(4)
                    .spacing([6.0, 4.0])
                    .show(ui, |ui| {
                        ui.label("");
                        for axis in ["X", "Y", "Z"] {
                            ui.label(axis);
                        }
                        ui.end_row();
                        let controller = &mut *controller;
                        for (label, joint) in ["Shoulder", "Elbow", "Wrist"]
                            .iter()
                            .zip(controller.joints.iter_mut())
                        {
                            ui.label(*label);
                            for value in [
                                &mut joint.angles.x,
                                &mut joint.angles.y,
                                &mut joint.angles.z,
                            ] {
                                ui.add(
                                    egui::DragValue::new(value)
                                        .speed(1.0)
                                        .range(-180.0..=180.0)
                                        .suffix("°"),
                                );
                            }
                            ui.end_row();
                        }
                    });
                ui.horizontal(|ui| {
                    if ui.button("Rotate").clicked() {
                        press_rotate(&mut controller);
                    }
                    if ui.button("Read current").clicked() {
                        controller.capture = true;
                    }
                    if ui.small_button("Inspect").clicked() {
                        state.inspected = Some(entity);
                        state.inspector_open = true;
                    }
                });
                ui.separator();
            }

            let Ok((entity, mut chain, chain_status)) = ik.single_mut() else {
                return;
            };
            let both_hands = hands.active();
            let tree = trees.single().ok();
            // The status of whatever moves the right hand.
            let status = match tree {
                Some((_, status, _)) if both_hands => status,
                _ => chain_status,
            };
            ui.heading("Options IK");
            let mut method = chain.settings.method;
            let selected = method_index(&method);
            for (index, label) in METHODS.iter().enumerate() {
                if ui.radio(selected == index, *label).clicked() && selected != index {
                    method = state.method(index);
                }
            }
            egui::Grid::new("ik")
                .num_columns(2)
                .spacing([8.0, 4.0])
                .show(ui, |ui| {
                    match &mut method {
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
                            *alpha = degrees.to_radians();
                            ui.end_row();
                        }
                        IkMethod::PseudoInverse { threshold } => {
                            ui.label("threshold (relative)");
                            ui.add(
                                egui::DragValue::new(threshold)
                                    .speed(0.001)
                                    .range(1e-4..=0.5),
                            );
                            ui.end_row();
                        }
                        IkMethod::DampedLeastSquares { lambda } => {
                            ui.label("lambda (m)");
                            ui.add(egui::DragValue::new(lambda).speed(0.005).range(0.001..=2.0));
                            ui.end_row();
                        }
                        IkMethod::LevenbergMarquardt { bias } => {
                            ui.label("bias (m)");
                            ui.add(egui::DragValue::new(bias).speed(0.001).range(0.0001..=1.0));
                            ui.end_row();
                        }
                        IkMethod::SelectivelyDamped { gamma_max } => {
                            let mut degrees = gamma_max.to_degrees();
                            ui.label("gamma max (°)");
                            ui.add(
                                egui::DragValue::new(&mut degrees)
                                    .speed(0.5)
                                    .range(0.5..=180.0),
                            );
                            *gamma_max = degrees.to_radians();
                            ui.end_row();
                        }
                        IkMethod::AdaptiveTranspose => {
                            ui.label("alpha");
                            ui.label("adaptive (Buss)");
                            ui.end_row();
                        }
                    }
                    let mut iterations = chain.settings.iterations;
                    ui.label("iterations / frame");
                    ui.add(egui::DragValue::new(&mut iterations).range(1..=500));
                    ui.end_row();
                    let mut tolerance_mm = chain.settings.tolerance * 1000.0;
                    ui.label("tolerance (mm)");
                    ui.add(
                        egui::DragValue::new(&mut tolerance_mm)
                            .speed(0.05)
                            .range(0.01..=100.0),
                    );
                    ui.end_row();
                    let mut model = chain.settings.joint_model;
                    ui.label("joints");
                    ui.horizontal(|ui| {
                        ui.radio_value(&mut model, IkJointModel::Adaptive, "adaptive axis");
                        ui.radio_value(&mut model, IkJointModel::Ball, "ball");
                    });
                    ui.end_row();
                    if iterations != chain.settings.iterations {
                        chain.settings.iterations = iterations;
                    }
                    if (tolerance_mm / 1000.0 - chain.settings.tolerance).abs() > 1e-9 {
                        chain.settings.tolerance = tolerance_mm / 1000.0;
                    }
                    if model != chain.settings.joint_model {
                        chain.settings.joint_model = model;
                    }
                });
            state.remember(&method);
            if method != chain.settings.method {
                chain.settings.method = method;
            }
            let mut enabled = if both_hands {
                hands.enabled()
            } else {
                chain.settings.enabled
            };
            let was_enabled = enabled;
            ui.horizontal(|ui| {
                ui.checkbox(&mut enabled, "IK enabled");
                if ui.small_button("Inspect").clicked() {
                    state.inspected = match tree {
                        Some((tree, _, _)) if both_hands => Some(tree),
                        _ => Some(entity),
                    };
                    state.inspector_open = true;
                }
                if let Ok(target) = target.single()
                    && ui.small_button("Inspect target").clicked()
                {
                    state.inspected = Some(target);
                    state.inspector_open = true;
                }
            });
            if enabled != was_enabled {
                if both_hands {
                    hands.set_enabled(enabled);
                } else {
                    chain.settings.enabled = enabled;
                }
            }

            ui.separator();
            ui.heading("Goals");
            let mut limits = switches.limits();
            if ui
                .checkbox(&mut limits, "joint limits")
                .on_hover_text(
                    "both arms: shoulder 100°, elbow 130°, wrist 70° cones, with twist ranges",
                )
                .changed()
            {
                switches.set_limits(limits);
            }
            let mut orientation = chain.effector.orientation != IkOrientation::Free;
            ui.horizontal(|ui| {
                if ui
                    .checkbox(&mut orientation, "match the sphere's rotation")
                    .on_hover_text(
                        "the gizmo rotates the sphere too; switches the arm to ball joints",
                    )
                    .changed()
                {
                    switches.set_orientation(&mut chain, orientation);
                }
                if let IkOrientation::MatchTarget { weight } = chain.effector.orientation {
                    let mut edited = weight;
                    ui.add(
                        egui::DragValue::new(&mut edited)
                            .speed(0.005)
                            .range(0.0..=2.0)
                            .suffix(" m/rad"),
                    )
                    .on_hover_text("metres of position error one radian is worth");
                    if edited != weight {
                        chain.effector.orientation = IkOrientation::MatchTarget { weight: edited };
                    }
                }
            });
            let mut pole = chain.effector.pole.is_some();
            if ui
                .add_enabled(
                    !both_hands,
                    egui::Checkbox::new(&mut pole, "elbow pole (orange sphere)"),
                )
                .on_hover_text("click the orange sphere to drag it")
                .on_disabled_hover_text("poles are for single chains: off with both hands")
                .changed()
            {
                switches.set_pole(&mut chain, pole);
            }

            ui.checkbox(&mut look.0, "the head looks at the white sphere")
                .on_hover_text("IkOrientation::LookAt on the neck and head (the tree's third effector with both hands)");

            ui.separator();
            ui.heading("Both hands");
            let mut on = both_hands;
            if ui
                .checkbox(&mut on, "left hand reaches for the blue sphere")
                .on_hover_text("both arms in one IkTree, with the method above")
                .changed()
            {
                if on && chain.effector.pole.is_some() {
                    switches.set_pole(&mut chain, false);
                }
                hands.set_active(&mut chain, on);
            }
            if both_hands {
                let mut lean = hands.lean();
                if ui
                    .checkbox(&mut lean, "lean with the ribs (a joint both hands share)")
                    .on_hover_text("the ribs lean at most 20° and twist at most 20°")
                    .changed()
                {
                    hands.set_lean(lean);
                }
                let mut weights = hands.weights();
                ui.horizontal(|ui| {
                    for (label, weight) in ["right weight", "left weight"].iter().zip(&mut weights)
                    {
                        ui.label(*label);
                        ui.add(egui::DragValue::new(weight).speed(0.01).range(0.0..=1.0))
                            .on_hover_text("when both cannot reach, the heavier hand gets closer");
                    }
                });
                hands.set_weights(weights);
            }

            ui.separator();
            ui.heading("Status");
            let (text, color) = describe(status);
            match tree {
                Some((_, _, cache)) if both_hands => {
                    for ((distance, _), hand) in cache.effector_errors().zip(["right", "left"]) {
                        ui.horizontal(|ui| {
                            ui.label(format!("{hand} hand to its target:"));
                            ui.monospace(format!("{:8.3} mm", distance * 1000.0));
                        });
                    }
                }
                _ => {
                    ui.horizontal(|ui| {
                        ui.label("distance to target:");
                        ui.monospace(format!("{:8.3} mm", status.error * 1000.0));
                    });
                }
            }
            if chain.effector.orientation != IkOrientation::Free {
                ui.horizontal(|ui| {
                    ui.label("angle to target:");
                    ui.monospace(format!("{:8.3}°", status.angle_error.to_degrees()));
                });
            }
            if look.0 {
                // With both hands the head is the tree's third effector.
                let aim = match tree {
                    Some((_, _, cache)) if both_hands => cache.effector_errors().nth(2).map(|e| e.0),
                    _ => heads.single().ok().map(|status| status.error),
                };
                if let Some(aim) = aim {
                    ui.horizontal(|ui| {
                        ui.label("head's aim, at the sphere:");
                        ui.monospace(format!("{:8.3} mm", aim * 1000.0));
                    });
                }
            }
            ui.horizontal(|ui| {
                ui.label("iterations this frame:");
                ui.monospace(format!("{}", status.iterations));
            });
            ui.colored_label(color, text);
            let points: Vec<[f64; 2]> = history.samples.iter().copied().collect();
            let now = points.last().map_or(0.0, |p| p[0]);
            let relative: Vec<[f64; 2]> = points.iter().map(|p| [p[0] - now, p[1]]).collect();
            Plot::new("error")
                .height(80.0)
                .allow_scroll(false)
                .allow_drag(false)
                .allow_zoom(false)
                .include_x(-HISTORY_SECONDS)
                .include_x(0.0)
                .include_y(0.0)
                .include_y(2.0)
                .x_axis_label("s")
                .y_axis_label("error (mm)")
                .show(ui, |plot| {
                    plot.line(
                        Line::new("error", PlotPoints::from(relative))
                            .color(egui::Color32::LIGHT_RED)
                            .width(1.5),
                    );
                });

            ui.separator();
            ui.heading("Debug drawing");
            ui.horizontal(|ui| {
                ui.checkbox(&mut debug.chain, "chain");
                ui.checkbox(&mut debug.axes, "rotation axes");
                ui.checkbox(&mut debug.error, "error vector");
            });
        });
    state.kinematics_open = open;
    Ok(())
}

fn describe(status: &IkStatus) -> (String, egui::Color32) {
    match status.state {
        IkState::Converged => ("on target".into(), egui::Color32::LIGHT_GREEN),
        IkState::Moving => ("moving towards the target".into(), egui::Color32::YELLOW),
        IkState::Unreachable => (
            "out of reach: holding the closest pose".into(),
            egui::Color32::from_rgb(255, 140, 60),
        ),
        IkState::Disabled => ("disabled".into(), egui::Color32::GRAY),
        IkState::Idle => ("weight 0: not solving".into(), egui::Color32::GRAY),
        IkState::Pending => ("not solved yet".into(), egui::Color32::GRAY),
        IkState::Invalid(reason) => (invalid_text(reason), egui::Color32::LIGHT_RED),
    }
}

fn invalid_text(reason: IkInvalid) -> String {
    format!("invalid: {reason}")
}

/// The inspector: the selected entity's components, editable (an exclusive system, as
/// bevy-inspector-egui needs the world).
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
    egui::Window::new("Inspector")
        .open(&mut still_open)
        .default_pos([985.0, 36.0])
        .default_width(290.0)
        .default_height(560.0)
        .show(context.get_mut(), |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| match inspected {
                Some(entity) => bevy_inspector::ui_for_entity(world, entity, ui),
                None => {
                    ui.label("Click a part of the robot or the sphere, or press Inspect in the Kinematics window.");
                }
            });
        });
    world.resource_mut::<UiState>().inspector_open = still_open;
}
