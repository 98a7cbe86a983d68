//! Headless app tests: `MinimalPlugins` + `TransformPlugin` + the plugin, on the Kyle-like
//! skeleton of Scene1.

mod common;

use bevy::prelude::*;
use bevy_jacobian_ik::kyle::{KyleSkeleton, Side};
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{IkDriven, IkInvalid, IkKeepSkeletons, jacobian_ik::rigs};
use common::{Frame, Scene, TestApp, spawn_robot};

const START: Vec3 = Vec3::new(-0.45, 1.1, 0.25);

/// The robot with one target at `START` and the chain `chain` makes for it.
fn scene(chain: impl FnOnce(&KyleSkeleton, Entity) -> IkChain) -> Scene {
    Scene::new(&[START], |skeleton, targets| chain(skeleton, targets[0]))
}

fn kyle_scene() -> Scene {
    scene(|skeleton, target| skeleton.right_arm_chain(target))
}

impl Scene {
    fn chain(&self) -> &IkChain {
        self.ik()
    }

    fn chain_mut(&mut self) -> Mut<'_, IkChain> {
        self.ik_mut()
    }

    fn target(&self) -> Entity {
        self.targets[0]
    }

    fn target_position(&self) -> Vec3 {
        self.app
            .component::<GlobalTransform>(self.target())
            .translation()
    }

    fn arm_transforms(&self) -> Vec<Transform> {
        rigs::KYLE_RIGHT_ARM
            .iter()
            .map(|name| *self.app.component::<Transform>(self.joint(name)))
            .collect()
    }
}

/// Rotations that move every unit vector by less than `tolerance`.
fn same_rotation(a: Quat, b: Quat, tolerance: f32) -> bool {
    [Vec3::X, Vec3::Y, Vec3::Z]
        .iter()
        .all(|v| (a * *v).distance(b * *v) < tolerance)
}

fn circle(frame: u32) -> Vec3 {
    let t = frame as f32 / 60.0;
    START
        + Vec3::new(
            0.08 * (2.0 * t).cos(),
            0.12 * (1.5 * t).sin(),
            0.08 * t.sin(),
        )
}

#[test]
fn right_arm_follows_a_target_moved_every_frame_in_the_same_frame() {
    let mut scene = kyle_scene();
    scene.set_path(0, circle);
    let frames = scene
        .run_until(IkState::Converged, 30)
        .expect("converges from rest");
    assert!(frames <= 3, "took {frames} frames");
    let tolerance = scene.chain().settings.tolerance;
    let bones: Vec<Vec3> = scene
        .arm_transforms()
        .iter()
        .map(|t| t.translation)
        .collect();
    for frame in 0..300 {
        scene.app.update();
        // The target moved in this frame's Update; the propagated fingertip of the same
        // frame is on it.
        let error = scene
            .fingertip(Side::Right)
            .distance(scene.target_position());
        assert!(error <= tolerance * 1.01, "frame {frame}: {error} m");
        assert_eq!(scene.status().state, IkState::Converged, "frame {frame}");
        assert!(
            (scene.target_position() - circle(scene.app.world().resource::<Frame>().0)).length()
                < 1e-6
        );
    }
    // Bones never change length: only rotations are written.
    let after: Vec<Vec3> = scene
        .arm_transforms()
        .iter()
        .map(|t| t.translation)
        .collect();
    assert_eq!(bones, after);
    assert!(scene.all_transforms_finite());
}

#[test]
fn a_bone_put_in_above_the_arm_or_below_the_hand_is_read_the_frame_it_comes() {
    // The walks up from the arm to the world and from the fingertip to the wrist read
    // this frame's hierarchy: a bone put in since the last frame counts at once.
    let mut scene = kyle_scene();
    scene.run(30);
    assert_eq!(scene.status().state, IkState::Converged);
    let tolerance = scene.chain().settings.tolerance;
    let ribs = scene.joint("Ribs");
    let root = scene.joint("Root");
    let tip = scene.joint(rigs::KYLE_RIGHT_EFFECTOR);
    let finger = scene
        .app
        .world()
        .get::<ChildOf>(tip)
        .map(ChildOf::parent)
        .unwrap();
    // A bone 4 cm aside between the root and the ribs (the arm's base moves), then one
    // 1 cm long between the fingertip and the finger joint above it (the effector moves
    // in the wrist's frame): each time the same frame's rendered fingertip is on the
    // target.
    for (parent, child, offset) in [
        (root, ribs, Vec3::new(0.04, 0.0, 0.0)),
        (finger, tip, Vec3::new(-0.01, 0.0, 0.0)),
    ] {
        let world = scene.app.world_mut();
        let rest = world.get::<Transform>(child).unwrap().translation;
        let bone = world
            .spawn((Transform::from_translation(offset), ChildOf(parent)))
            .id();
        world
            .entity_mut(child)
            .insert((ChildOf(bone), Transform::from_translation(rest - offset)));
        // Where the child's frame now is differs from before by the bone's frame only
        // if something reads it: move the bone so that it does.
        world.get_mut::<Transform>(bone).unwrap().translation = offset * 2.0;
        scene.app.update();
        let error = scene
            .fingertip(Side::Right)
            .distance(scene.target_position());
        assert!(
            error <= tolerance * 1.01,
            "{error} m off after the bone went in"
        );
        assert_eq!(scene.status().state, IkState::Converged);
    }
}

