//! The glTF example's rig, headless (no window, no renderer): the chain is found by
//! name once the scene spawns, the 0.01 armature and `Ribs`' non-uniform scale come
//! through, the hand reaches targets to 1 mm, and the wrist's twist is spread over the
//! forearm without moving the hand.

mod common;
#[path = "../examples/gltf_rig.rs"]
#[allow(dead_code)]
mod gltf_rig;

use std::time::{Duration, Instant};

use bevy::prelude::*;
use bevy::render::RenderPlugin;
use bevy::render::settings::{RenderCreation, WgpuSettings};
use bevy::window::ExitCondition;
use bevy::winit::WinitPlugin;
use bevy_jacobian_ik::jacobian_ik::rigs::{KYLE_RIGHT_ARM, KYLE_RIGHT_EFFECTOR, KYLE_SKELETON};
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{IkTwist, IkTwistBone};
use common::TestApp;

#[derive(Resource)]
struct Root(Entity);

fn headless_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: None,
                exit_condition: ExitCondition::DontExit,
                ..default()
            })
            .set(RenderPlugin {
                render_creation: RenderCreation::Automatic(WgpuSettings {
                    backends: None,
                    ..default()
                }),
                ..default()
            })
            .disable::<WinitPlugin>(),
        KinematicsPlugin::default(),
    ))
    .add_systems(
        Startup,
        |mut commands: Commands, assets: Res<AssetServer>| {
            let root = gltf_rig::spawn_rig(&mut commands, &assets);
            commands.insert_resource(Root(root));
        },
    );
    app
}

fn named(app: &mut App, name: &str) -> Entity {
    let mut names = app.world_mut().query::<(Entity, &Name)>();
    names
        .iter(app.world())
        .find(|(_, n)| n.as_str() == name)
        .map(|(e, _)| e)
        .unwrap_or_else(|| panic!("no entity named {name}"))
}

#[test]
fn the_gltf_rig_is_found_by_name_and_its_hand_reaches_targets() {
    let mut app = headless_app();
    // What `App::run` does first: plugins register some things (the glTF loader) in
    // `finish`.
    app.finish();
    app.cleanup();
    app.update();
    let root = app.world().resource::<Root>().0;
    // The asset loads on other threads: update until the chain is resolved.
    let start = Instant::now();
    while app.world().get::<IkChain>(root).is_none() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the glTF scene never spawned its named joints"
        );
        std::thread::sleep(Duration::from_millis(5));
        app.update();
    }
    app.update();
    // The wrist's twist spread half onto the forearm, from the rest the rig spawned in
    // (the IK's input pose), while the IK reaches below.
    let [_, forearm, wrist] = KYLE_RIGHT_ARM.map(|name| named(&mut app, name));
    app.world_mut().spawn(IkTwist::new(
        wrist,
        [IkTwistBone {
            joint: forearm,
            fraction: 0.5,
        }],
    ));

    // The rig is Mixamo-like: a 0.01 armature and a non-uniform scale above the arm.
    let armature = named(&mut app, "Armature");
    let ribs = named(&mut app, "Ribs");
    assert_eq!(
        app.component::<Transform>(armature).scale,
        Vec3::splat(0.01)
    );
    assert_eq!(
        app.component::<Transform>(ribs).scale,
        Vec3::new(1.0, 1.25, 0.8)
    );
    // The spawned joints stand where the skeleton table says (the arm may have moved).
    for joint in KYLE_SKELETON
        .iter()
        .filter(|j| !j.name.starts_with("Right_"))
    {
        let entity = named(&mut app, joint.name);
        let at = app.component::<GlobalTransform>(entity).translation();
        assert!(
            at.distance(joint.rest_position) < 1e-4,
            "{} at {at} instead of {}",
            joint.name,
            joint.rest_position
        );
    }
    let mut skinned = app
        .world_mut()
        .query::<&bevy::mesh::skinning::SkinnedMesh>();
    assert_eq!(skinned.iter(app.world()).count(), 1, "one skinned mesh");

    // Targets around the circle of the example: each reached to 1 mm within a few
    // frames, through the sheared frames of the scaled parents.
    let effector = named(&mut app, KYLE_RIGHT_EFFECTOR);
    let target = {
        let mut targets = app
            .world_mut()
            .query_filtered::<Entity, With<gltf_rig::RigTarget>>();
        targets.single(app.world()).unwrap()
    };
    for step in 0..12 {
        let goal = gltf_rig::circle(step as f32 * 0.4);
        app.component_mut::<Transform>(target).translation = goal;
        app.run_frames(3);
        let status = *app.component::<IkStatus>(root);
        let tip = app.component::<GlobalTransform>(effector).translation();
        assert_eq!(status.state, IkState::Converged, "step {step}: {status:?}");
        assert!(
            tip.distance(goal) < 1e-3,
            "step {step}: {} m",
            tip.distance(goal)
        );
    }

    // The twist is shared while the hand reaches (the split keeps the hand's pose).
    let (f, w) = common::forearm_and_wrist_twist(app.world(), forearm, wrist);
    assert!((f - w).abs() < 1e-3, "forearm {f} rad, wrist {w} rad");

    // The IK off, the wrist turned by 1 rad about the forearm every frame (as an
    // animation would): the forearm takes half of the whole twist, and the hand holds
    // still from frame to frame, through the sheared frames below Ribs.
    app.component_mut::<IkChain>(root).settings.enabled = false;
    let axis = app.component::<Transform>(wrist).translation.normalize();
    let mut hands = Vec::new();
    for _ in 0..4 {
        app.component_mut::<Transform>(wrist).rotation = Quat::from_axis_angle(axis, 1.0);
        app.update();
        hands.push(*app.component::<GlobalTransform>(wrist));
    }
    let (f, w) = common::forearm_and_wrist_twist(app.world(), forearm, wrist);
    assert!((f - w).abs() < 1e-3, "forearm {f} rad, wrist {w} rad");
    assert!(f + w > 0.9, "the animated turn is shared: {}", f + w);
    let last = hands[3];
    for hand in &hands[1..] {
        assert!(hand.rotation().angle_between(last.rotation()) < 1e-4);
        assert!(hand.translation().distance(last.translation()) < 1e-6);
    }
}
