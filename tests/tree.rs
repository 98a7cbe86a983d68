//! Headless app tests of `IkTree`: both of Kyle's hands on targets, sharing the ribs,
//! with weights, separate roots, limits and bad input.

mod common;

use bevy::prelude::*;
use bevy_jacobian_ik::IkInvalid;
use bevy_jacobian_ik::jacobian_ik::{JointModel, rigs};
use bevy_jacobian_ik::kyle::{KyleSkeleton, Side};
use bevy_jacobian_ik::prelude::*;
use common::{Scene, TestApp, fingertip, spawn_robot};

const RIGHT: Vec3 = Vec3::new(-0.45, 1.1, 0.25);
const LEFT: Vec3 = Vec3::new(0.4, 1.2, 0.3);

fn hand(skeleton: &KyleSkeleton, right: bool, ancestors: u32, target: Entity) -> IkEffector {
    let side = if right { Side::Right } else { Side::Left };
    skeleton.hand_effector(side, ancestors, target)
}

/// Both hands as a tree: each wrist and its `ancestors` nearest ancestors.
fn hands_tree(skeleton: &KyleSkeleton, ancestors: u32, targets: &[Entity]) -> IkTree {
    IkTree::new([
        hand(skeleton, true, ancestors, targets[0]),
        hand(skeleton, false, ancestors, targets[1]),
    ])
    .with_iterations(30)
}

fn scene(ancestors: u32, targets: [Vec3; 2]) -> Scene {
    Scene::new(&targets, |skeleton, targets| {
        hands_tree(skeleton, ancestors, targets)
    })
}

/// A point `beyond` metres further out to the side than the right arm reaches from its
/// shoulder.
fn beyond_right_reach(beyond: f32) -> Vec3 {
    let arm = rigs::kyle_right_arm(JointModel::Ball);
    let shoulder = arm.joint_positions()[0];
    shoulder + Vec3::new(-(arm.reach(0) + beyond), 0.0, 0.0)
}

impl Scene {
    fn tree_mut(&mut self) -> Mut<'_, IkTree> {
        self.ik_mut()
    }

    fn errors(&self) -> Vec<f32> {
        self.cache().effector_errors().map(|(d, _)| d).collect()
    }

    /// The rendered (propagated) fingertips, right then left.
    fn fingertips(&self) -> [Vec3; 2] {
        [Side::Right, Side::Left].map(|side| self.fingertip(side))
    }

    fn target(&self, index: usize) -> Vec3 {
        let target = self.targets[index];
        self.app.component::<Transform>(target).translation
    }

    /// Runs `frames` frames; in each one whose status is converged, the rendered hands are
    /// on `targets` (1 mm). Returns how many frames were.
    fn run_checking_converged_hands(&mut self, frames: u32, targets: [Vec3; 2]) -> u32 {
        let mut converged_frames = 0;
        for _ in 0..frames {
            self.app.update();
            if self.status().state == IkState::Converged {
                converged_frames += 1;
                let tips = self.fingertips();
                assert!(tips[0].distance(targets[0]) < 1e-3, "{tips:?}");
                assert!(tips[1].distance(targets[1]) < 1e-3, "{tips:?}");
            }
        }
        converged_frames
    }

    /// Every skeleton joint's local rotation.
    fn rotations(&self) -> Vec<Quat> {
        self.skeleton
            .joints()
            .map(|(_, joint)| self.app.component::<Transform>(joint).rotation)
            .collect()
    }
}