#[test]
fn every_method_tracks_the_moving_target() {
    for method in [
        IkMethod::default(),
        IkMethod::COURSEWORK_DLS,
        IkMethod::SelectivelyDamped { gamma_max: 0.785 },
        IkMethod::PseudoInverse { threshold: 0.01 },
        IkMethod::AdaptiveTranspose,
    ] {
        let mut scene = scene(|skeleton, target| {
            skeleton
                .right_arm_chain(target)
                .with_method(method)
                .with_iterations(100)
        });
        scene.set_path(0, circle);
        let mut worst: f32 = 0.0;
        for frame in 0..200 {
            scene.app.update();
            if frame >= 20 {
                worst = worst.max(
                    scene
                        .fingertip(Side::Right)
                        .distance(scene.target_position()),
                );
            }
        }
        assert!(worst < 2e-3, "{method:?}: worst error {worst} m");
    }
}

#[test]
fn status_moves_through_its_states() {
    let mut scene = kyle_scene();
    assert_eq!(scene.status().state, IkState::Pending);
    scene.app.update();
    assert_ne!(scene.status().state, IkState::Pending);
    assert!(scene.run_until(IkState::Converged, 10).is_some());
    assert!(scene.status().error <= 1e-3);
    scene.app.update();
    // Converged and still: no iteration needed, nothing written.
    assert_eq!(scene.status().iterations, 0);

    // Out of reach: the arm stretches towards it, then holds still.
    scene.chain_mut().effector.target = IkTarget::Point(Vec3::new(-2.0, 1.5, 1.0));
    assert!(scene.run_until(IkState::Unreachable, 60).is_some());
    let held = scene.arm_transforms();
    for _ in 0..20 {
        scene.app.update();
        assert_eq!(scene.status().state, IkState::Unreachable);
        assert_eq!(scene.arm_transforms(), held, "held still, exactly");
    }
    let shoulder = scene
        .app
        .component::<GlobalTransform>(scene.joint(rigs::KYLE_RIGHT_ARM[0]))
        .translation();
    let best = Vec3::new(-2.0, 1.5, 1.0).distance(shoulder)
        - rigs::kyle_right_arm(Default::default()).reach(0);
    assert!(scene.status().error < best + 0.02);

    // Back in reach.
    scene.chain_mut().effector.target = IkTarget::Entity(scene.target());
    assert!(scene.run_until(IkState::Converged, 30).is_some());

    // Disabled chains are left alone.
    scene.chain_mut().settings.enabled = false;
    scene.set_path(0, circle);
    let before = scene.arm_transforms();
    scene.app.update();
    assert_eq!(scene.status().state, IkState::Disabled);
    assert_eq!(before, scene.arm_transforms());
    scene.chain_mut().settings.enabled = true;
    scene.app.update();
    assert_eq!(scene.status().state, IkState::Converged);
}

/// Sets up the chain, converges it, applies `edit`, and checks that the chain becomes
/// invalid for `reason` with the arm untouched and every transform finite.
fn assert_rejected(edit: impl FnOnce(&mut Scene), reason: fn(&Scene) -> IkInvalid) {
    let mut scene = kyle_scene();
    scene.run_until(IkState::Converged, 10).unwrap();
    edit(&mut scene);
    let before = scene.arm_transforms();
    for _ in 0..3 {
        scene.app.update();
        assert_eq!(scene.status().state, IkState::Invalid(reason(&scene)));
        assert_eq!(scene.arm_transforms(), before);
    }
    assert!(scene.all_transforms_finite());
}

#[test]
fn a_reparented_joint_is_reported_until_the_chain_is_edited() {
    let mut scene = kyle_scene();
    scene.run_until(IkState::Converged, 10).unwrap();
    // The forearm moves under the left upper arm: wrist and two ancestors would now be
    // the left upper arm, the forearm and the wrist.
    let forearm = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
    let left_upper = scene.joint(rigs::KYLE_LEFT_ARM[0]);
    scene
        .app
        .world_mut()
        .entity_mut(forearm)
        .insert(ChildOf(left_upper));
    let left_before = *scene.app.component::<Transform>(left_upper);
    let target = scene.target();
    scene.transform_mut(target).translation += Vec3::new(0.05, 0.05, 0.0);
    for _ in 0..3 {
        scene.app.update();
        assert_eq!(
            scene.status().state,
            IkState::Invalid(IkInvalid::HierarchyChanged(forearm))
        );
        assert_eq!(
            *scene.app.component::<Transform>(left_upper),
            left_before,
            "the new, unrelated parent is not turned"
        );
    }
    // Edited (here only touched), the chain solves the joints it now names.
    scene.chain_mut().set_changed();
    scene.run(3);
    assert!(!matches!(scene.status().state, IkState::Invalid(_)));
    assert_eq!(scene.cache().joints()[0], left_upper);
}

#[test]
fn non_finite_targets_are_rejected() {
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        assert_rejected(
            |scene| scene.chain_mut().effector.target = IkTarget::Point(Vec3::new(bad, 1.0, 0.0)),
            |_| IkInvalid::NonFiniteTarget,
        );
        // A target entity moved to NaN.
        assert_rejected(
            |scene| {
                let target = scene.target();
                scene.transform_mut(target).translation.y = bad;
            },
            |_| IkInvalid::NonFiniteTarget,
        );
    }
}

