//! What character IK in a game needs from the plugin: a blend that keeps the input pose
//! (with no animation, the weight does not compound), a repeatable mode, stiff joints,
//! and events when a state changes.

mod common;

use bevy::prelude::*;
use bevy_jacobian_ik::jacobian_ik::rigs;
use bevy_jacobian_ik::kyle::Side;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{
    IkInvalid, IkNamedEffector, IkNamedLimits, IkStateChanged, IkTreeByName, IkTwist, IkTwistAxis,
    IkTwistBone,
};
use common::{Scene, TestApp, turn_between, twist_about};

const START: Vec3 = Vec3::new(-0.45, 1.1, 0.25);

/// The robot with Scene1's right-arm chain reaching for a target at `target`, set up by
/// `settings`.
fn arm_scene(target: Vec3, settings: impl FnOnce(IkChain) -> IkChain) -> Scene {
    Scene::new(&[target], |skeleton, targets| {
        settings(skeleton.right_arm_chain(targets[0]))
    })
}

/// The right arm's joints' local transforms (shoulder, elbow, wrist).
fn arm_transforms(scene: &Scene) -> [Transform; 3] {
    rigs::KYLE_RIGHT_ARM.map(|name| *scene.app.component::<Transform>(scene.joint(name)))
}

/// The right arm's joint rotations.
fn arm(scene: &Scene) -> [Quat; 3] {
    arm_transforms(scene).map(|transform| transform.rotation)
}

/// The arm reaching for `START` at full weight, after 10 frames; its joints' rotations
/// before and after.
fn solved_arm() -> (Scene, [Quat; 3], [Quat; 3]) {
    let mut scene = arm_scene(START, |chain| chain);
    let rest = arm(&scene);
    scene.run(10);
    let solved = arm(&scene);
    (scene, rest, solved)
}

/// Rotations that move every unit vector by less than `tolerance`.
fn same_rotation(a: Quat, b: Quat, tolerance: f32) -> bool {
    [Vec3::X, Vec3::Y, Vec3::Z]
        .iter()
        .all(|v| (a * *v).distance(b * *v) < tolerance)
}

#[test]
fn half_weight_stays_the_halfway_pose_frame_after_frame_without_animation() {
    let (full, rest, solved) = solved_arm();
    assert_eq!(full.status().state, IkState::Converged);

    let mut half = arm_scene(START, |chain| chain.with_weight(0.5));
    half.run(3);
    let first = arm(&half);
    for frame in 3..200 {
        half.run(1);
        // Blended over the pose the arm had before IK, not over the last blend (which
        // would compound towards weight 1 and reach the target).
        assert_eq!(arm(&half), first, "frame {frame}");
    }
    for ((r, s), h) in rest.iter().zip(&solved).zip(&first) {
        assert!(same_rotation(*h, r.slerp(*s, 0.5), 1e-4), "{h:?}");
    }
    let status = half.status();
    // The IK pose reached: the state says so, the error says how far the blend holds
    // the hand.
    assert_eq!(status.state, IkState::Converged);
    // Held halfway, the hand stays well off the target, and the status says how far.
    let error = half.fingertip(Side::Right).distance(START);
    assert!(error > 0.05, "{error}");
    assert!((status.error - error).abs() < 1e-4);
    // The IK pose under the blend has converged: no iterations are spent on it.
    assert_eq!(status.iterations, 0);
}

#[test]
fn weight_zero_gives_the_input_pose_back_and_weight_one_goes_on_from_the_ik_pose() {
    let (mut scene, rest, solved) = solved_arm();
    assert_ne!(solved, rest);
    scene.ik_mut::<IkChain>().settings.weight = 0.0;
    scene.run(1);
    assert_eq!(arm(&scene), rest, "weight 0 is the pose before IK");
    assert_eq!(scene.status().state, IkState::Idle);
    scene.ik_mut::<IkChain>().settings.weight = 1.0;
    scene.run(1);
    assert_eq!(scene.status().state, IkState::Converged);
    assert_eq!(scene.status().iterations, 0, "from where IK was");
    assert_eq!(arm(&scene), solved);
}

#[test]
fn a_joint_whose_result_is_the_rotation_it_holds_is_not_written() {
    // At weight 0 the IK gives the input pose back. An imported rotation a rounding off
    // unit length (as glTF files hold them) stays as it is, to the bit, and nothing
    // marks its `Transform` changed (propagation would wake for it every frame).
    let mut scene = arm_scene(START, |chain| chain.with_weight(0.0));
    let elbow = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
    let rounded = Quat::from_xyzw(0.0, 0.0, 0.0, 0.99999994);
    assert_ne!(rounded, rounded.normalize(), "a rotation off unit length");
    scene.transform_mut(elbow).rotation = rounded;
    scene.run(3);
    let changed = |scene: &Scene| {
        let transform = scene.app.world().entity(elbow).get_ref::<Transform>();
        transform.unwrap().last_changed()
    };
    let before = changed(&scene);
    scene.run(5);
    assert_eq!(scene.status().state, IkState::Idle);
    assert_eq!(
        arm(&scene)[1],
        rounded,
        "the rotation as it was, to the bit"
    );
    assert_eq!(changed(&scene), before, "the elbow was not written");
}