#[test]
fn both_hands_reach_their_targets_with_the_ribs_shared() {
    let mut scene = scene(4, [RIGHT, LEFT]);
    scene.run(5);
    assert_eq!(scene.status().state, IkState::Converged);
    let tips = scene.fingertips();
    assert!(tips[0].distance(RIGHT) < 1e-3, "{tips:?}");
    assert!(tips[1].distance(LEFT) < 1e-3, "{tips:?}");
    assert!(scene.errors().iter().all(|e| *e < 1e-3));
    // Ribs, both shoulders, both arms: nine joints, the shared ribs first, once.
    let ribs = scene.joint("Ribs");
    let joints = scene.cache().joints();
    assert_eq!(joints.len(), 9);
    assert_eq!(joints[0], ribs);
    assert_eq!(joints.iter().filter(|j| **j == ribs).count(), 1);

    // Moving targets are followed in the frame they move.
    fn right_path(frame: u32) -> Vec3 {
        RIGHT + Vec3::new(0.05, 0.08, 0.0) * (frame as f32 / 20.0).sin()
    }
    fn left_path(frame: u32) -> Vec3 {
        LEFT + Vec3::new(0.0, -0.06, 0.06) * (frame as f32 / 15.0).sin()
    }
    scene.set_path(0, right_path);
    scene.set_path(1, left_path);
    for _ in 0..60 {
        scene.app.update();
        let tips = scene.fingertips();
        for (k, tip) in tips.iter().enumerate() {
            assert!(tip.distance(scene.target(k)) < 1e-3, "hand {k}: {tips:?}");
        }
    }
}

#[test]
fn the_ribs_lean_to_reach_further_than_the_arm() {
    // 8 cm beyond the right arm's reach, out to the side: the ribs lean over while the
    // left hand holds its place.
    let far = beyond_right_reach(0.08);
    let left_rest = {
        let tree = rigs::kyle_arms_tree(JointModel::Ball, true);
        tree.effector_position(1)
    };
    let mut scene = scene(4, [far, left_rest]);
    scene.tree_mut().settings.joint_model = IkJointModel::Ball;
    scene.run(10);
    scene.assert_state(IkState::Converged);
    let ribs = scene.joint("Ribs");
    let rotation = scene.app.component::<Transform>(ribs).rotation;
    assert!(rotation.angle_between(Quat::IDENTITY) > 0.1);

    // With the arms alone (two ancestors each) the right hand stops short, and the left
    // hand still gets where it should: separate roots are solved separately.
    let mut scene = self::scene(2, [far, LEFT]);
    scene.tree_mut().settings.joint_model = IkJointModel::Ball;
    scene.run(10);
    assert_eq!(scene.status().state, IkState::Unreachable);
    let errors = scene.errors();
    assert!(errors[0] > 0.05 && errors[1] < 1e-3, "{errors:?}");
    assert_eq!(scene.cache().joints().len(), 6);
}

#[test]
fn the_heavier_hand_gets_closer_when_both_cannot() {
    let apart = [Vec3::new(-1.3, 1.3, 0.3), Vec3::new(1.2, 1.3, 0.3)];
    let errors = |right: f32, left: f32| {
        let mut scene = scene(4, apart);
        scene.tree_mut().effectors[0].weight = right;
        scene.tree_mut().effectors[1].weight = left;
        scene.run(20);
        assert_eq!(scene.status().state, IkState::Unreachable);
        scene.errors()
    };
    let right_heavy = errors(1.0, 0.2);
    let left_heavy = errors(0.2, 1.0);
    assert!(
        right_heavy[0] < left_heavy[0],
        "{right_heavy:?} {left_heavy:?}"
    );
    assert!(
        left_heavy[1] < right_heavy[1],
        "{right_heavy:?} {left_heavy:?}"
    );
}