#[test]
fn nonsense_parameters_are_rejected() {
    let edits: [fn(&mut IkSettings); 10] = [
        |c| c.method = IkMethod::DampedLeastSquares { lambda: 0.0 },
        |c| c.method = IkMethod::DampedLeastSquares { lambda: -0.1 },
        |c| c.method = IkMethod::JacobianTranspose { alpha: 0.0 },
        |c| c.method = IkMethod::JacobianTranspose { alpha: -16.0 },
        |c| {
            c.method = IkMethod::PseudoInverse {
                threshold: f32::NAN,
            }
        },
        |c| c.iterations = 0,
        |c| c.tolerance = -1.0,
        |c| c.max_joint_step = f32::INFINITY,
        |c| c.max_joint_step = 1e-30,
        |c| c.error_clamp = Some(0.0),
    ];
    for edit in edits {
        let mut scene = kyle_scene();
        scene.run_until(IkState::Converged, 10).unwrap();
        edit(&mut scene.chain_mut().settings);
        scene.set_path(0, circle);
        let before = scene.arm_transforms();
        for _ in 0..3 {
            scene.app.update();
            assert!(
                matches!(
                    scene.status().state,
                    IkState::Invalid(IkInvalid::InvalidParameter { .. })
                ),
                "{:?}",
                scene.status()
            );
            assert_eq!(scene.arm_transforms(), before);
            // The status says how far the hand is, as it stands (not 0, nor the error
            // of the last frame solved).
            let distance = scene
                .fingertip(Side::Right)
                .distance(scene.target_position());
            assert!(
                distance > 0.01 && (scene.status().error - distance).abs() < 1e-4,
                "{:?} with the hand {distance} m off",
                scene.status()
            );
        }
        // Fixing the value resumes solving.
        let fixed = scene.skeleton.right_arm_chain(scene.target());
        *scene.chain_mut() = fixed;
        assert!(scene.run_until(IkState::Converged, 10).is_some());
    }
}

#[test]
fn joints_that_are_not_an_ancestor_line_are_rejected() {
    assert_rejected(
        |scene| {
            let joints = [
                rigs::KYLE_RIGHT_ARM[0],
                rigs::KYLE_RIGHT_ARM[2],
                rigs::KYLE_RIGHT_ARM[1],
            ]
            .map(|n| scene.joint(n));
            scene.chain_mut().effector.joints = IkJoints::from(joints);
        },
        |scene| IkInvalid::NotAnAncestorLine(scene.joint(rigs::KYLE_RIGHT_ARM[2])),
    );
    assert_rejected(
        |scene| scene.chain_mut().effector.joints = IkJoints::Listed(vec![]),
        |_| IkInvalid::NoJoints,
    );
    assert_rejected(
        |scene| {
            let root = scene.skeleton.root;
            scene.chain_mut().effector.joints = IkJoints::TipAndAncestors {
                tip: root,
                ancestors: 5,
            };
            scene.chain_mut().effector.end_effector = root;
        },
        |scene| IkInvalid::TooFewAncestors(scene.skeleton.root),
    );
}

#[test]
fn an_effector_not_below_the_last_joint_is_rejected() {
    assert_rejected(
        |scene| {
            scene.chain_mut().effector.end_effector = scene.joint("Left_Middle_Finger_Joint_01c")
        },
        |scene| IkInvalid::EffectorNotBelowChain(scene.joint("Left_Middle_Finger_Joint_01c")),
    );
}

#[test]
fn a_zero_length_bone_is_rejected() {
    // The effector is the wrist itself, with no offset: the wrist cannot move it.
    assert_rejected(
        |scene| {
            let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
            let mut chain = scene.chain_mut();
            chain.effector.end_effector = wrist;
            chain.effector.effector_offset = Vec3::ZERO;
        },
        |scene| IkInvalid::ZeroLengthBone(scene.joint(rigs::KYLE_RIGHT_ARM[2])),
    );
}

#[test]
fn despawned_joints_and_targets_are_reported_not_panicked_on() {
    // The target goes away.
    assert_rejected(
        |scene| {
            let target = scene.target();
            scene.app.world_mut().despawn(target);
        },
        |scene| IkInvalid::MissingTarget(scene.target()),
    );
    // A listed joint goes away while the chain runs (the wrist, with the hand below it).
    let mut scene = kyle_scene();
    let wrist = scene.joint(rigs::KYLE_RIGHT_ARM[2]);
    let joints = rigs::KYLE_RIGHT_ARM.map(|n| scene.joint(n));
    scene.chain_mut().effector.joints = IkJoints::from(joints);
    scene.set_path(0, circle);
    scene.run_until(IkState::Converged, 10).unwrap();
    scene.app.world_mut().despawn(wrist);
    for _ in 0..3 {
        scene.app.update();
        assert_eq!(
            scene.status().state,
            IkState::Invalid(IkInvalid::MissingJoint(wrist))
        );
    }
    assert!(scene.all_transforms_finite());
    // The chain entity itself can go, too.
    let chain = scene.ik;
    scene.app.world_mut().despawn(chain);
    scene.app.update();
}