#[test]
fn a_joint_the_game_turns_is_the_new_input_of_the_blend() {
    let mut scene = arm_scene(START, |chain| chain.with_weight(0.5));
    scene.run(5);
    let before = arm(&scene);
    // Another system turns the elbow (a game's own code, or the inspector).
    let elbow = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
    let turned = Quat::from_rotation_x(0.6);
    scene.transform_mut(elbow).rotation = turned;
    scene.run(1);
    let after = arm(&scene);
    let ik_elbow = scene.cache().rotations()[1];
    // This frame's elbow is halfway between the new input and the IK pose (the cache's
    // rotations are the blend's; the unblended IK elbow is near the solved one).
    assert!(
        !same_rotation(after[1], turned, 1e-3),
        "IK still blends over it"
    );
    assert_eq!(after[1], ik_elbow);
    // And not the blend over the old input: the turn counts.
    assert!(
        !same_rotation(after[1], before[1], 1e-3),
        "the turn was ignored"
    );
    for _ in 0..20 {
        scene.run(1);
    }
    // It stays the input from then on: the blend no longer moves.
    let settled = arm(&scene);
    scene.run(5);
    assert_eq!(arm(&scene), settled);
}

/// Ends a repeatable (or not) right arm at `target` after visiting `path` first: the
/// arm's rotations.
fn visit(path: &[Vec3], target: Vec3, repeatable: bool) -> [Quat; 3] {
    let mut scene = arm_scene(path.first().copied().unwrap_or(target), |chain| {
        let chain = chain.with_iterations(100);
        if repeatable {
            chain.repeatable()
        } else {
            chain
        }
    });
    let entity = scene.targets[0];
    for point in path.iter().chain([&target]) {
        scene.transform_mut(entity).translation = *point;
        scene.run(2);
    }
    assert_eq!(scene.status().state, IkState::Converged);
    arm(&scene)
}

#[test]
fn repeatable_gives_the_same_pose_for_the_same_target_whatever_came_before() {
    let target = START;
    let detour = [
        Vec3::new(-0.3, 1.5, 0.4),
        Vec3::new(-0.6, 0.9, -0.2),
        Vec3::new(-0.2, 1.2, 0.45),
    ];
    let direct = visit(&[], target, true);
    let after_detour = visit(&detour, target, true);
    assert_eq!(direct, after_detour);
    // Solved on from the last pose, the same target ends in another pose of the
    // redundant arm: the test above could fail.
    let from_last = visit(&detour, target, false);
    assert!(
        direct
            .iter()
            .zip(&from_last)
            .any(|(a, b)| !same_rotation(*a, *b, 1e-3)),
        "the detour left no trace without the repeatable mode"
    );
}

#[test]
fn a_stiff_spine_leans_less_while_both_hands_reach() {
    let right = Vec3::new(-0.5, 1.0, 0.45);
    let left = Vec3::new(0.55, 1.25, 0.35);
    let run = |stiffness: f32| {
        let mut scene = Scene::new(&[right, left], |skeleton, targets| {
            skeleton
                .both_hands_tree(targets[0], targets[1])
                .with_iterations(50)
        });
        let ribs = scene.joint("Ribs");
        scene
            .app
            .world_mut()
            .entity_mut(ribs)
            .insert(IkJoint::default().with_stiffness(stiffness));
        let rest = scene.app.component::<Transform>(ribs).rotation;
        scene.run(10);
        let leaned = scene.app.component::<Transform>(ribs).rotation;
        (scene.status(), leaned.angle_between(rest))
    };
    let (free, free_lean) = run(0.0);
    let (stiff, stiff_lean) = run(0.8);
    assert_eq!(free.state, IkState::Converged);
    assert_eq!(stiff.state, IkState::Converged, "{stiff:?}");
    assert!(
        stiff_lean < 0.5 * free_lean,
        "stiff {stiff_lean} rad, free {free_lean} rad"
    );
    // Locked, the ribs do not turn at all.
    let (_, locked_lean) = run(1.0);
    assert_eq!(locked_lean, 0.0);
    // Out of range, the tree says why.
    let (bad, _) = run(1.5);
    assert_eq!(
        bad.state,
        IkState::Invalid(IkInvalid::InvalidParameter {
            name: "stiffness",
            requirement: "between 0 (free) and 1 (locked)",
        })
    );
}

/// The state changes observed, in order.
#[derive(Resource, Default)]
struct Seen(Vec<(Entity, IkState, IkState)>);

#[test]
fn a_state_change_triggers_one_event_on_the_chain() {
    let mut scene = arm_scene(START, |chain| chain);
    scene.app.init_resource::<Seen>();
    scene
        .app
        .add_observer(|changed: On<IkStateChanged>, mut seen: ResMut<Seen>| {
            seen.0
                .push((changed.entity, changed.previous, changed.state));
        });
    let chain = scene.ik;
    let seen = |scene: &Scene| scene.app.world().resource::<Seen>().0.clone();
    scene.run(10);
    // From Pending to the first solve's state, and on to Converged.
    let first = seen(&scene);
    assert_eq!(first[0].0, chain);
    assert_eq!(first[0].1, IkState::Pending);
    assert_eq!(first.last().unwrap().2, IkState::Converged);
    for pair in first.windows(2) {
        assert_eq!(
            pair[0].2, pair[1].1,
            "each event starts where the last ended"
        );
    }
    // Nothing changes while the hand holds the target.
    scene.run(20);
    assert_eq!(seen(&scene).len(), first.len());

    // Out of reach: the arm stretches, then says so, once.
    let target = scene.targets[0];
    scene.transform_mut(target).translation = Vec3::new(-3.0, 1.4, 0.0);
    scene.run(30);
    let far = seen(&scene);
    assert_eq!(far.last().unwrap().2, IkState::Unreachable);
    assert_eq!(
        far.iter()
            .filter(|(_, _, state)| *state == IkState::Unreachable)
            .count(),
        1
    );
    // The target goes: invalid, with the reason.
    scene.app.world_mut().despawn(target);
    scene.run(3);
    let gone = seen(&scene);
    assert_eq!(
        gone.last().unwrap(),
        &(
            chain,
            IkState::Unreachable,
            IkState::Invalid(IkInvalid::MissingTarget(target))
        )
    );
    assert_eq!(gone.len(), far.len() + 1);
    assert_eq!(scene.status().state, gone.last().unwrap().2);
}

