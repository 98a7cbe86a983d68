//! Beyond position goals: joint limits, orientation goals and pole targets, on the
//! 7-joint arm and the Kyle arm, over seeded random reachable goals.

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::rigs::{SplitMix64, kyle_right_arm, seven_joint_arm};
use jacobian_ik::{
    Chain, Goal, GoalKind, Joint, JointLimits, JointModel, Method, Skeleton, SolveOutcome,
    SolveSettings, Solver,
};

mod common;
use common::random_turn;

/// The 7-joint arm with every hinge limited to `range` radians either side of its home
/// rotation.
fn limited_seven_joint_arm(range: f32) -> Skeleton {
    let mut arm = seven_joint_arm();
    for joint in &mut arm.joints {
        joint.limits = Some(JointLimits::hinge(-range, range).with_rest(joint.rotation));
    }
    arm
}

/// A pose of `chain` with every hinge turned by a random angle in `[-range, range]`
/// from its rest rotation (ball and adaptive joints by a random rotation of at most
/// `range`).
fn random_pose(chain: &Skeleton, range: f32, random: &mut SplitMix64) -> Skeleton {
    let mut posed = chain.clone();
    for joint in &mut posed.joints {
        let turn = match joint.model {
            JointModel::Hinge { axis } => {
                Quat::from_axis_angle(axis.normalize(), random.range(-range, range))
            }
            JointModel::Ball | JointModel::Adaptive => random_turn(random, range),
        };
        joint.rotation = (joint.rotation * turn).normalize();
    }
    posed
}

fn within_limits(chain: &Skeleton) -> bool {
    chain.joints.iter().all(|joint| {
        joint
            .limits
            .is_none_or(|limits| limits.contains(joint.model, joint.rotation))
    })
}

/// Solves `count` targets from `rest` (each the effector of `posed(random)`, a pose the
/// limits allow), asserting the limits hold after every solve; returns how many were
/// reached.
fn reached_within_limits(
    rest: &Skeleton,
    count: usize,
    seed: u64,
    mut posed: impl FnMut(&mut SplitMix64) -> Skeleton,
) -> usize {
    let mut random = SplitMix64::new(seed);
    let settings = SolveSettings {
        max_iterations: 100,
        ..SolveSettings::default()
    };
    let mut solver = Solver::default();
    let mut reached = 0;
    for _ in 0..count {
        let target = posed(&mut random).effector_position(0);
        let mut arm = rest.clone();
        let report = solver
            .solve(&mut arm, &[Goal::position(target)], &settings)
            .unwrap();
        assert!(within_limits(&arm), "limits exceeded for {target:?}");
        reached += usize::from(report.outcome == SolveOutcome::Converged);
    }
    reached
}

#[test]
fn hinge_limits_hold_and_targets_inside_them_are_reached() {
    let rest = limited_seven_joint_arm(1.2);
    let count = 500;
    // Targets the arm reaches with every joint inside its limits.
    let reached = reached_within_limits(&rest, count, 11, |random| random_pose(&rest, 1.1, random));
    println!("hinge limits: {reached} / {count} reached");
    assert!(reached * 100 >= count * 99, "{reached} / {count}");
}

#[test]
fn limits_hold_after_every_iteration() {
    let rest = limited_seven_joint_arm(0.6);
    let mut random = SplitMix64::new(12);
    let settings = SolveSettings {
        max_iterations: 1,
        ..SolveSettings::default()
    };
    let mut solver = Solver::default();
    for _ in 0..100 {
        // Targets anywhere, most of them beyond what the limits allow.
        let target = Vec3::new(
            random.range(-1.0, 1.0),
            random.range(-0.2, 1.2),
            random.range(-1.0, 1.0),
        );
        let mut arm = rest.clone();
        for _ in 0..30 {
            solver
                .solve(&mut arm, &[Goal::position(target)], &settings)
                .unwrap();
            assert!(within_limits(&arm));
        }
    }
}

