//! Solves that depend on each other: an arm chain whose shoulder hangs below a spine
//! chain is solved after it, from the pose the spine wrote this frame, so both statuses
//! are true of the rendered pose, frame after frame; two chains on the same joints do not
//! take turns.

mod common;

use bevy::prelude::*;
use bevy_jacobian_ik::kyle::{KyleSkeleton, Side};
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{IkDriven, IkInvalid};
use common::{Path, TestApp, fingertip, spawn_robot};

/// Where `Ribs` stands in the rest pose (the robot at the origin), and the neck's
/// distance from it.
const RIBS: Vec3 = Vec3::new(0.0, 1.14, 0.03);
const NECK: Vec3 = Vec3::new(0.0, 1.54, -0.01);

/// A neck target that sways on the sphere the neck can reach from the ribs.
fn neck_path(frame: u32) -> Vec3 {
    let t = frame as f32 * 0.05;
    let direction = Vec3::new(0.25 * t.sin(), 1.0, -0.1 + 0.1 * t.cos()).normalize();
    RIBS + direction * RIBS.distance(NECK)
}

/// A hand target that circles in front of the right shoulder.
fn hand_path(frame: u32) -> Vec3 {
    let t = frame as f32 * 0.07;
    Vec3::new(-0.42, 1.12, 0.28) + Vec3::new(t.cos(), t.sin(), 0.0) * 0.05
}

#[test]
fn an_arm_on_a_spine_chain_is_solved_from_the_spine_it_hangs_from() {
    let mut app = common::app();
    let world = app.world_mut();
    let (_, skeleton) = spawn_robot(world, Transform::default());
    let ribs = skeleton.joint("Ribs").unwrap();
    let neck = skeleton.joint("Neck").unwrap();
    let neck_target = world
        .spawn((Transform::from_translation(neck_path(0)), Path(neck_path)))
        .id();
    let spine = world
        .spawn(IkChain::new([ribs], neck, neck_target).with_joint_model(IkJointModel::Ball))
        .id();
    let hand_target = world
        .spawn((Transform::from_translation(hand_path(0)), Path(hand_path)))
        .id();
    let arm = world.spawn(skeleton.right_arm_chain(hand_target)).id();

    let mut worst = 0.0f32;
    for frame in 0..120 {
        app.update();
        let world = app.world();
        let status = |entity| *world.get::<IkStatus>(entity).unwrap();
        let at = |entity| world.get::<Transform>(entity).unwrap().translation;
        let hand = fingertip(world, &skeleton, Side::Right).distance(at(hand_target));
        let head = world
            .get::<GlobalTransform>(neck)
            .unwrap()
            .translation()
            .distance(at(neck_target));
        let (arm_status, spine_status) = (status(arm), status(spine));
        if frame == 0 {
            // The joints are marked with their solve at the end of the first frame; from
            // the second on, the arm waits for the spine.
            continue;
        }
        // Each status is measured on the pose that is rendered.
        assert!(
            (arm_status.error - hand).abs() < 1e-4,
            "frame {frame}: the arm says {} m, its hand is {hand} m off",
            arm_status.error
        );
        assert!(
            (spine_status.error - head).abs() < 1e-4,
            "frame {frame}: the spine says {} m, its neck is {head} m off",
            spine_status.error
        );
        if frame >= 10 {
            assert_eq!(arm_status.state, IkState::Converged, "frame {frame}");
            assert_eq!(spine_status.state, IkState::Converged, "frame {frame}");
            worst = worst.max(hand);
        }
    }
    // The ribs really turned under the arm, and the arm kept up.
    let turned = app
        .component::<Transform>(ribs)
        .rotation
        .angle_between(Quat::IDENTITY);
    assert!(turned > 0.05, "the ribs turned {turned} rad");
    assert!(worst < 1e-3, "the hand was {worst} m off at worst");
    // Each chain's joints say who turns them.
    let owner = |entity| app.world().get::<IkDriven>(entity).map(IkDriven::owner);
    assert_eq!(owner(ribs), Some(spine));
    assert_eq!(
        owner(skeleton.joint("Right_Upper_Arm_Joint_01").unwrap()),
        Some(arm)
    );
}

#[test]
fn two_chains_on_the_same_joints_do_not_take_turns() {
    let mut app = common::app();
    let world = app.world_mut();
    let (_, skeleton) = spawn_robot(world, Transform::default());
    let near = world.spawn(Transform::from_xyz(-0.42, 1.12, 0.28)).id();
    let far = world.spawn(Transform::from_xyz(-0.55, 1.0, 0.1)).id();
    let first = world.spawn(skeleton.right_arm_chain(near)).id();
    let second = world.spawn(skeleton.right_arm_chain(far)).id();
    app.update();
    app.update();
    let mut previous = fingertip(app.world(), &skeleton, Side::Right);
    for frame in 0..20 {
        app.update();
        let world = app.world();
        let tip = fingertip(world, &skeleton, Side::Right);
        assert!(
            tip.distance(previous) < 1e-5,
            "frame {frame}: the hand moved {} m",
            tip.distance(previous)
        );
        previous = tip;
        let (a, b) = (
            world.get::<IkStatus>(first).unwrap(),
            world.get::<IkStatus>(second).unwrap(),
        );
        // One keeps the arm and is true of it; the other says why it does not.
        let (keeper, other, target) = match (a.state, b.state) {
            (IkState::Converged, IkState::Invalid(IkInvalid::SharedJoint(..))) => (a, b, near),
            (IkState::Invalid(IkInvalid::SharedJoint(..)), IkState::Converged) => (b, a, far),
            states => panic!("frame {frame}: {states:?}"),
        };
        let other_target = if target == near { far } else { near };
        let target = world.get::<Transform>(target).unwrap().translation;
        assert!((keeper.error - tip.distance(target)).abs() < 1e-4);
        assert!(matches!(
            other.state,
            IkState::Invalid(IkInvalid::SharedJoint(..))
        ));
        // The one without the arm says how far the hand is from its own target (not
        // an error left from a frame it solved in, which would look like success).
        let other_target = world.get::<Transform>(other_target).unwrap().translation;
        assert!(
            (other.error - tip.distance(other_target)).abs() < 1e-4,
            "frame {frame}: {} against {}",
            other.error,
            tip.distance(other_target)
        );
    }
}