#[test]
fn limits_on_a_shared_joint_hold() {
    let targets = [Vec3::new(-0.9, 1.2, 0.2), Vec3::new(0.9, 1.0, 0.2)];
    // Unlimited, the ribs turn further than the limit below allows.
    let mut scene = scene(4, targets);
    let ribs = scene.joint("Ribs");
    scene.run(20);
    let free = scene.app.component::<Transform>(ribs).rotation;
    assert!(free.angle_between(Quat::IDENTITY) > 0.2, "{free}");

    let mut scene = self::scene(4, targets);
    let limits = IkJointLimits::cone(Vec3::Y, 0.1, -0.1, 0.1);
    scene.app.world_mut().entity_mut(ribs).insert(limits);
    let limits = bevy_jacobian_ik::jacobian_ik::JointLimits::from(limits);
    let model = JointModel::Adaptive;
    for _ in 0..20 {
        scene.app.update();
        let rotation = scene.app.component::<Transform>(ribs).rotation;
        assert!(limits.contains(model, rotation), "{rotation}");
    }
    // Targets the hands reach with the ribs inside their limits are still reached.
    let [right, left] = [scene.targets[0], scene.targets[1]];
    scene.transform_mut(right).translation = RIGHT;
    scene.transform_mut(left).translation = LEFT;
    scene.run(10);
    assert_eq!(scene.status().state, IkState::Converged);
    let tips = scene.fingertips();
    assert!(tips[0].distance(RIGHT) < 1e-3 && tips[1].distance(LEFT) < 1e-3);
}

#[test]
fn effectors_whose_joints_start_at_different_depths_share_the_joints_above() {
    // The right hand lists the ribs; the left lists only its arm, whose parent (the
    // shoulder) hangs under the ribs. When the ribs lean for the right hand, the left
    // arm moves with them, and the left hand must still end on its target.
    let far = beyond_right_reach(0.08);
    let mut scene = scene(4, [far, LEFT]);
    if let IkJoints::TipAndAncestors { ancestors, .. } = &mut scene.tree_mut().effectors[1].joints {
        *ancestors = 2;
    }
    // Whenever the status says converged, the rendered hands (through the real
    // hierarchy) are on their targets: a left arm solved on a stale shoulder would be
    // carried off by the lean written in the same frame.
    let converged_frames = scene.run_checking_converged_hands(10, [far, LEFT]);
    assert!(converged_frames > 0);
    assert_eq!(scene.status().state, IkState::Converged);
    let ribs = scene.joint("Ribs");
    let rotation = scene.app.component::<Transform>(ribs).rotation;
    assert!(rotation.angle_between(Quat::IDENTITY) > 0.1);
    // Ribs, right shoulder and arm, left arm: the left shoulder is not a joint.
    assert_eq!(scene.cache().joints().len(), 8);
}

#[test]
fn an_effector_below_another_effectors_joints_moves_with_them() {
    // The first effector lists only the ribs, but its fingertip hangs below the right
    // arm, which the second effector (weight 0) lists: the fingertip moves with the arm's
    // joints too, and reaches a target the ribs alone could not bring it to.
    let mut scene = scene(4, [RIGHT, LEFT]);
    let ribs = scene.joint("Ribs");
    let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
    {
        let mut tree = scene.tree_mut();
        let mut arm = tree.effectors[0].clone();
        arm.joints = IkJoints::TipAndAncestors {
            tip: wrist,
            ancestors: 2,
        };
        tree.effectors[0].joints = IkJoints::from([ribs]);
        tree.effectors[1] = arm;
    }
    scene.tree_mut().effectors[1].weight = 0.0;
    scene.run(10);
    scene.assert_state(IkState::Converged);
    assert!(scene.fingertips()[0].distance(RIGHT) < 1e-3);
}

