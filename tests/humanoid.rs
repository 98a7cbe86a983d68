//! `IkHumanoid`: bones found in the common naming schemes, goals reached, the animation
//! left as it is at weight 0, clear errors for rigs that lack a bone, no NaN.

mod common;

use std::time::Duration;

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{
    HumanoidBone, IkGroundingPlugin, IkHumanoid, IkHumanoidBoneName, IkHumanoidError,
    IkHumanoidGoal, IkHumanoidPart, IkHumanoidState, IkHumanoidStepping,
};

use HumanoidBone as B;
use bevy_jacobian_ik::mannequin::{
    Kind, Mannequin, SCHEMES, Scheme, rest_rotation, spawn_mannequin,
};
use common::ground::{Terrain, TestGround};
use common::twist_about;

/// The height of the ground under the left foot (x > 0); 0 under the right.
const LEFT_GROUND: f32 = 0.06;

/// A test humanoid in its app: the character's root and its mannequin.
struct Body {
    app: App,
    root: Entity,
    mannequin: Mannequin,
    joints: Vec<Entity>,
    table: Vec<bevy_jacobian_ik::mannequin::Joint>,
}

impl Body {
    /// The mannequin named as `scheme` names it, at the origin, 60 frames a second.
    fn new(scheme: Scheme) -> Body {
        let mut app = common::app();
        app.insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f32(
            1.0 / 60.0,
        )));
        let world = app.world_mut();
        let root = world
            .spawn((Name::new("Character"), Transform::default()))
            .id();
        let mannequin = spawn_mannequin(&mut world.commands(), root, scheme);
        world.flush();
        Body {
            app,
            root,
            joints: mannequin.joints.clone(),
            table: mannequin.table.clone(),
            mannequin,
        }
    }

    fn bone(&self, bone: HumanoidBone) -> Entity {
        self.mannequin.bone(bone)
    }

    /// The bone's rest position.
    fn rest(&self, bone: HumanoidBone) -> Vec3 {
        self.mannequin.rest(bone)
    }

    /// A target entity at `position` (and `rotation`).
    fn target(&mut self, position: Vec3, rotation: Quat) -> Entity {
        self.app
            .world_mut()
            .spawn(Transform::from_translation(position).with_rotation(rotation))
            .id()
    }

    /// `IkHumanoid` on the root, with the bone map and `humanoid`'s goals.
    fn humanoid(&mut self, humanoid: IkHumanoid) {
        let humanoid = match self.mannequin.scheme {
            Scheme::Custom => IkHumanoid {
                bone_map: self.mannequin.bone_map(),
                ..humanoid
            },
            _ => humanoid,
        };
        self.app.world_mut().entity_mut(self.root).insert(humanoid);
    }

    fn humanoid_mut(&mut self) -> Mut<'_, IkHumanoid> {
        self.app
            .world_mut()
            .get_mut::<IkHumanoid>(self.root)
            .unwrap()
    }

    fn state(&self) -> &IkHumanoidState {
        self.app.world().get::<IkHumanoidState>(self.root).unwrap()
    }

    fn run(&mut self, frames: usize) {
        for _ in 0..frames {
            self.app.update();
        }
    }

    fn global(&self, entity: Entity) -> GlobalTransform {
        *self.app.world().get::<GlobalTransform>(entity).unwrap()
    }

    fn position(&self, bone: HumanoidBone) -> Vec3 {
        self.global(self.bone(bone)).translation()
    }

    /// Every joint's local transform.
    fn pose(&self) -> Vec<Transform> {
        self.joints
            .iter()
            .map(|joint| *self.app.world().get::<Transform>(*joint).unwrap())
            .collect()
    }

    fn parts(&mut self) -> usize {
        let world = self.app.world_mut();
        world.query::<&IkHumanoidPart>().iter(world).count()
    }
}

/// Bit patterns, so that equality is to the bit (and NaN equals itself).
fn bits(pose: &[Transform]) -> Vec<[u32; 10]> {
    pose.iter()
        .map(|t| {
            let mut bits = [0; 10];
            let values = t
                .translation
                .to_array()
                .into_iter()
                .chain(t.rotation.to_array());
            for (bit, value) in bits.iter_mut().zip(values.chain(t.scale.to_array())) {
                *bit = value.to_bits();
            }
            bits
        })
        .collect()
}

#[test]
fn bones_are_found_in_each_naming_scheme() {
    for scheme in SCHEMES {
        let mut body = Body::new(scheme);
        body.humanoid(IkHumanoid::default());
        body.run(1);
        let state = body.state();
        assert_eq!(state.error(), None, "{scheme:?}");
        let bones = state
            .bones()
            .unwrap_or_else(|| panic!("{scheme:?}: no bones"));
        for joint in &body.table {
            if let Kind::Bone(bone) = joint.kind {
                assert_eq!(
                    bones.get(bone),
                    Some(body.bone(bone)),
                    "{scheme:?}: {bone:?}"
                );
            }
        }
        let spine = [B::Spine, B::Chest, B::UpperChest].map(|bone| body.bone(bone));
        assert_eq!(bones.spine, spine, "{scheme:?}");
        // Rigify's upper arms are split in two (`DEF-upper_arm.L.001`): their twist bones.
        let split_arms = body.table.iter().enumerate().filter_map(|(index, joint)| {
            matches!(joint.kind, Kind::Twist(_)).then_some(vec![body.joints[index]])
        });
        let split_arms: Vec<_> = split_arms.collect();
        let twists = bones
            .upper_arm_twists
            .iter()
            .filter(|bones| !bones.is_empty());
        assert_eq!(
            twists.cloned().collect::<Vec<_>>(),
            split_arms,
            "{scheme:?}"
        );
        // The rig's solves: the upper body's tree (without goals, one effector that
        // idles) and the two legs.
        let upper = body.state().upper_body().unwrap();
        let tree = body.app.world().get::<IkTree>(upper).unwrap();
        assert_eq!((tree.effectors.len(), tree.effectors[0].weight), (1, 0.0));
        let status = body.app.world().get::<IkStatus>(upper).unwrap();
        assert_eq!(status.state, IkState::Idle, "{scheme:?}");
        for leg in body.state().legs().unwrap() {
            assert!(body.app.world().get::<IkChain>(leg).is_some());
        }
        // And an `IkTwist` for each split upper arm.
        assert_eq!(body.parts(), 3 + split_arms.len(), "{scheme:?}");
    }
}