#[test]
fn ball_joint_cones_hold_and_targets_inside_them_are_reached() {
    let mut rest = kyle_right_arm(JointModel::Ball);
    for index in 0..rest.joints.len() {
        // Twist about the bone to the next joint (or to the effector).
        let bone = rest
            .joints
            .get(index + 1)
            .map_or(rest.effectors[0].offset, |next| next.translation);
        rest.joints[index].limits = Some(JointLimits::cone(bone, 1.0, -0.5, 0.5));
    }
    let count = 500;
    // Inside the cones: a turn of at most 0.45 rad has swing and twist below 0.5.
    let reached =
        reached_within_limits(&rest, count, 13, |random| random_pose(&rest, 0.45, random));
    println!("ball limits: {reached} / {count} reached");
    assert!(reached * 100 >= count * 99, "{reached} / {count}");
}

#[test]
fn a_limited_joint_leaves_the_error_to_the_others() {
    // The elbow may turn only 0.15 rad either way: once it is clamped and out of the
    // Jacobian, the shoulder and wrist take up the rest of the error.
    let mut rest = seven_joint_arm();
    let elbow = 3;
    rest.joints[elbow].limits =
        Some(JointLimits::hinge(-0.15, 0.15).with_rest(rest.joints[elbow].rotation));
    let count = 300;
    let reached = reached_within_limits(&rest, count, 14, |random| {
        let mut posed = random_pose(&rest, 1.0, random);
        posed.joints[elbow].rotation = rest.joints[elbow].rotation;
        posed
    });
    println!("one tight elbow: {reached} / {count} reached");
    assert!(reached * 100 >= count * 99, "{reached} / {count}");
}

#[test]
fn orientation_goals_are_met_with_the_position_on_the_seven_joint_arm() {
    let rest = seven_joint_arm();
    let mut random = SplitMix64::new(21);
    let mut solver = Solver::default();
    // Fraction of goals each method must meet (seen: 100%, 95.2%, 97.6%, 99.6%).
    for (method, required) in [
        (Method::LEVENBERG_MARQUARDT, 1.0),
        (Method::COURSEWORK_DLS, 0.95),
        (Method::PSEUDO_INVERSE, 0.97),
        (Method::SDLS, 0.99),
    ] {
        let count = 500;
        let (reached, iterations) =
            oriented_goals_met(&rest, method, count, &mut random, &mut solver);
        println!(
            "{method:?} orientation: {reached} / {count}, mean {} iterations",
            iterations / reached.max(1) as u32
        );
        assert!(
            reached as f32 >= required * count as f32,
            "{method:?}: {reached}"
        );
    }
}

/// Solves `count` position and orientation goals from `rest` with `method` (up to 200
/// iterations), each the effector frame of a random pose, asserting that a converged
/// solve is within both tolerances; returns how many converged and their iterations.
fn oriented_goals_met(
    rest: &Skeleton,
    method: Method,
    count: usize,
    random: &mut SplitMix64,
    solver: &mut Solver,
) -> (usize, u32) {
    let settings = SolveSettings {
        method,
        max_iterations: 200,
        ..SolveSettings::default()
    };
    let (mut reached, mut iterations) = (0, 0);
    for _ in 0..count {
        let posed = random_pose(rest, core::f32::consts::PI, random);
        let goal = Goal::position(posed.effector_position(0))
            .with_rotation(posed.effector_rotation(0), 0.2);
        let mut arm = rest.clone();
        let report = solver.solve(&mut arm, &[goal], &settings).unwrap();
        if report.outcome == SolveOutcome::Converged {
            let distance = arm.effector_position(0).distance(goal.position);
            let angle = arm
                .effector_rotation(0)
                .angle_between(posed.effector_rotation(0));
            assert!(distance <= settings.tolerance * 1.01, "{distance}");
            assert!(angle <= settings.angular_tolerance * 1.5, "{angle}");
            reached += 1;
            iterations += report.iterations;
        }
    }
    (reached, iterations)
}