#[test]
fn targets_on_a_joint_or_on_the_effector_are_handled() {
    // Exactly on the effector: converged without a single iteration.
    let mut scene = kyle_scene();
    scene.chain_mut().settings.enabled = false;
    scene.app.update();
    scene.chain_mut().settings.enabled = true;
    let tip = scene.fingertip(Side::Right);
    scene.chain_mut().effector.target = IkTarget::Point(tip);
    scene.app.update();
    assert_eq!(scene.status().state, IkState::Converged);
    assert_eq!(scene.status().iterations, 0);

    // Exactly on a joint of the chain (the elbow, the wrist) or on its base.
    for name in [
        rigs::KYLE_RIGHT_ARM[1],
        rigs::KYLE_RIGHT_ARM[2],
        rigs::KYLE_RIGHT_ARM[0],
    ] {
        let mut scene = kyle_scene();
        scene.chain_mut().settings.enabled = false;
        scene.app.update();
        scene.chain_mut().settings.enabled = true;
        let joint = scene
            .app
            .component::<GlobalTransform>(scene.joint(name))
            .translation();
        assert!(joint.length() > 0.5, "rest pose propagated");
        scene.chain_mut().effector.target = IkTarget::Point(joint);
        for _ in 0..30 {
            scene.app.update();
            assert!(
                !matches!(scene.status().state, IkState::Invalid(_)),
                "{name}"
            );
        }
        // The arm folds so the fingertip reaches the joint's old position.
        assert_eq!(scene.status().state, IkState::Converged, "{name}");
        assert!(
            scene.fingertip(Side::Right).distance(joint) <= 1e-3,
            "{name}"
        );
        assert!(scene.all_transforms_finite());
    }
}

/// Computes the left wrist position by hand from the bone offsets, with explicit
/// rotation matrices (not quaternions) combined as Rz * Ry * Rx.
fn wrist_by_hand(skeleton_angles: [Vec3; 2]) -> Vec3 {
    fn matrix(degrees: Vec3) -> Mat3 {
        let (x, y, z) = (
            degrees.x.to_radians(),
            degrees.y.to_radians(),
            degrees.z.to_radians(),
        );
        let rx =
            Mat3::from_cols_array(&[1.0, 0.0, 0.0, 0.0, x.cos(), x.sin(), 0.0, -x.sin(), x.cos()]);
        let ry =
            Mat3::from_cols_array(&[y.cos(), 0.0, -y.sin(), 0.0, 1.0, 0.0, y.sin(), 0.0, y.cos()]);
        let rz =
            Mat3::from_cols_array(&[z.cos(), z.sin(), 0.0, -z.sin(), z.cos(), 0.0, 0.0, 0.0, 1.0]);
        rz * ry * rx
    }
    let rest = |name: &str| rigs::kyle_joint(name).unwrap().rest_position;
    let [shoulder, elbow, wrist] = rigs::KYLE_LEFT_ARM.map(rest);
    let upper = matrix(skeleton_angles[0]);
    let fore = matrix(skeleton_angles[1]);
    shoulder + upper * (elbow - shoulder) + upper * fore * (wrist - elbow)
}

#[test]
fn fk_angles_pose_the_left_arm_as_computed_by_hand() {
    let mut scene = kyle_scene();
    let fk = scene.skeleton.left_arm_controller();
    let arm = scene.app.world_mut().spawn(fk).id();
    let wrist = scene.joint(rigs::KYLE_LEFT_ARM[2]);
    let rest_wrist = rigs::kyle_joint(rigs::KYLE_LEFT_ARM[2])
        .unwrap()
        .rest_position;

    // Adding the controller captures the current (rest) angles and moves nothing.
    scene.app.update();
    let controller = scene.app.component::<FkController>(arm).clone();
    assert!(!controller.capture);
    assert!(controller.joints.iter().all(|j| j.angles.length() < 1e-4));
    let at_rest = scene.app.component::<GlobalTransform>(wrist).translation();
    assert!(at_rest.distance(rest_wrist) < 1e-5);

    for angles in [
        [Vec3::new(0.0, 0.0, 90.0), Vec3::ZERO],
        [Vec3::new(30.0, 45.0, 60.0), Vec3::new(-20.0, 10.0, 70.0)],
        [Vec3::new(-80.0, 15.0, -35.0), Vec3::new(0.0, -90.0, 10.0)],
    ] {
        {
            let mut controller = scene.app.component_mut::<FkController>(arm);
            controller.joints[0].angles = angles[0];
            controller.joints[1].angles = angles[1];
            controller.joints[2].angles = Vec3::new(10.0, 20.0, 30.0);
            // Not applied until asked (the Rotate button).
        }
        scene.app.update();
        assert!(
            scene
                .app
                .component::<GlobalTransform>(wrist)
                .translation()
                .distance(wrist_by_hand(angles))
                > 1e-3
                || angles[0] == Vec3::ZERO
        );
        scene.app.component_mut::<FkController>(arm).apply = true;
        scene.app.update();
        let posed = scene.app.component::<GlobalTransform>(wrist).translation();
        let expected = wrist_by_hand(angles);
        assert!(
            posed.distance(expected) < 1e-5,
            "{angles:?}: {posed} vs {expected}"
        );
        assert!(!scene.app.component::<FkController>(arm).apply);

        // Reading the angles back gives the typed ones.
        scene.app.component_mut::<FkController>(arm).capture = true;
        scene.app.update();
        let read = scene.app.component::<FkController>(arm).clone();
        for (joint, typed) in
            read.joints
                .iter()
                .zip([angles[0], angles[1], Vec3::new(10.0, 20.0, 30.0)])
        {
            let back = bevy_jacobian_ik::fk::rotation_from_angles(joint.angles);
            let wanted = bevy_jacobian_ik::fk::rotation_from_angles(typed);
            assert!(same_rotation(back, wanted, 1e-4));
        }
    }

    // Non-finite angles leave the joint alone.
    let before = *scene
        .app
        .component::<Transform>(scene.joint(rigs::KYLE_LEFT_ARM[0]));
    {
        let mut controller = scene.app.component_mut::<FkController>(arm);
        controller.joints[0].angles = Vec3::new(f32::NAN, 0.0, 0.0);
        controller.apply = true;
    }
    scene.app.update();
    assert_eq!(
        *scene
            .app
            .component::<Transform>(scene.joint(rigs::KYLE_LEFT_ARM[0])),
        before
    );
    assert!(scene.all_transforms_finite());
}

