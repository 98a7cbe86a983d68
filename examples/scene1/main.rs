//! Scene1 of the CAV coursework, recreated: a Kyle-like robot whose left arm is posed by
//! forward kinematics from the "Kinematics" window (menu CAV -> Kinematics) and whose
//! right arm reaches by inverse kinematics for the white sphere, which you drag with a
//! translation gizmo.
//!
//! ```text
//! cargo run --example scene1
//! cargo run --example scene1 -- --smoke-test docs/scene1.png
//! ```
//!
//! `--smoke-test PATH` runs a scripted session (the sphere moves along a path, FK angles
//! are typed and Rotate is pressed), checks the result, saves a screenshot to PATH and
//! exits; `tests/demo.rs` runs it in CI. `--both-hands` starts with the left hand
//! reaching for the blue sphere too (in the smoke test both spheres move), `--look` with
//! the head looking at the white sphere.
//!
//! The Kinematics window's "Both hands" switch gives the left hand its own target: both
//! arms are then solved together by one `IkTree`, sharing the ribs when they lean.

mod camera;
mod goals;
mod hands;
mod robot;
mod ui;

use std::path::PathBuf;

use bevy::prelude::*;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured, save_to_disk};
use bevy::window::WindowResolution;
use bevy_egui::{EguiPlugin, EguiPrimaryContextPass};
use bevy_inspector_egui::DefaultInspectorConfigPlugin;
use bevy_jacobian_ik::fk::rotation_from_angles;
use bevy_jacobian_ik::jacobian_ik::JointLimits;
use bevy_jacobian_ik::jacobian_ik::rigs::{KYLE_LEFT_ARM, KYLE_RIGHT_ARM, KYLE_RIGHT_EFFECTOR};
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{KinematicsDebugDraw, KinematicsDebugPlugin};
use transform_gizmo_bevy::{
    GizmoCamera, GizmoMode, GizmoOptions, GizmoTarget, TransformGizmoPlugin,
};

use camera::OrbitCamera;
use robot::BodyPart;
use ui::{ErrorHistory, UiState};

/// The chain entity of the right arm (it carries the `IkChain`).
#[derive(Component)]
pub struct IkArm;
/// The left arm's entity (it carries the `FkController`).
#[derive(Component)]
pub struct FkArm;
/// The white sphere.
#[derive(Component)]
pub struct Target;

/// Where the sphere starts: in front of the robot, within the right arm's reach.
pub const TARGET_START: Vec3 = Vec3::new(-0.42, 1.12, 0.28);

#[derive(Default)]
pub struct DemoOptions {
    /// Run the scripted session, save a screenshot here, check the result and exit.
    pub smoke_test: Option<PathBuf>,
    /// Start with this method instead of the default (`--method dls`, ...).
    pub method: Option<IkMethod>,
    /// Start with every debug drawing on (`--draw-all`).
    pub draw_all: bool,
    /// Start with joint limits, the orientation goal and the pole on (`--goals`).
    pub goals: bool,
    /// Start with the left hand reaching for its own target (`--both-hands`).
    pub both_hands: bool,
    /// Start with the head looking at the white sphere (`--look`).
    pub look: bool,
}

impl DemoOptions {
    pub fn from_args() -> Self {
        let args: Vec<String> = std::env::args().collect();
        let value = |flag: &str| {
            args.iter()
                .position(|a| a == flag)
                .and_then(|i| args.get(i + 1))
        };
        let method = value("--method").map(|name| match name.as_str() {
            "transpose" => IkMethod::COURSEWORK_TRANSPOSE,
            "adaptive-transpose" => IkMethod::AdaptiveTranspose,
            "pinv" => IkMethod::PseudoInverse { threshold: 0.01 },
            "dls" => IkMethod::COURSEWORK_DLS,
            "sdls" => IkMethod::SelectivelyDamped {
                gamma_max: core::f32::consts::FRAC_PI_4,
            },
            "lm" => IkMethod::default(),
            other => panic!(
                "unknown method {other}: transpose, adaptive-transpose, pinv, dls, sdls or lm"
            ),
        });
        Self {
            smoke_test: value("--smoke-test").map(PathBuf::from),
            method,
            draw_all: args.iter().any(|a| a == "--draw-all"),
            goals: args.iter().any(|a| a == "--goals"),
            both_hands: args.iter().any(|a| a == "--both-hands"),
            look: args.iter().any(|a| a == "--look"),
        }
    }
}