#[test]
fn every_reachable_goal_is_reached_within_a_millimetre() {
    for scheme in SCHEMES {
        let mut body = Body::new(scheme);
        let head_turn = Quat::from_rotation_y(0.25) * Quat::from_rotation_x(0.1);
        body.run(1);
        let head_rest = body.global(body.bone(B::Head)).rotation();
        let goals = [
            (
                B::LeftHand,
                body.rest(B::LeftHand) + Vec3::new(-0.12, -0.25, 0.2),
            ),
            (
                B::RightHand,
                body.rest(B::RightHand) + Vec3::new(0.05, 0.1, 0.25),
            ),
            (B::Head, body.rest(B::Head) + Vec3::new(0.0, -0.03, 0.05)),
            (
                B::LeftFoot,
                body.rest(B::LeftFoot) + Vec3::new(0.0, 0.15, 0.1),
            ),
            (
                B::RightFoot,
                body.rest(B::RightFoot) + Vec3::new(0.02, 0.05, -0.1),
            ),
        ];
        let targets = goals.map(|(bone, at)| {
            let rotation = if bone == B::Head {
                head_turn * head_rest
            } else {
                Quat::IDENTITY
            };
            body.target(at, rotation)
        });
        body.humanoid(IkHumanoid {
            left_hand: Some(IkHumanoidGoal::new(targets[0])),
            right_hand: Some(IkHumanoidGoal::new(targets[1])),
            head: Some(IkHumanoidGoal::new(targets[2]).with_rotation(0.3)),
            left_foot: Some(IkHumanoidGoal::new(targets[3])),
            right_foot: Some(IkHumanoidGoal::new(targets[4])),
            ..default()
        });
        body.run(60);
        for (bone, at) in goals {
            let error = body.position(bone).distance(at);
            assert!(error < 1e-3, "{scheme:?}: {bone:?} {error} m off");
        }
        let angle = body
            .global(body.bone(B::Head))
            .rotation()
            .angle_between(head_turn * head_rest);
        assert!(angle < 0.01, "{scheme:?}: the head is {angle} rad off");
        // The knee bends forward, as a humanoid's does, for the raised left foot.
        let knee = body.position(B::LeftLowerLeg);
        assert!(
            knee.z > body.rest(B::LeftLowerLeg).z + 0.05,
            "{scheme:?}: knee at {knee}"
        );
    }
}

#[test]
fn the_head_looks_at_its_point() {
    let mut body = Body::new(Scheme::Vrm);
    let point = Vec3::new(0.6, 1.2, 1.0);
    let target = body.target(point, Quat::IDENTITY);
    body.run(1);
    let rest = body.global(body.bone(B::Head)).rotation();
    body.humanoid(IkHumanoid {
        look_at: Some(IkHumanoidGoal::new(target)),
        ..default()
    });
    body.run(60);
    let head = body.global(body.bone(B::Head));
    // The body's forward in the rest pose: from its left (+X) and its up (from the hips
    // to the head), as the head turned it since.
    let up = (body.rest(B::Head) - body.rest(B::Hips)).normalize();
    let forward = head.rotation() * rest.inverse() * Vec3::X.cross(up).normalize();
    let angle = forward.angle_between(point - head.translation());
    assert!(angle < 0.01, "the head looks {angle} rad away");
}

/// A stand-in for the animation: every joint's rotation set each frame, in `Update`.
#[derive(Resource)]
struct Animated {
    joints: Vec<(Entity, Quat)>,
    frame: u32,
}

impl Animated {
    /// Joint `index`'s rotation in `frame`: glTF-like, not quite of unit length.
    fn rotation(&self, index: usize, frame: u32) -> Quat {
        let t = frame as f32 * 0.05;
        let sway = Quat::from_rotation_z((t + index as f32).sin() * 0.1);
        Quat::from_vec4(Vec4::from((self.joints[index].1 * sway).to_array()) * 0.99999994)
    }
}

impl Body {
    /// The mannequin animated: each joint's rest rotation swaying, set every frame.
    fn animated(scheme: Scheme) -> Body {
        let mut body = Body::new(scheme);
        let rests: Vec<_> = body
            .joints
            .iter()
            .enumerate()
            .map(|(index, joint)| (*joint, rest_rotation(index)))
            .collect();
        body.app
            .insert_resource(Animated {
                joints: rests,
                frame: 0,
            })
            .add_systems(Update, animate);
        body
    }
}

fn animate(mut animated: ResMut<Animated>, mut joints: Query<&mut Transform>) {
    animated.frame += 1;
    for (index, (joint, _)) in animated.joints.iter().enumerate() {
        if let Ok(mut transform) = joints.get_mut(*joint) {
            transform.rotation = animated.rotation(index, animated.frame);
        }
    }
}

#[test]
fn weight_zero_gives_the_animation_back_to_the_bit() {
    let mut body = Body::animated(Scheme::Mixamo);
    let hand = body.rest(B::RightHand) + Vec3::new(0.0, 0.2, 0.2);
    let foot = body.rest(B::LeftFoot) + Vec3::new(0.0, 0.1, 0.1);
    let [hand, foot] = [hand, foot].map(|at| body.target(at, Quat::IDENTITY));
    body.humanoid(IkHumanoid {
        right_hand: Some(IkHumanoidGoal::new(hand)),
        left_foot: Some(IkHumanoidGoal::new(foot)),
        weight: 0.0,
        ..default()
    });
    // What the animation alone gives in the next frame.
    let animation = |body: &mut Body| {
        let animated = body.app.world().resource::<Animated>();
        let mut pose = body.pose();
        for (index, transform) in pose.iter_mut().enumerate() {
            transform.rotation = animated.rotation(index, animated.frame + 1);
        }
        pose
    };
    for _ in 0..20 {
        let expected = animation(&mut body);
        body.run(1);
        assert_eq!(bits(&body.pose()), bits(&expected));
    }
    body.humanoid_mut().weight = 1.0;
    body.run(20);
    let expected = animation(&mut body);
    body.run(1);
    assert_ne!(bits(&body.pose()), bits(&expected), "the IK does something");
    // The hand's goal alone off: the right arm goes back to the animation.
    body.humanoid_mut().right_hand.as_mut().unwrap().weight = 0.0;
    body.run(1);
    let expected = animation(&mut body);
    body.run(1);
    let pose = bits(&body.pose());
    for bone in [
        B::RightShoulder,
        B::RightUpperArm,
        B::RightLowerArm,
        B::RightHand,
        B::Spine,
    ] {
        let index = body
            .joints
            .iter()
            .position(|j| *j == body.bone(bone))
            .unwrap();
        assert_eq!(pose[index], bits(&expected)[index], "{bone:?}");
    }
    body.humanoid_mut().weight = 0.0;
    for _ in 0..5 {
        let expected = animation(&mut body);
        body.run(1);
        assert_eq!(bits(&body.pose()), bits(&expected));
    }
}

