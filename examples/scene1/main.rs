//! Scene1 of the CAV coursework, recreated: a robot posed by FK and reaching by IK.
//!
//! The Kyle-like robot's left arm is posed by forward kinematics from the "Kinematics"
//! window (menu CAV -> Kinematics); its right arm reaches by inverse kinematics for the
//! white sphere, which you drag with a translation gizmo (the kinematics run after the
//! gizmo, so the hand is on the sphere in the frame it moves).
//!
//! ```text
//! cargo run --example scene1 --features debug-draw,mesh-ground
//! cargo run --example scene1 --features debug-draw,mesh-ground -- --method dls --draw-all
//! cargo run --example scene1 --features debug-draw,mesh-ground -- --smoke-test docs/scene1.png
//! ```
//!
//! Flags: `--method NAME` starts with another method (`transpose`, `adaptive-transpose`,
//! `pinv`, `dls`, `sdls`, `lm`, the default, or `two-bone`); `--draw-all` with every
//! debug drawing on; `--goals` with joint limits, the orientation goal (not with
//! `two-bone`) and the elbow pole on; `--both-hands` with the left hand reaching for the
//! blue sphere too; `--look` with the head looking at the white sphere; `--terrain` with
//! the steps and the slope shown, the feet planted on them and the arrow keys walking the
//! robot. `--smoke-test PATH` runs a scripted session (the sphere moves along a path,
//! with `--both-hands` the blue one too; FK angles are typed and Rotate is pressed; the
//! wheel is turned beside and over the Kinematics window; the sphere is dragged with the
//! gizmo), checks the result, saves a screenshot to PATH and exits; `tests/demo.rs` runs
//! it in CI.
//!
//! The Kinematics window's "Both hands" switch gives the left hand its own target: both
//! arms are then solved together by one `IkTree`, sharing the ribs when they lean. Its
//! "Terrain" switch shows two steps and a slope on the robot's right: the arrow keys walk
//! the robot over them, and an `IkGrounding` keeps both feet on the ground. The
//! window's switches are the `DemoMode` resource, which the inspector shows too.

mod after_gizmo;
mod camera;
mod goals;
mod hands;
mod mode;
mod robot;
mod smoke;
mod terrain;
mod ui;
#[cfg(target_arch = "wasm32")]
mod web;

use std::path::PathBuf;

use bevy::gizmos::config::GizmoConfigStore;
use bevy::prelude::*;
use bevy::window::WindowResolution;
use bevy_egui::EguiPlugin;
use bevy_inspector_egui::DefaultInspectorConfigPlugin;
use bevy_jacobian_ik::jacobian_ik::rigs::{KYLE_LEFT_ARM, KYLE_RIGHT_ARM};
use bevy_jacobian_ik::kyle::KyleSkeleton;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{KinematicsDebugPlugin, KinematicsGizmos};
use transform_gizmo_bevy::{
    GizmoCamera, GizmoMode, GizmoOptions, GizmoTarget, TransformGizmoPlugin,
};

use camera::OrbitCamera;
use mode::DemoMode;
use robot::BodyPart;
use ui::UiState;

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

/// What the command line asks for.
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
    /// Start with the terrain on (`--terrain`).
    pub terrain: bool,
}

impl DemoOptions {
    /// The options of this process's command line.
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
            "two-bone" => IkMethod::TwoBone {
                soft: 0.0,
                stretch: 0.0,
            },
            other => panic!(
                "unknown method {other}: transpose, adaptive-transpose, pinv, dls, sdls, lm or two-bone"
            ),
        });
        Self {
            smoke_test: value("--smoke-test").map(PathBuf::from),
            method,
            draw_all: args.iter().any(|a| a == "--draw-all"),
            goals: args.iter().any(|a| a == "--goals"),
            both_hands: args.iter().any(|a| a == "--both-hands"),
            look: args.iter().any(|a| a == "--look"),
            terrain: args.iter().any(|a| a == "--terrain"),
        }
    }

    /// The switches the demo starts with.
    pub fn mode(&self) -> DemoMode {
        DemoMode {
            limits: self.goals,
            // The two-bone method takes no orientation goal (the window greys it out).
            orientation: self.goals && !matches!(self.method, Some(IkMethod::TwoBone { .. })),
            pole: self.goals,
            both_hands: self.both_hands,
            look: self.look,
            terrain: self.terrain,
            ..default()
        }
    }
}