#[test]
fn a_tree_by_name_gets_its_limits_measured_from_the_spawned_pose() {
    let mut app = common::app();
    let world = app.world_mut();
    let (robot, skeleton) = common::spawn_robot(world, Transform::default());
    // The rig spawned with its right elbow bent: that is its rest.
    let elbow = skeleton.joint(rigs::KYLE_RIGHT_ARM[1]).unwrap();
    let wrist = skeleton.joint(rigs::KYLE_RIGHT_ARM[2]).unwrap();
    let spawned = Quat::from_rotation_x(0.5);
    world.get_mut::<Transform>(elbow).unwrap().rotation = spawned;
    let forearm = world
        .get::<Transform>(wrist)
        .unwrap()
        .translation
        .normalize();
    let left_target = START * Vec3::new(-1.0, 1.0, 1.0);
    let right = world.spawn(Transform::from_translation(START)).id();
    let left = world.spawn(Transform::from_translation(left_target)).id();
    let named = |side: Side, arm: [&str; 3], effector: &str, target: Entity| {
        // The template's joints and end effector are replaced by the named ones.
        IkNamedEffector::new(arm[2], 2, effector, skeleton.hand_effector(side, 0, target))
    };
    let swing = 0.2;
    world.entity_mut(robot).insert(
        IkTreeByName::new(
            [
                named(
                    Side::Right,
                    rigs::KYLE_RIGHT_ARM,
                    rigs::KYLE_RIGHT_EFFECTOR,
                    right,
                ),
                named(
                    Side::Left,
                    rigs::KYLE_LEFT_ARM,
                    rigs::KYLE_LEFT_EFFECTOR,
                    left,
                ),
            ],
            IkTree::default().with_iterations(50),
        )
        .with_limits(IkNamedLimits::new(
            rigs::KYLE_RIGHT_ARM[1],
            IkJointLimits::cone(forearm, swing, -0.1, 0.1),
        )),
    );
    app.update();
    let tree = app
        .world()
        .get::<IkTree>(robot)
        .expect("the tree is inserted");
    assert_eq!(
        tree.effectors[0].joints,
        IkJoints::TipAndAncestors {
            tip: wrist,
            ancestors: 2
        }
    );
    assert_eq!(tree.effectors[1].target, IkTarget::Entity(left));
    let limits = *app.component::<IkJointLimits>(elbow);
    assert_eq!(limits.rest, spawned);
    app.run_frames(20);
    // The elbow stays within its cone about the spawned pose (around the identity, the
    // limits would have pulled it 0.5 rad back), and the free left arm reaches.
    let bent = app.component::<Transform>(elbow).rotation;
    assert!(bent.angle_between(spawned) <= swing + 0.1 + 1e-3);
    assert_ne!(bent, spawned, "the elbow moved within its limits");
    let cache = app.component::<bevy_jacobian_ik::IkCache>(robot);
    let (left_error, _) = cache.effector_errors().nth(1).unwrap();
    assert!(left_error < 1e-3, "{left_error}");
    assert!(common::fingertip(app.world(), &skeleton, Side::Left).distance(left_target) < 1e-3);
}

/// The right arm (ball joints, a hinge elbow) reaching for a target whose rotation turns
/// the hand by 1.2 rad about the forearm, with the wrist's twist spread half onto the forearm when
/// `spread`: the forearm's and the wrist's twists, the chain's status, and the hand's
/// rendered rotation against the target's.
fn twisted_reach(spread: bool) -> ((f32, f32), IkStatus, f32, Vec<Quat>) {
    let mut scene = arm_scene(START, |chain| {
        chain
            .with_joint_model(IkJointModel::Ball)
            .with_orientation(IkOrientation::MatchTarget { weight: 0.3 })
            .with_iterations(100)
    });
    let [_, forearm, wrist] = rigs::KYLE_RIGHT_ARM.map(|name| scene.joint(name));
    let axis = scene
        .app
        .component::<Transform>(wrist)
        .translation
        .normalize();
    // The elbow bends about an axis across the forearm only: the twist about the
    // forearm is the wrist's.
    let bend = axis.cross(Vec3::Z).normalize();
    scene
        .app
        .world_mut()
        .entity_mut(forearm)
        .insert(IkJoint::new(IkJointModel::Hinge { axis: bend }));
    // A hand pose the arm takes: its own, after turns of the shoulder and elbow and a
    // twist of the wrist about the forearm.
    let pose = [
        Quat::from_rotation_z(-0.5),
        Quat::from_axis_angle(bend, 0.6),
        Quat::from_axis_angle(axis, 1.2),
    ];
    let joints = rigs::KYLE_RIGHT_ARM.map(|name| scene.joint(name));
    for (joint, rotation) in joints.iter().zip(pose) {
        scene.transform_mut(*joint).rotation = rotation;
    }
    scene.app.update();
    let hand = scene
        .app
        .component::<GlobalTransform>(wrist)
        .compute_transform();
    let tip = scene.fingertip(Side::Right);
    for (joint, _) in joints.iter().zip(pose) {
        scene.transform_mut(*joint).rotation = Quat::IDENTITY;
    }
    let target = scene.targets[0];
    *scene.transform_mut(target) = Transform::from_translation(tip).with_rotation(hand.rotation);
    if spread {
        let twist = IkTwist::new(
            wrist,
            [IkTwistBone {
                joint: forearm,
                fraction: 0.5,
            }],
        );
        scene.app.world_mut().spawn(twist);
    }
    scene.run(10);
    let rendered = scene.app.component::<GlobalTransform>(wrist).rotation();
    let poses: Vec<Quat> = (0..30)
        .map(|_| {
            scene.run(1);
            arm(&scene)[1]
        })
        .collect();
    (
        common::forearm_and_wrist_twist(scene.app.world(), forearm, wrist),
        scene.status(),
        rendered.angle_between(hand.rotation),
        poses,
    )
}

