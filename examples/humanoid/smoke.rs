//! The scripted session of `--smoke-test PATH`, which `tests/demo.rs` runs: time steps
//! by 1/60 s a frame whatever the frame rate, the character walks from its start over
//! the steps and halfway down the slope (the lower foot must stand on each), stops, the sphere is put in
//! front of its right shoulder (the hand must reach it to 1 mm, the head must face it),
//! a screenshot is saved, the IK is switched off (the hand must go back to the
//! animation's pose), and the app exits with an error if a check failed.

use std::path::PathBuf;
use std::time::Duration;

use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured, save_to_disk};
use bevy::time::TimeUpdateStrategy;
use bevy::transform::TransformSystems;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{HumanoidBone, IkHumanoid, IkHumanoidState};

use super::after_gizmo::AfterGizmo;
use super::camera::OrbitCamera;
use super::{Ball, Character, SHOULDER, Switches, ground_height};

/// Runs the scripted session, saving the screenshot to `screenshot`.
pub struct SmokeTestPlugin {
    pub screenshot: PathBuf,
}

/// Frames (after the rig is built) of the walk, of the reach, then the screenshot's,
/// the IK switched off, and the last checks.
/// From the start at x = -1.5 over both steps to halfway down the slope (x = 1.5).
const WALK_FRAMES: u32 = 248;
const REACHED: u32 = WALK_FRAMES + 70;
const SCREENSHOT: u32 = REACHED + 10;
const IK_OFF: u32 = SCREENSHOT + 10;
const LAST: u32 = IK_OFF + 40;
/// How long the scene may take to load and its rig to be built, frames.
const LOAD_FRAMES: u32 = 1200;
/// The ankle's height above the sole.
const ANKLE: f32 = 0.08;

#[derive(Resource)]
struct Script {
    screenshot: PathBuf,
    /// Frames since the rig was built (`None` before).
    frame: Option<u32>,
    waited: u32,
    /// The lower foot's height above the terrain under it, less the ankle's, each frame
    /// of the walk over the steps, and over the slope.
    lower_foot: [Vec<f32>; 2],
    /// The hand's distance to the sphere in the frames of the walk its goal was fully on
    /// and the sphere within the arm's reach.
    reached: Vec<f32>,
    shot: bool,
    failures: Vec<String>,
}

impl Plugin for SmokeTestPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f64(
            1.0 / 60.0,
        )))
        .insert_resource(Script {
            screenshot: self.screenshot.clone(),
            frame: None,
            waited: 0,
            lower_foot: [Vec::new(), Vec::new()],
            reached: Vec::new(),
            shot: false,
            failures: Vec::new(),
        })
        // After the IK and the propagation that follows it: what is drawn this frame.
        .add_systems(
            AfterGizmo,
            (count_frame, script)
                .chain()
                .after(TransformSystems::Propagate),
        );
    }
}

/// The joints the checks read.
fn bone(state: &IkHumanoidState, bone: HumanoidBone) -> Option<Entity> {
    state.bones().and_then(|bones| bones.get(bone))
}

fn count_frame(mut script: ResMut<Script>, states: Query<&IkHumanoidState, With<Character>>) {
    let built = states.iter().any(|state| state.bones().is_some());
    match (script.frame, built) {
        (Some(frame), _) => script.frame = Some(frame + 1),
        (None, true) => script.frame = Some(0),
        (None, false) => script.waited += 1,
    }
}