pub fn build_app(options: DemoOptions) -> App {
    let mut app = App::new();
    app.add_plugins(DefaultPlugins.set(WindowPlugin {
        primary_window: Some(Window {
            title: "bevy_jacobian_ik - CAV Scene1".into(),
            resolution: WindowResolution::new(1280, 720).with_scale_factor_override(1.0),
            ..default()
        }),
        ..default()
    }))
    .add_plugins((
        MeshPickingPlugin,
        EguiPlugin::default(),
        DefaultInspectorConfigPlugin,
        TransformGizmoPlugin,
        KinematicsPlugin::default(),
        KinematicsDebugPlugin,
    ))
    .insert_resource(GizmoOptions {
        gizmo_modes: GizmoMode::all_translate(),
        ..default()
    })
    .insert_resource(ClearColor(Color::srgb(0.09, 0.10, 0.13)))
    .insert_resource(GlobalAmbientLight {
        color: Color::srgb(0.85, 0.9, 1.0),
        brightness: 350.0,
        ..default()
    })
    .insert_resource(KinematicsDebugDraw {
        chain: options.draw_all,
        axes: options.draw_all,
        error: true,
        axis_length: 0.12,
    })
    .insert_resource(StartMethod(options.method))
    .insert_resource(StartGoals {
        goals: options.goals,
        both_hands: options.both_hands,
    })
    .init_resource::<UiState>()
    .insert_resource(hands::LookAtSphere(options.look))
    .init_resource::<ErrorHistory>()
    .add_systems(Startup, (setup, start_goals).chain())
    .add_systems(
        Update,
        (
            camera::orbit_camera,
            draw_floor_grid,
            goals::draw_goals,
            hands::sync_tree_settings,
        ),
    )
    .add_systems(
        EguiPrimaryContextPass,
        (ui::menu_bar, ui::kinematics_window, ui::inspector_window).chain(),
    )
    .add_systems(Last, ui::record_error)
    .add_observer(select_on_click);
    if let Some(path) = options.smoke_test {
        app.insert_resource(Script {
            screenshot: path,
            frame: 0,
            both_hands: options.both_hands,
            look: options.look,
        })
        .add_systems(Update, run_script);
    }
    app
}

#[allow(dead_code)]
fn main() {
    build_app(DemoOptions::from_args()).run();
}

/// The method the chain starts with, from the command line.
#[derive(Resource)]
struct StartMethod(Option<IkMethod>);

#[derive(Resource)]
struct StartGoals {
    goals: bool,
    both_hands: bool,
}

fn start_goals(
    start: Res<StartGoals>,
    mut switches: goals::GoalSwitches,
    mut hands: hands::HandSwitches,
    mut chains: Query<&mut IkChain, With<IkArm>>,
) {
    let Ok(mut chain) = chains.single_mut() else {
        return;
    };
    if start.goals {
        switches.set_limits(true);
        switches.set_orientation(&mut chain, true);
        if !start.both_hands {
            switches.set_pole(&mut chain, true);
        }
    }
    if start.both_hands {
        hands.set_active(&mut chain, true);
    }
}

