//! A humanoid in one component: an animated, skinned character (`assets/humanoid.glb`,
//! Mixamo's names) walks over two steps and a slope with its walk clip, and one
//! [`IkHumanoid`] on its root plants its feet on them, reaches its right hand for the
//! white sphere (drag it with the gizmo) and turns its head to look at it.
//!
//! ```text
//! cargo run --example humanoid --features debug-draw,mesh-ground
//! cargo run --example humanoid --features debug-draw,mesh-ground -- --smoke-test docs/humanoid.png
//! ```
//!
//! The "Humanoid" window (and the keys) switch the IK off and on (Space: the animation
//! alone, or the animation with the IK over it), the walk (W), the reach (R) and the
//! look (L). The hand reaches while the sphere is within its arm's length of the
//! shoulder (the spine leans for the last bit), and the head looks while the sphere is
//! in front: each goal's weight follows, smoothly, so the IK blends in and out over the
//! clip. `--smoke-test PATH` runs a scripted session (the character walks over the
//! terrain, the sphere is moved into reach, the IK is switched off and on), checks it,
//! saves a screenshot to PATH and exits; `tests/demo.rs` runs it in CI.

#[path = "../scene1/after_gizmo.rs"]
mod after_gizmo;
#[path = "../scene1/camera.rs"]
mod camera;
#[path = "../export_humanoid_gltf.rs"]
#[allow(dead_code)]
mod export_humanoid_gltf;
mod smoke;

use std::path::PathBuf;
use std::time::Duration;

use bevy::prelude::*;
use bevy::scene::SceneInstanceReady;
use bevy::window::WindowResolution;
use bevy_egui::{EguiContexts, EguiPlugin, EguiPrimaryContextPass, egui};
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{
    IkGroundingPlugin, IkHumanoid, IkHumanoidGoal, IkHumanoidState, MeshGround,
};
use transform_gizmo_bevy::{
    GizmoCamera, GizmoMode, GizmoOptions, GizmoTarget, TransformGizmoPlugin,
};

use camera::OrbitCamera;
use export_humanoid_gltf::{CLIPS, WALK_SPEED};

/// The character's root: the entity a controller moves, with the [`IkHumanoid`].
#[derive(Component)]
pub struct Character;

/// The white sphere the right hand reaches for and the head looks at.
#[derive(Component)]
pub struct Ball;

/// The demo's switches: the window, the keys and the scripted session change them.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct Switches {
    /// The IK over the animation (off: the animation alone).
    pub ik: bool,
    /// Walking to and fro over the terrain (off: standing, the idle clip).
    pub walk: bool,
    /// The right hand reaches for the sphere when it is near enough.
    pub reach: bool,
    /// The head looks at the sphere when it is in front.
    pub look: bool,
}

impl Default for Switches {
    fn default() -> Self {
        Self {
            ik: true,
            walk: true,
            reach: true,
            look: true,
        }
    }
}

/// The walk's turning points along X, and how fast the character turns round, radians
/// a second.
pub const WALK_FROM: f32 = -1.5;
pub const WALK_TO: f32 = 2.1;
const TURN_SPEED: f32 = 2.5;
/// Where the sphere starts: beside the first step, at the height of a hand.
pub const BALL_START: Vec3 = Vec3::new(0.45, 1.15, 0.42);
/// The right shoulder in the character's frame (the mannequin's, its hips lowered by
/// the clips).
pub const SHOULDER: Vec3 = Vec3::new(-0.17, 1.42, -0.02);
/// The hand reaches fully while the sphere is this near the shoulder, and not at all
/// beyond `REACH_FAR`, metres.
const REACH_NEAR: f32 = 0.6;
const REACH_FAR: f32 = 0.8;
/// How fast a goal's weight follows, per second.
const WEIGHT_RATE: f32 = 4.0;

/// The steps: x from, x to, height; then the slope from the last step's end down to
/// the floor at `SLOPE_END`. The terrain runs across the whole walk, `DEPTH` deep.
const STEPS: [(f32, f32, f32); 2] = [(0.2, 0.6, 0.06), (0.6, 1.0, 0.12)];
const SLOPE_END: f32 = 1.8;
const DEPTH: f32 = 2.0;

/// What the command line asks for.
#[derive(Default)]
pub struct DemoOptions {
    /// Run the scripted session, save a screenshot here, check the result and exit.
    pub smoke_test: Option<PathBuf>,
}

impl DemoOptions {
    /// The options of this process's command line.
    pub fn from_args() -> Self {
        let args: Vec<String> = std::env::args().collect();
        let smoke_test = args
            .iter()
            .position(|a| a == "--smoke-test")
            .and_then(|i| args.get(i + 1))
            .map(PathBuf::from);
        Self { smoke_test }
    }
}