#[test]
fn two_unlisted_bones_between_listed_joints_compose_in_order() {
    // The left hand lists only its forearm and wrist: the shoulder and upper arm between
    // them and the ribs stay still, composed in order into the forearm's frame (they are
    // turned, so the order matters).
    let far = beyond_right_reach(0.05);
    let mut scene = scene(4, [far, LEFT]);
    let left_shoulder = scene.joint("Left_Shoulder_Joint_01");
    let left_upper = scene.joint(rigs::KYLE_LEFT_ARM[0]);
    let shoulder_turn = Quat::from_rotation_z(0.4);
    let upper_turn = Quat::from_rotation_x(-0.5) * Quat::from_rotation_z(-0.6);
    {
        let world = scene.app.world_mut();
        world.get_mut::<Transform>(left_shoulder).unwrap().rotation = shoulder_turn;
        world.get_mut::<Transform>(left_upper).unwrap().rotation = upper_turn;
    }
    // The left target a little away from where the turned arm puts the hand.
    scene.tree_mut().settings.enabled = false;
    scene.app.update();
    let left = scene.fingertips()[1] + Vec3::new(0.03, 0.04, 0.05);
    let left_target = scene.targets[1];
    scene.transform_mut(left_target).translation = left;
    {
        let mut tree = scene.tree_mut();
        tree.settings.enabled = true;
        tree.settings.joint_model = IkJointModel::Ball;
        if let IkJoints::TipAndAncestors { ancestors, .. } = &mut tree.effectors[1].joints {
            *ancestors = 1;
        }
    }
    let converged_frames = scene.run_checking_converged_hands(15, [far, left]);
    assert!(converged_frames > 0, "{:?}", scene.status());
    // The unlisted bones did not move; the ribs did.
    let world = scene.app.world();
    assert_eq!(
        world.get::<Transform>(left_upper).unwrap().rotation,
        upper_turn
    );
    assert_eq!(
        world.get::<Transform>(left_shoulder).unwrap().rotation,
        shoulder_turn
    );
    let ribs = world
        .get::<Transform>(scene.joint("Ribs"))
        .unwrap()
        .rotation;
    assert!(ribs.angle_between(Quat::IDENTITY) > 0.05);
    assert_eq!(scene.cache().joints().len(), 7);
}

#[test]
fn a_hand_and_its_finger_as_two_effectors() {
    // The wrist's position is one effector (on the forearm's list), the fingertip another
    // (on a list that goes on to the wrist): the wrist joint, which the first effector
    // sits on, does not count as moving it; the forearm does.
    let mut posed = rigs::kyle_right_arm(JointModel::Ball);
    for (index, joint) in posed.joints.iter_mut().enumerate() {
        joint.rotation = Quat::from_euler(EulerRot::XYZ, 0.3, -0.2 * index as f32, 0.5);
    }
    let wrist_target = posed.joint_positions()[2];
    let finger_target = posed.effector_position(0);
    let mut scene = scene(2, [finger_target, wrist_target]);
    let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
    let forearm = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
    let target = scene.targets[1];
    let mut tree = scene.tree_mut();
    tree.settings.joint_model = IkJointModel::Ball;
    tree.effectors[1] = IkEffector::new(
        IkJoints::TipAndAncestors {
            tip: forearm,
            ancestors: 1,
        },
        wrist,
        target,
    );
    scene.run(10);
    scene.assert_state(IkState::Converged);
    let world = scene.app.world();
    let at = world.get::<GlobalTransform>(wrist).unwrap().translation();
    assert!(at.distance(wrist_target) < 1e-3);
    assert!(scene.fingertips()[0].distance(finger_target) < 1e-3);
}

#[test]
fn a_weightless_effector_with_an_orientation_goal_is_out_of_the_solve() {
    let mut scene = scene(4, [RIGHT, LEFT]);
    let left = scene.targets[1];
    // A rotation the left hand is nowhere near.
    scene.transform_mut(left).rotation = Quat::from_rotation_x(3.0);
    scene.tree_mut().effectors[1].weight = 0.0;
    scene.tree_mut().effectors[1].orientation = IkOrientation::MATCH_TARGET;
    scene.run(5);
    scene.assert_state(IkState::Converged);
    assert!(scene.fingertips()[0].distance(RIGHT) < 1e-3);
    // Nothing pulls the left arm's own joints: they stay as they were.
    for name in rigs::KYLE_LEFT_ARM {
        let joint = scene.joint(name);
        let rotation = scene.app.component::<Transform>(joint).rotation;
        assert!(
            common::turn_between(rotation, Quat::IDENTITY) < 1e-6,
            "{name}: {rotation}"
        );
    }
}