fn setup(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    start: Res<StartMethod>,
) {
    let orbit = OrbitCamera {
        focus: Vec3::new(-0.12, 1.05, 0.0),
        radius: 2.4,
        yaw: -0.35,
        pitch: 0.12,
    };
    commands.spawn((
        Name::new("Camera"),
        Camera3d::default(),
        orbit.transform(),
        orbit,
        GizmoCamera,
    ));
    commands.spawn((
        Name::new("Sun"),
        DirectionalLight {
            illuminance: 9_000.0,
            shadows_enabled: true,
            ..default()
        },
        Transform::from_xyz(2.0, 5.0, 4.0).looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
    ));
    commands.spawn((
        Name::new("Floor"),
        Mesh3d(meshes.add(Plane3d::default().mesh().size(12.0, 12.0))),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.22, 0.23, 0.26),
            perceptual_roughness: 0.9,
            ..default()
        })),
        Pickable::IGNORE,
    ));

    let skeleton = robot::spawn_robot(&mut commands, &mut meshes, &mut materials);

    let target = commands
        .spawn((
            Name::new("Target"),
            Target,
            Mesh3d(meshes.add(Sphere::new(0.05).mesh().uv(32, 18))),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::WHITE,
                emissive: LinearRgba::rgb(0.25, 0.25, 0.25),
                ..default()
            })),
            Transform::from_translation(TARGET_START),
        ))
        .id();

    // The IK chain lives on the right upper arm, the FK controller on the left one, so
    // the inspector finds them on the arms.
    let pole = commands
        .spawn((
            Name::new("Pole"),
            goals::Pole,
            Mesh3d(meshes.add(Sphere::new(0.03).mesh().uv(24, 12))),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::srgb(1.0, 0.55, 0.1),
                emissive: LinearRgba::rgb(0.3, 0.15, 0.0),
                ..default()
            })),
            Transform::from_translation(goals::POLE_START),
            Visibility::Hidden,
        ))
        .id();
    commands.insert_resource(goals::GoalEntities {
        arm: KYLE_RIGHT_ARM.map(|name| skeleton.joint(name).expect("right arm")),
        left_arm: KYLE_LEFT_ARM.map(|name| skeleton.joint(name).expect("left arm")),
        pole,
    });

    let left_target = commands
        .spawn((
            Name::new("Left target"),
            hands::LeftTarget,
            Mesh3d(meshes.add(Sphere::new(0.05).mesh().uv(32, 18))),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::srgb(0.45, 0.7, 1.0),
                emissive: LinearRgba::rgb(0.08, 0.14, 0.25),
                ..default()
            })),
            Transform::from_translation(hands::LEFT_TARGET_START),
            Visibility::Hidden,
        ))
        .id();
    // The both-hands tree lives on the ribs, the joint the two hands can share; the
    // ribs lean at most 20 degrees and twist as much either way.
    let ribs = skeleton.joint("Ribs").expect("the ribs");
    commands.entity(ribs).insert((
        hands::BothHands,
        hands::both_hands_tree(&skeleton, target, left_target),
        hands::ribs_limits(),
    ));

    let right_arm = skeleton.joint(KYLE_RIGHT_ARM[0]).expect("right arm");
    let mut chain = skeleton.right_arm_chain(target);
    if let Some(method) = start.0 {
        chain.settings.method = method;
    }
    commands.entity(right_arm).insert((IkArm, chain));
    // The head's look-at lives on the neck; the neck and the head are ball joints (in the
    // both-hands tree too) with human-like limits.
    let neck = skeleton.joint("Neck").expect("the neck");
    let head = skeleton.joint("Head").expect("the head");
    commands
        .entity(neck)
        .insert((hands::HeadLook, hands::head_look_chain(&skeleton, target)));
    for joint in [neck, head] {
        commands
            .entity(joint)
            .insert((IkJoint(IkJointModel::Ball), hands::neck_limits()));
    }
    let left_arm = skeleton.joint(KYLE_LEFT_ARM[0]).expect("left arm");
    commands
        .entity(left_arm)
        .insert((FkArm, skeleton.left_arm_controller()));
}

fn draw_floor_grid(mut gizmos: Gizmos) {
    gizmos.grid(
        Isometry3d::new(
            Vec3::new(0.0, 0.001, 0.0),
            Quat::from_rotation_x(core::f32::consts::FRAC_PI_2),
        ),
        UVec2::splat(24),
        Vec2::splat(0.5),
        Color::srgba(0.6, 0.65, 0.75, 0.15),
    );
}

