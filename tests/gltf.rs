//! The glTF example's rig, headless (no window, no renderer): the chain is found by
//! name once the scene spawns, the 0.01 armature and `Ribs`' non-uniform scale come
//! through, the hand reaches targets to 1 mm, and the wrist's twist is spread over the
//! forearm without moving the hand. And the animated humanoid (`assets/humanoid.glb`),
//! played by Bevy's `AnimationPlayer`: its bones found by their Mixamo names, its hand on
//! a moving goal while it walks, and the IK at weight 0 giving the clip back to the bit.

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
use bevy_jacobian_ik::{
    HumanoidBone, IkHumanoid, IkHumanoidGoal, IkHumanoidState, IkTwist, IkTwistBone,
};
use common::TestApp;

#[derive(Resource)]
struct Root(Entity);

/// Bevy's default plugins without a window or a GPU, and the kinematics.
fn headless() -> App {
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
    ));
    app
}

fn headless_app() -> App {
    let mut app = headless();
    app.add_systems(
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

/// The animated humanoid (`assets/humanoid.glb`): the character's root, what it plays.
#[derive(Resource)]
struct Humanoid {
    root: Entity,
    target: Entity,
}

/// Starts the walk clip on the humanoid's animation player once its scene is ready.
fn play_walk(
    ready: On<bevy::scene::SceneInstanceReady>,
    mut commands: Commands,
    assets: Res<AssetServer>,
    mut graphs: ResMut<Assets<AnimationGraph>>,
    children: Query<&Children>,
    mut players: Query<&mut AnimationPlayer>,
) {
    let walk = assets.load(GltfAssetLabel::Animation(1).from_asset("humanoid.glb"));
    let (graph, nodes) = AnimationGraph::from_clip(walk);
    let graph = graphs.add(graph);
    for entity in children.iter_descendants(ready.entity) {
        if let Ok(mut player) = players.get_mut(entity) {
            player.play(nodes).repeat();
            commands
                .entity(entity)
                .insert(AnimationGraphHandle(graph.clone()));
        }
    }
}

/// The humanoid's scene on a root at the origin, its walk clip played, time stepping by
/// 1/60 s a frame; with `ik`, an [`IkHumanoid`] on the root whose right hand reaches for
/// a target, at that global weight.
fn humanoid_app(ik: Option<f32>) -> App {
    let mut app = headless();
    app.insert_resource(bevy::time::TimeUpdateStrategy::ManualDuration(
        Duration::from_secs_f64(1.0 / 60.0),
    ))
    .add_observer(play_walk);
    let world = app.world_mut();
    let target = world.spawn(Transform::default()).id();
    let scene = world
        .resource::<AssetServer>()
        .load(GltfAssetLabel::Scene(0).from_asset("humanoid.glb"));
    let mut root = world.spawn((SceneRoot(scene), Transform::default()));
    if let Some(weight) = ik {
        root.insert(IkHumanoid {
            right_hand: Some(IkHumanoidGoal::new(target)),
            weight,
            ..default()
        });
    }
    let root = root.id();
    app.insert_resource(Humanoid { root, target });
    app.finish();
    app.cleanup();
    app
}

/// Updates `app` until its walk clip plays, then rewinds the clip: apps started this
/// way run it in step from here.
fn until_playing(app: &mut App) {
    let start = Instant::now();
    loop {
        app.update();
        let mut players = app.world_mut().query::<&mut AnimationPlayer>();
        if let Some(mut player) = players.iter_mut(app.world_mut()).next()
            && let Some((_, active)) = player.playing_animations_mut().next()
        {
            active.seek_to(0.0);
            return;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the humanoid's scene never played its walk"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Every named joint's local transform in `app`, by name.
fn joint_poses(app: &mut App) -> Vec<(String, Transform)> {
    let mut names = app.world_mut().query::<(&Name, &Transform)>();
    let mut poses: Vec<(String, Transform)> = names
        .iter(app.world())
        .filter(|(name, _)| name.starts_with("mixamorig:"))
        .map(|(name, transform)| (name.to_string(), *transform))
        .collect();
    poses.sort_by(|a, b| a.0.cmp(&b.0));
    poses
}

#[test]
fn the_animated_humanoid_is_found_walks_and_reaches_and_weight_0_is_the_animation() {
    let mut animated = humanoid_app(None);
    let mut reaching = humanoid_app(Some(1.0));
    let mut off = humanoid_app(Some(0.0));
    for app in [&mut animated, &mut reaching, &mut off] {
        until_playing(app);
    }
    let Humanoid { root, target } = *reaching.world().resource::<Humanoid>();
    let bones = reaching
        .component::<IkHumanoidState>(root)
        .bones()
        .cloned()
        .expect("the glTF humanoid's bones found by their Mixamo names");
    let off_root = off.world().resource::<Humanoid>().root;
    assert!(
        off.component::<IkHumanoidState>(off_root).bones().is_some(),
        "the rig at weight 0 is built too"
    );
    let bone_at = |app: &App, bone: HumanoidBone| {
        app.component::<GlobalTransform>(bones.get(bone).unwrap())
            .translation()
    };
    // (The three apps spawned the same scene: the same names, not the same entities.)
    let named_at = |app: &mut App, name: &str| {
        let entity = named(app, name);
        app.component::<GlobalTransform>(entity).translation()
    };
    let mut foot_path = Vec::new();
    for frame in 0..90u32 {
        // A target moving in front of the right shoulder, within the arm's reach.
        let shoulder = bone_at(&reaching, HumanoidBone::RightUpperArm);
        let t = frame as f32 / 60.0;
        let goal = shoulder + Vec3::new(-0.15 + 0.05 * t.sin(), -0.15, 0.3 + 0.05 * t.cos());
        reaching.component_mut::<Transform>(target).translation = goal;
        for app in [&mut animated, &mut reaching, &mut off] {
            app.update();
        }
        if frame >= 3 {
            let hand = bone_at(&reaching, HumanoidBone::RightHand);
            assert!(
                hand.distance(goal) < 1e-3,
                "frame {frame}: the hand {} m from its goal",
                hand.distance(goal)
            );
        }
        // Weight 0: every joint as the clip alone put it, to the bit.
        assert_eq!(
            joint_poses(&mut off),
            joint_poses(&mut animated),
            "frame {frame}"
        );
        foot_path.push(named_at(&mut animated, "mixamorig:LeftFoot"));
    }
    // The clip walks: the left foot (in place) goes back and forth by a stride.
    let (min, max) = foot_path.iter().fold((f32::MAX, f32::MIN), |(lo, hi), p| {
        (lo.min(p.z), hi.max(p.z))
    });
    assert!(
        max - min > 0.4,
        "the left foot moves {} m along z",
        max - min
    );
}