#[test]
fn many_chains_solve_together() {
    // Enough chains for several batches of the parallel solve and write; then a second
    // chain on the first robot's arm, which is reported: the first chain keeps the arm.
    let mut app = common::app();
    let world = app.world_mut();
    let mut chains = Vec::new();
    let mut arms = Vec::new();
    let mut first_arm = None;
    for i in 0..400 {
        let offset = Vec3::new((i % 8) as f32 * 2.0, 0.0, (i / 8) as f32 * 2.0);
        let (_, skeleton) = spawn_robot(world, Transform::from_translation(offset));
        let target = offset + START + Vec3::new(0.0, (i as f32 * 0.37).sin() * 0.1, 0.0);
        chains.push(world.spawn(skeleton.right_arm_chain(target)).id());
        first_arm.get_or_insert(skeleton.right_arm_chain(target + Vec3::new(0.0, 0.05, 0.0)));
        arms.push(rigs::KYLE_RIGHT_ARM.map(|name| skeleton.joint(name).unwrap()));
    }
    app.run_frames(5);
    for chain in &chains {
        assert_eq!(app.component::<IkStatus>(*chain).state, IkState::Converged);
    }
    let state = |app: &App, chain: Entity| app.component::<IkStatus>(chain).state;
    // Whether robot `robot`'s arm is marked as turned by `chain`. (This replaces
    // `IkWorkers::writes_in_parallel`, gone with the plugin's worker pool: the joints
    // now say which chain turns them.)
    let turned_by = |app: &App, robot: usize, chain: Entity| {
        arms[robot]
            .iter()
            .all(|joint| app.world().get::<IkDriven>(*joint).map(IkDriven::owner) == Some(chain))
    };
    assert!(
        (0..chains.len()).all(|i| turned_by(&app, i, chains[i])),
        "no shared joint: every arm is its own chain's"
    );
    let sharing = app.world_mut().spawn(first_arm.unwrap()).id();
    app.run_frames(5);
    assert_eq!(
        state(&app, sharing),
        IkState::Invalid(IkInvalid::SharedJoint(arms[0][0], chains[0])),
        "a shared joint: the second chain on the arm is reported"
    );
    assert!(turned_by(&app, 0, chains[0]));
    for chain in &chains[1..] {
        assert_eq!(app.component::<IkStatus>(*chain).state, IkState::Converged);
    }
    // Two chains on the first arm, and nothing breaks.
    assert!(app.component::<IkStatus>(sharing).error.is_finite());
    let mut transforms = app.world_mut().query::<&Transform>();
    assert!(transforms.iter(app.world()).all(|t| t.is_finite()));
    // Without the second chain the first one has its arm to itself.
    app.world_mut().despawn(sharing);
    app.run_frames(3);
    assert!(turned_by(&app, 0, chains[0]));
    assert_eq!(state(&app, chains[0]), IkState::Converged);
    // A copy of a chain (its cache cloned too) while another chain goes, so that the
    // number of chains stays the same, is noticed.
    let copied = {
        let world = app.world_mut();
        let copied = world.commands().entity(chains[3]).clone_and_spawn().id();
        world.despawn(chains[4]);
        world.flush();
        copied
    };
    app.run_frames(3);
    assert_eq!(
        state(&app, copied),
        IkState::Invalid(IkInvalid::SharedJoint(arms[3][0], chains[3])),
        "the copy shares the arm of the chain it copies"
    );
    app.world_mut().despawn(copied);
    app.run_frames(3);
    // The copy's cloned cache took none of the arm's marks with it.
    assert!(turned_by(&app, 3, chains[3]));
    assert_eq!(state(&app, chains[3]), IkState::Converged);
    // A chain moved onto another robot's arm is noticed too.
    let second_arm = app.component::<IkChain>(chains[1]).effector.joints.clone();
    app.component_mut::<IkChain>(chains[2]).effector.joints = second_arm;
    app.run_frames(3);
    assert_eq!(
        state(&app, chains[2]),
        IkState::Invalid(IkInvalid::SharedJoint(arms[1][0], chains[1]))
    );
    assert!(turned_by(&app, 1, chains[1]));
}

#[test]
fn a_joint_override_makes_the_elbow_a_hinge() {
    let mut scene = kyle_scene();
    let elbow = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
    scene
        .app
        .world_mut()
        .entity_mut(elbow)
        .insert(IkJoint::new(IkJointModel::Hinge { axis: Vec3::Z }));
    scene.set_path(0, circle);
    assert!(scene.run_until(IkState::Converged, 10).is_some());
    scene.run(60);
    // The elbow only ever turned about its local Z axis (its rest rotation is identity).
    let rotation = scene.app.component::<Transform>(elbow).rotation;
    assert!(
        rotation.x.abs() < 1e-5 && rotation.y.abs() < 1e-5,
        "{rotation:?}"
    );
    assert!(rotation.z.abs() > 1e-3, "the elbow moved");
    assert_eq!(scene.status().state, IkState::Converged);
}

/// The right arm's joints, upper arm first.
fn right_arm(scene: &Scene) -> [Entity; 3] {
    rigs::KYLE_RIGHT_ARM.map(|name| scene.joint(name))
}