#[test]
fn orientation_goals_are_met_under_a_mirrored_base() {
    // Mirrored rigs (negative scale at the base, as some exporters leave them) meet
    // position and orientation goals as the unmirrored arm does (100 of 100).
    for mirror in [Vec3::new(-1.0, 1.0, 1.0), Vec3::new(0.8, -0.8, 0.8)] {
        let mut rest = seven_joint_arm();
        rest.joints[0].frame *= Affine3A::from_scale(mirror);
        let mut random = SplitMix64::new(22);
        let (reached, _) = oriented_goals_met(
            &rest,
            Method::default(),
            100,
            &mut random,
            &mut Solver::default(),
        );
        println!("mirror {mirror}: {reached} / 100");
        assert!(reached >= 99, "mirror {mirror}: {reached} / 100");
    }
}

#[test]
fn the_elbow_bends_towards_the_pole_and_never_flips() {
    let rest = kyle_right_arm(JointModel::Ball);
    let shoulder = rest.joint_positions()[0];
    let settings = SolveSettings {
        max_iterations: 50,
        ..SolveSettings::default()
    };
    let mut solver = Solver::default();
    let elbow = 1;
    // A pole behind and below the shoulder; the target sweeps across the line from the
    // shoulder to the pole, in 1 cm steps, as if dragged.
    let pole = shoulder + Vec3::new(-0.2, -0.3, -0.4);
    let through = shoulder + (pole - shoulder).normalize() * 0.45;
    let across = Vec3::new(0.0, 0.0, 1.0).cross(pole - shoulder).normalize();
    let mut arm = rest.clone();
    let mut previous_elbow: Option<Vec3> = None;
    let mut largest_jump: f32 = 0.0;
    for step in -30..=30 {
        let target = through + across * (step as f32 * 0.01);
        let goal = Goal::position(target).with_pole(pole, elbow);
        // One solve per frame, as the plugin does.
        solver.solve(&mut arm, &[goal], &settings).unwrap();
        assert!(arm.effector_position(0).distance(target) < 2e-3);
        let elbow_position = arm.joint_positions()[elbow];
        if let Some(previous) = previous_elbow {
            let jump = elbow_position.distance(previous);
            // A swing of at most 0.15 rad at about 0.2 m from the axis, plus the 1 cm
            // the target moved: a flip in one frame would move the elbow 0.3 m.
            assert!(jump < 0.045, "elbow jumped {jump} m at step {step}");
            largest_jump = largest_jump.max(jump);
        }
        previous_elbow = Some(elbow_position);
    }
    println!("largest elbow move in one frame: {largest_jump} m");
    // After the crossing the elbow has swung over to the pole's new side.
    let axis = (arm.effector_position(0) - shoulder).normalize();
    let reject = |v: Vec3| v - axis * axis.dot(v);
    let side = reject(previous_elbow.unwrap() - shoulder).normalize();
    assert!(side.dot(reject(pole - shoulder).normalize()) > 0.9);
    // Away from the line, the elbow lies in the pole's half-plane.
    for target in [
        shoulder + Vec3::new(-0.3, -0.1, 0.35),
        shoulder + Vec3::new(-0.45, 0.1, 0.2),
        shoulder + Vec3::new(-0.2, -0.4, 0.1),
    ] {
        let goal = Goal::position(target).with_pole(pole, elbow);
        let mut arm = rest.clone();
        // From rest the elbow may be up to half a turn away: 0.15 rad per frame.
        for _ in 0..30 {
            solver.solve(&mut arm, &[goal], &settings).unwrap();
        }
        let points = arm.joint_positions();
        let axis = (arm.effector_position(0) - shoulder).normalize();
        let reject = |v: Vec3| v - axis * axis.dot(v);
        let bend = reject(points[elbow] - shoulder).normalize();
        let towards = reject(pole - shoulder).normalize();
        assert!(
            bend.dot(towards) > 0.99,
            "elbow {bend:?} vs pole {towards:?} for {target:?}"
        );
        assert!(arm.effector_position(0).distance(target) < 2e-3);
    }
}