/// Left click: the sphere gets the translation gizmo; a robot part is shown in the
/// inspector; empty space deselects.
/// The spheres the gizmo drags: the targets and the pole.
type Draggable = Or<(With<Target>, With<hands::LeftTarget>, With<goals::Pole>)>;

fn select_on_click(
    mut click: On<Pointer<Click>>,
    targets: Query<(), Draggable>,
    parts: Query<&BodyPart>,
    windows: Query<(), With<Window>>,
    selected: Query<Entity, With<GizmoTarget>>,
    mut state: ResMut<UiState>,
    mut commands: Commands,
) {
    if click.button != PointerButton::Primary {
        return;
    }
    click.propagate(false);
    let entity = click.entity;
    if targets.contains(entity) {
        // One dragged sphere at a time: a target or the pole.
        for other in &selected {
            if other != entity {
                commands.entity(other).remove::<GizmoTarget>();
            }
        }
        commands.entity(entity).insert(GizmoTarget::default());
        state.inspected = Some(entity);
    } else if let Ok(part) = parts.get(entity) {
        state.inspected = Some(part.joint);
        state.inspector_open = true;
    } else if windows.contains(entity) {
        for entity in &selected {
            commands.entity(entity).remove::<GizmoTarget>();
        }
    }
}

/// The scripted session of `--smoke-test`.
#[derive(Resource)]
struct Script {
    screenshot: PathBuf,
    frame: u32,
    both_hands: bool,
    look: bool,
}

/// FK angles typed in the script: shoulder, elbow, wrist (degrees).
const TYPED_ANGLES: [Vec3; 3] = [
    Vec3::new(0.0, -20.0, 55.0),
    Vec3::new(0.0, 0.0, 50.0),
    Vec3::new(15.0, 0.0, 20.0),
];
const MOVE_FRAMES: u32 = 240;
const SCREENSHOT_FRAME: u32 = 320;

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

fn script_path(frame: u32) -> Vec3 {
    let t = frame as f32 / 60.0;
    TARGET_START
        + Vec3::new(
            -0.06 * (1.0 - (1.3 * t).cos()),
            0.12 * (1.1 * t).sin(),
            0.07 * (0.8 * t).sin(),
        )
}

#[allow(clippy::too_many_arguments)]
fn run_script(
    mut script: ResMut<Script>,
    mut commands: Commands,
    mut state: ResMut<UiState>,
    mut targets: Query<(Entity, &mut Transform), With<Target>>,
    mut left_targets: Query<&mut Transform, (With<hands::LeftTarget>, Without<Target>)>,
    mut fk: Query<&mut FkController, With<FkArm>>,
    ik: Query<Entity, With<IkArm>>,
    tree: Query<Entity, With<hands::BothHands>>,
    mut debug: ResMut<KinematicsDebugDraw>,
) {
    script.frame += 1;
    let frame = script.frame;
    let Ok((target, mut transform)) = targets.single_mut() else {
        return;
    };
    if frame == 1 {
        // What a user does first: select the sphere, open CAV -> Kinematics.
        commands.entity(target).insert(GizmoTarget::default());
        ui::open_kinematics(&mut state, &mut fk);
        // With both hands the inspector would hide the blue sphere; the tree's bones
        // (and the head's line of sight) are drawn instead.
        state.inspector_open = !script.both_hands;
        debug.chain |= script.both_hands;
        state.inspected = if script.both_hands {
            tree.single().ok()
        } else {
            ik.single().ok()
        };
    }
    if frame <= MOVE_FRAMES {
        transform.translation = script_path(frame);
        if script.both_hands
            && let Ok(mut left) = left_targets.single_mut()
        {
            left.translation = left_script_path(frame);
        }
    }
    // With both hands the left arm is IK's: no FK angles are typed.
    if frame == 120 && !script.both_hands {
        // Type the angles into the window's fields and press Rotate.
        let mut controller = fk.single_mut().expect("the FK arm");
        for (joint, angles) in controller.joints.iter_mut().zip(TYPED_ANGLES) {
            joint.angles = angles;
        }
        ui::press_rotate(&mut controller);
    }
    if frame == SCREENSHOT_FRAME {
        info!("smoke test: taking the screenshot");
        commands
            .spawn(Screenshot::primary_window())
            .observe(save_to_disk(script.screenshot.clone()))
            .observe(check_and_exit);
    }
}