#[test]
fn weight_zero_with_grounding_on_uneven_ground_gives_the_animation_back_to_the_bit() {
    let mut body = Body::animated(Scheme::Mixamo);
    // The right foot's ground lower than the left's: at full weight the pelvis drops.
    body.app
        .insert_resource(Terrain::Step {
            right: -0.05,
            left: LEFT_GROUND,
        })
        .add_plugins(IkGroundingPlugin::<TestGround>::default());
    let hand = body.rest(B::RightHand) + Vec3::new(0.0, 0.2, 0.2);
    let hand = body.target(hand, Quat::IDENTITY);
    body.humanoid(IkHumanoid {
        right_hand: Some(IkHumanoidGoal::new(hand)),
        grounding: true,
        weight: 0.0,
        ..default()
    });
    // The animation keys rotations only: every translation stays the rest pose's.
    let rest = body.pose();
    let animation = |body: &Body| {
        let animated = body.app.world().resource::<Animated>();
        let mut pose = rest.clone();
        for (index, transform) in pose.iter_mut().enumerate() {
            transform.rotation = animated.rotation(index, animated.frame + 1);
        }
        pose
    };
    for _ in 0..20 {
        let expected = animation(&body);
        body.run(1);
        assert_eq!(bits(&body.pose()), bits(&expected));
    }
    let hips = body.bone(B::Hips);
    let hips_height = |body: &Body| {
        body.app
            .world()
            .get::<Transform>(hips)
            .unwrap()
            .translation
            .y
    };
    body.humanoid_mut().weight = 1.0;
    body.run(90);
    let dropped = hips_height(&body)
        - rest[body.joints.iter().position(|j| *j == hips).unwrap()]
            .translation
            .y;
    assert!(
        dropped < -0.01,
        "the pelvis drops at full weight: {dropped}"
    );
    // Half the weight, half the drop (the grounding's smoothing has settled).
    body.humanoid_mut().weight = 0.5;
    body.run(1);
    let half = hips_height(&body)
        - rest[body.joints.iter().position(|j| *j == hips).unwrap()]
            .translation
            .y;
    assert!(
        (half - 0.5 * dropped).abs() < 1e-4,
        "{half} against {dropped}"
    );
    // And back at 0, the animation to the bit in the next frame.
    body.humanoid_mut().weight = 0.0;
    body.run(1);
    for _ in 0..5 {
        let expected = animation(&body);
        body.run(1);
        assert_eq!(bits(&body.pose()), bits(&expected));
    }
}

#[test]
fn a_forearms_twist_bones_share_the_hands_twist() {
    // A twist bone beside the hand (a game rig's `LeftForeArmTwist`), and one in line
    // between the forearm and the hand (Rigify's `DEF-forearm.L.001`), each half way
    // along the forearm with the identity as its rest.
    for (scheme, name, in_line) in [
        (Scheme::Mixamo, "mixamorig:LeftForeArmTwist", false),
        (Scheme::Rigify, "DEF-forearm.L.001", true),
    ] {
        let mut body = Body::new(scheme);
        let (forearm, hand) = (body.bone(B::LeftLowerArm), body.bone(B::LeftHand));
        let world = body.app.world_mut();
        let hand_local = *world.get::<Transform>(hand).unwrap();
        let twist = world
            .spawn((
                Name::new(name),
                Transform::from_translation(hand_local.translation * 0.5),
                ChildOf(forearm),
            ))
            .id();
        if in_line {
            world.entity_mut(hand).insert((
                ChildOf(twist),
                Transform {
                    translation: hand_local.translation * 0.5,
                    ..hand_local
                },
            ));
        }
        // The bone's axis in the forearm's frame (the twist bone's too: its rest is the
        // identity).
        let axis = hand_local.translation.normalize();
        body.run(1);
        // The hand's goal: where it stands, turned 1 rad about the forearm.
        let (elbow, wrist) = (
            body.global(forearm).translation(),
            body.global(hand).translation(),
        );
        let turn = Quat::from_axis_angle((wrist - elbow).normalize(), 1.0);
        let goal_rotation = turn * body.global(hand).rotation();
        let target = body.target(wrist, goal_rotation);
        body.humanoid(IkHumanoid {
            left_hand: Some(IkHumanoidGoal::new(target).with_rotation(0.5)),
            ..default()
        });
        body.run(60);
        let bones = body.state().bones().unwrap();
        assert_eq!(bones.forearm_twists, [vec![twist], vec![]], "{scheme:?}");
        let upper_part = body.state().upper_body().unwrap();
        eprintln!(
            "{scheme:?} {:?}",
            body.app.world().get::<IkStatus>(upper_part)
        );
        // The IK's result stands: the hand on its goal.
        let hand_now = body.global(hand);
        assert!(
            hand_now.translation().distance(wrist) < 1e-3,
            "{scheme:?}: {}",
            hand_now.translation().distance(wrist)
        );
        let off = hand_now.rotation().angle_between(goal_rotation);
        assert!(
            off < 0.01,
            "{scheme:?}: the hand {off} rad off its rotation"
        );
        // The hand's twist from the forearm, and the twist bone's: half of it.
        let local = |entity| *body.app.world().get::<Transform>(entity).unwrap();
        let below_forearm = if in_line {
            local(twist).rotation * local(hand).rotation
        } else {
            local(hand).rotation
        };
        let hand_twist = twist_about(below_forearm * hand_local.rotation.inverse(), axis);
        let bone_twist = twist_about(local(twist).rotation, axis);
        assert!(
            hand_twist.abs() > 0.2,
            "{scheme:?}: the hand twisted {hand_twist} rad"
        );
        assert!(
            (bone_twist - 0.5 * hand_twist).abs() < 0.02,
            "{scheme:?}: the twist bone turned {bone_twist} rad for the hand's {hand_twist}"
        );
        // Taken apart with the rest of the rig.
        body.app
            .world_mut()
            .entity_mut(body.root)
            .remove::<IkHumanoid>();
        body.run(1);
        assert_eq!(body.parts(), 0, "{scheme:?}");
    }
}