#[test]
fn the_wrists_twist_is_spread_over_the_forearm_and_the_hand_stays_on_target() {
    let ((forearm, wrist), status, off, poses) = twisted_reach(true);
    println!(
        "spread: forearm {forearm:.3} rad, wrist {wrist:.3} rad, {status:?}, hand {off} rad off"
    );
    assert_eq!(status.state, IkState::Converged, "{status:?}");
    assert!(
        off < 2e-3,
        "the hand is {off} rad off the target's rotation"
    );
    let total = forearm + wrist;
    assert!(total.abs() > 0.05, "the reach needs a twist: {total}");
    assert!((forearm - 0.5 * total).abs() < 1e-3, "{forearm} of {total}");
    // Frame after frame, nothing builds up.
    for pose in &poses {
        assert!(common::turn_between(*pose, poses[0]) < 1e-5);
    }
    // Without the spread, the wrist carries the twist alone: the test above could fail.
    let ((forearm, wrist), status, _, _) = twisted_reach(false);
    println!("alone: forearm {forearm:.3} rad, wrist {wrist:.3} rad, {status:?}");
    assert_eq!(status.state, IkState::Converged);
    assert!(
        forearm.abs() < 1e-4 && wrist.abs() > 0.05,
        "{forearm} {wrist}"
    );
}

/// Turns the right wrist by 1.2 rad about the forearm every frame, as an animation would.
fn twist_the_wrist(mut joints: Query<(&Name, &mut Transform)>) {
    for (name, mut transform) in &mut joints {
        if name.as_str() == rigs::KYLE_RIGHT_ARM[2] {
            let axis = transform.translation.normalize();
            transform.rotation = Quat::from_axis_angle(axis, 1.2);
        }
    }
}

#[test]
fn an_animated_twist_is_spread_by_fractions_over_in_line_and_side_bones() {
    // The forearm takes 40% in line; a bone beside the wrist (a twist bone of a game rig,
    // under the forearm too) 70%; the wrist keeps the rest, and the hand does not move.
    let run = |spread: bool| {
        let mut scene = arm_scene(START, |chain| {
            let mut chain = chain;
            chain.settings.enabled = false;
            chain
        });
        scene.app.add_systems(
            PostUpdate,
            twist_the_wrist.in_set(bevy::app::AnimationSystems),
        );
        let [_, forearm, wrist] = rigs::KYLE_RIGHT_ARM.map(|name| scene.joint(name));
        let wrist_at = scene.app.component::<Transform>(wrist).translation;
        let side = scene
            .app
            .world_mut()
            .spawn((
                Transform::from_translation(wrist_at * 0.5),
                ChildOf(forearm),
            ))
            .id();
        if spread {
            scene.app.world_mut().spawn(IkTwist::new(
                wrist,
                [
                    IkTwistBone {
                        joint: forearm,
                        fraction: 0.4,
                    },
                    IkTwistBone {
                        joint: side,
                        fraction: 0.7,
                    },
                ],
            ));
        }
        scene.run(5);
        let world = scene.app.world();
        let hand = *world.get::<GlobalTransform>(wrist).unwrap();
        let twists = common::forearm_and_wrist_twist(world, forearm, wrist);
        let side_twist = {
            let rotation = world.get::<Transform>(side).unwrap().rotation;
            2.0 * Vec3::new(rotation.x, rotation.y, rotation.z)
                .dot(wrist_at.normalize())
                .atan2(rotation.w)
        };
        (hand, twists, side_twist, scene.fingertip(Side::Right))
    };
    let (hand, (forearm, wrist), side, tip) = run(true);
    let (alone, (forearm_alone, wrist_alone), _, tip_alone) = run(false);
    assert!(forearm_alone.abs() < 1e-6 && (wrist_alone - 1.2).abs() < 1e-5);
    assert!((forearm - 0.48).abs() < 1e-4, "{forearm}");
    assert!((wrist - 0.72).abs() < 1e-4, "{wrist}");
    // 70% of the twist in the world is 0.84 rad, of which the forearm under it turned
    // 0.48.
    assert!((side - (0.84 - 0.48)).abs() < 1e-4, "{side}");
    assert!(hand.rotation().angle_between(alone.rotation()) < 1e-4);
    assert!(tip.distance(tip_alone) < 1e-5);
}