#[test]
fn a_tree_whose_effectors_all_weigh_nothing_is_idle_with_its_real_errors() {
    let mut scene = scene(4, [RIGHT, LEFT]);
    let rest = scene.rotations();
    for effector in &mut scene.tree_mut().effectors {
        effector.weight = 0.0;
    }
    scene.run(3);
    let tips = scene.fingertips();
    let status = scene.status();
    assert_eq!(status.state, IkState::Idle, "{status:?}");
    assert_eq!(status.iterations, 0);
    // Nothing moved, and the errors are the hands' real distances (0.37 m and more).
    assert_eq!(scene.rotations(), rest);
    let real = [tips[0].distance(RIGHT), tips[1].distance(LEFT)];
    let errors = scene.errors();
    for (error, real) in errors.iter().zip(real) {
        assert!((error - real).abs() < 1e-5, "{errors:?} vs {real}");
    }
    assert!(real.iter().all(|d| *d > 0.3), "{real:?}");
    assert!(
        (status.error - real[0].max(real[1])).abs() < 1e-5,
        "{status:?}"
    );

    // Weight back on one hand: solved again.
    scene.tree_mut().effectors[0].weight = 1.0;
    scene.run(5);
    assert_eq!(scene.status().state, IkState::Converged);
    assert!(scene.fingertips()[0].distance(RIGHT) < 1e-3);
}

fn assert_rejected(edit: impl FnOnce(&mut Scene), reason: impl FnOnce(&Scene) -> IkInvalid) {
    let mut scene = scene(4, [RIGHT, LEFT]);
    scene.app.update();
    assert_eq!(scene.status().state, IkState::Converged);
    let before = scene.rotations();
    edit(&mut scene);
    scene.run(2);
    assert_eq!(scene.status().state, IkState::Invalid(reason(&scene)));
    assert!(scene.all_transforms_finite());
    assert_eq!(scene.rotations(), before);
}

#[test]
fn bad_trees_are_rejected_and_leave_the_joints_alone() {
    assert_rejected(
        |scene| {
            let target = scene.targets[1];
            scene.transform_mut(target).translation.x = f32::NAN;
        },
        |_| IkInvalid::NonFiniteTarget,
    );
    assert_rejected(
        |scene| {
            let target = scene.targets[0];
            scene.app.world_mut().despawn(target);
        },
        |scene| IkInvalid::MissingTarget(scene.targets[0]),
    );
    assert_rejected(
        |scene| scene.tree_mut().effectors[1].weight = -1.0,
        |_| IkInvalid::InvalidParameter {
            name: "effector weight",
            requirement: "finite and at least 0",
        },
    );
    assert_rejected(
        |scene| {
            scene.tree_mut().effectors[0].orientation = IkOrientation::LookAt { axis: Vec3::ZERO }
        },
        |_| IkInvalid::InvalidParameter {
            name: "look-at axis",
            requirement: "finite and not zero",
        },
    );
    assert_rejected(
        |scene| scene.tree_mut().effectors.clear(),
        |_| IkInvalid::InvalidParameter {
            name: "effectors",
            requirement: "at least one",
        },
    );
    assert_rejected(
        |scene| scene.tree_mut().settings.iterations = 0,
        |_| IkInvalid::InvalidParameter {
            name: "iterations",
            requirement: "at least 1",
        },
    );
    // The upper arm and the wrist, skipping the forearm.
    assert_rejected(
        |scene| {
            let joints = [rigs::KYLE_LEFT_ARM[0], rigs::KYLE_LEFT_ARM[2]].map(|n| scene.joint(n));
            scene.tree_mut().effectors[1].joints = IkJoints::from(joints);
        },
        |scene| IkInvalid::NotAnAncestorLine(scene.joint(rigs::KYLE_LEFT_ARM[2])),
    );
    // The left hand's effector set to the right hand.
    assert_rejected(
        |scene| {
            let right = scene.joint(rigs::KYLE_RIGHT_EFFECTOR);
            scene.tree_mut().effectors[1].end_effector = right;
        },
        |scene| IkInvalid::EffectorNotBelowChain(scene.joint(rigs::KYLE_RIGHT_EFFECTOR)),
    );
    // A zero-scaled bone between the ribs and the left arm, which lists only its arm.
    assert_rejected(
        |scene| {
            if let IkJoints::TipAndAncestors { ancestors, .. } =
                &mut scene.tree_mut().effectors[1].joints
            {
                *ancestors = 2;
            }
            let shoulder = scene.joint("Left_Shoulder_Joint_01");
            scene.transform_mut(shoulder).scale = Vec3::ZERO;
        },
        |scene| IkInvalid::BadTransform(scene.joint(rigs::KYLE_LEFT_ARM[0])),
    );
    // A shared joint despawned (with everything below it).
    let mut scene = scene(4, [RIGHT, LEFT]);
    let shoulder = scene.joint("Left_Shoulder_Joint_01");
    scene.app.update();
    scene.app.world_mut().entity_mut(shoulder).despawn();
    for _ in 0..3 {
        scene.app.update();
        assert!(matches!(
            scene.status().state,
            IkState::Invalid(IkInvalid::MissingJoint(_))
        ));
    }
    assert!(scene.all_transforms_finite());
    let tree = scene.ik;
    scene.app.world_mut().despawn(tree);
    scene.app.update();
}