#[test]
fn a_hand_at_half_weight_goes_half_way_while_the_head_looks_in_full() {
    // The right hand's position after 60 frames at `weight`, the head looking at a point
    // in front in full.
    let hand_at = |weight: f32| {
        let mut body = Body::new(Scheme::Mixamo);
        let hand = body.rest(B::RightHand) + Vec3::new(0.05, 0.2, 0.25);
        let [hand, point] =
            [hand, Vec3::new(0.5, 1.4, 1.5)].map(|at| body.target(at, Quat::IDENTITY));
        body.humanoid(IkHumanoid {
            right_hand: Some(IkHumanoidGoal::new(hand).with_weight(weight)),
            look_at: Some(IkHumanoidGoal::new(point)),
            ..default()
        });
        body.run(60);
        body.position(B::RightHand)
    };
    let [start, half, reached] = [0.0, 0.5, 1.0].map(hand_at);
    let span = reached.distance(start);
    assert!(
        span > 0.1,
        "the hand's goal is {span} m from where it hangs"
    );
    assert!(
        half.distance(start) > 0.25 * span && half.distance(reached) > 0.25 * span,
        "the half-weighted hand at {half}, between {start} and {reached}"
    );
}

#[test]
fn a_missing_bone_is_named_and_nothing_moves() {
    for (scheme, bone) in [
        (Scheme::Vrm, B::LeftHand),
        (Scheme::Mixamo, B::Head),
        (Scheme::Rigify, B::RightUpperLeg),
    ] {
        let mut body = Body::new(scheme);
        let lost_joint = body.bone(bone);
        body.app
            .world_mut()
            .entity_mut(lost_joint)
            .insert(Name::new("something else"));
        let target = body.target(Vec3::new(0.3, 1.2, 0.4), Quat::IDENTITY);
        body.humanoid(IkHumanoid {
            right_hand: Some(IkHumanoidGoal::new(target)),
            head: Some(IkHumanoidGoal::new(target)),
            ..default()
        });
        body.run(1);
        let before = bits(&body.pose());
        body.run(10);
        assert_eq!(
            body.state().error(),
            Some(&IkHumanoidError::MissingBone(bone)),
            "{scheme:?}"
        );
        assert!(
            body.state()
                .error()
                .unwrap()
                .to_string()
                .contains(&format!("{bone:?}"))
        );
        assert_eq!(bits(&body.pose()), before, "{scheme:?}: nothing moves");
        assert_eq!(body.parts(), 0);
    }
}

#[test]
fn a_bone_map_name_not_in_the_rig_is_an_error() {
    let mut body = Body::new(Scheme::Vrm);
    body.humanoid(IkHumanoid {
        bone_map: vec![IkHumanoidBoneName::new(B::LeftHand, "leftPalm")],
        ..default()
    });
    body.run(2);
    assert_eq!(
        body.state().error(),
        Some(&IkHumanoidError::NoSuchJoint {
            bone: B::LeftHand,
            name: "leftPalm".into()
        })
    );
    // Mapped to the finger, the hand is the finger.
    let finger = body.joints[body
        .table
        .iter()
        .position(|joint| joint.kind == Kind::Finger(true))
        .unwrap()];
    body.humanoid_mut().bone_map = vec![IkHumanoidBoneName::new(B::LeftHand, "leftIndexProximal")];
    body.run(1);
    assert_eq!(body.state().error(), None);
    assert_eq!(body.state().bones().unwrap().get(B::LeftHand), Some(finger));
}

#[test]
fn bad_input_leaves_no_nan_and_the_pose_in_place() {
    let mut body = Body::new(Scheme::Rigify);
    let bad = body.target(Vec3::new(f32::NAN, 1.0, 0.0), Quat::IDENTITY);
    let good = body.target(
        body.rest(B::LeftFoot) + Vec3::new(0.0, 0.1, 0.1),
        Quat::IDENTITY,
    );
    body.humanoid(IkHumanoid {
        right_hand: Some(IkHumanoidGoal::new(bad)),
        left_hand: Some(IkHumanoidGoal::new(good).with_weight(f32::NAN)),
        left_foot: Some(IkHumanoidGoal::new(good)),
        pelvis: Some(IkHumanoidGoal::new(bad)),
        ..default()
    });
    body.run(1);
    let upper_before: Vec<_> = bits(&body.pose());
    body.run(30);
    for transform in body.pose() {
        assert!(transform.translation.is_finite() && transform.rotation.is_finite());
    }
    let upper = body.state().upper_body().unwrap();
    let status = body.app.world().get::<IkStatus>(upper).unwrap();
    assert!(matches!(status.state, IkState::Invalid(_)), "{status:?}");
    // The upper body stayed where it was; the leg with its good goal reached.
    let hand = body
        .joints
        .iter()
        .position(|j| *j == body.bone(B::RightLowerArm))
        .unwrap();
    assert_eq!(bits(&body.pose())[hand], upper_before[hand]);
    let foot = body.rest(B::LeftFoot) + Vec3::new(0.0, 0.1, 0.1);
    assert!(body.position(B::LeftFoot).distance(foot) < 1e-3);
}

