//! The scripted session of `--smoke-test PATH`, which `tests/demo.rs` runs.
//!
//! The white sphere moves along a path (the blue one too with both hands), FK angles are
//! typed and Rotate is pressed, the mouse wheel is turned beside and over the Kinematics
//! window, and the sphere is dragged with the transform gizmo; then a screenshot is saved
//! to PATH, the outcome is checked, and the app exits with an error if a check failed.

mod drag;
mod mouse;
mod wheel;

use std::path::PathBuf;

use bevy::ecs::system::SystemParam;
use bevy::gizmos::config::GizmoConfigStore;
use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured, save_to_disk};
use bevy_jacobian_ik::fk::rotation_from_angles;
use bevy_jacobian_ik::jacobian_ik::rigs::KYLE_LEFT_ARM;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{IkCache, IkGroundingState, KinematicsGizmos};
use transform_gizmo_bevy::GizmoTarget;

use super::hands::{self, BothHands, LeftTarget};
use super::mode::DemoMode;
use super::terrain::{self, Leg, WalkTo};
use super::ui::{self, UiState};
use super::{FkArm, IkArm, TARGET_START, Target};

/// Runs the scripted session, saving the screenshot to `screenshot`; `both_hands` and
/// `look` say which switches the session started with.
pub struct SmokeTestPlugin {
    pub screenshot: PathBuf,
    pub both_hands: bool,
    pub look: bool,
    pub terrain: bool,
}

impl Plugin for SmokeTestPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(Script {
            screenshot: self.screenshot.clone(),
            frame: 0,
            both_hands: self.both_hands,
            look: self.look,
            terrain: self.terrain,
            failures: Vec::new(),
        })
        .add_systems(
            Update,
            (
                count_frame,
                start_session,
                walk_onto_the_step,
                move_spheres,
                type_angles,
                wheel::turn_wheel,
                drag::drag_sphere,
                take_screenshot,
            )
                .chain(),
        );
    }
}

/// The scripted session's state.
#[derive(Resource)]
pub struct Script {
    screenshot: PathBuf,
    /// Frames since the session started.
    pub frame: u32,
    both_hands: bool,
    look: bool,
    terrain: bool,
    /// What the checks along the way found wrong, reported with the final checks.
    pub failures: Vec<String>,
}

/// FK angles typed in the script: shoulder, elbow, wrist (degrees).
const TYPED_ANGLES: [Vec3; 3] = [
    Vec3::new(0.0, -20.0, 55.0),
    Vec3::new(0.0, 0.0, 50.0),
    Vec3::new(15.0, 0.0, 20.0),
];
/// The frame the angles are typed and Rotate is pressed.
const ROTATE_FRAME: u32 = 120;
/// The spheres follow their paths up to this frame.
const MOVE_FRAMES: u32 = 240;
/// The wheel is turned from this frame on ([`wheel`]).
pub const WHEEL_FRAME: u32 = 250;
/// The sphere is dragged with the gizmo from this frame on ([`drag`]); until then it
/// stays where its path ended.
pub const DRAG_FRAME: u32 = 270;
const SCREENSHOT_FRAME: u32 = 320;
/// Where the robot walks to on the terrain (x, z): its right foot on the first step, its
/// left on the floor.
const TERRAIN_STAND: Vec2 = Vec2::new(-0.32, 0.0);

/// The blue sphere's scripted path: out to the robot's left and up, so that the ribs
/// lean.
fn left_script_path(frame: u32) -> Vec3 {
    let t = frame as f32 / 60.0;
    hands::LEFT_TARGET_START
        + Vec3::new(
            0.06 * (1.0 - (0.9 * t).cos()),
            0.16 * (0.7 * t).sin(),
            0.10 * (1.2 * t).sin(),
        )
}

/// The white sphere's scripted path, in front of the right hand.
fn script_path(frame: u32) -> Vec3 {
    let t = frame as f32 / 60.0;
    TARGET_START
        + Vec3::new(
            -0.06 * (1.0 - (1.3 * t).cos()),
            0.12 * (1.1 * t).sin(),
            0.07 * (0.8 * t).sin(),
        )
}