/// A twist spread over bones in line along a line that bends (the elbow bent, the upper
/// arm and the forearm both in line for the wrist): each in-line bone turns about its own
/// bone and the one below takes the turn back about the bone it came in by, so the wrist
/// and the fingertip do not move.
#[test]
fn a_twist_spread_in_line_over_a_bent_elbow_moves_nothing() {
    let run = |spread: bool| {
        let mut scene = arm_scene(START, |chain| {
            let mut chain = chain;
            chain.settings.enabled = false;
            chain
        });
        let [upper, forearm, wrist] = rigs::KYLE_RIGHT_ARM.map(|name| scene.joint(name));
        let elbow = scene.app.component::<Transform>(forearm).translation;
        let bend = elbow.normalize().any_orthonormal_vector();
        // The elbow bent 0.8 rad, the wrist twisted 1.2 rad about the forearm.
        scene.app.add_systems(
            PostUpdate,
            (
                move |mut joints: Query<&mut Transform>| {
                    joints.get_mut(forearm).unwrap().rotation = Quat::from_axis_angle(bend, 0.8);
                },
                twist_the_wrist,
            )
                .in_set(bevy::app::AnimationSystems),
        );
        if spread {
            scene.app.world_mut().spawn(IkTwist::new(
                wrist,
                [(upper, 0.3), (forearm, 0.6)]
                    .map(|(joint, fraction)| IkTwistBone { joint, fraction }),
            ));
        }
        scene.run(5);
        let world = scene.app.world();
        let global = |entity| *world.get::<GlobalTransform>(entity).unwrap();
        (
            [global(upper), global(forearm), global(wrist)],
            scene.fingertip(Side::Right),
        )
    };
    let ([upper, forearm, wrist], tip) = run(true);
    let ([upper_alone, forearm_alone, wrist_alone], tip_alone) = run(false);
    // The bones in line turned...
    for (turned, alone) in [(upper, upper_alone), (forearm, forearm_alone)] {
        assert!(turned.rotation().angle_between(alone.rotation()) > 0.1);
        assert!(turned.translation().distance(alone.translation()) < 1e-6);
    }
    // ...and nothing below them moved.
    assert!(wrist.translation().distance(wrist_alone.translation()) < 1e-6);
    assert!(turn_between(wrist.rotation(), wrist_alone.rotation()) < 1e-5);
    assert!(
        tip.distance(tip_alone) < 1e-6,
        "{}",
        tip.distance(tip_alone)
    );
}

/// An upper arm's twist about its own bone, from an animation, spread over two twist
/// bones beside the elbow (as an Unreal mannequin's `upperarm_twist_01_l`): each carries
/// its fraction of it in the world, and nothing else moves. A twist naming the elbow
/// itself as a twist bone is skipped, and leaves the arm as it is.
#[test]
fn an_upper_arms_twist_about_its_own_bone_is_taken_back_by_the_bones_beside_the_elbow() {
    const TWIST: f32 = 0.9;
    let run = |spread: Option<bool>| {
        let mut scene = arm_scene(START, |chain| {
            let mut chain = chain;
            chain.settings.enabled = false;
            chain
        });
        let [upper, forearm, _] = rigs::KYLE_RIGHT_ARM.map(|name| scene.joint(name));
        let world = scene.app.world();
        let (upper_rest, elbow) = (
            world.get::<Transform>(upper).unwrap().rotation,
            world.get::<Transform>(forearm).unwrap().translation,
        );
        // The upper arm turned about its bone, after its rest, as an animation would.
        let axis = elbow.normalize();
        scene.app.add_systems(
            PostUpdate,
            (move |mut joints: Query<&mut Transform>| {
                joints.get_mut(upper).unwrap().rotation =
                    upper_rest * Quat::from_axis_angle(axis, TWIST);
            })
            .in_set(bevy::app::AnimationSystems),
        );
        let rest = Quat::from_rotation_x(0.3);
        let sides = [0.2, 0.7].map(|fraction| {
            let side = scene
                .app
                .world_mut()
                .spawn((
                    Transform::from_translation(elbow * fraction).with_rotation(rest),
                    ChildOf(upper),
                ))
                .id();
            IkTwistBone {
                joint: side,
                fraction,
            }
        });
        if let Some(good) = spread {
            let mut bones = sides.to_vec();
            if !good {
                bones.push(IkTwistBone {
                    joint: forearm,
                    fraction: 0.5,
                });
            }
            scene.app.world_mut().spawn(
                IkTwist::new(upper, bones).with_axis(IkTwistAxis::Outgoing { child: forearm }),
            );
        }
        scene.run(5);
        let world = scene.app.world();
        let local = |entity| *world.get::<Transform>(entity).unwrap();
        let turns =
            sides.map(|side| twist_about(local(side.joint).rotation * rest.inverse(), axis));
        (
            [local(upper), local(forearm)],
            turns,
            scene.fingertip(Side::Right),
        )
    };
    let (arm, turns, tip) = run(Some(true));
    let (arm_alone, turns_alone, tip_alone) = run(None);
    let (arm_skipped, turns_skipped, _) = run(Some(false));
    // Without the spread the bones turn with the upper arm, by all of its twist.
    assert!(
        turns_alone.iter().all(|turn| turn.abs() < 1e-6),
        "{turns_alone:?}"
    );
    // With it, each turns back what it does not carry: 80% and 30% of the twist.
    for (turn, fraction) in turns.into_iter().zip([0.2, 0.7]) {
        assert!(
            (turn - (fraction - 1.0) * TWIST).abs() < 1e-5,
            "{turn} for the fraction {fraction}"
        );
    }
    assert_eq!(arm, arm_alone);
    assert_eq!(tip, tip_alone);
    assert_eq!((arm_skipped, turns_skipped), (arm_alone, turns_alone));
}