#[test]
fn the_pelvis_follows_its_goal_and_comes_back() {
    let mut body = Body::new(Scheme::Mixamo);
    let hips = body.rest(B::Hips);
    let goal = hips + Vec3::new(0.05, -0.1, 0.05);
    let target = body.target(goal, Quat::IDENTITY);
    let [left, right] = [B::LeftFoot, B::RightFoot].map(|foot| {
        let at = body.rest(foot);
        body.target(at, Quat::IDENTITY)
    });
    body.humanoid(IkHumanoid {
        pelvis: Some(IkHumanoidGoal::new(target)),
        left_foot: Some(IkHumanoidGoal::new(left)),
        right_foot: Some(IkHumanoidGoal::new(right)),
        ..default()
    });
    body.run(30);
    assert!(body.position(B::Hips).distance(goal) < 1e-4);
    // The feet stay planted on their goals.
    for foot in [B::LeftFoot, B::RightFoot] {
        assert!(
            body.position(foot).distance(body.rest(foot)) < 1e-3,
            "{foot:?}"
        );
    }
    body.humanoid_mut().pelvis.as_mut().unwrap().weight = 0.5;
    body.run(2);
    assert!(body.position(B::Hips).distance(hips.lerp(goal, 0.5)) < 1e-4);
    body.humanoid_mut().pelvis = None;
    body.run(2);
    assert!(body.position(B::Hips).distance(hips) < 1e-5);
}

#[test]
fn grounded_feet_stand_on_the_ground() {
    let mut body = Body::new(Scheme::Vrm);
    body.app
        .insert_resource(Terrain::Step {
            right: 0.0,
            left: LEFT_GROUND,
        })
        .add_plugins(IkGroundingPlugin::<TestGround>::default());
    body.humanoid(IkHumanoid {
        grounding: true,
        ..default()
    });
    body.run(90);
    let ankle = body.rest(B::LeftFoot).y;
    let (left, right) = (body.position(B::LeftFoot), body.position(B::RightFoot));
    assert!(
        (left.y - (ankle + LEFT_GROUND)).abs() < 1e-3,
        "left ankle at {left}"
    );
    assert!((right.y - ankle).abs() < 1e-3, "right ankle at {right}");
    // Taking the humanoid off takes its solves and its grounding with it.
    body.app
        .world_mut()
        .entity_mut(body.root)
        .remove::<IkHumanoid>();
    body.run(1);
    assert_eq!(body.parts(), 0);
    assert!(
        body.app
            .world()
            .get::<bevy_jacobian_ik::IkGrounding>(body.root)
            .is_none()
    );
}

/// A lower leg's twist bone beside the foot (a game rig's `LeftLegTwist`), half way
/// along the shin: found, and turned by half the foot's twist from the shin when the
/// foot's goal turns it about the shin.
#[test]
fn a_shins_twist_bone_shares_the_foots_twist() {
    let mut body = Body::new(Scheme::Mixamo);
    let (shin, foot) = (body.bone(B::LeftLowerLeg), body.bone(B::LeftFoot));
    let world = body.app.world_mut();
    let foot_local = *world.get::<Transform>(foot).unwrap();
    let twist = world
        .spawn((
            Name::new("mixamorig:LeftLegTwist"),
            Transform::from_translation(foot_local.translation * 0.5),
            ChildOf(shin),
        ))
        .id();
    let axis = foot_local.translation.normalize();
    body.run(1);
    // The foot's goal: where it stands, turned 0.6 rad about the shin.
    let (knee, ankle) = (
        body.global(shin).translation(),
        body.global(foot).translation(),
    );
    let turn = Quat::from_axis_angle((ankle - knee).normalize(), 0.6);
    let goal_rotation = turn * body.global(foot).rotation();
    let target = body.target(ankle, goal_rotation);
    body.humanoid(IkHumanoid {
        left_foot: Some(IkHumanoidGoal::new(target).with_rotation(0.5)),
        ..default()
    });
    body.run(60);
    let bones = body.state().bones().unwrap();
    assert_eq!(bones.shin_twists, [vec![twist], vec![]]);
    assert_eq!(bones.forearm_twists, [vec![], vec![]]);
    let foot_now = body.global(foot);
    assert!(foot_now.translation().distance(ankle) < 1e-3);
    let off = foot_now.rotation().angle_between(goal_rotation);
    assert!(off < 0.01, "the foot {off} rad off its rotation");
    let local = |entity| *body.app.world().get::<Transform>(entity).unwrap();
    let foot_twist = twist_about(local(foot).rotation * foot_local.rotation.inverse(), axis);
    let bone_twist = twist_about(local(twist).rotation, axis);
    assert!(foot_twist.abs() > 0.2, "the foot twisted {foot_twist} rad");
    assert!(
        (bone_twist - 0.5 * foot_twist).abs() < 0.02,
        "the twist bone turned {bone_twist} rad for the foot's {foot_twist}"
    );
}