/// The right fingertip, and the solver that moves it: the both-hands tree while both
/// hands are on, else the right arm's chain.
#[derive(SystemParam)]
pub struct RightHand<'w, 's> {
    chains: Query<'w, 's, (&'static IkChain, &'static IkStatus, &'static IkCache), With<IkArm>>,
    trees: Query<'w, 's, (&'static IkTree, &'static IkStatus, &'static IkCache), With<BothHands>>,
    globals: Query<'w, 's, &'static GlobalTransform>,
    mode: Res<'w, DemoMode>,
}

/// The right hand's effector, and its solver's settings and outcome.
struct HandSolver<'a> {
    effector: &'a IkEffector,
    settings: &'a IkSettings,
    status: &'a IkStatus,
    cache: &'a IkCache,
}

impl RightHand<'_, '_> {
    fn solver(&self) -> Option<HandSolver<'_>> {
        let (effector, settings, status, cache) = if self.mode.both_hands {
            let (tree, status, cache) = self.trees.single().ok()?;
            (tree.effectors.first()?, &tree.settings, status, cache)
        } else {
            let (chain, status, cache) = self.chains.single().ok()?;
            (&chain.effector, &chain.settings, status, cache)
        };
        Some(HandSolver {
            effector,
            settings,
            status,
            cache,
        })
    }

    /// Where the fingertip is in this frame's propagated pose.
    pub fn fingertip(&self) -> Option<Vec3> {
        let effector = self.solver()?.effector;
        let global = self.globals.get(effector.end_effector).ok()?;
        Some(global.transform_point(effector.effector_offset))
    }

    /// How far from its target the solver found the fingertip after its last solve.
    pub fn solved_distance(&self) -> Option<f32> {
        let (distance, _) = self.solver()?.cache.effector_errors().next()?;
        Some(distance)
    }

    /// How close the fingertip must come to its target.
    pub fn tolerance(&self) -> f32 {
        self.solver()
            .map_or(f32::INFINITY, |solver| solver.settings.tolerance)
    }

    /// What the solver concluded in its last solve.
    fn state(&self) -> Option<IkState> {
        self.solver().map(|solver| solver.status.state)
    }
}

/// Counts the session's frames.
fn count_frame(mut script: ResMut<Script>) {
    script.frame += 1;
}

/// The right arm's chain and the both-hands tree, each with whether it is the tree.
type Solvers<'w, 's> = Query<'w, 's, (Entity, Has<BothHands>), Or<(With<IkArm>, With<BothHands>)>>;

/// A sphere's transform, to move it, and where it was drawn.
type Placement = (&'static mut Transform, &'static GlobalTransform);

/// What a user does first: select the sphere, open CAV -> Kinematics.
fn start_session(
    script: Res<Script>,
    mut commands: Commands,
    mut state: ResMut<UiState>,
    targets: Query<Entity, With<Target>>,
    mut fk: Query<&mut FkController, With<FkArm>>,
    solvers: Solvers,
    mut gizmos: ResMut<GizmoConfigStore>,
) {
    if script.frame != 1 {
        return;
    }
    if let Ok(target) = targets.single() {
        commands.entity(target).insert(GizmoTarget::default());
    }
    ui::open_kinematics(&mut state, &mut fk);
    // With both hands the inspector would hide the blue sphere, on the terrain the
    // robot; the tree's bones (and the head's line of sight) are drawn instead.
    state.inspector_open = !script.both_hands && !script.terrain;
    gizmos.config_mut::<KinematicsGizmos>().1.chain |= script.both_hands;
    // The solver moving the right hand.
    state.inspected = solvers
        .iter()
        .find(|(_, tree)| *tree == script.both_hands)
        .map(|(entity, _)| entity);
}

/// On the terrain, the robot walks onto the first step.
fn walk_onto_the_step(script: Res<Script>, mut walk_to: ResMut<WalkTo>) {
    if script.frame == 1 && script.terrain {
        walk_to.0 = Some(TERRAIN_STAND);
    }
}

/// The spheres follow their paths; once they stopped, they must still be where the paths
/// ended (nothing else moved them).
fn move_spheres(
    mut script: ResMut<Script>,
    mut targets: Query<Placement, With<Target>>,
    mut left_targets: Query<Placement, (With<LeftTarget>, Without<Target>)>,
) {
    let frame = script.frame;
    let (Ok(mut target), left) = (targets.single_mut(), left_targets.single_mut().ok()) else {
        return;
    };
    let mut left = left.filter(|_| script.both_hands);
    if frame <= MOVE_FRAMES {
        target.0.translation = script_path(frame);
        if let Some(left) = &mut left {
            left.0.translation = left_script_path(frame);
        }
    }
    if frame == DRAG_FRAME {
        if target.1.translation().distance(script_path(MOVE_FRAMES)) > 1e-5 {
            script
                .failures
                .push("the target did not follow the scripted path".into());
        }
        if left
            .is_some_and(|left| left.1.translation().distance(left_script_path(MOVE_FRAMES)) > 1e-5)
        {
            script
                .failures
                .push("the left target did not follow the scripted path".into());
        }
    }
}