/// Cone limits on the right arm: each joint's bone swings at most `swing` and twists
/// at most `twist`.
fn limit_right_arm(scene: &mut Scene, swing: f32, twist: f32) -> Vec<IkJointLimits> {
    let joints = right_arm(scene);
    let mut limits = Vec::new();
    for (index, joint) in joints.iter().enumerate() {
        let next = joints
            .get(index + 1)
            .copied()
            .unwrap_or(scene.joint(rigs::KYLE_RIGHT_EFFECTOR));
        let bone = scene.app.component::<Transform>(next).translation;
        let limit = IkJointLimits::cone(bone, swing, -twist, twist);
        scene.app.world_mut().entity_mut(*joint).insert(limit);
        limits.push(limit);
    }
    limits
}

#[test]
fn joint_limits_hold_every_frame_and_reachable_targets_are_still_reached() {
    let mut scene = kyle_scene();
    let limits = limit_right_arm(&mut scene, 0.9, 0.4);
    let joints = right_arm(&scene);
    let inside = |scene: &Scene| {
        joints.iter().zip(&limits).all(|(joint, limit)| {
            let rotation = scene.app.component::<Transform>(*joint).rotation;
            jacobian_ik::JointLimits::from(*limit)
                .contains(jacobian_ik::JointModel::Adaptive, rotation)
        })
    };
    // A target path that asks for more than the limits allow in places.
    scene.set_path(0, |frame| {
        circle(frame) + Vec3::new(0.15, -0.1, 0.1) * (frame as f32 / 40.0).sin()
    });
    for _ in 0..120 {
        scene.app.update();
        assert!(inside(&scene), "a joint left its limits");
        assert!(scene.all_transforms_finite());
    }
    // A target the arm reaches inside its limits: its fingertip in a pose within them.
    let mut posed = rigs::kyle_right_arm(jacobian_ik::JointModel::Ball);
    posed.joints[0].rotation = Quat::from_rotation_x(-0.6);
    posed.joints[1].rotation = Quat::from_rotation_z(0.5);
    let target = posed.effector_position(0);
    let mut scene = kyle_scene();
    limit_right_arm(&mut scene, 0.9, 0.4);
    scene.chain_mut().effector.target = IkTarget::Point(target);
    assert!(scene.run_until(IkState::Converged, 10).is_some());
    assert!(scene.fingertip(Side::Right).distance(target) < 1e-3);
    assert!(inside(&scene));
}

#[test]
fn an_orientation_goal_matches_the_target_entity_rotation() {
    let mut scene = scene(|skeleton, target| {
        skeleton
            .right_arm_chain(target)
            .with_joint_model(IkJointModel::Ball)
            .with_orientation(IkOrientation::MATCH_TARGET)
            .with_iterations(50)
    });
    // A reachable pose: the fingertip frame with the arm raised and bent.
    let joints = right_arm(&scene);
    let effector = scene.joint(rigs::KYLE_RIGHT_EFFECTOR);
    scene.chain_mut().settings.enabled = false;
    let turns = [
        Quat::from_rotation_x(-0.7),
        Quat::from_rotation_z(0.6),
        Quat::from_rotation_y(0.4),
    ];
    for (joint, turn) in joints.iter().zip(turns) {
        scene.transform_mut(*joint).rotation = turn;
    }
    scene.app.update();
    let goal = *scene.app.component::<GlobalTransform>(effector);
    let goal_position = scene.fingertip(Side::Right);
    let goal_rotation = goal.rotation();
    for joint in joints {
        scene.transform_mut(joint).rotation = Quat::IDENTITY;
    }
    let target = scene.target();
    *scene.transform_mut(target) =
        Transform::from_translation(goal_position).with_rotation(goal_rotation);
    scene.chain_mut().settings.enabled = true;
    assert!(scene.run_until(IkState::Converged, 10).is_some());
    let reached = scene.app.component::<GlobalTransform>(effector).rotation();
    assert!(scene.fingertip(Side::Right).distance(goal_position) < 1e-3);
    assert!(
        reached.angle_between(goal_rotation) < 2e-3,
        "{}",
        reached.angle_between(goal_rotation)
    );
    assert!(scene.status().angle_error < 1e-3);
}

#[test]
fn a_pole_entity_turns_the_elbow_towards_it() {
    for pole_offset in [Vec3::new(0.0, 0.0, -0.5), Vec3::new(0.0, 0.6, 0.0)] {
        let mut scene = kyle_scene();
        let shoulder = scene.joint(rigs::KYLE_RIGHT_ARM[0]);
        let elbow = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
        scene.app.update();
        let shoulder_at = scene
            .app
            .component::<GlobalTransform>(shoulder)
            .translation();
        let pole = scene
            .app
            .world_mut()
            .spawn(Transform::from_translation(shoulder_at + pole_offset))
            .id();
        scene.chain_mut().effector.pole = Some(IkPole {
            entity: pole,
            joint: 1,
        });
        scene.run(40);
        assert_eq!(scene.status().state, IkState::Converged);
        let elbow_at = scene.app.component::<GlobalTransform>(elbow).translation();
        let axis = (scene.fingertip(Side::Right) - shoulder_at).normalize();
        let reject = |v: Vec3| v - axis * axis.dot(v);
        let bend = reject(elbow_at - shoulder_at).normalize();
        let towards = reject(pole_offset).normalize();
        assert!(bend.dot(towards) > 0.99, "{bend:?} vs {towards:?}");
    }
}