#[test]
fn a_tree_can_be_disabled_and_blended() {
    let mut scene = scene(4, [RIGHT, LEFT]);
    scene.tree_mut().settings.enabled = false;
    scene.app.update();
    assert_eq!(scene.status().state, IkState::Disabled);
    let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
    assert_eq!(
        scene.app.component::<Transform>(wrist).rotation,
        Quat::IDENTITY
    );
    // Half weight: the pose halfway from the input pose (the rest pose, as nothing
    // else writes the joints) to the IK pose, frame after frame: the hands stay off
    // their targets (the weight does not compound towards 1).
    scene.tree_mut().settings.enabled = true;
    scene.tree_mut().settings.weight = 0.5;
    scene.app.update();
    let first = scene.status().error;
    assert!(first > 1e-2, "{first}");
    scene.run(30);
    let held = scene.status().error;
    assert!(held > 0.5 * first, "{held} of {first}");
    let rotation = |scene: &Scene| scene.app.component::<Transform>(wrist).rotation;
    let settled = rotation(&scene);
    scene.run(3);
    assert_eq!(rotation(&scene), settled);
    // The IK pose converged; the blend holds the hands off their targets by design.
    assert_eq!(scene.status().state, IkState::Converged);
    scene.tree_mut().settings.weight = 1.5;
    scene.app.update();
    assert!(matches!(
        scene.status().state,
        IkState::Invalid(IkInvalid::InvalidParameter { name: "weight", .. })
    ));
}

/// The settings are checked once after each edit, and a tree that was beside a chain
/// (invalid) is checked when the chain goes, though the tree was not edited since.
#[test]
fn a_tree_left_alone_by_a_chain_has_its_settings_checked() {
    let mut scene = scene(4, [RIGHT, LEFT]);
    scene.app.update();
    assert_eq!(scene.status().state, IkState::Converged);
    let effector = scene.tree_mut().effectors[0].clone();
    let chain = IkChain {
        effector,
        settings: IkSettings::default(),
    };
    scene.tree_mut().settings.weight = 1.5;
    let ik = scene.ik;
    scene.app.world_mut().entity_mut(ik).insert(chain);
    scene.app.update();
    assert!(matches!(
        scene.status().state,
        IkState::Invalid(IkInvalid::InvalidParameter { name: "IkTree", .. })
    ));
    let before = scene.rotations();
    scene.app.world_mut().entity_mut(ik).remove::<IkChain>();
    for _ in 0..2 {
        scene.app.update();
        assert!(
            matches!(
                scene.status().state,
                IkState::Invalid(IkInvalid::InvalidParameter { name: "weight", .. })
            ),
            "{:?}",
            scene.status()
        );
    }
    assert_eq!(scene.rotations(), before);
    // Fixed, then broken again: each edit is checked.
    scene.tree_mut().settings.weight = 1.0;
    scene.app.update();
    assert_eq!(scene.status().state, IkState::Converged);
    scene.tree_mut().settings.max_joint_step = 0.0;
    scene.app.update();
    assert!(matches!(scene.status().state, IkState::Invalid(_)));
}

