//! Feet on uneven ground: two steps and a slope on the robot's right, the legs as chains
//! and an `IkGrounding` on the robot that plants the feet on them (mesh ray casts), and
//! the arrow keys to walk the robot over them.
//!
//! The robot stands where a character controller would put it: its origin at the height
//! of the ground under it, moved by the keys. The grounding does the rest: each foot on
//! the ground under it, turned to the slope, the pelvis down for the lower foot.

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_egui::input::EguiWantsInput;
use bevy_jacobian_ik::kyle::KyleSkeleton;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{IkFoot, IkGrounding, IkGroundingPlugin, MeshGround};

use super::camera::OrbitCamera;
use super::mode::DemoMode;

/// A mesh of the terrain (hidden while the terrain is off).
#[derive(Component)]
pub struct TerrainPart;

/// A leg's chain (disabled while the terrain is off).
#[derive(Component)]
pub struct Leg;

/// The robot's root entity, which the keys move.
#[derive(Component)]
pub struct Walker;

/// Where the scripted session walks the robot to (x, z), as if the keys were held.
#[derive(Resource, Default)]
pub struct WalkTo(pub Option<Vec2>);

/// The first step's top (x from `STEP_X[0]` to `STEP_X[1]`), the second's, then the slope
/// down to the floor at `SLOPE_END`.
const STEPS: [f32; 2] = [0.07, 0.14];
const STEP_X: [f32; 3] = [-0.3, -0.6, -0.9];
const SLOPE_END: f32 = -1.7;
/// How far the terrain reaches towards and away from the camera.
const DEPTH: f32 = 1.2;
/// Walking speed with the arrow keys, metres a second.
const WALK_SPEED: f32 = 0.4;
/// The ankle's height above the sole in the rest pose.
pub const ANKLE: f32 = 0.11;
/// The first step's height.
pub const STEP_HEIGHT: f32 = STEPS[0];

/// The terrain, the legs' grounding and the walking.
pub struct TerrainPlugin;

impl Plugin for TerrainPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(IkGroundingPlugin::<MeshGround>::in_schedule(
            super::after_gizmo::AfterGizmo,
        ))
        .init_resource::<WalkTo>()
        .add_systems(Update, (apply_terrain_mode, walk).chain());
    }
}

/// The ground's height under `x` (the terrain is the same along z).
pub fn ground_height(x: f32, z: f32) -> f32 {
    if z.abs() > DEPTH * 0.5 || !(SLOPE_END..=STEP_X[0]).contains(&x) {
        0.0
    } else if x > STEP_X[1] {
        STEPS[0]
    } else if x > STEP_X[2] {
        STEPS[1]
    } else {
        STEPS[1] * (x - SLOPE_END) / (STEP_X[2] - SLOPE_END)
    }
}

/// Spawns the terrain's meshes (hidden), the legs' chains and targets, and the robot's
/// grounding (both off until the terrain is switched on).
pub fn spawn_terrain(
    commands: &mut Commands,
    meshes: &mut Assets<Mesh>,
    materials: &mut Assets<StandardMaterial>,
    skeleton: &KyleSkeleton,
    robot: Entity,
) {
    // Two shades, so each step's edge shows.
    let shades = [(0.42, 0.36, 0.30), (0.52, 0.45, 0.37)].map(|(r, g, b)| {
        materials.add(StandardMaterial {
            base_color: Color::srgb(r, g, b),
            perceptual_roughness: 0.95,
            ..default()
        })
    });
    let mut shade = 0;
    let mut part = |name: &str, mesh: Mesh, transform: Transform| {
        shade = 1 - shade;
        commands.spawn((
            Name::new(name.to_owned()),
            TerrainPart,
            Mesh3d(meshes.add(mesh)),
            MeshMaterial3d(shades[shade].clone()),
            transform,
            Visibility::Hidden,
            Pickable::IGNORE,
        ));
    };
    for (index, height) in STEPS.iter().enumerate() {
        let (from, to) = (STEP_X[index], STEP_X[index + 1]);
        part(
            &format!("Step {}", index + 1),
            Cuboid::new(from - to, *height, DEPTH).into(),
            Transform::from_xyz((from + to) * 0.5, height * 0.5, 0.0),
        );
    }
    // The slope: a thin box whose top runs from the second step down to the floor.
    let (run, rise) = (STEP_X[2] - SLOPE_END, STEPS[1]);
    let tilt = Quat::from_rotation_z((rise / run).atan());
    let thickness = 0.02;
    let top = Vec3::new((STEP_X[2] + SLOPE_END) * 0.5, rise * 0.5, 0.0);
    part(
        "Slope",
        Cuboid::new((run * run + rise * rise).sqrt(), thickness, DEPTH).into(),
        Transform::from_translation(top - tilt * Vec3::Y * (thickness * 0.5)).with_rotation(tilt),
    );

    let mut feet = Vec::new();
    for side in ["Right", "Left"] {
        let joint = |part: &str| {
            skeleton
                .joint(&format!("{side}_{part}_Joint_01"))
                .expect("a leg joint")
        };
        let (thigh, knee, ankle) = (joint("Thigh"), joint("Knee"), joint("Ankle"));
        let target = commands
            .spawn((
                Name::new(format!("{side} foot target")),
                Transform::default(),
            ))
            .id();
        // The knee bends forward only.
        commands.entity(knee).insert((
            IkJoint::new(IkJointModel::Hinge { axis: Vec3::X }),
            IkJointLimits::hinge(0.0, 2.4),
        ));
        let sole = Vec3::new(0.0, -ANKLE, 0.0);
        let mut chain = IkChain::new(vec![thigh, knee, ankle], ankle, target)
            .with_effector_offset(sole)
            .with_orientation(IkOrientation::MatchTarget { weight: 0.5 })
            .with_joint_model(IkJointModel::Ball)
            .with_iterations(40);
        chain.settings.enabled = false;
        commands.entity(thigh).insert((Leg, chain));
        feet.push(IkFoot {
            leg: thigh,
            ankle,
            target,
            sole,
        });
    }
    let pelvis = skeleton.joint("Root").expect("the root joint");
    let mut grounding = IkGrounding::new(pelvis, feet);
    grounding.enabled = false;
    commands.entity(robot).insert((Walker, grounding));
}