pub fn build_app(options: DemoOptions) -> App {
    let mut app = App::new();
    app.add_plugins(DefaultPlugins.set(WindowPlugin {
        primary_window: Some(Window {
            title: "bevy_jacobian_ik - a humanoid on its animation".into(),
            resolution: WindowResolution::new(1280, 720).with_scale_factor_override(1.0),
            ..default()
        }),
        ..default()
    }))
    .add_plugins((
        EguiPlugin::default(),
        TransformGizmoPlugin,
        after_gizmo::KinematicsAfterGizmoPlugin,
        IkGroundingPlugin::<MeshGround>::in_schedule(after_gizmo::AfterGizmo),
        camera::OrbitCameraPlugin,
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
    .init_resource::<Switches>()
    .add_systems(Startup, setup)
    .add_systems(Update, (keys, walk, (play_clip, set_goals)).chain())
    .add_systems(EguiPrimaryContextPass, window)
    .add_observer(start_animation);
    if let Some(screenshot) = options.smoke_test {
        app.add_plugins(smoke::SmokeTestPlugin { screenshot });
    }
    app
}

#[allow(dead_code)]
fn main() {
    build_app(DemoOptions::from_args()).run();
}

/// The ground's height at `x` (the terrain is the same along z).
pub fn ground_height(x: f32, z: f32) -> f32 {
    let (last_end, last_height) = (STEPS[1].1, STEPS[1].2);
    if z.abs() > DEPTH * 0.5 {
        0.0
    } else if let Some(&(_, _, height)) =
        STEPS.iter().find(|(from, to, _)| (*from..*to).contains(&x))
    {
        height
    } else if (last_end..SLOPE_END).contains(&x) {
        last_height * (SLOPE_END - x) / (SLOPE_END - last_end)
    } else {
        0.0
    }
}

/// The clips, and the graph that plays them.
#[derive(Resource)]
struct Clips {
    graph: Handle<AnimationGraph>,
    /// The idle's and the walk's nodes in the graph.
    nodes: [AnimationNodeIndex; 2],
}

/// The camera, the light, the floor and the terrain, the sphere, and the character.
fn setup(
    mut commands: Commands,
    assets: Res<AssetServer>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
) {
    // The whole walk, from the front and the right of its way onto the steps.
    let orbit = OrbitCamera {
        focus: Vec3::new(0.3, 0.8, 0.0),
        radius: 4.6,
        yaw: 0.6,
        pitch: 0.22,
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
        Transform::from_xyz(4.0, 5.0, 3.0).looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
    ));
    let mut material = |r, g, b| {
        materials.add(StandardMaterial {
            base_color: Color::srgb(r, g, b),
            perceptual_roughness: 0.9,
            ..default()
        })
    };
    let shades = [material(0.42, 0.36, 0.30), material(0.52, 0.45, 0.37)];
    let floor = material(0.22, 0.23, 0.26);
    commands.spawn((
        Name::new("Floor"),
        Mesh3d(meshes.add(Plane3d::default().mesh().size(12.0, 12.0))),
        MeshMaterial3d(floor),
    ));
    for (index, &(from, to, height)) in STEPS.iter().enumerate() {
        commands.spawn((
            Name::new(format!("Step {}", index + 1)),
            Mesh3d(meshes.add(Cuboid::new(to - from, height, DEPTH))),
            MeshMaterial3d(shades[index % 2].clone()),
            Transform::from_xyz((from + to) * 0.5, height * 0.5, 0.0),
        ));
    }
    // The slope: a thin box whose top runs from the last step down to the floor.
    let (run, rise) = (SLOPE_END - STEPS[1].1, STEPS[1].2);
    let tilt = Quat::from_rotation_z(-(rise / run).atan());
    let thickness = 0.02;
    let top = Vec3::new((STEPS[1].1 + SLOPE_END) * 0.5, rise * 0.5, 0.0);
    commands.spawn((
        Name::new("Slope"),
        Mesh3d(meshes.add(Cuboid::new(
            (run * run + rise * rise).sqrt(),
            thickness,
            DEPTH,
        ))),
        MeshMaterial3d(shades[0].clone()),
        Transform::from_translation(top - tilt * Vec3::Y * (thickness * 0.5)).with_rotation(tilt),
    ));

    let ball = commands
        .spawn((
            Name::new("Ball"),
            Ball,
            Mesh3d(meshes.add(Sphere::new(0.05).mesh().uv(32, 18))),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::WHITE,
                emissive: LinearRgba::rgb(0.25, 0.25, 0.25),
                ..default()
            })),
            Transform::from_translation(BALL_START),
            GizmoTarget::default(),
        ))
        .id();

    let clips = CLIPS
        .iter()
        .enumerate()
        .map(|(index, _)| assets.load(GltfAssetLabel::Animation(index).from_asset("humanoid.glb")));
    let (graph, nodes) = AnimationGraph::from_clips(clips);
    commands.insert_resource(Clips {
        graph: graphs.add(graph),
        nodes: [nodes[0], nodes[1]],
    });
    commands.spawn((
        Name::new("Character"),
        Character,
        SceneRoot(assets.load(GltfAssetLabel::Scene(0).from_asset("humanoid.glb"))),
        Transform::from_xyz(WALK_FROM, 0.0, 0.0).with_rotation(facing(1.0)),
        IkHumanoid {
            // Off until the sphere is near or in front (`set_goals`).
            right_hand: Some(IkHumanoidGoal::new(ball).with_weight(0.0)),
            look_at: Some(IkHumanoidGoal::new(ball).with_weight(0.0)),
            grounding: true,
            ..default()
        },
    ));
}