#[test]
fn a_tree_edited_into_an_error_and_mended_solves_on() {
    use bevy_jacobian_ik::kyle::WRIST_TO_RIBS;
    let right = Vec3::new(-0.5, 1.0, 0.45);
    let left = Vec3::new(0.55, 1.25, 0.35);
    let mut scene = Scene::new(&[right, left], |skeleton, targets| {
        IkTree::new([
            skeleton.hand_effector(Side::Right, 2, targets[0]),
            skeleton.hand_effector(Side::Left, 2, targets[1]),
        ])
    });
    scene.run(3);
    let pole = scene
        .app
        .world_mut()
        .spawn(Transform::from_xyz(-0.4, 1.0, 1.0))
        .id();
    // More joints (down from the ribs) and a pole on a joint the effector does not have:
    // the joints resolve, then the pole fails.
    let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
    {
        let mut tree = scene.ik_mut::<IkTree>();
        tree.effectors[0].joints = IkJoints::TipAndAncestors {
            tip: wrist,
            ancestors: WRIST_TO_RIBS,
        };
        tree.effectors[0].pole = Some(IkPole {
            entity: pole,
            joint: 99,
        });
    }
    scene.run(2);
    assert!(matches!(
        scene.status().state,
        IkState::Invalid(IkInvalid::InvalidParameter {
            name: "pole joint",
            ..
        })
    ));
    // Mended: the same joints, a pole on the elbow.
    scene.ik_mut::<IkTree>().effectors[0].pole = Some(IkPole {
        entity: pole,
        joint: 3,
    });
    scene.run(20);
    scene.assert_state(IkState::Converged);
    assert!(scene.all_transforms_finite());
}

/// The right arm's joint translations.
fn arm_translations(scene: &Scene) -> [Vec3; 3] {
    arm_transforms(scene).map(|transform| transform.translation)
}

/// The world position of a Kyle joint.
fn joint_position(scene: &Scene, name: &str) -> Vec3 {
    scene
        .app
        .component::<GlobalTransform>(scene.joint(name))
        .translation()
}

#[test]
fn a_stretching_two_bone_arm_writes_longer_bones_and_gives_them_back() {
    let stretch = IkMethod::TwoBone {
        soft: 0.0,
        stretch: 0.15,
    };
    // Where the straight arm reaches: a target far away, without stretch.
    let far = Vec3::new(-4.0, 1.6, 1.5);
    let mut straight = arm_scene(far, |chain| {
        chain.with_method(IkMethod::TwoBone {
            soft: 0.0,
            stretch: 0.0,
        })
    });
    straight.run(3);
    let shoulder = joint_position(&straight, rigs::KYLE_RIGHT_ARM[0]);
    let reach = straight.fingertip(Side::Right).distance(shoulder);
    let direction = (straight.fingertip(Side::Right) - shoulder).normalize();
    let finger = rigs::KYLE_RIGHT_EFFECTOR;
    let finger_rest = straight
        .app
        .world()
        .get::<Transform>(straight.joint(finger))
        .copied();

    let beyond = shoulder + direction * reach * 1.06;
    let mut scene = arm_scene(beyond, |chain| chain.with_method(stretch));
    let rest = arm_translations(&scene);
    scene.run(3);
    assert_eq!(scene.status().state, IkState::Converged);
    let missed = scene.fingertip(Side::Right).distance(beyond);
    assert!(missed < 1e-4, "{missed}");
    // The upper arm (the elbow's translation) and the forearm (the wrist's) by the same
    // factor, more than the 6% the reach grew (the hand keeps its size); the shoulder
    // and the fingers as they were.
    let stretched = arm_translations(&scene);
    let upper = stretched[1].length() / rest[1].length();
    let lower = stretched[2].length() / rest[2].length();
    assert!((upper - lower).abs() < 1e-5, "{upper} {lower}");
    assert!(upper > 1.06 && upper < 1.15, "{upper}");
    assert_eq!(stretched[0], rest[0]);
    let finger_now = scene
        .app
        .world()
        .get::<Transform>(scene.joint(finger))
        .copied();
    assert_eq!(finger_now, finger_rest);
    // Held there, the stretch does not build up frame after frame.
    scene.run(50);
    assert_eq!(arm_translations(&scene), stretched);
    assert_eq!(scene.status().state, IkState::Converged);

    // Within reach again, the bones are the input's, exactly.
    scene.transform_mut(scene.targets[0]).translation = START;
    scene.run(3);
    assert_eq!(arm_translations(&scene), rest);
    assert!(scene.fingertip(Side::Right).distance(START) < 1e-4);

    // Too far even stretched: the bones stop at 1.15 and the status says so.
    scene.transform_mut(scene.targets[0]).translation = shoulder + direction * reach * 1.5;
    scene.run(3);
    assert_eq!(scene.status().state, IkState::Unreachable);
    let upper = arm_translations(&scene)[1].length() / rest[1].length();
    assert!((upper - 1.15).abs() < 1e-5, "{upper}");

    // Half weight: halfway between the input's bones and the stretched ones, and so it
    // stays.
    scene.transform_mut(scene.targets[0]).translation = beyond;
    scene.ik_mut::<IkChain>().settings.weight = 0.5;
    scene.run(3);
    let half = arm_translations(&scene);
    scene.run(20);
    assert_eq!(arm_translations(&scene), half);
    for ((h, r), s) in half.iter().zip(&rest).zip(&stretched) {
        assert!(h.distance(r.lerp(*s, 0.5)) < 1e-6, "{h} {r} {s}");
    }

    // Another method stretches nothing: the bones go back to the input's.
    scene.ik_mut::<IkChain>().settings.weight = 1.0;
    scene.run(2);
    assert_eq!(arm_translations(&scene), stretched);
    scene.ik_mut::<IkChain>().settings.method = IkMethod::default();
    scene.run(2);
    assert_eq!(arm_translations(&scene), rest);

    // Another joint list while stretched (the clavicle added, then taken out again):
    // the stretched bones do not become the input, and within reach they come back.
    scene.ik_mut::<IkChain>().settings.method = stretch;
    scene.run(2);
    assert_eq!(arm_translations(&scene), stretched);
    let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
    for ancestors in [3, 2] {
        scene.ik_mut::<IkChain>().effector.joints = IkJoints::TipAndAncestors {
            tip: wrist,
            ancestors,
        };
        scene.run(2);
    }
    scene.transform_mut(scene.targets[0]).translation = START;
    scene.run(3);
    assert_eq!(arm_translations(&scene), rest);
    // (The clavicle keeps the turn it took while in the list, as any joint a solve
    // leaves does: the same target is now another stretch away.)
    scene.transform_mut(scene.targets[0]).translation = beyond;
    scene.run(3);
    assert_eq!(scene.status().state, IkState::Converged);

    // Switched off while stretched, or gone invalid: the bones are given back (nothing
    // else would: animation seldom keys translations), the rotations left as they are.
    let long = arm_translations(&scene);
    assert!(long[1].length() > rest[1].length() * 1.01);
    let rotations = arm_transforms(&scene).map(|transform| transform.rotation);
    scene.ik_mut::<IkChain>().settings.enabled = false;
    scene.run(2);
    assert_eq!(scene.status().state, IkState::Disabled);
    assert_eq!(arm_translations(&scene), rest);
    assert_eq!(
        arm_transforms(&scene).map(|transform| transform.rotation),
        rotations
    );
    scene.ik_mut::<IkChain>().settings.enabled = true;
    scene.run(3);
    assert_eq!(arm_translations(&scene), long);
    // A bone something else set since (a game's own stretch) is left as it set it.
    let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
    let set = long[2] * 1.01;
    scene.transform_mut(wrist).translation = set;
    scene.ik_mut::<IkChain>().settings.enabled = false;
    scene.run(2);
    assert_eq!(arm_translations(&scene), [rest[0], rest[1], set]);
    scene.transform_mut(wrist).translation = rest[2];
    scene.ik_mut::<IkChain>().settings.enabled = true;
    scene.run(3);
    assert_eq!(arm_translations(&scene), long);
    scene.ik_mut::<IkChain>().settings.tolerance = -1.0;
    scene.run(2);
    assert!(matches!(scene.status().state, IkState::Invalid(_)));
    assert_eq!(arm_translations(&scene), rest);
    assert!(scene.all_transforms_finite());
    // And when the chain is removed.
    scene.ik_mut::<IkChain>().settings.tolerance = 1e-3;
    scene.run(3);
    assert_eq!(arm_translations(&scene), long);
    let ik = scene.ik;
    scene.app.world_mut().entity_mut(ik).remove::<IkChain>();
    scene.run(1);
    assert_eq!(arm_translations(&scene), rest);
}