/// An upper arm's and a thigh's twist bones, half way along the limb: one beside the
/// lower arm (a game rig's `LeftArmTwist` or `upperarm_twist_01_l`) takes back half of
/// the upper arm's own twist; one in line between the upper arm and the lower arm
/// (Rigify's `DEF-upper_arm.L.001`, which the mannequin has) carries half of it, the upper
/// arm none. The same for a thigh's, with the foot's goal. The hand (the foot) stays on
/// its goal.
#[test]
fn an_upper_arms_and_a_thighs_twist_bones_share_their_own_twist() {
    let arm = [B::LeftUpperArm, B::LeftLowerArm, B::LeftHand];
    let leg = [B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot];
    for (scheme, limb, name) in [
        (Scheme::Mixamo, arm, "mixamorig:LeftArmTwist"),
        (Scheme::Rigify, arm, ""),
        (Scheme::Mixamo, leg, "mixamorig:LeftUpLegTwist"),
        (Scheme::Rigify, leg, "DEF-thigh.L.001"),
    ] {
        let in_line = scheme == Scheme::Rigify;
        let mut body = Body::new(scheme);
        let [upper, lower, end] = limb.map(|bone| body.bone(bone));
        let world = body.app.world_mut();
        let lower_local = *world.get::<Transform>(lower).unwrap();
        let twist = if name.is_empty() {
            world.get::<ChildOf>(lower).unwrap().parent()
        } else {
            world
                .spawn((
                    Name::new(name),
                    Transform::from_translation(lower_local.translation * 0.5),
                    ChildOf(upper),
                ))
                .id()
        };
        if in_line && !name.is_empty() {
            world.entity_mut(lower).insert((
                ChildOf(twist),
                Transform {
                    translation: lower_local.translation * 0.5,
                    ..lower_local
                },
            ));
        }
        let rest = |entity| *body.app.world().get::<Transform>(entity).unwrap();
        let [upper_rest, twist_rest, lower_rest] = [upper, twist, lower].map(rest);
        body.run(1);
        // The end's goal: where it stands, turned 1 rad about the upper bone.
        let (top, knee, at) = (
            body.global(upper).translation(),
            body.global(lower).translation(),
            body.global(end).translation(),
        );
        let turn = Quat::from_axis_angle((knee - top).normalize(), 1.0);
        let goal_rotation = turn * body.global(end).rotation();
        let target = Some(IkHumanoidGoal::new(body.target(at, goal_rotation)).with_rotation(0.5));
        body.humanoid(if limb == arm {
            IkHumanoid {
                left_hand: target,
                ..default()
            }
        } else {
            IkHumanoid {
                left_foot: target,
                ..default()
            }
        });
        body.run(60);
        let case = format!("{scheme:?} {:?}", limb[0]);
        let bones = body.state().bones().unwrap();
        let found = if limb == arm {
            &bones.upper_arm_twists
        } else {
            &bones.thigh_twists
        };
        assert_eq!(found[0], vec![twist], "{case}");
        assert_eq!(bones.forearm_twists, [vec![], vec![]], "{case}");
        let end_now = body.global(end);
        assert!(end_now.translation().distance(at) < 1e-4, "{case}");
        let off = end_now.rotation().angle_between(goal_rotation);
        assert!(off < 0.01, "{case}: the end {off} rad off its rotation");
        // Each joint's twist from its rest about its bone down the limb, in its frame.
        let local = |entity| *body.app.world().get::<Transform>(entity).unwrap();
        let own_twist = |entity, rest: Transform, child_rest: Transform| {
            let axis = child_rest.translation.normalize();
            twist_about(rest.rotation.inverse() * local(entity).rotation, axis)
        };
        let below_upper = if in_line { twist_rest } else { lower_rest };
        let upper_twist = own_twist(upper, upper_rest, below_upper);
        // The lower bone's about its bone from its parent, in its parent's frame.
        let lower_twist = twist_about(
            local(lower).rotation * lower_rest.rotation.inverse(),
            lower_rest.translation.normalize(),
        );
        let (whole, bone_world) = if in_line {
            let bone_twist = own_twist(twist, twist_rest, lower_rest);
            (
                upper_twist + bone_twist + lower_twist,
                upper_twist + bone_twist,
            )
        } else {
            // Beside the lower bone, about the upper bone in the upper bone's frame.
            let axis = lower_rest.translation.normalize();
            let back = twist_about(local(twist).rotation * twist_rest.rotation.inverse(), axis);
            (upper_twist + lower_twist, upper_twist + back)
        };
        assert!(
            whole.abs() > 0.1,
            "{case}: the upper bone twisted {whole} rad"
        );
        let upper_part = if in_line { 0.0 } else { 1.0 };
        assert!(
            (upper_twist - upper_part * whole).abs() < 0.01,
            "{case}: the upper bone turned {upper_twist} rad of {whole}"
        );
        assert!(
            (bone_world - 0.5 * whole).abs() < 0.01,
            "{case}: the twist bone turned {bone_world} rad of {whole}"
        );
    }
}

/// With toes, a grounded foot stands on the ground under its middle (half way from the
/// ankle to the toes' base), not under its heel: a ledge just in front of the ankles,
/// under the middle of the feet, lifts both feet onto it.
#[test]
fn with_toes_a_grounded_foot_stands_on_the_ground_under_its_middle() {
    let mut body = Body::new(Scheme::Mixamo);
    let [ankle, toes] = [B::LeftFoot, B::LeftToes].map(|bone| body.rest(bone));
    let middle = (ankle + toes) * 0.5;
    assert!(
        middle.z - ankle.z > 0.02,
        "the toes in front of the ankle: {ankle}, {toes}"
    );
    let height = 0.04;
    body.app
        .insert_resource(Terrain::Ledge {
            z: (ankle.z + middle.z) * 0.5,
            height,
        })
        .add_plugins(IkGroundingPlugin::<TestGround>::default());
    body.humanoid(IkHumanoid {
        grounding: true,
        ..default()
    });
    body.run(120);
    for foot in [B::LeftFoot, B::RightFoot] {
        let (at, rest) = (body.position(foot), body.rest(foot));
        assert!(
            (at.y - (rest.y + height)).abs() < 1e-3,
            "{foot:?} at {at} (at rest {rest}): on the ledge"
        );
    }
}

/// A foot in one frame of a walk.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Foot {
    /// Stepping neither this frame nor the last.
    Planted,
    /// The frame it landed.
    Landed,
    Stepping,
}

/// The mannequin tracked as a VR player is: its head and hands' goals (the targets, at
/// their rest places) and stepping, with `grounding` or not; the targets and their
/// rest places.
fn tracked(body: &mut Body, grounding: bool) -> ([Entity; 3], [Vec3; 3]) {
    let rests = [B::Head, B::LeftHand, B::RightHand].map(|bone| body.rest(bone));
    let targets = rests.map(|at| body.target(at, Quat::IDENTITY));
    body.humanoid(IkHumanoid {
        head: Some(IkHumanoidGoal::new(targets[0])),
        left_hand: Some(IkHumanoidGoal::new(targets[1])),
        right_hand: Some(IkHumanoidGoal::new(targets[2])),
        stepping: Some(IkHumanoidStepping::default()),
        grounding,
        ..default()
    });
    body.run(5);
    (targets, rests)
}