/// The character's rotation facing along X, `direction` 1 or -1 (it faces +Z at rest).
fn facing(direction: f32) -> Quat {
    Quat::from_rotation_y(direction * core::f32::consts::FRAC_PI_2)
}

/// Once the character's scene has spawned: its animation player gets the graph and
/// plays the walk.
fn start_animation(
    ready: On<SceneInstanceReady>,
    mut commands: Commands,
    clips: Res<Clips>,
    children: Query<&Children>,
    mut players: Query<&mut AnimationPlayer>,
) {
    for entity in children.iter_descendants(ready.entity) {
        let Ok(mut player) = players.get_mut(entity) else {
            continue;
        };
        let mut transitions = AnimationTransitions::new();
        transitions
            .play(&mut player, clips.nodes[1], Duration::ZERO)
            .repeat();
        commands
            .entity(entity)
            .insert((AnimationGraphHandle(clips.graph.clone()), transitions));
    }
}

/// Space, W, R and L switch the IK, the walk, the reach and the look.
fn keys(keys: Res<ButtonInput<KeyCode>>, mut switches: ResMut<Switches>) {
    let s = &mut *switches;
    for (key, switch) in [
        (KeyCode::Space, &mut s.ik),
        (KeyCode::KeyW, &mut s.walk),
        (KeyCode::KeyR, &mut s.reach),
        (KeyCode::KeyL, &mut s.look),
    ] {
        if keys.just_pressed(key) {
            *switch = !*switch;
        }
    }
}

/// Where the character walks: to and fro along X between [`WALK_FROM`] and
/// [`WALK_TO`] at the walk clip's speed, turning round at each end, its origin at the
/// ground's height under it (as a character controller keeps it).
fn walk(
    time: Res<Time>,
    switches: Res<Switches>,
    mut characters: Query<(&mut Transform, &IkHumanoidState), With<Character>>,
) {
    let Ok((mut transform, state)) = characters.single_mut() else {
        return;
    };
    // Once the character's scene has spawned (its bones are found), and while walking.
    if state.bones().is_none() || !switches.walk {
        return;
    }
    let dt = time.delta_secs();
    let forward = transform.rotation * Vec3::Z;
    let heading = if transform.translation.x >= WALK_TO {
        -1.0
    } else if transform.translation.x <= WALK_FROM {
        1.0
    } else {
        forward.x.signum()
    };
    let goal = facing(heading);
    let angle = transform.rotation.angle_between(goal);
    if angle > 1e-3 {
        // Turning round on the spot.
        let turn = (TURN_SPEED * dt / angle).min(1.0);
        transform.rotation = transform.rotation.slerp(goal, turn);
    } else {
        transform.rotation = goal;
        let x = transform.translation.x + heading * WALK_SPEED * dt;
        transform.translation.x = x.clamp(WALK_FROM, WALK_TO);
    }
    let at = transform.translation;
    transform.translation.y = ground_height(at.x, at.z);
}

/// The walk while walking straight, the idle while standing or turning round.
fn play_clip(
    switches: Res<Switches>,
    clips: Res<Clips>,
    characters: Query<&Transform, With<Character>>,
    mut players: Query<(&mut AnimationPlayer, &mut AnimationTransitions)>,
) {
    let Ok(transform) = characters.single() else {
        return;
    };
    let turning = transform
        .rotation
        .angle_between(facing((transform.rotation * Vec3::Z).x.signum()))
        > 1e-3;
    let node = clips.nodes[usize::from(switches.walk && !turning)];
    for (mut player, mut transitions) in &mut players {
        if !player.is_playing_animation(node) {
            transitions
                .play(&mut player, node, Duration::from_millis(250))
                .repeat();
        }
    }
}