/// Checks the scripted session's outcome once the screenshot is saved, then exits.
#[allow(clippy::too_many_arguments)]
fn check_and_exit(
    _: On<ScreenshotCaptured>,
    script: Res<Script>,
    chains: Query<(&IkChain, &IkStatus), With<IkArm>>,
    trees: Query<(&IkTree, &IkStatus), With<hands::BothHands>>,
    names: Query<(Entity, &Name)>,
    globals: Query<&GlobalTransform>,
    transforms: Query<&Transform>,
    targets: Query<&GlobalTransform, With<Target>>,
    left_targets: Query<&GlobalTransform, With<hands::LeftTarget>>,
    mut exit: MessageWriter<AppExit>,
) {
    let mut failures = Vec::new();
    let joint = |name: &str| {
        names
            .iter()
            .find(|(_, n)| n.as_str() == name)
            .map(|(e, _)| e)
    };
    let target = targets.single().expect("the target").translation();
    if target.distance(script_path(MOVE_FRAMES)) > 1e-5 {
        failures.push("the target did not follow the scripted path".into());
    }
    // Each hand's fingertip against its target, with the solver that moves it.
    let mut check_hand = |hand: &str, tip: Option<Vec3>, target: Vec3, tolerance, state| {
        let Some(tip) = tip else {
            failures.push(format!("no {hand} fingertip"));
            return;
        };
        let error = tip.distance(target);
        println!("smoke test: {hand} fingertip {error:.6} m from its target ({state:?})");
        if error > tolerance || state != IkState::Converged {
            failures.push(format!(
                "{hand} fingertip {error} m from its target, state {state:?}"
            ));
        }
    };
    if script.both_hands {
        let (tree, status) = trees.single().expect("the both-hands tree");
        let left_target = left_targets
            .single()
            .expect("the left target")
            .translation();
        for (effector, (hand, target)) in tree
            .effectors
            .iter()
            .zip([("right", target), ("left", left_target)])
        {
            let tip = globals
                .get(effector.end_effector)
                .ok()
                .map(|g| g.transform_point(effector.effector_offset));
            check_hand(hand, tip, target, tree.settings.tolerance, status.state);
        }
        if left_target.distance(left_script_path(MOVE_FRAMES)) > 1e-5 {
            failures.push("the left target did not follow the scripted path".into());
        }
        // The ribs are shared by both hands: they turn with them, within their limits.
        let ribs = joint("Ribs").and_then(|e| transforms.get(e).ok());
        let rotation = ribs.map_or(Quat::IDENTITY, |t| t.rotation);
        let lean = rotation.angle_between(Quat::IDENTITY);
        let limits = JointLimits::from(hands::ribs_limits());
        let within = limits.contains(tree.settings.joint_model.into(), rotation);
        println!(
            "smoke test: the ribs turned {:.2} degrees, within their limits: {within}",
            lean.to_degrees()
        );
        if lean < 0.01 || !within {
            failures.push(format!(
                "the ribs turned {lean} rad, within limits: {within}"
            ));
        }
    } else {
        let (chain, status) = chains.single().expect("the IK arm");
        let tip = joint(KYLE_RIGHT_EFFECTOR)
            .and_then(|e| globals.get(e).ok())
            .map(|g| g.transform_point(chain.effector.effector_offset));
        check_hand("right", tip, target, chain.settings.tolerance, status.state);
        for (name, angles) in KYLE_LEFT_ARM.iter().zip(TYPED_ANGLES) {
            let rotation = joint(name)
                .and_then(|e| transforms.get(e).ok())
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
    if script.look {
        // The head's face (+Z) towards the white sphere.
        let head = joint("Head").and_then(|e| globals.get(e).ok());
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
    if failures.is_empty() {
        exit.write(AppExit::Success);
    } else {
        for failure in &failures {
            error!("smoke test: {failure}");
        }
        exit.write(AppExit::error());
    }
}