#[test]
fn a_pole_does_not_keep_an_orientation_goal_from_being_met() {
    // The swivel changes the effector's rotation; the iterations after it restore it.
    let rest = kyle_right_arm(JointModel::Ball);
    let shoulder = rest.joint_positions()[0];
    let mut random = SplitMix64::new(31);
    let settings = SolveSettings {
        max_iterations: 50,
        ..SolveSettings::default()
    };
    let mut solver = Solver::default();
    let mut on_pole_side = 0;
    for _ in 0..50 {
        let posed = random_pose(&rest, 1.0, &mut random);
        let goal = Goal::position(posed.effector_position(0))
            .with_rotation(posed.effector_rotation(0), 0.2)
            .with_pole(shoulder + Vec3::new(-0.1, -0.4, -0.4), 1);
        let mut arm = rest.clone();
        let mut report = solver.solve(&mut arm, &[goal], &settings).unwrap();
        for _ in 0..30 {
            report = solver.solve(&mut arm, &[goal], &settings).unwrap();
        }
        assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
        assert!(arm.effector_position(0).distance(goal.position) <= 1e-3);
        assert!(
            arm.effector_rotation(0)
                .angle_between(posed.effector_rotation(0))
                < 2e-3
        );
        // With a rotation to match too, the iterations after the swivel may turn the
        // elbow back (the pole is not a null-space task): count how often it stays on
        // the pole's side.
        let points = arm.joint_positions();
        let axis = (arm.effector_position(0) - shoulder).normalize();
        let reject = |v: Vec3| v - axis * axis.dot(v);
        let pole = goal.pole.unwrap().position;
        on_pole_side +=
            usize::from(reject(points[1] - shoulder).dot(reject(pole - shoulder)) > 0.0);
    }
    println!("pole and orientation: elbow on the pole's side in {on_pole_side} / 50");
    assert!(on_pole_side >= 48, "seen 49 of 50");
}

#[test]
fn a_zero_weight_takes_its_error_out_of_the_goal() {
    let rest = seven_joint_arm();
    let posed = random_pose(&rest, 1.0, &mut SplitMix64::new(41));
    // Rotation weight 0: the position alone decides, and the solve converges.
    let goal =
        Goal::position(posed.effector_position(0)).with_rotation(Quat::from_rotation_x(2.0), 0.0);
    let mut arm = rest.clone();
    let settings = SolveSettings {
        max_iterations: 100,
        ..SolveSettings::default()
    };
    let report = Solver::default()
        .solve(&mut arm, &[goal], &settings)
        .unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
    assert!(report.error <= 1e-3);
}

/// A neck and a head (ball joints) at 1.5 m, the eye at the head joint and the effector
/// on the line of sight 0.5 m ahead (+Z).
fn neck_and_head() -> Skeleton {
    Chain::new(
        Affine3A::from_translation(Vec3::new(0.0, 1.5, 0.0)),
        Vec3::Z * 0.5,
    )
    .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
    .with_joint(Joint::new(Vec3::Y * 0.1, JointModel::Ball))
    .build()
}

/// World transform of the tip joint (the joint effector 0 is fixed to).
fn tip_matrix(skeleton: &Skeleton) -> Affine3A {
    skeleton.world_transforms()[skeleton.effectors[0].joint]
}

#[test]
fn aim_goals_point_the_line_of_sight_at_targets_near_and_far() {
    let rest = neck_and_head();
    let mut random = SplitMix64::new(41);
    let settings = SolveSettings {
        max_iterations: 50,
        ..Default::default()
    };
    let count = 200;
    let mut reached = 0;
    for _ in 0..count {
        // In front of the head, 0.2 to 20 m away.
        let direction = Vec3::new(
            random.range(-1.0, 1.0),
            random.range(-0.7, 0.7),
            random.range(0.3, 1.0),
        )
        .normalize();
        let distance = 0.2 * 100f32.powf(random.next_f32());
        let eye = tip_matrix(&rest).translation;
        let target = Vec3::from(eye) + direction * distance;
        let mut chain = rest.clone();
        let report = Solver::default()
            .solve(&mut chain, &[Goal::aim(target, Vec3::ZERO)], &settings)
            .unwrap();
        if report.outcome == SolveOutcome::Converged {
            reached += 1;
            let tip = tip_matrix(&chain);
            let sight = Vec3::from(tip.matrix3 * glam::Vec3A::Z);
            let to_target = target - Vec3::from(tip.translation);
            let angle = sight.cross(to_target).length().atan2(sight.dot(to_target));
            // 1 mm at the target's distance from the eye (which the neck moves).
            let distance = to_target.length();
            assert!(
                angle <= 1.01e-3 / distance + 1e-5,
                "{angle} at {distance} m"
            );
            assert!((report.angle_error - angle).abs() < 1e-4);
        }
    }
    println!("aim goals: {reached}/{count}");
    assert!(reached >= 199, "{reached}/{count}");
}

