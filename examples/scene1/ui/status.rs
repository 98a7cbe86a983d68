//! The Kinematics window's "Status": the errors, the solver's state, and the error plot.
//!
//! How far the hands are from their targets, the head's aim, the iterations, what the
//! solver concluded.

use bevy_egui::egui;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{IkCache, IkInvalid};
use egui_plot::{Line, Plot, PlotPoints};

use super::history::{ErrorHistory, HISTORY_SECONDS};

/// What the section reports.
pub struct Report<'a> {
    /// The status of the solver that moves the right hand.
    pub status: &'a IkStatus,
    /// While both hands are on, the tree's cache, with each hand's distance.
    pub hands: Option<&'a IkCache>,
    /// Whether the right hand has an orientation goal (its angle is shown).
    pub orientation: bool,
    /// With the head's look-at on, how far its line of sight passes the sphere (metres).
    pub head_aim: Option<f32>,
}

pub fn section(ui: &mut egui::Ui, report: &Report, history: &ErrorHistory) {
    ui.heading("Status");
    let status = report.status;
    match report.hands {
        Some(cache) => {
            for ((distance, _), hand) in cache.effector_errors().zip(["right", "left"]) {
                let label = format!("{hand} hand to its target:");
                value_row(ui, &label, format!("{:8.3} mm", distance * 1000.0));
            }
        }
        None => value_row(
            ui,
            "distance to target:",
            format!("{:8.3} mm", status.error * 1000.0),
        ),
    }
    if report.orientation {
        let degrees = status.angle_error.to_degrees();
        value_row(ui, "angle to target:", format!("{degrees:8.3}°"));
    }
    if let Some(aim) = report.head_aim {
        value_row(
            ui,
            "head's aim, at the sphere:",
            format!("{:8.3} mm", aim * 1000.0),
        );
    }
    value_row(ui, "iterations this frame:", status.iterations.to_string());
    let (text, color) = describe(status);
    ui.colored_label(color, text);
    plot(ui, history);
}

/// A label and its value in monospace.
fn value_row(ui: &mut egui::Ui, label: &str, value: String) {
    ui.horizontal(|ui| {
        ui.label(label);
        ui.monospace(value);
    });
}

/// The error over the last seconds, in millimetres, the newest sample at 0.
fn plot(ui: &mut egui::Ui, history: &ErrorHistory) {
    let now = history.samples.back().map_or(0.0, |p| p[0]);
    let relative: Vec<[f64; 2]> = history.samples.iter().map(|p| [p[0] - now, p[1]]).collect();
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