/// Each goal's weight follows what the switches and the sphere's place ask: the hand
/// while the sphere is within the arm's reach, the head while it is in front; all of
/// the IK off with the IK switch.
fn set_goals(
    time: Res<Time>,
    switches: Res<Switches>,
    balls: Query<&GlobalTransform, With<Ball>>,
    mut characters: Query<(&mut IkHumanoid, &IkHumanoidState, &GlobalTransform), With<Character>>,
) {
    let (Ok(ball), Ok((mut humanoid, state, root))) = (balls.single(), characters.single_mut())
    else {
        return;
    };
    if state.bones().is_none() {
        return;
    }
    let ball = ball.translation();
    // From where the shoulder stands in the character's frame, not where the IK has
    // put it: a spine bent towards the sphere would keep the goal on ever further.
    let shoulder = root.transform_point(SHOULDER);
    let near = 1.0 - smoothstep(REACH_NEAR, REACH_FAR, shoulder.distance(ball));
    // In front: the sphere's direction along the ground, against the facing.
    let to_ball = (ball - root.translation()).with_y(0.0).normalize_or_zero();
    let ahead = smoothstep(-0.3, 0.3, to_ball.dot(root.rotation() * Vec3::Z));
    let step = WEIGHT_RATE * time.delta_secs();
    let follow = |weight: f32, goal: f32| weight + (goal - weight).clamp(-step, step);
    let reach = if switches.reach { near } else { 0.0 };
    let look = if switches.look { ahead } else { 0.0 };
    // Written only when they change, so the rig passes goals on only then.
    let hand = humanoid.right_hand.map(|goal| follow(goal.weight, reach));
    let head = humanoid.look_at.map(|goal| follow(goal.weight, look));
    let weight = if switches.ik { 1.0 } else { 0.0 };
    let now = (
        humanoid.right_hand.map(|goal| goal.weight),
        humanoid.look_at.map(|goal| goal.weight),
        humanoid.weight,
    );
    if now != (hand, head, weight) {
        if let (Some(goal), Some(hand)) = (humanoid.right_hand.as_mut(), hand) {
            goal.weight = hand;
        }
        if let (Some(goal), Some(head)) = (humanoid.look_at.as_mut(), head) {
            goal.weight = head;
        }
        humanoid.weight = weight;
    }
}

fn smoothstep(from: f32, to: f32, x: f32) -> f32 {
    let t = ((x - from) / (to - from)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The "Humanoid" window: the switches, and what the IK does.
fn window(
    mut contexts: EguiContexts,
    mut switches: ResMut<Switches>,
    characters: Query<(&IkHumanoid, &IkHumanoidState), With<Character>>,
    statuses: Query<&IkStatus>,
) -> Result {
    let ctx = contexts.ctx_mut()?;
    egui::Window::new("Humanoid")
        .default_pos([12.0, 12.0])
        .resizable(false)
        .show(ctx, |ui| {
            let mut s = *switches;
            ui.checkbox(&mut s.ik, "IK over the animation (Space)");
            ui.checkbox(&mut s.walk, "Walk (W)");
            ui.checkbox(&mut s.reach, "Right hand reaches for the sphere (R)");
            ui.checkbox(&mut s.look, "Head looks at the sphere (L)");
            if s != *switches {
                *switches = s;
            }
            ui.separator();
            let Ok((humanoid, state)) = characters.single() else {
                return;
            };
            if let Some(error) = state.error() {
                ui.label(format!("not built: {error}"));
                return;
            }
            let weight = |goal: Option<IkHumanoidGoal>| goal.map_or(0.0, |g| g.weight);
            ui.label(format!(
                "hand weight {:.2}, look weight {:.2}",
                weight(humanoid.right_hand),
                weight(humanoid.look_at)
            ));
            let status = |entity: Option<Entity>| {
                entity
                    .and_then(|e| statuses.get(e).ok())
                    .map_or("-".to_owned(), |s| format!("{:?}", s.state))
            };
            ui.label(format!("upper body: {}", status(state.upper_body())));
            if let Some([left, right]) = state.legs() {
                ui.label(format!(
                    "legs: {}, {}",
                    status(Some(left)),
                    status(Some(right))
                ));
            }
        });
    Ok(())
}