#[test]
fn an_aim_goal_ignores_the_distance_to_the_target() {
    // A target straight ahead, at any distance, is already looked at: no iteration, no
    // motion (a "reach the point on the line" goal would pull the head along the line).
    let rest = neck_and_head();
    for distance in [0.2, 0.5, 3.0, 40.0] {
        let target = Vec3::new(0.0, 1.6, distance);
        let mut chain = rest.clone();
        let report = Solver::default()
            .solve(
                &mut chain,
                &[Goal::aim(target, Vec3::ZERO)],
                &SolveSettings::default(),
            )
            .unwrap();
        assert_eq!(report.outcome, SolveOutcome::Converged);
        assert_eq!(report.iterations, 0);
        assert_eq!(chain, rest);
    }
    // Behind the head is as far as it gets, not "on the line".
    let mut chain = rest.clone();
    let behind = Goal::aim(Vec3::new(0.0, 1.6, -2.0), Vec3::ZERO);
    Solver::default()
        .solve(
            &mut chain,
            &[behind],
            &SolveSettings {
                max_iterations: 100,
                ..Default::default()
            },
        )
        .unwrap();
    let sight = Vec3::from(tip_matrix(&chain).matrix3 * glam::Vec3A::Z);
    assert!(sight.z < -0.99, "{sight}");
    // An aim goal cannot carry a rotation goal too (it was rejected at run time): the
    // kinds exclude each other by type, and the last one given is the goal's.
    let both = Goal::aim(Vec3::ONE, Vec3::ZERO).with_rotation(Quat::IDENTITY, 0.2);
    assert_eq!(
        both.kind,
        GoalKind::Orient {
            rotation: Quat::IDENTITY
        }
    );
    assert_eq!(both.eye(), None);
}

#[test]
fn an_effector_on_its_joint_is_turned_by_it_for_a_rotation_or_an_aim() {
    // A forearm and a wrist, the effector on the wrist joint itself: the wrist cannot move
    // it, but it can turn it (a hand's rotation goal, a head's aim).
    let arm = || {
        Chain::new(Affine3A::from_translation(Vec3::Y), Vec3::ZERO)
            .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
            .with_joint(Joint::new(Vec3::X * 0.3, JointModel::Ball))
            .build()
    };
    let settings = SolveSettings {
        max_iterations: 50,
        ..Default::default()
    };
    let at = Vec3::new(0.2, 1.1, 0.2);
    let rotation = Quat::from_rotation_y(0.8) * Quat::from_rotation_x(0.3);
    let mut turned = arm();
    let report = Solver::default()
        .solve(
            &mut turned,
            &[Goal::position(at).with_rotation(rotation, 0.3)],
            &settings,
        )
        .unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
    let tip = tip_matrix(&turned);
    assert!(Vec3::from(tip.translation).distance(at) < 1e-3);
    assert!(Quat::from_mat3a(&tip.matrix3).angle_between(rotation) < 2e-3);
    // An aim through the joint, from an eye behind it.
    let mut aimed = arm();
    let target = Vec3::new(1.0, 2.0, 1.0);
    let report = Solver::default()
        .solve(&mut aimed, &[Goal::aim(target, Vec3::X * -0.1)], &settings)
        .unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
    // A position alone is still no goal for it.
    let error = Solver::default()
        .solve(&mut arm(), &[Goal::position(at)], &settings)
        .unwrap_err();
    assert_eq!(error, jacobian_ik::IkError::ZeroLengthBone { joint: 1 });
}