pub fn build_app(options: DemoOptions) -> App {
    let mut app = App::new();
    app.add_plugins(DefaultPlugins.set(WindowPlugin {
        primary_window: Some(Window {
            title: "bevy_jacobian_ik - CAV Scene1".into(),
            resolution: WindowResolution::new(1280, 720).with_scale_factor_override(1.0),
            // In a browser: the page's canvas, as large as the page.
            #[cfg(target_arch = "wasm32")]
            canvas: Some("#scene1".into()),
            #[cfg(target_arch = "wasm32")]
            fit_canvas_to_parent: true,
            ..default()
        }),
        ..default()
    }))
    .add_plugins((
        MeshPickingPlugin,
        EguiPlugin::default(),
        DefaultInspectorConfigPlugin,
        TransformGizmoPlugin,
        after_gizmo::KinematicsAfterGizmoPlugin,
        KinematicsDebugPlugin,
        camera::OrbitCameraPlugin,
        terrain::TerrainPlugin,
        ui::UiPlugin,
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
    .insert_resource(StartMethod(options.method))
    .insert_resource(options.mode())
    .register_type::<DemoMode>()
    .add_systems(Startup, (setup_stage, setup_robot))
    .add_systems(
        Update,
        (
            draw_floor_grid,
            goals::draw_goals,
            (mode::apply_mode, hands::sync_tree_settings).chain(),
        ),
    )
    .add_observer(select_on_click);
    #[cfg(target_arch = "wasm32")]
    app.add_plugins(web::PageTitlePlugin);
    let (_, draw) = app
        .world_mut()
        .resource_mut::<GizmoConfigStore>()
        .into_inner()
        .config_mut::<KinematicsGizmos>();
    *draw = KinematicsGizmos {
        chain: options.draw_all,
        axes: options.draw_all,
        error: true,
        axis_length: 0.12,
    };
    if let Some(screenshot) = options.smoke_test {
        app.add_plugins(smoke::SmokeTestPlugin {
            screenshot,
            both_hands: options.both_hands,
            look: options.look,
            terrain: options.terrain,
        });
    }
    app
}

#[allow(dead_code)]
fn main() {
    build_app(DemoOptions::from_args()).run();
}

/// Where the camera starts: the robot's upper body, the sphere and the arms.
pub const START_CAMERA: OrbitCamera = OrbitCamera {
    focus: Vec3::new(-0.12, 1.05, 0.0),
    radius: 2.4,
    yaw: -0.35,
    pitch: 0.12,
};

/// The method the chain starts with, from the command line.
#[derive(Resource)]
struct StartMethod(Option<IkMethod>);

/// The camera, the sun and the floor.
fn setup_stage(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    let orbit = START_CAMERA;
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
}

/// The robot, the spheres it reaches for (the blue one and the poles hidden, as every
/// switch of `DemoMode` starts off) and its solvers.
fn setup_robot(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    start: Res<StartMethod>,
) {
    let (robot, skeleton) = robot::spawn_robot(&mut commands, &mut meshes, &mut materials);
    terrain::spawn_terrain(&mut commands, &mut meshes, &mut materials, &skeleton, robot);
    let mut sphere = |radius: f32, color: Color, emissive: LinearRgba| {
        (
            Mesh3d(meshes.add(Sphere::new(radius).mesh().uv(32, 18))),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: color,
                emissive,
                ..default()
            })),
        )
    };
    let target = commands
        .spawn((
            Name::new("Target"),
            Target,
            sphere(0.05, Color::WHITE, LinearRgba::rgb(0.25, 0.25, 0.25)),
            Transform::from_translation(TARGET_START),
        ))
        .id();
    let mut pole = |name: &'static str, left: bool, start: Vec3| {
        commands
            .spawn((
                Name::new(name),
                goals::Pole { left },
                sphere(
                    0.03,
                    Color::srgb(1.0, 0.55, 0.1),
                    LinearRgba::rgb(0.3, 0.15, 0.0),
                ),
                Transform::from_translation(start),
                Visibility::Hidden,
            ))
            .id()
    };
    let (pole, left_pole) = (
        pole("Pole", false, goals::POLE_START),
        pole("Left pole", true, goals::LEFT_POLE_START),
    );
    let left_target = commands
        .spawn((
            Name::new("Left target"),
            hands::LeftTarget,
            sphere(
                0.05,
                Color::srgb(0.45, 0.7, 1.0),
                LinearRgba::rgb(0.08, 0.14, 0.25),
            ),
            Transform::from_translation(hands::LEFT_TARGET_START),
            Visibility::Hidden,
        ))
        .id();
    commands.insert_resource(goals::GoalEntities {
        arm: KYLE_RIGHT_ARM.map(|name| skeleton.joint(name).expect("right arm")),
        left_arm: KYLE_LEFT_ARM.map(|name| skeleton.joint(name).expect("left arm")),
        pole,
        left_pole,
    });
    spawn_solvers(&mut commands, &skeleton, [target, left_target], start.0);
}

/// The solvers on the robot's joints, each where the inspector finds it: the right
/// arm's chain (started with `method`) on its upper arm, the both-hands tree on the
/// ribs, the head's look-at on the neck, the FK controller on the left upper arm. The
/// spheres are `[white, blue]`.
fn spawn_solvers(
    commands: &mut Commands,
    skeleton: &KyleSkeleton,
    [target, left_target]: [Entity; 2],
    method: Option<IkMethod>,
) {
    // The both-hands tree lives on the ribs, the joint the two hands can share; the
    // ribs lean at most 20 degrees and twist as much either way.
    let ribs = skeleton.joint("Ribs").expect("the ribs");
    commands.entity(ribs).insert((
        hands::BothHands,
        hands::both_hands_tree(skeleton, target, left_target),
        hands::ribs_limits(),
    ));
    let right_arm = skeleton.joint(KYLE_RIGHT_ARM[0]).expect("right arm");
    let mut chain = skeleton.right_arm_chain(target);
    if let Some(method) = method {
        chain.settings.method = method;
    }
    commands.entity(right_arm).insert((IkArm, chain));
    // The neck and the head are ball joints (in the both-hands tree too) with
    // human-like limits.
    let neck = skeleton.joint("Neck").expect("the neck");
    let head = skeleton.joint("Head").expect("the head");
    commands
        .entity(neck)
        .insert((hands::HeadLook, hands::head_look_chain(skeleton, target)));
    for joint in [neck, head] {
        commands
            .entity(joint)
            .insert((IkJoint::new(IkJointModel::Ball), hands::neck_limits()));
    }
    let left_arm = skeleton.joint(KYLE_LEFT_ARM[0]).expect("left arm");
    commands
        .entity(left_arm)
        .insert((FkArm, skeleton.left_arm_controller()));
}

/// A faint grid on the floor.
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

/// The spheres the gizmo drags: the targets and the poles.
type Draggable = Or<(With<Target>, With<hands::LeftTarget>, With<goals::Pole>)>;

/// Left click: the sphere gets the translation gizmo; a robot part is shown in the
/// inspector; empty space deselects.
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
        // One dragged sphere at a time: a target or a pole.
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