#[test]
fn a_joint_taken_out_of_a_stretched_limb_gets_its_bone_back() {
    let stretch = IkMethod::TwoBone {
        soft: 0.0,
        stretch: 0.15,
    };
    // Where the straight arm reaches: a target far away, without stretch.
    let mut straight = arm_scene(Vec3::new(-4.0, 1.6, 1.5), |chain| {
        chain.with_method(IkMethod::TwoBone {
            soft: 0.0,
            stretch: 0.0,
        })
    });
    straight.run(3);
    let shoulder = joint_position(&straight, rigs::KYLE_RIGHT_ARM[0]);
    let reach = straight.fingertip(Side::Right) - shoulder;
    let beyond = shoulder + reach * 1.06;
    // The wrist taken out of the list by a method that stretches nothing, or by one that
    // cannot stretch the shorter list (the effector then hangs on the limb's lower
    // joint: invalid).
    for method in [IkMethod::default(), stretch] {
        let mut scene = arm_scene(beyond, |chain| chain.with_method(stretch));
        let rest = arm_translations(&scene);
        scene.run(3);
        assert_eq!(scene.status().state, IkState::Converged);
        let stretched = arm_translations(&scene);
        assert!(stretched[2].length() > rest[2].length() * 1.05);
        let (forearm, wrist) = (
            scene.joint(rigs::KYLE_RIGHT_ARM[1]),
            scene.joint(rigs::KYLE_RIGHT_ARM[2]),
        );
        let mut chain = scene.ik_mut::<IkChain>();
        chain.settings.method = method;
        chain.effector.joints = IkJoints::TipAndAncestors {
            tip: forearm,
            ancestors: 1,
        };
        scene.run(2);
        let now = arm_translations(&scene);
        // The wrist (which held the stretched forearm's length) is given its bone back;
        // the elbow, still listed, too where the stretch no longer runs.
        assert_eq!(now[2], rest[2], "{method:?}");
        assert_eq!(now[1], rest[1], "{method:?}");
        assert_eq!(now[0], rest[0]);
        assert!(scene.all_transforms_finite());
        // Given back once: the wrist set to the stretched length again (by the game) keeps
        // it.
        scene.transform_mut(wrist).translation = stretched[2];
        scene.run(2);
        assert_eq!(arm_translations(&scene)[2], stretched[2], "{method:?}");
    }
}