/// What switching the terrain changes.
#[derive(SystemParam)]
pub struct TerrainSwitch<'w, 's> {
    parts: Query<'w, 's, &'static mut Visibility, With<TerrainPart>>,
    legs: Query<'w, 's, &'static mut IkChain, With<Leg>>,
    groundings: Query<'w, 's, (&'static mut IkGrounding, &'static mut Transform), With<Walker>>,
    cameras: Query<'w, 's, &'static mut OrbitCamera>,
}

/// Shows the terrain and grounds the feet while `DemoMode::terrain` is on; off, the
/// robot goes back to where it started.
fn apply_terrain_mode(mode: Res<DemoMode>, mut applied: Local<bool>, mut switch: TerrainSwitch) {
    if mode.terrain == *applied {
        return;
    }
    *applied = mode.terrain;
    let on = mode.terrain;
    for mut visibility in &mut switch.parts {
        *visibility = if on {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        };
    }
    // Off, the legs go back to their input pose (weight 0) rather than holding the
    // grounded one.
    for mut leg in &mut switch.legs {
        leg.settings.enabled = true;
        leg.settings.weight = if on { 1.0 } else { 0.0 };
    }
    for (mut grounding, mut transform) in &mut switch.groundings {
        grounding.enabled = on;
        if !on {
            transform.translation = Vec3::ZERO;
        }
    }
    // Framed to show the feet and the terrain, or the upper body again.
    for mut camera in &mut switch.cameras {
        *camera = if on {
            // The terrain and the robot to the right of the Kinematics window.
            OrbitCamera {
                focus: Vec3::new(-1.2, 0.8, 0.0),
                radius: 3.9,
                yaw: -0.12,
                pitch: 0.25,
            }
        } else {
            super::START_CAMERA
        };
    }
}

/// The arrow keys walk the robot over the terrain (left and right along it, up and down
/// towards and away from the camera), its origin at the ground's height under it, as a
/// character controller would keep it. [`WalkTo`] (the scripted session) walks it to a
/// point instead.
fn walk(
    keys: Res<ButtonInput<KeyCode>>,
    time: Res<Time>,
    mode: Res<DemoMode>,
    mut walk_to: ResMut<WalkTo>,
    egui: Option<Res<EguiWantsInput>>,
    mut walkers: Query<&mut Transform, With<Walker>>,
) {
    if !mode.terrain {
        return;
    }
    let Ok(mut transform) = walkers.single_mut() else {
        return;
    };
    let mut step = Vec3::ZERO;
    if !egui.is_some_and(|egui| egui.wants_any_keyboard_input()) {
        for (key, direction) in [
            (KeyCode::ArrowLeft, Vec3::NEG_X),
            (KeyCode::ArrowRight, Vec3::X),
            (KeyCode::ArrowUp, Vec3::NEG_Z),
            (KeyCode::ArrowDown, Vec3::Z),
        ] {
            if keys.pressed(key) {
                step += direction;
            }
        }
    }
    let mut at = transform.translation;
    let speed = WALK_SPEED * time.delta_secs();
    if let Some(goal) = walk_to.0 {
        let to_goal = Vec3::new(goal.x - at.x, 0.0, goal.y - at.z);
        if to_goal.length() <= speed {
            at = Vec3::new(goal.x, at.y, goal.y);
            walk_to.0 = None;
        } else {
            step = to_goal;
        }
    }
    at += step.normalize_or_zero() * speed;
    at.y = ground_height(at.x, at.z);
    if transform.translation != at {
        transform.translation = at;
    }
}