/// Poses the right arm every frame, in the animation set, as an `AnimationPlayer` would.
fn animate_right_arm(mut joints: Query<(&Name, &mut Transform)>) {
    for (name, mut transform) in &mut joints {
        if name.as_str() == rigs::KYLE_RIGHT_ARM[0] {
            transform.rotation = Quat::from_rotation_z(-0.3);
        } else if name.as_str() == rigs::KYLE_RIGHT_ARM[1] {
            transform.rotation = Quat::from_rotation_x(0.4);
        } else if name.as_str() == rigs::KYLE_RIGHT_ARM[2] {
            transform.rotation = Quat::from_rotation_y(0.2);
        }
    }
}

#[test]
fn weight_blends_the_ik_pose_over_the_animated_pose() {
    let run = |weight: f32| {
        let mut scene = kyle_scene();
        scene.app.add_systems(
            PostUpdate,
            animate_right_arm.in_set(bevy::app::AnimationSystems),
        );
        scene.chain_mut().settings.weight = weight;
        scene.run(5);
        let rotations: Vec<Quat> = scene.arm_transforms().iter().map(|t| t.rotation).collect();
        (
            rotations,
            scene.fingertip(Side::Right),
            scene.target_position(),
            scene.status(),
        )
    };
    let (animated, untouched_tip, target, untouched) = run(0.0);
    let (full, fingertip, _, status) = run(1.0);
    let (half, _, _, blended) = run(0.5);
    assert_eq!(animated[0], Quat::from_rotation_z(-0.3));
    assert_eq!(animated[1], Quat::from_rotation_x(0.4));
    // Weight 0 solves nothing and says so, with the hand's real distance.
    assert_eq!(untouched.state, IkState::Idle);
    assert_eq!(untouched.iterations, 0);
    assert!((untouched.error - untouched_tip.distance(target)).abs() < 1e-5);
    // Every frame starts from the animated pose, so the solve is the same whatever the
    // weight.
    assert_eq!(status.iterations, blended.iterations);
    assert!(fingertip.distance(target) < 1e-3);
    assert_eq!(status.state, IkState::Converged);
    // Half the IK on top of the animation, every frame: the slerp halfway.
    for ((a, f), h) in animated.iter().zip(&full).zip(&half) {
        assert!(same_rotation(*h, a.slerp(*f, 0.5), 1e-5), "{h:?}");
    }
    assert!(
        blended.error > 1e-2,
        "the blended effector is off the target"
    );
    // The state is the IK pose's (converged); the error is the blended pose's.
    assert_eq!(blended.state, IkState::Converged);
}

#[test]
fn bad_poles_weights_and_limits_are_rejected() {
    assert_rejected(
        |scene| {
            let pole = scene
                .app
                .world_mut()
                .spawn(Transform::from_xyz(0.0, f32::NAN, 0.0))
                .id();
            scene.chain_mut().effector.pole = Some(IkPole {
                entity: pole,
                joint: 1,
            });
        },
        |_| IkInvalid::NonFiniteTarget,
    );
    assert_rejected(
        |scene| {
            let pole = scene.app.world_mut().spawn_empty().id();
            scene.chain_mut().effector.pole = Some(IkPole {
                entity: pole,
                joint: 1,
            });
        },
        |scene| IkInvalid::MissingPole(scene.chain().effector.pole.unwrap().entity),
    );
    assert_rejected(
        |scene| {
            let pole = scene.app.world_mut().spawn(Transform::default()).id();
            scene.chain_mut().effector.pole = Some(IkPole {
                entity: pole,
                joint: 7,
            });
        },
        |_| IkInvalid::InvalidParameter {
            name: "pole joint",
            requirement: "the index of one of the effector's joints after the first",
        },
    );
    // A bad orientation weight is named after the component's field.
    assert_rejected(
        |scene| {
            scene.chain_mut().effector.orientation = IkOrientation::MatchTarget { weight: -1.0 }
        },
        |_| IkInvalid::InvalidParameter {
            name: "orientation weight",
            requirement: "finite and at least 0",
        },
    );
    // A zero or NaN hinge axis is named as such, with its joint.
    for axis in [Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 1.0)] {
        assert_rejected(
            move |scene| {
                let elbow = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
                scene
                    .app
                    .world_mut()
                    .entity_mut(elbow)
                    .insert(IkJoint::new(IkJointModel::Hinge { axis }));
            },
            |scene| IkInvalid::DegenerateAxis(scene.joint(rigs::KYLE_RIGHT_ARM[1])),
        );
    }
    // A base whose scale collapses (the shoulder above the chain) leaves nothing to move.
    assert_rejected(
        |scene| {
            let shoulder = scene.joint("Right_Shoulder_Joint_01");
            scene.transform_mut(shoulder).scale = Vec3::ZERO;
        },
        |scene| IkInvalid::BadTransform(scene.joint(rigs::KYLE_RIGHT_ARM[0])),
    );
    assert_rejected(
        |scene| scene.chain_mut().settings.weight = 1.5,
        |_| IkInvalid::InvalidParameter {
            name: "weight",
            requirement: "between 0 and 1",
        },
    );
    assert_rejected(
        |scene| {
            let elbow = scene.joint(rigs::KYLE_RIGHT_ARM[1]);
            scene
                .app
                .world_mut()
                .entity_mut(elbow)
                .insert(IkJointLimits::hinge(1.0, -1.0));
        },
        |_| IkInvalid::InvalidParameter {
            name: "limits",
            requirement: "-pi <= min <= max <= pi, 0 <= swing <= pi, a finite rest and a non-zero twist axis",
        },
    );
}