/// Both hands as a tree blended per effector, the right hand at `right`, the left at 1,
/// after 30 frames: the scene and each listed joint's rotation before the first frame.
fn blended_per_effector(right: f32) -> (Scene, Vec<(Entity, Quat)>) {
    let mut scene = Scene::new(&[RIGHT, LEFT], |skeleton, targets| {
        let mut tree = hands_tree(skeleton, 4, targets).with_blend(IkBlend::PerEffector);
        tree.effectors[0].weight = right;
        tree
    });
    // The input pose: the rest pose, which nothing else writes.
    let before: Vec<(Entity, Quat)> = scene
        .skeleton
        .joints()
        .map(|(_, joint)| (joint, scene.app.component::<Transform>(joint).rotation))
        .collect();
    scene.app.update();
    let listed = scene.cache().joints().to_vec();
    let rest = before
        .into_iter()
        .filter(|(joint, _)| listed.contains(joint))
        .collect();
    scene.run(29);
    (scene, rest)
}

#[test]
fn blended_per_effector_each_hand_blends_its_own_arm_and_the_ribs_the_largest() {
    let (full, rest) = blended_per_effector(1.0);
    let (half, _) = blended_per_effector(0.5);
    let (none, _) = blended_per_effector(0.0);
    let rotation = |scene: &Scene, joint| scene.app.component::<Transform>(joint).rotation;
    // The left hand's joints: its wrist and 4 ancestors; the others only the right one
    // lists.
    let mut left = vec![full.joint(rigs::KYLE_LEFT_ARM[2])];
    for _ in 0..4 {
        let parent = full
            .app
            .component::<ChildOf>(*left.last().unwrap())
            .parent();
        left.push(parent);
    }
    let mut right_only = 0;
    for &(joint, input) in &rest {
        let solved = rotation(&full, joint);
        if !left.contains(&joint) {
            right_only += 1;
            // The right arm's joints, which only the right hand lists: half way from the
            // input pose to the solved one, and at 0 the input pose to the bit.
            let halfway = input.slerp(solved, 0.5).normalize();
            let off = rotation(&half, joint).angle_between(halfway);
            assert!(off < 1e-4, "{joint}: {off} rad off half way");
            assert!(solved.angle_between(input) > 0.05, "{joint} turned");
            assert_eq!(rotation(&none, joint), input, "{joint}");
        } else {
            // The left arm's and the shared ribs' (the left hand weighs 1): solved in
            // full, as with both hands at 1.
            let off = rotation(&half, joint).angle_between(solved);
            assert!(off < 1e-4, "{joint}: {off} rad off the solved pose");
        }
    }
    // The right wrist and its 4 ancestors, less the shared ribs.
    assert_eq!(right_only, 4);
    // Both hands at 1 reach; the left hand does so whatever the right one's weight.
    for scene in [&full, &half, &none] {
        assert!(scene.fingertips()[1].distance(LEFT) < 1e-3);
    }
    assert!(full.fingertips()[0].distance(RIGHT) < 1e-3);
    let (start, reached) = (none.fingertips()[0], full.fingertips()[0]);
    let between = half.fingertips()[0];
    assert!(
        between.distance(start) > 0.2 * reached.distance(start)
            && between.distance(reached) > 0.2 * reached.distance(start),
        "the half-weighted hand at {between}, between {start} and {reached}"
    );
    // Blending per effector, a weight is a blend: above 1 is rejected.
    let (mut scene, _) = blended_per_effector(1.0);
    scene.tree_mut().effectors[0].weight = 1.5;
    scene.app.update();
    assert!(matches!(
        scene.status().state,
        IkState::Invalid(IkInvalid::InvalidParameter {
            name: "effector weight",
            ..
        })
    ));
}