/// Types the angles into the window's fields and presses Rotate (with both hands the
/// left arm is IK's: no angles are typed).
fn type_angles(script: Res<Script>, mut fk: Query<&mut FkController, With<FkArm>>) {
    if script.frame != ROTATE_FRAME || script.both_hands {
        return;
    }
    let Ok(mut controller) = fk.single_mut() else {
        return;
    };
    for (joint, angles) in controller.joints.iter_mut().zip(TYPED_ANGLES) {
        joint.angles = angles;
    }
    ui::press_rotate(&mut controller);
}

/// Takes the screenshot; [`check_and_exit`] runs once it is saved.
fn take_screenshot(script: Res<Script>, mut commands: Commands) {
    if script.frame != SCREENSHOT_FRAME {
        return;
    }
    info!("smoke test: taking the screenshot");
    commands
        .spawn(Screenshot::primary_window())
        .observe(save_to_disk(script.screenshot.clone()))
        .observe(check_and_exit);
}

/// What the final checks read: the solvers, the joints by name and the spheres.
#[derive(SystemParam)]
struct Outcome<'w, 's> {
    hand: RightHand<'w, 's>,
    trees: Query<'w, 's, (&'static IkTree, &'static IkStatus), With<BothHands>>,
    names: Query<'w, 's, (Entity, &'static Name)>,
    globals: Query<'w, 's, &'static GlobalTransform>,
    transforms: Query<'w, 's, &'static Transform>,
    targets: Query<'w, 's, &'static GlobalTransform, With<Target>>,
    left_targets: Query<'w, 's, &'static GlobalTransform, With<LeftTarget>>,
    legs: Query<'w, 's, &'static IkStatus, With<Leg>>,
    groundings: Query<'w, 's, &'static IkGroundingState>,
}

/// Checks the session's outcome once the screenshot is saved, then exits.
fn check_and_exit(
    _: On<ScreenshotCaptured>,
    mut script: ResMut<Script>,
    outcome: Outcome,
    mut exit: MessageWriter<AppExit>,
) {
    let mut failures = std::mem::take(&mut script.failures);
    let target = outcome.target();
    let tip = outcome.hand.fingertip();
    let state = outcome.hand.state();
    check_hand(
        &mut failures,
        "right",
        tip,
        target,
        outcome.hand.tolerance(),
        state,
    );
    if script.both_hands {
        outcome.check_left_hand(&mut failures);
        outcome.check_ribs(&mut failures);
    } else {
        outcome.check_typed_angles(&mut failures);
    }
    if script.look {
        outcome.check_look(&mut failures);
    }
    if script.terrain {
        outcome.check_feet(&mut failures);
    }
    if failures.is_empty() {
        exit.write(AppExit::Success);
    } else {
        for failure in &failures {
            error!("smoke test: {failure}");
        }
        exit.write(AppExit::error());
    }
}

/// A fingertip (`tip`) against its target, with the state of the solver that moves it.
fn check_hand(
    failures: &mut Vec<String>,
    hand: &str,
    tip: Option<Vec3>,
    target: Vec3,
    tolerance: f32,
    state: Option<IkState>,
) {
    let Some(tip) = tip else {
        failures.push(format!("no {hand} fingertip"));
        return;
    };
    let error = tip.distance(target);
    println!("smoke test: {hand} fingertip {error:.6} m from its target ({state:?})");
    if error > tolerance || state != Some(IkState::Converged) {
        failures.push(format!(
            "{hand} fingertip {error} m from its target, state {state:?}"
        ));
    }
}

impl Outcome<'_, '_> {
    fn joint(&self, name: &str) -> Option<Entity> {
        self.names
            .iter()
            .find(|(_, n)| n.as_str() == name)
            .map(|(entity, _)| entity)
    }

    /// Where the white sphere is.
    fn target(&self) -> Vec3 {
        self.targets
            .single()
            .map_or(Vec3::NAN, GlobalTransform::translation)
    }