#[test]
fn weight_blends_over_an_animation_player_driving_the_same_joints() {
    use bevy::animation::{AnimatedBy, AnimationTargetId, animated_field};
    use bevy::math::curve::{ConstantCurve, Interval};

    // An `AnimationPlayer` holds the right arm in a pose (a clip with a constant rotation
    // curve per joint, looped); the IK runs after it every frame.
    let pose = [
        Quat::from_rotation_z(-0.3),
        Quat::from_rotation_x(0.4),
        Quat::from_rotation_y(0.2),
    ];
    let run = |weight: f32| {
        let mut scene = kyle_scene();
        scene.app.add_plugins((
            bevy::asset::AssetPlugin::default(),
            bevy::animation::AnimationPlugin,
        ));
        let joints = right_arm(&scene);
        let mut clip = AnimationClip::default();
        for (joint, rotation) in joints.iter().zip(pose) {
            let name = scene.app.component::<Name>(*joint).clone();
            clip.add_curve_to_target(
                AnimationTargetId::from_name(&name),
                AnimatableCurve::new(
                    animated_field!(Transform::rotation),
                    ConstantCurve::new(Interval::new(0.0, 1.0).unwrap(), rotation),
                ),
            );
        }
        let world = scene.app.world_mut();
        let clip = world.resource_mut::<Assets<AnimationClip>>().add(clip);
        let (graph, node) = AnimationGraph::from_clip(clip);
        let graph = world.resource_mut::<Assets<AnimationGraph>>().add(graph);
        let mut player = AnimationPlayer::default();
        player.play(node).repeat();
        let player = world.spawn((player, AnimationGraphHandle(graph))).id();
        for joint in joints {
            let name = world.get::<Name>(joint).unwrap().clone();
            world
                .entity_mut(joint)
                .insert((AnimationTargetId::from_name(&name), AnimatedBy(player)));
        }
        scene.chain_mut().settings.weight = weight;
        scene.app.finish();
        scene.app.cleanup();
        scene.run(8);
        let rotations: Vec<Quat> = scene.arm_transforms().iter().map(|t| t.rotation).collect();
        (
            rotations,
            scene
                .fingertip(Side::Right)
                .distance(scene.target_position()),
            scene.status(),
        )
    };
    let (animated, _, _) = run(0.0);
    let (full, error, status) = run(1.0);
    let (half, _, _) = run(0.5);
    for (rotation, posed) in animated.iter().zip(pose) {
        assert!(
            same_rotation(*rotation, posed, 1e-5),
            "the player drives the arm"
        );
    }
    assert_eq!(status.state, IkState::Converged);
    assert!(
        error < 1e-3,
        "IK over the animation reaches the target: {error}"
    );
    for ((a, f), h) in animated.iter().zip(&full).zip(&half) {
        assert!(same_rotation(*h, a.slerp(*f, 0.5), 1e-5), "{h:?}");
    }
}

#[test]
fn a_straight_arm_bends_for_targets_on_its_line_and_on_its_joints() {
    // A T-pose arm (the rest pose of most glTF rigs): shoulder, elbow, wrist and hand
    // on one line along -X. Targets on that line inside the reach, on the elbow and the
    // wrist included, are reached (they stalled, reported out of reach).
    for along in [0.1, 0.25, 0.4, 0.5, 0.6] {
        let mut app = common::app();
        let world = app.world_mut();
        let shoulder = world.spawn(Transform::from_xyz(0.0, 1.4, 0.0)).id();
        let elbow = world
            .spawn((Transform::from_xyz(-0.25, 0.0, 0.0), ChildOf(shoulder)))
            .id();
        let wrist = world
            .spawn((Transform::from_xyz(-0.25, 0.0, 0.0), ChildOf(elbow)))
            .id();
        let hand = world
            .spawn((Transform::from_xyz(-0.15, 0.0, 0.0), ChildOf(wrist)))
            .id();
        let target = Vec3::new(-along, 1.4, 0.0);
        let chain = world
            .spawn(IkChain::new(vec![shoulder, elbow, wrist], hand, target))
            .id();
        let mut state = IkState::Pending;
        for _ in 0..5 {
            app.update();
            state = app.component::<IkStatus>(chain).state;
            assert_ne!(
                state,
                IkState::Unreachable,
                "target {along} m along the arm"
            );
            if state == IkState::Converged {
                break;
            }
        }
        assert_eq!(state, IkState::Converged, "target {along} m along the arm");
        let at = app.component::<GlobalTransform>(hand).translation();
        assert!(at.distance(target) < 1e-3, "{at} for {target}");
    }
}

#[test]
fn the_solved_skeleton_is_kept_only_while_asked_for() {
    let mut scene = kyle_scene();
    scene.run(3);
    assert!(scene.cache().skeleton().is_none(), "not kept by default");
    scene.app.insert_resource(IkKeepSkeletons(true));
    scene.run(1);
    let rotations = scene.cache().rotations().to_vec();
    let (skeleton, goals) = scene.cache().skeleton().expect("kept while asked for");
    // The pose written, and the goal it was solved for.
    assert_eq!(skeleton.joints.len(), 3);
    for (joint, written) in skeleton.joints.iter().zip(&rotations) {
        assert!(joint.rotation.angle_between(*written) < 1e-6);
    }
    assert_eq!(goals.len(), 1);
    assert!(goals[0].position.distance(scene.target_position()) < 1e-5);
    scene.app.insert_resource(IkKeepSkeletons(false));
    scene.run(1);
    assert!(
        scene.cache().skeleton().is_none(),
        "dropped when no longer asked for"
    );
}