/// An app with one robot at the origin and Scene1's right-arm chain reaching for a
/// target in front of the right shoulder: the robot's skeleton, the target and the chain.
fn arm_chain() -> (App, KyleSkeleton, Entity, Entity) {
    let mut app = common::app();
    let world = app.world_mut();
    let (_, skeleton) = spawn_robot(world, Transform::default());
    let target = world.spawn(Transform::from_xyz(-0.42, 1.12, 0.28)).id();
    let chain = world.spawn(skeleton.right_arm_chain(target)).id();
    (app, skeleton, target, chain)
}

#[test]
fn a_removed_chain_leaves_no_status_cache_or_marks() {
    let (mut app, skeleton, _, chain) = arm_chain();
    app.run_frames(3);
    let shoulder = skeleton.joint("Right_Upper_Arm_Joint_01").unwrap();
    assert_eq!(
        app.world().get::<IkDriven>(shoulder).map(IkDriven::owner),
        Some(chain)
    );
    app.world_mut().entity_mut(chain).remove::<IkChain>();
    app.update();
    let world = app.world();
    assert!(world.get::<IkStatus>(chain).is_none(), "a stale status");
    assert!(world.get::<bevy_jacobian_ik::IkCache>(chain).is_none());
    assert!(world.get::<IkDriven>(shoulder).is_none());
}

#[test]
fn a_disabled_chain_lets_its_joints_go_to_the_one_that_takes_over() {
    // The demo's switch to both hands: the arm's chain is disabled and a tree over both
    // arms takes over. The tree solves the arm the chain let go (it was reported as
    // sharing the chain's joints); the chain, enabled again, finds the arm taken.
    let (mut app, skeleton, right, chain) = arm_chain();
    let left = app
        .world_mut()
        .spawn(Transform::from_xyz(0.4, 1.2, 0.3))
        .id();
    app.run_frames(3);
    let state = |app: &App, entity: Entity| app.component::<IkStatus>(entity).state;
    assert_eq!(state(&app, chain), IkState::Converged);
    app.component_mut::<IkChain>(chain).settings.enabled = false;
    let tree = app
        .world_mut()
        .spawn(skeleton.both_hands_tree(right, left))
        .id();
    app.run_frames(6);
    assert_eq!(state(&app, chain), IkState::Disabled);
    assert_eq!(state(&app, tree), IkState::Converged);
    let hands = [Side::Right, Side::Left].map(|side| fingertip(app.world(), &skeleton, side));
    let targets = [right, left].map(|t| app.component::<Transform>(t).translation);
    assert!(hands[0].distance(targets[0]) < 1e-3 && hands[1].distance(targets[1]) < 1e-3);
    let shoulder = skeleton.joint("Right_Upper_Arm_Joint_01").unwrap();
    assert_eq!(
        app.world().get::<IkDriven>(shoulder).map(IkDriven::owner),
        Some(tree)
    );

    app.component_mut::<IkChain>(chain).settings.enabled = true;
    app.run_frames(2);
    assert!(matches!(
        state(&app, chain),
        IkState::Invalid(IkInvalid::SharedJoint(_, owner)) if owner == tree
    ));
    assert_eq!(state(&app, tree), IkState::Converged);
}

#[test]
fn an_edited_chain_marks_the_joints_it_now_turns_and_no_others() {
    // The marks follow the joint list: one more ancestor is marked, one less is let go.
    let (mut app, skeleton, _, chain) = arm_chain();
    let names = [
        "Right_Shoulder_Joint_01",
        "Right_Upper_Arm_Joint_01",
        "Right_Forearm_Joint_01",
        "Right_Wrist_Joint_01",
    ];
    let joints = names.map(|name| skeleton.joint(name).unwrap());
    let marked = |app: &App| {
        joints.map(|joint| app.world().get::<IkDriven>(joint).map(IkDriven::owner) == Some(chain))
    };
    app.run_frames(3);
    assert_eq!(marked(&app), [false, true, true, true]);
    for (ancestors, expected) in [
        (3, [true, true, true, true]),
        (1, [false, false, true, true]),
        (2, [false, true, true, true]),
    ] {
        app.component_mut::<IkChain>(chain).effector.joints = IkJoints::TipAndAncestors {
            tip: joints[3],
            ancestors,
        };
        app.run_frames(2);
        assert_eq!(marked(&app), expected, "{ancestors} ancestors");
        let status = app.component::<IkStatus>(chain);
        assert!(!matches!(status.state, IkState::Invalid(_)), "{status:?}");
    }
}