    /// The left fingertip on the blue sphere, solved by the tree.
    fn check_left_hand(&self, failures: &mut Vec<String>) {
        let Ok((tree, status)) = self.trees.single() else {
            failures.push("no both-hands tree".into());
            return;
        };
        let left_target = self
            .left_targets
            .single()
            .map_or(Vec3::NAN, GlobalTransform::translation);
        let tip = tree.effectors.get(1).and_then(|effector| {
            let global = self.globals.get(effector.end_effector).ok()?;
            Some(global.transform_point(effector.effector_offset))
        });
        let tolerance = tree.settings.tolerance;
        check_hand(
            failures,
            "left",
            tip,
            left_target,
            tolerance,
            Some(status.state),
        );
    }

    /// The ribs are shared by both hands: they turn with them, within their limits (but
    /// for the two-bone method, whose limbs are the arms).
    fn check_ribs(&self, failures: &mut Vec<String>) {
        let Ok((tree, _)) = self.trees.single() else {
            return;
        };
        if matches!(tree.settings.method, IkMethod::TwoBone { .. }) {
            return;
        }
        let ribs = self.joint("Ribs").and_then(|e| self.transforms.get(e).ok());
        let rotation = ribs.map_or(Quat::IDENTITY, |t| t.rotation);
        let lean = rotation.angle_between(Quat::IDENTITY);
        let limits = hands::ribs_limits();
        let within = limits.contains(tree.settings.joint_model, rotation);
        println!(
            "smoke test: the ribs turned {:.2} degrees, within their limits: {within}",
            lean.to_degrees()
        );
        if lean < 0.01 || !within {
            failures.push(format!(
                "the ribs turned {lean} rad, within limits: {within}"
            ));
        }
    }

    /// The left arm's joints at the typed angles.
    fn check_typed_angles(&self, failures: &mut Vec<String>) {
        for (name, angles) in KYLE_LEFT_ARM.iter().zip(TYPED_ANGLES) {
            let rotation = self
                .joint(name)
                .and_then(|e| self.transforms.get(e).ok())
                .map(|t| t.rotation);
            let wanted = rotation_from_angles(angles);
            let ok = rotation.is_some_and(|r| {
                [Vec3::X, Vec3::Y, Vec3::Z]
                    .iter()
                    .all(|v| (r * *v).distance(wanted * *v) < 1e-4)
            });
            println!("smoke test: {name} at the typed angles {angles}: {ok}");
            if !ok {
                failures.push(format!("{name} is not at {angles}"));
            }
        }
    }

    /// Both soles on the ground under them (the right on the first step, the left on
    /// the floor), the legs converged, and the pelvis down by the step's height.
    fn check_feet(&self, failures: &mut Vec<String>) {
        for side in ["Right", "Left"] {
            let ankle = self
                .joint(&format!("{side}_Ankle_Joint_01"))
                .and_then(|e| self.globals.get(e).ok());
            let Some(ankle) = ankle else {
                failures.push(format!("no {side} ankle"));
                continue;
            };
            let sole = ankle.transform_point(Vec3::new(0.0, -terrain::ANKLE, 0.0));
            let ground = terrain::ground_height(sole.x, sole.z);
            println!(
                "smoke test: the {side} sole {:.4} m above the ground at {sole}",
                sole.y - ground
            );
            if (sole.y - ground).abs() > 0.005 {
                failures.push(format!(
                    "the {side} sole is {} m off the ground",
                    sole.y - ground
                ));
            }
        }
        for status in &self.legs {
            if status.state != IkState::Converged {
                failures.push(format!("a leg did not converge: {status:?}"));
            }
        }
        let drop = self
            .groundings
            .single()
            .map_or(0.0, IkGroundingState::pelvis_offset);
        println!("smoke test: the pelvis dropped {drop:.4} m");
        if (drop + terrain::STEP_HEIGHT).abs() > 0.005 {
            failures.push(format!("the pelvis dropped {drop} m"));
        }
    }

    /// The head's face (+Z) towards the white sphere.
    fn check_look(&self, failures: &mut Vec<String>) {
        let target = self.target();
        let head = self.joint("Head").and_then(|e| self.globals.get(e).ok());
        let aim = head.map_or(f32::INFINITY, |g| {
            let facing = Vec3::from(g.affine().matrix3 * Vec3A::Z);
            facing.angle_between(target - g.translation())
        });
        println!(
            "smoke test: the head looks {:.3} degrees off the sphere",
            aim.to_degrees()
        );
        if aim > 2e-3 {
            failures.push(format!("the head looks {aim} rad off the sphere"));
        }
    }
}