#[test]
fn many_robots_each_with_a_tree_solve_in_one_frame() {
    // Twelve robots side by side, each with both hands on targets; the trees are solved
    // in parallel, each into its own joints.
    let mut app = common::app();
    let world = app.world_mut();
    let mut robots = Vec::new();
    for index in 0..12 {
        let offset = Vec3::new(2.0 * index as f32, 0.0, 0.0);
        let (_, skeleton) = spawn_robot(world, Transform::from_translation(offset));
        let wobble = Vec3::new(0.0, 0.01 * index as f32, 0.0);
        let targets = [RIGHT, LEFT].map(|t| {
            world
                .spawn(Transform::from_translation(t + offset + wobble))
                .id()
        });
        let tree = world.spawn(hands_tree(&skeleton, 4, &targets)).id();
        robots.push((skeleton, tree, targets));
    }
    app.run_frames(3);
    for (skeleton, tree, targets) in &robots {
        let world = app.world();
        assert_eq!(
            world.get::<IkStatus>(*tree).unwrap().state,
            IkState::Converged
        );
        for (side, target) in [Side::Right, Side::Left].into_iter().zip(targets) {
            let tip = fingertip(world, skeleton, side);
            let target = world.get::<Transform>(*target).unwrap().translation;
            assert!(tip.distance(target) < 1e-3, "{tip} {target}");
        }
    }
}

/// The angle between the head's +Z axis (its face) and the direction to `target`.
fn head_aim_error(scene: &Scene, target: Vec3) -> f32 {
    let head = scene.joint("Head");
    let global = scene.app.component::<GlobalTransform>(head);
    let facing = global.affine().matrix3 * bevy::math::Vec3A::Z;
    Vec3::from(facing).angle_between(target - global.translation())
}

#[test]
fn the_head_looks_at_a_moving_target_as_a_chain_and_in_the_tree() {
    fn path(frame: u32) -> Vec3 {
        let t = frame as f32 / 30.0;
        Vec3::new(0.4 * t.sin(), 1.5 + 0.2 * (0.7 * t).cos(), 0.9)
    }
    // As a chain of the neck and the head, beside the tree of both hands.
    let mut scene = scene(4, [RIGHT, LEFT]);
    let look = scene.spawn_on_path(path);
    let chain = scene.skeleton.head_look_chain(look);
    let chain = scene.app.world_mut().spawn(chain).id();
    for frame in 0..40 {
        scene.app.update();
        let status = *scene.app.component::<IkStatus>(chain);
        let target = scene.app.component::<Transform>(look).translation;
        if frame > 2 {
            assert_eq!(status.state, IkState::Converged, "{status:?}");
            // 1 mm at about a metre.
            assert!(head_aim_error(&scene, target) < 2e-3, "frame {frame}");
        }
    }

    // As a third effector of the tree: the neck hangs under the ribs the hands lean.
    let far = beyond_right_reach(0.05);
    let mut scene = self::scene(4, [far, LEFT]);
    let head = scene.joint("Head");
    let look = scene.spawn_on_path(path);
    {
        let mut tree = scene.tree_mut();
        tree.settings.joint_model = IkJointModel::Ball;
        tree.effectors.push(
            IkEffector::new(
                IkJoints::TipAndAncestors {
                    tip: head,
                    ancestors: 1,
                },
                head,
                look,
            )
            .with_orientation(IkOrientation::LookAt { axis: Vec3::Z }),
        );
    }
    let mut converged = 0;
    for _ in 0..40 {
        scene.app.update();
        if scene.status().state == IkState::Converged {
            converged += 1;
            let target = scene.app.component::<Transform>(look).translation;
            assert!(head_aim_error(&scene, target) < 2e-3);
            let tips = scene.fingertips();
            assert!(tips[0].distance(far) < 1e-3 && tips[1].distance(LEFT) < 1e-3);
        }
    }
    assert!(converged > 30, "{converged}");
    let ribs = scene
        .app
        .component::<Transform>(scene.joint("Ribs"))
        .rotation;
    assert!(ribs.angle_between(Quat::IDENTITY) > 0.05);
}