#[allow(clippy::too_many_arguments)]
fn script(
    mut script: ResMut<Script>,
    mut switches: ResMut<Switches>,
    mut commands: Commands,
    characters: Query<(&IkHumanoid, &IkHumanoidState, &GlobalTransform), With<Character>>,
    statuses: Query<&IkStatus>,
    globals: Query<&GlobalTransform>,
    mut balls: Query<&mut Transform, With<Ball>>,
    mut cameras: Query<&mut OrbitCamera>,
    mut exit: MessageWriter<AppExit>,
) {
    let Some(frame) = script.frame else {
        if script.waited > LOAD_FRAMES {
            let why = characters
                .single()
                .ok()
                .and_then(|(_, state, _)| state.error().map(ToString::to_string))
                .unwrap_or_else(|| "the scene did not spawn".into());
            error!("smoke test: the humanoid's rig was not built: {why}");
            exit.write(AppExit::error());
        }
        return;
    };
    let Ok((humanoid, state, root)) = characters.single() else {
        return;
    };
    let at = |bone_name: HumanoidBone| {
        bone(state, bone_name)
            .and_then(|joint| globals.get(joint).ok())
            .map(GlobalTransform::translation)
    };
    let (Some(left), Some(right), Some(hand)) = (
        at(HumanoidBone::LeftFoot),
        at(HumanoidBone::RightFoot),
        at(HumanoidBone::RightHand),
    ) else {
        script.failures.push("a bone has no transform".into());
        return;
    };
    if !(left.is_finite() && right.is_finite() && hand.is_finite()) {
        script
            .failures
            .push(format!("frame {frame}: a NaN in the pose"));
    }
    let over_ground = |foot: Vec3| foot.y - ground_height(foot.x, foot.z) - ANKLE;
    let ball = balls
        .single()
        .map(|ball| ball.translation)
        .unwrap_or(Vec3::ZERO);
    let hand_weight = humanoid.right_hand.map_or(0.0, |goal| goal.weight);
    if frame < WALK_FRAMES {
        // On the terrain, the lower foot stands on it: on the steps (x from 0.2 to 1),
        // then on the slope.
        let x = root.translation().x;
        if x > 0.25 {
            let lower = over_ground(left).min(over_ground(right));
            script.lower_foot[usize::from(x > 1.05)].push(lower);
        }
        // The goal fully on and the sphere within the arm's length (0.54 m) of the
        // shoulder: the hand on it.
        if hand_weight >= 1.0 && root.transform_point(SHOULDER).distance(ball) < 0.5 {
            script.reached.push(hand.distance(ball));
        }
    }
    if frame == WALK_FRAMES {
        switches.walk = false;
        // Framed on where it stopped, on the slope, from its front and right.
        for mut camera in &mut cameras {
            *camera = OrbitCamera {
                focus: root.translation() + Vec3::Y * 0.85,
                radius: 3.3,
                yaw: 1.1,
                pitch: 0.2,
            };
        }
    }
    if frame == WALK_FRAMES + 20 {
        // In front of the right shoulder and out to the side (where the arm shows), a
        // little down: within the arm's reach.
        let forward = root.rotation() * Vec3::Z;
        let right_side = root.rotation() * Vec3::NEG_X;
        if let Ok(mut ball) = balls.single_mut() {
            ball.translation =
                root.transform_point(SHOULDER) + forward * 0.25 + right_side * 0.3 - Vec3::Y * 0.05;
        }
    }
    if frame == REACHED {
        let status = state.upper_body().and_then(|tree| statuses.get(tree).ok());
        info!(
            "smoke test: the hand {:.5} m from the sphere (weight {hand_weight:.2}), the upper body {:?}",
            hand.distance(ball),
            status.map(|s| s.state)
        );
        if hand.distance(ball) > 1e-3 {
            script.failures.push(format!(
                "the standing character's hand is {:.4} m from the sphere",
                hand.distance(ball)
            ));
        }
        // The tree holds the hand's goal and the head's look-at: both met.
        if status.map(|s| s.state) != Some(IkState::Converged) {
            script.failures.push(format!(
                "the upper body (the hand and the look-at) did not converge: {status:?}"
            ));
        }
    }
    if frame == SCREENSHOT {
        info!("smoke test: taking the screenshot");
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(script.screenshot.clone()))
            .observe(|_: On<ScreenshotCaptured>, mut script: ResMut<Script>| {
                script.shot = true;
            });
    }
    if frame == IK_OFF {
        switches.ik = false;
    }
    if frame >= LAST && (script.shot || frame > LAST + 300) {
        if hand.distance(ball) < 0.05 {
            script.failures.push(format!(
                "with the IK off the hand stays {:.3} m from the sphere",
                hand.distance(ball)
            ));
        }
        finish(&mut script, &mut exit);
    }
}

/// The walk's and the reach's numbers, the checks' outcome, and the exit.
fn finish(script: &mut Script, exit: &mut MessageWriter<AppExit>) {
    // Measured: on the steps a median of 0.1 mm and a 95th percentile of 2.0 mm (at most
    // 2.8 mm; 1.9 and 2.6 before the feet stood by their middle), on the slope 1.0 and
    // 3.8 mm; the animation alone is off by the step's height, 60 mm. (Before a foot was kept out of the ground under it, a swing foot
    // landing on the higher step sank into it: 13 mm at the 95th percentile.)
    for (part, frames) in ["the steps", "the slope"].iter().zip(&script.lower_foot) {
        let mut lower: Vec<f32> = frames.iter().map(|d| d.abs()).collect();
        lower.sort_by(f32::total_cmp);
        let quantile = |q: f32| {
            lower
                .get(((lower.len() as f32 * q) as usize).min(lower.len().saturating_sub(1)))
                .copied()
                .unwrap_or(f32::NAN)
        };
        info!(
            "smoke test: the lower foot over {part} in {} frames: median {:.4} m, p95 {:.4} m, max {:.4} m",
            lower.len(),
            quantile(0.5),
            quantile(0.95),
            quantile(1.0)
        );
        if lower.len() < 20 {
            script
                .failures
                .push(format!("only {} frames on {part}", lower.len()));
        } else if quantile(0.5) > 0.002 || quantile(0.95) > 0.006 {
            script.failures.push(format!(
                "the lower foot does not stand on {part}: median {:.4} m, p95 {:.4} m",
                quantile(0.5),
                quantile(0.95)
            ));
        }
    }
    let reached = script.reached.iter().copied().fold(0.0f32, f32::max);
    info!(
        "smoke test: the walking hand fully on and in reach in {} frames, at most {reached:.5} m from the sphere",
        script.reached.len()
    );
    if script.reached.len() < 25 || reached > 1e-3 {
        script.failures.push(format!(
            "the walking hand reached the sphere in {} frames, at most {reached:.4} m from it",
            script.reached.len()
        ));
    }
    if !script.shot {
        script.failures.push("no screenshot".into());
    }
    if script.failures.is_empty() {
        info!("smoke test: passed");
        exit.write(AppExit::Success);
    } else {
        for failure in &script.failures {
            error!("smoke test: {failure}");
        }
        exit.write(AppExit::error());
    }
}
