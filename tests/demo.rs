//! Runs the demos in a real window for a few hundred frames each (under Xvfb with
//! Mesa's software Vulkan when there is no display), one process a session:
//!
//! - Scene1 as the coursework's scene: the sphere moves along a scripted path and the
//!   right arm must end on it, typed FK angles must be reached;
//! - Scene1 with both hands and the head's look-at: both spheres move, both hands must end
//!   on them, the shared ribs must turn within their limits, the head must face the white
//!   sphere;
//! - Scene1 on the terrain: the robot walks onto the step and its feet stand on it;
//! - the humanoid demo (`examples/humanoid`): the animated character walks over the
//!   steps and down the slope with the lower foot on them, its hand reaches the sphere
//!   while it walks and while it stands, and the IK switched off gives the animation
//!   back.
//!
//! In Scene1's sessions the mouse wheel must zoom beside the windows and not over the
//! Kinematics window, and each frame's solve must aim at where the transform gizmo dragged
//! the sphere in that frame. Each session's screenshot must be written and not blank.
//! Needs `xvfb` and `mesa-vulkan-drivers` (`.ci/run` installs them), and the features
//! `debug-draw` and `mesh-ground`, which the demos need: they are the test's required
//! features, so `cargo test --workspace --all-features` runs it and a plain `cargo test`
//! skips it.

// Both demos bring the camera and the kinematics' schedule of Scene1 (`camera.rs`,
// `after_gizmo.rs`) as modules of their own: here, in one crate, each has its copy.
#![allow(clippy::duplicate_mod)]

#[path = "../examples/humanoid/main.rs"]
#[allow(dead_code)]
mod humanoid;
#[path = "../examples/scene1/main.rs"]
#[allow(dead_code)]
mod scene1;

use std::path::PathBuf;
use std::process::{Command, ExitCode};

use bevy::app::AppExit;

/// Set in the child processes: which scripted session to run.
const MODE: &str = "SCENE1_SMOKE_MODE";
const MODES: [&str; 4] = ["coursework", "both-hands", "terrain", "humanoid"];

fn main() -> ExitCode {
    // Test harness flags (`--nocapture`, filters) are accepted and ignored.
    if let Ok(mode) = std::env::var(MODE) {
        return run(&mode);
    }
    // One process per session: a window's event loop can be created once per process.
    let has_display =
        std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    let exe = std::env::current_exe().expect("the test binary's path");
    let mut failed = 0;
    for mode in MODES {
        let mut command = if has_display {
            Command::new(&exe)
        } else {
            let mut command = Command::new("xvfb-run");
            command
                .args(["-a", "-s", "-screen 0 1280x720x24"])
                .arg(&exe);
            command
        };
        match command.env(MODE, mode).status() {
            Ok(status) if status.success() => {}
            Ok(status) => {
                eprintln!("demo smoke test {mode} failed: {status}");
                failed += 1;
            }
            Err(error) => {
                eprintln!(
                    "demo smoke test {mode}: could not start ({error}); without a display, install xvfb and mesa-vulkan-drivers"
                );
                failed += 1;
            }
        }
    }
    println!("demo: {} passed, {failed} failed", MODES.len() - failed);
    if failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

/// Runs one scripted session in this process and checks its screenshot.
fn run(mode: &str) -> ExitCode {
    let screenshot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("demo-{mode}.png"));
    let _ = std::fs::remove_file(&screenshot);
    let exit = if mode == "humanoid" {
        humanoid::build_app(humanoid::DemoOptions {
            smoke_test: Some(screenshot.clone()),
        })
        .run()
    } else {
        scene1::build_app(scene1::DemoOptions {
            smoke_test: Some(screenshot.clone()),
            both_hands: mode == "both-hands",
            look: mode == "both-hands",
            terrain: mode == "terrain",
            ..Default::default()
        })
        .run()
    };
    let mut failures = Vec::new();
    if exit != AppExit::Success {
        failures.push(format!("the scripted session failed: {exit:?}"));
    }
    match image::open(&screenshot) {
        Ok(image) => {
            let rgb = image.to_rgb8();
            let luma: Vec<f64> = rgb
                .pixels()
                .map(|p| {
                    0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2])
                })
                .collect();
            let mean = luma.iter().sum::<f64>() / luma.len() as f64;
            let spread =
                (luma.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / luma.len() as f64).sqrt();
            let mut colors: Vec<[u8; 3]> = rgb.pixels().step_by(7).map(|p| p.0).collect();
            colors.sort_unstable();
            colors.dedup();
            println!(
                "demo {mode}: screenshot {}x{}, mean {mean:.1}, spread {spread:.1}, {} colours",
                rgb.width(),
                rgb.height(),
                colors.len()
            );
            if spread < 10.0 || colors.len() < 200 {
                failures.push("the screenshot is blank".into());
            }
        }
        Err(error) => failures.push(format!(
            "no screenshot at {}: {error}",
            screenshot.display()
        )),
    }
    for failure in &failures {
        eprintln!("demo: {failure}");
    }
    if failures.is_empty() {
        println!("demo {mode}: passed");
        ExitCode::SUCCESS
    } else {
        println!("demo {mode}: failed");
        ExitCode::FAILURE
    }
}