impl Body {
    /// 180 frames with the `targets` moved to their `rests` plus `moved(frame)`, calling
    /// `each` after every frame with what each foot (left, right) did; how many steps
    /// each foot took.
    fn walk(
        &mut self,
        (targets, rests): ([Entity; 3], [Vec3; 3]),
        moved: impl Fn(u32) -> Vec3,
        mut each: impl FnMut(&Body, [Foot; 2]),
    ) -> [u32; 2] {
        let mut steps = [0, 0];
        let mut was_stepping = None;
        for frame in 1..=180 {
            for (target, rest) in targets.iter().zip(rests) {
                self.app
                    .world_mut()
                    .get_mut::<Transform>(*target)
                    .unwrap()
                    .translation = rest + moved(frame);
            }
            self.run(1);
            let now = self.state().stepping();
            let feet = [B::LeftFoot, B::RightFoot].map(|foot| {
                match (now == Some(foot), was_stepping == Some(foot)) {
                    (true, _) => Foot::Stepping,
                    (false, true) => Foot::Landed,
                    (false, false) => Foot::Planted,
                }
            });
            for (index, foot) in [B::LeftFoot, B::RightFoot].into_iter().enumerate() {
                if now == Some(foot) && was_stepping != Some(foot) {
                    steps[index] += 1;
                }
            }
            each(self, feet);
            was_stepping = now;
        }
        steps
    }
}

#[test]
fn with_head_and_hands_only_the_feet_stay_planted_and_step_after_the_body() {
    let mut body = Body::new(Scheme::Mixamo);
    let stepping = IkHumanoidStepping::default();
    let tracked = tracked(&mut body, false);
    let targets = tracked.0;
    // The player walks forward (+Z) and a little to the left, 5 mm a frame (0.3 m/s) for
    // two seconds; then stands.
    let walk = Vec3::new(0.0015, 0.0, 0.005);
    let mut head_error = 0.0f32;
    let mut hand_error = 0.0f32;
    let mut slide = 0.0f32;
    let mut feet = [B::LeftFoot, B::RightFoot].map(|foot| body.position(foot));
    let steps = body.walk(
        tracked,
        |frame| walk * frame.min(120) as f32,
        |body, now| {
            for (index, foot) in [B::LeftFoot, B::RightFoot].into_iter().enumerate() {
                let at = body.position(foot);
                // A planted foot does not slide.
                if now[index] == Foot::Planted {
                    slide = slide.max(at.distance(feet[index]));
                }
                feet[index] = at;
            }
            // The hands keep up; the head as far as the legs let the pelvis stand.
            for (target, bone) in targets.iter().zip([B::Head, B::LeftHand, B::RightHand]) {
                let at = body.global(*target).translation();
                let error = body.position(bone).distance(at);
                if bone == B::Head {
                    head_error = head_error.max(error);
                } else {
                    hand_error = hand_error.max(error);
                }
            }
        },
    );
    println!("steps {steps:?}, head at most {head_error} m off, hands {hand_error}, slide {slide}");
    // 60 cm walked in steps of at most 25 cm: each foot stepped, twice or more.
    assert!(steps[0] >= 2 && steps[1] >= 2, "steps {steps:?}");
    // A planted foot held (0.12 mm here); the hands reached (0.06 mm).
    assert!(slide < 1e-3, "a planted foot slid {slide} m in a frame");
    assert!(hand_error < 1e-3, "a hand was {hand_error} m off");
    // While a foot lags behind, the legs hold the pelvis lower than the head would have
    // it, by at most the drop that starts a step (3.7 cm here, the legs near straight).
    assert!(head_error < 0.05, "the head was {head_error} m off");
    // Standing, the head is reached again.
    let head = body.global(targets[0]).translation();
    assert!(body.position(B::Head).distance(head) < 1e-3);
    // Standing again, the feet are under the body, where the rest pose has them.
    let moved = walk * 120.0;
    for foot in [B::LeftFoot, B::RightFoot] {
        let off = body.position(foot) - (body.rest(foot) + moved);
        assert!(
            Vec3::new(off.x, 0.0, off.z).length() <= stepping.length * 0.2 + 1e-3,
            "the {foot:?} is {off} from under the body"
        );
        assert!(
            off.y.abs() < 2e-3,
            "the {foot:?} stands {off} off the ground"
        );
    }
}

impl Body {
    /// Turns `target` about up from `rotation` by 90 degrees to the left over a second
    /// (never less than `from` radians), 150 frames; whether each foot (left, right)
    /// stepped.
    fn turn_over_a_second(&mut self, target: Entity, rotation: Quat, from: f32) -> [bool; 2] {
        let mut stepped = [false, false];
        for frame in 1..=150 {
            let angle = std::f32::consts::FRAC_PI_2 * (frame as f32 / 60.0).min(1.0);
            self.app
                .world_mut()
                .get_mut::<Transform>(target)
                .unwrap()
                .rotation = Quat::from_rotation_y(angle.max(from)) * rotation;
            self.run(1);
            match self.state().stepping() {
                Some(B::LeftFoot) => stepped[0] = true,
                Some(B::RightFoot) => stepped[1] = true,
                _ => {}
            }
        }
        stepped
    }

    /// Asserts that the feet stand about where the body wants them with its hips at
    /// `hips`, turned by `turn` from the rest pose (within a fifth of the step length).
    fn assert_feet_under(&self, hips: Vec3, turn: Quat, stepping: &IkHumanoidStepping) {
        for foot in [B::LeftFoot, B::RightFoot] {
            let wanted = hips + turn * (self.rest(foot) - self.rest(B::Hips));
            let off = self.position(foot) - wanted;
            assert!(
                Vec3::new(off.x, 0.0, off.z).length() <= stepping.length * 0.2 + 1e-3,
                "the {foot:?} is {off} from where the body wants it"
            );
        }
    }
}

