//! Runs the demo scene in a real window for a few hundred frames (under Xvfb with Mesa's
//! software Vulkan when there is no display): the sphere moves along a scripted path and
//! the right arm must end on it, typed FK angles must be reached, and the screenshot must
//! be written and not blank. Needs `xvfb` and `mesa-vulkan-drivers` (`.ci/run` installs
//! them).

#[path = "../examples/scene1/main.rs"]
#[allow(dead_code)]
mod scene1;

use std::path::PathBuf;
use std::process::{Command, ExitCode};

use bevy::app::AppExit;

fn main() -> ExitCode {
    // Test harness flags (`--nocapture`, filters) are accepted and ignored.
    let has_display =
        std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    if !has_display {
        let exe = std::env::current_exe().expect("the test binary's path");
        let status = Command::new("xvfb-run")
            .args(["-a", "-s", "-screen 0 1280x720x24"])
            .arg(exe)
            .status();
        return match status {
            Ok(status) if status.success() => ExitCode::SUCCESS,
            Ok(status) => {
                eprintln!("demo smoke test failed under xvfb-run: {status}");
                ExitCode::FAILURE
            }
            Err(error) => {
                eprintln!(
                    "demo smoke test: no display and no xvfb-run ({error}); install xvfb and mesa-vulkan-drivers"
                );
                ExitCode::FAILURE
            }
        };
    }

    let screenshot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("scene1-smoke.png");
    let _ = std::fs::remove_file(&screenshot);
    let exit = scene1::build_app(scene1::DemoOptions {
        smoke_test: Some(screenshot.clone()),
        ..Default::default()
    })
    .run();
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
                "demo: screenshot {}x{}, mean {mean:.1}, spread {spread:.1}, {} colours",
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
        println!("demo: 1 passed, 0 failed");
        ExitCode::SUCCESS
    } else {
        println!("demo: 0 passed, 1 failed");
        ExitCode::FAILURE
    }
}