#[test]
fn a_stretch_needs_the_joint_that_ends_the_lower_bone() {
    // Shoulder and elbow only, the wrist the end effector: the forearm is the effector's
    // offset, which the plugin cannot lengthen.
    let mut scene = Scene::new(&[START], |skeleton, targets| {
        IkChain::new(
            IkJoints::TipAndAncestors {
                tip: skeleton.joint(rigs::KYLE_RIGHT_ARM[1]).unwrap(),
                ancestors: 1,
            },
            skeleton.joint(rigs::KYLE_RIGHT_ARM[2]).unwrap(),
            targets[0],
        )
        .with_method(IkMethod::TwoBone {
            soft: 0.0,
            stretch: 0.1,
        })
    });
    let before = (arm(&scene), arm_translations(&scene));
    scene.run(3);
    assert!(
        matches!(
            scene.status().state,
            IkState::Invalid(IkInvalid::InvalidParameter {
                name: "stretch",
                ..
            })
        ),
        "{:?}",
        scene.status()
    );
    assert_eq!((arm(&scene), arm_translations(&scene)), before);
    // Without the stretch the same chain solves.
    scene.ik_mut::<IkChain>().settings.method = IkMethod::TwoBone {
        soft: 0.0,
        stretch: 0.0,
    };
    scene.run(3);
    assert_eq!(scene.status().state, IkState::Converged);
}

#[test]
fn a_pole_on_each_elbow_gives_the_both_hands_tree_its_arms_as_two_bone_limbs() {
    let upper_arms = [rigs::KYLE_RIGHT_ARM[0], rigs::KYLE_LEFT_ARM[0]];
    let clavicles = upper_arms.map(|name| rigs::kyle_joint(name).unwrap().parent.unwrap());
    // Placeholders: the targets go where the arms reach once the scene stands (a frame
    // with the tree off, for the joints' world positions).
    let mut scene = Scene::new(&[Vec3::ZERO, Vec3::ZERO], |skeleton, targets| {
        let mut tree = skeleton
            .both_hands_tree(targets[0], targets[1])
            .with_method(IkMethod::TwoBone {
                soft: 0.0,
                stretch: 0.0,
            });
        tree.settings.enabled = false;
        tree
    });
    scene.run(1);
    let shoulders = upper_arms.map(|name| joint_position(&scene, name));
    let targets = [
        shoulders[0] + Vec3::new(-0.2, -0.3, 0.25),
        shoulders[1] + Vec3::new(0.15, -0.2, 0.3),
    ];
    for (target, position) in scene.targets.clone().into_iter().zip(targets) {
        scene.transform_mut(target).translation = position;
    }
    // Clavicles, ribs, upper arms, forearms, wrists.
    let joints = [
        clavicles[0],
        clavicles[1],
        "Ribs",
        upper_arms[0],
        upper_arms[1],
    ]
    .into_iter()
    .chain([rigs::KYLE_RIGHT_ARM[1], rigs::KYLE_LEFT_ARM[1]])
    .chain([rigs::KYLE_RIGHT_ARM[2], rigs::KYLE_LEFT_ARM[2]]);
    let rotations = |scene: &Scene| -> Vec<Quat> {
        joints
            .clone()
            .map(|name| rotation_of(scene, name))
            .collect()
    };
    let rest = rotations(&scene);
    let poles = shoulders.map(|shoulder| {
        scene
            .app
            .world_mut()
            .spawn(Transform::from_translation(
                shoulder + Vec3::new(0.0, -0.3, -0.5),
            ))
            .id()
    });
    {
        let mut tree = scene.ik_mut::<IkTree>();
        tree.settings.enabled = true;
        for (effector, pole) in tree.effectors.iter_mut().zip(poles) {
            // Joint 3 of ribs, clavicle, upper arm, forearm, wrist: the elbow.
            effector.pole = Some(IkPole {
                entity: pole,
                joint: 3,
            });
        }
    }
    scene.run(2);
    scene.assert_state(IkState::Converged);
    for (side, target) in [Side::Right, Side::Left].into_iter().zip(targets) {
        let reached = scene.fingertip(side).distance(target);
        assert!(reached < 1e-3, "{side:?}: {reached}");
    }
    let now = rotations(&scene);
    // The clavicles, the ribs and the wrists hold; the upper arms and forearms moved.
    for i in [0, 1, 2, 7, 8] {
        assert!(common::turn_between(now[i], rest[i]) < 1e-6, "joint {i}");
    }
    for i in 3..7 {
        assert!(now[i].angle_between(rest[i]) > 1e-2, "joint {i}");
    }
    // Each elbow on its pole's side of the line from its shoulder to its target.
    let elbows =
        [rigs::KYLE_RIGHT_ARM[1], rigs::KYLE_LEFT_ARM[1]].map(|name| joint_position(&scene, name));
    for k in 0..2 {
        let axis = (targets[k] - shoulders[k]).normalize();
        let across = |v: Vec3| v - axis * axis.dot(v);
        let pole = shoulders[k] + Vec3::new(0.0, -0.3, -0.5);
        assert!(across(elbows[k] - shoulders[k]).dot(across(pole - shoulders[k])) > 0.0);
    }
}

/// The local rotation of a Kyle joint.
fn rotation_of(scene: &Scene, name: &str) -> Quat {
    scene.app.component::<Transform>(scene.joint(name)).rotation
}