#[test]
fn the_body_turns_after_the_heads_goal_and_the_feet_step_under_it() {
    let mut body = Body::new(Scheme::Vrm);
    body.run(1);
    let head = body.global(body.bone(B::Head));
    let hips_rest = body.global(body.bone(B::Hips));
    let target = body.target(head.translation(), head.rotation());
    let stepping = IkHumanoidStepping::default();
    body.humanoid(IkHumanoid {
        head: Some(IkHumanoidGoal::new(target).with_rotation(0.3)),
        stepping: Some(stepping),
        ..default()
    });
    body.run(5);
    let hips_yaw = |body: &Body| {
        let forward =
            body.global(body.bone(B::Hips)).rotation() * hips_rest.rotation().inverse() * Vec3::Z;
        forward.x.atan2(forward.z)
    };
    let turn_head = |body: &mut Body, angle: f32| {
        body.app
            .world_mut()
            .get_mut::<Transform>(target)
            .unwrap()
            .rotation = Quat::from_rotation_y(angle) * head.rotation();
    };
    // A look 20 degrees aside, within `body_turn`: the body stays.
    turn_head(&mut body, 20f32.to_radians());
    body.run(60);
    assert!(
        hips_yaw(&body).abs() < 1e-3,
        "the hips turned {}",
        hips_yaw(&body)
    );
    assert_eq!(body.state().stepping(), None);
    // The head turns 90 degrees to the left over a second: the body follows, `body_turn`
    // behind, and both feet step under it.
    let stepped = body.turn_over_a_second(target, head.rotation(), 20f32.to_radians());
    assert_eq!(stepped, [true, true]);
    let expected = std::f32::consts::FRAC_PI_2 - stepping.body_turn;
    assert!(
        (hips_yaw(&body) - expected).abs() < 0.02,
        "the hips turned {} rad, not {expected}",
        hips_yaw(&body)
    );
    // The head on its goal, its rotation too; the feet turned with the body.
    let head_now = body.global(body.bone(B::Head));
    assert!(head_now.translation().distance(head.translation()) < 0.01);
    let goal = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2) * head.rotation();
    assert!(head_now.rotation().angle_between(goal) < 0.05);
    let turn = Quat::from_rotation_y(hips_yaw(&body));
    body.assert_feet_under(body.position(B::Hips), turn, &stepping);
}

/// Walking with stepping and grounding over a 4 cm ledge, the feet land and stand on the
/// ground under their middle (half way from the ankle to the toes' base, where the
/// grounding stands a foot): with the ledge 25 cm ahead, and 33 cm ahead, where the left
/// foot lands with its ankle before the edge and its middle beyond it (on the ledge).
#[test]
fn stepping_with_grounding_plants_the_feet_on_uneven_ground() {
    for (edge, straddles) in [(0.25, false), (0.33, true)] {
        let ledge = Terrain::Ledge {
            z: edge,
            height: 0.04,
        };
        let mut body = Body::new(Scheme::Mixamo);
        body.app
            .insert_resource(ledge)
            .add_plugins(IkGroundingPlugin::<TestGround>::default());
        let tracked = tracked(&mut body, true);
        let ankle = [B::LeftFoot, B::RightFoot].map(|foot| body.rest(foot).y);
        let feet = [B::LeftFoot, B::RightFoot];
        let middle = |body: &Body, index: usize| {
            let toes = [B::LeftToes, B::RightToes][index];
            (body.position(feet[index]) + body.position(toes)) * 0.5
        };
        // How far each foot's ankle stands off the ground under its middle, in the rest
        // pose's height.
        let off_ground = |body: &Body| {
            feet.into_iter()
                .zip(ankle)
                .enumerate()
                .map(|(index, (foot, ankle))| {
                    let under = middle(body, index);
                    body.position(foot).y - ankle - ledge.height(under.x, under.z)
                })
                .collect::<Vec<_>>()
        };
        // The player walks forward, onto the ledge and beyond, 5 mm a frame for two
        // seconds, the head and the hands rising with the ground under them; then stands.
        let mut worst = 0.0f32;
        let mut landing = 0.0f32;
        let mut on_the_ledge = [false, false];
        let mut straddled = false;
        let moved = |frame: u32| {
            let travelled = Vec3::Z * 0.005 * frame.min(120) as f32;
            travelled + Vec3::Y * ledge.height(0.0, travelled.z)
        };
        let steps = body.walk(tracked, moved, |body, now| {
            let off = off_ground(body);
            for (index, foot) in feet.into_iter().enumerate() {
                match now[index] {
                    // A planted foot stands on the ground under it.
                    Foot::Planted => {
                        worst = worst.max(off[index].abs());
                        let at = body.position(foot).z;
                        on_the_ledge[index] |= at > edge + 0.02;
                        straddled |= at < edge && middle(body, index).z > edge;
                    }
                    Foot::Landed => landing = landing.max(off[index].abs()),
                    Foot::Stepping => {}
                }
            }
        });
        println!(
            "edge {edge}: steps {steps:?}, planted feet at most {worst} m off the ground, landing {landing}"
        );
        assert!(
            steps[0] >= 2 && steps[1] >= 2,
            "edge {edge}: steps {steps:?}"
        );
        assert_eq!(
            on_the_ledge,
            [true, true],
            "edge {edge}: both feet on the ledge"
        );
        assert_eq!(
            straddled, straddles,
            "edge {edge}: a foot planted over the edge"
        );
        // (0.09 mm here; 0.01 mm in the frames the feet land.)
        assert!(
            worst < 5e-4,
            "edge {edge}: a planted foot stood {worst} m off the ground under it"
        );
        assert!(
            landing < 5e-4,
            "edge {edge}: a foot landed {landing} m off the ground under it"
        );
        for off in off_ground(&body) {
            assert!(
                off.abs() < 5e-4,
                "edge {edge}: standing, a foot is {off} m off the ground"
            );
        }
    }
}

#[test]
fn the_feet_step_when_the_body_turns_too_far() {
    let mut body = Body::new(Scheme::Vrm);
    body.run(1);
    let hips = body.global(body.bone(B::Hips));
    let target = body.target(hips.translation(), hips.rotation());
    let stepping = IkHumanoidStepping::default();
    body.humanoid(IkHumanoid {
        pelvis: Some(IkHumanoidGoal::new(target).with_rotation(1.0)),
        stepping: Some(stepping),
        ..default()
    });
    body.run(5);
    // The pelvis turns 90 degrees to the left over a second, on the spot.
    let stepped = body.turn_over_a_second(target, hips.rotation(), 0.0);
    assert_eq!(stepped, [true, true]);
    // The feet stand turned with the body, about where it wants them.
    let turn = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
    body.assert_feet_under(hips.translation(), turn, &stepping);
}
