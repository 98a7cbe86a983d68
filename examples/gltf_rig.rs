//! IK on a rigged, skinned glTF model: the robot's right hand follows a circling sphere.
//!
//! The model is the Kyle-like robot as exported by
//! `cargo run -p jacobian_ik --example export_kyle_gltf` (`assets/kyle_robot.glb`), with
//! a Mixamo-style 0.01 armature scale and a non-uniform scale on `Ribs`. The right arm's
//! chain is found by its joints' names once the scene has spawned.
//!
//! `cargo run --example gltf_rig`

use bevy::prelude::*;
use bevy_jacobian_ik::jacobian_ik::rigs::{KYLE_RIGHT_ARM, KYLE_RIGHT_EFFECTOR};
use bevy_jacobian_ik::prelude::*;

/// The moving target.
#[derive(Component)]
pub struct RigTarget;

/// Centre of the target's circle, in front of the right shoulder.
pub const CIRCLE_CENTRE: Vec3 = Vec3::new(-0.40, 1.10, 0.25);

/// Spawns the glTF robot with its right-arm chain (resolved by name) and the target.
/// Returns the scene root, which carries the chain once it is resolved.
pub fn spawn_rig(commands: &mut Commands, asset_server: &AssetServer) -> Entity {
    let target = commands
        .spawn((
            Name::new("Target"),
            RigTarget,
            Transform::from_translation(CIRCLE_CENTRE),
        ))
        .id();
    let [_, _, wrist] = KYLE_RIGHT_ARM;
    commands
        .spawn((
            Name::new("Kyle glTF"),
            SceneRoot(asset_server.load(GltfAssetLabel::Scene(0).from_asset("kyle_robot.glb"))),
            IkChainByName::new(
                wrist,
                2,
                KYLE_RIGHT_EFFECTOR,
                IkChain::default().with_target(target),
            ),
        ))
        .id()
}

/// The target's position at time `t` seconds: a circle of 8 cm radius.
pub fn circle(t: f32) -> Vec3 {
    CIRCLE_CENTRE + 0.08 * Vec3::new((1.3 * t).cos(), (1.3 * t).sin(), 0.5 * (0.7 * t).sin())
}

pub fn move_target(time: Res<Time>, mut targets: Query<&mut Transform, With<RigTarget>>) {
    for mut transform in &mut targets {
        transform.translation = circle(time.elapsed_secs());
    }
}

#[allow(dead_code)]
fn main() {
    App::new()
        .add_plugins((DefaultPlugins, KinematicsPlugin::default()))
        .insert_resource(ClearColor(Color::srgb(0.09, 0.10, 0.13)))
        .add_systems(Startup, setup)
        .add_systems(Update, (move_target, show_target))
        .run();
}

fn setup(
    mut commands: Commands,
    asset_server: Res<AssetServer>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    commands.spawn((
        Camera3d::default(),
        Transform::from_xyz(-0.9, 1.4, 2.2).looking_at(Vec3::new(-0.15, 1.0, 0.0), Vec3::Y),
    ));
    commands.spawn((
        DirectionalLight {
            illuminance: 9_000.0,
            shadows_enabled: true,
            ..default()
        },
        Transform::from_xyz(2.0, 5.0, 4.0).looking_at(Vec3::new(0.0, 1.0, 0.0), Vec3::Y),
    ));
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::default().mesh().size(8.0, 8.0))),
        MeshMaterial3d(materials.add(Color::srgb(0.22, 0.23, 0.26))),
    ));
    spawn_rig(&mut commands, &asset_server);
}

/// Gives the target a visible sphere.
fn show_target(
    mut commands: Commands,
    targets: Query<Entity, (With<RigTarget>, Without<Mesh3d>)>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
) {
    for target in &targets {
        commands.entity(target).insert((
            Mesh3d(meshes.add(Sphere::new(0.04))),
            MeshMaterial3d(materials.add(StandardMaterial {
                base_color: Color::WHITE,
                emissive: LinearRgba::rgb(0.25, 0.25, 0.25),
                ..default()
            })),
        ));
    }
}
