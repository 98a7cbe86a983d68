//! One solver kept across solves: a skeleton rebuilt every frame with the same shape
//! reuses the last solve's layout, and any change of shape (parents, joint models,
//! effector joints, goal rows or weights) is noticed. Either way every solve gives
//! exactly what a fresh solver gives.

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::rigs::{kyle_arms_tree, kyle_right_arm, reachable_targets, seven_joint_arm};
use jacobian_ik::{
    Goal, IkError, Joint, JointModel, Method, Skeleton, SolveReport, SolveSettings, Solver,
};

fn settings() -> SolveSettings {
    SolveSettings {
        method: Method::LEVENBERG_MARQUARDT,
        max_iterations: 30,
        ..SolveSettings::default()
    }
}

/// Solves `skeleton` towards `goals` with `solver` and with a fresh solver, and asserts
/// both give the same report and the same pose.
fn same_as_fresh(solver: &mut Solver, skeleton: &Skeleton, goals: &[Goal]) -> SolveReport {
    same_as_fresh_with(solver, skeleton, goals, &settings())
}

/// [`same_as_fresh`] with `settings`.
fn same_as_fresh_with(
    solver: &mut Solver,
    skeleton: &Skeleton,
    goals: &[Goal],
    settings: &SolveSettings,
) -> SolveReport {
    let (mut kept, mut fresh) = (skeleton.clone(), skeleton.clone());
    let report = solver.solve(&mut kept, goals, settings);
    let expected = Solver::default().solve(&mut fresh, goals, settings);
    assert_eq!(report, expected);
    assert_eq!(kept, fresh);
    report.unwrap()
}

/// The same skeleton built again from its parts, as a caller that gathers it every frame
/// does.
fn rebuilt(into: &mut Skeleton, from: &Skeleton) {
    into.joints.clear();
    into.effectors.clear();
    into.joints.extend(from.joints.iter().copied());
    into.effectors.extend(from.effectors.iter().copied());
}

#[test]
fn a_skeleton_rebuilt_every_frame_solves_like_a_fresh_one() {
    let rest = kyle_right_arm(JointModel::Adaptive);
    let mut solver = Solver::default();
    let mut skeleton = rest.clone();
    for (frame, target) in reachable_targets(&rest, 50, 3).into_iter().enumerate() {
        let mut gathered = Skeleton::default();
        rebuilt(&mut gathered, &skeleton);
        // Now and then the bones move too (an animated frame, a scaled joint): values,
        // not shape.
        if frame % 7 == 3 {
            gathered.joints[0].frame =
                Affine3A::from_translation(Vec3::new(0.0, 0.01, 0.0)) * gathered.joints[0].frame;
            gathered.joints[1].scale = Vec3::splat(1.1);
        }
        same_as_fresh(&mut solver, &gathered, &[Goal::position(target)]);
        let goals = [Goal::position(target)];
        solver.solve(&mut gathered, &goals, &settings()).unwrap();
        skeleton = gathered;
    }
}

#[test]
fn every_change_of_shape_is_noticed() {
    let arm = kyle_right_arm(JointModel::Adaptive);
    let target = reachable_targets(&arm, 1, 9)[0];
    let goal = Goal::position(target);
    let mut ball = arm.clone();
    ball.joints[1].model = JointModel::Ball;
    let mut hinge = arm.clone();
    hinge.joints[2].model = JointModel::Hinge { axis: Vec3::Z };
    let mut other_axis = hinge.clone();
    other_axis.joints[2].model = JointModel::Hinge { axis: Vec3::X };
    // The effector on the forearm instead of the hand.
    let mut forearm = arm.clone();
    forearm.effectors[0].joint = 1;
    // The same three joints, the wrist directly on the shoulder.
    let mut branched = arm.clone();
    branched.joints[2].parent = Some(0);
    let seven = seven_joint_arm();
    let seven_target = reachable_targets(&seven, 1, 4)[0];
    let tree = kyle_arms_tree(JointModel::Ball, true);
    let tree_goals = [
        Goal::position(Vec3::new(-0.5, 1.2, 0.3)),
        Goal::position(Vec3::new(0.5, 1.3, 0.2)),
    ];
    let two_roots = kyle_arms_tree(JointModel::Ball, false);
    let oriented = goal.with_rotation(Quat::from_rotation_y(0.4), 0.2);
    let heavier = Goal {
        position_weight: 2.0,
        ..goal
    };
    let mut solver = Solver::default();
    for _round in 0..2 {
        same_as_fresh(&mut solver, &arm, &[goal]);
        same_as_fresh(&mut solver, &arm, &[goal]);
        same_as_fresh(&mut solver, &ball, &[goal]);
        same_as_fresh(&mut solver, &hinge, &[goal]);
        same_as_fresh(&mut solver, &other_axis, &[goal]);
        same_as_fresh(&mut solver, &forearm, &[goal]);
        same_as_fresh(&mut solver, &branched, &[goal]);
        same_as_fresh(&mut solver, &arm, &[oriented]);
        same_as_fresh(&mut solver, &arm, &[heavier]);
        same_as_fresh(&mut solver, &arm, &[goal]);
        same_as_fresh(&mut solver, &seven, &[Goal::position(seven_target)]);
        same_as_fresh(&mut solver, &tree, &tree_goals);
        same_as_fresh(&mut solver, &tree, &tree_goals);
        same_as_fresh(&mut solver, &two_roots, &tree_goals);
        same_as_fresh(&mut solver, &two_roots, &tree_goals);
        same_as_fresh(&mut solver, &tree, &tree_goals);
        // Measuring another skeleton, or drawing its axes, between solves.
        let mut other = Solver::default();
        other
            .solve(
                &mut seven.clone(),
                &[Goal::position(seven_target)],
                &settings(),
            )
            .unwrap();
        solver.measure(&tree, &tree_goals).unwrap();
        same_as_fresh(&mut solver, &arm, &[goal]);
        let _ = solver
            .axes(&seven, &[Goal::position(seven_target)])
            .unwrap()
            .count();
        same_as_fresh(&mut solver, &arm, &[goal]);
    }
}

/// A body's two legs, solved one after the other by one solver: the same shape with
/// other hinge axes (a mirrored knee), which the layout takes again each solve.
#[test]
fn limbs_of_one_shape_about_other_hinge_axes_solve_like_fresh_ones() {
    let left = kyle_right_arm(JointModel::Hinge {
        axis: Vec3::new(0.0, 0.3, 1.0),
    });
    let mut right = left.clone();
    right.joints[1].model = JointModel::Hinge {
        axis: Vec3::new(0.0, -0.3, -1.0),
    };
    right.joints[2].model = JointModel::Hinge {
        axis: Vec3::new(0.2, 0.0, 1.0),
    };
    let targets = reachable_targets(&left, 6, 5);
    let mut solver = Solver::default();
    for method in [Method::TWO_BONE, Method::LEVENBERG_MARQUARDT, Method::SDLS] {
        let settings = SolveSettings {
            method,
            ..settings()
        };
        for target in &targets {
            // (A pole takes the limb off the short chains' path, onto the general one's
            // layout.)
            let goal = Goal::position(*target).with_pole(Vec3::new(0.3, 1.0, 1.0), 1);
            for leg in [&left, &right] {
                same_as_fresh_with(&mut solver, leg, &[goal], &settings);
            }
        }
    }
}

#[test]
fn a_known_shape_is_still_checked_for_bad_values() {
    let arm = kyle_right_arm(JointModel::Hinge { axis: Vec3::Z });
    let goal = [Goal::position(reachable_targets(&arm, 1, 2)[0])];
    let mut solver = Solver::default();
    solver.solve(&mut arm.clone(), &goal, &settings()).unwrap();
    let mut bad = arm.clone();
    bad.joints[1].rotation = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0);
    assert_eq!(
        same_as_fresh_error(&mut solver, &bad, &goal),
        IkError::NonFiniteJoint { joint: 1 }
    );
    let mut bad = arm.clone();
    bad.joints[0].frame = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
    assert_eq!(
        same_as_fresh_error(&mut solver, &bad, &goal),
        IkError::DegenerateScale { joint: 0 }
    );
    let mut bad = arm.clone();
    bad.effectors[0].offset = Vec3::NAN;
    assert_eq!(
        same_as_fresh_error(&mut solver, &bad, &goal),
        IkError::NonFiniteEffector
    );
    let mut bad = arm.clone();
    bad.joints[2].parent = Some(2);
    assert!(matches!(
        same_as_fresh_error(&mut solver, &bad, &goal),
        IkError::InvalidParameter { name: "parent", .. }
    ));
    let mut bad = arm.clone();
    bad.joints[2].model = JointModel::Hinge { axis: Vec3::ZERO };
    assert_eq!(
        same_as_fresh_error(&mut solver, &bad, &goal),
        IkError::DegenerateAxis { joint: 2 }
    );
    let mut bad = arm.clone();
    bad.joints.push(Joint::new(Vec3::X, JointModel::Ball));
    bad.joints[3].parent = Some(2);
    bad.effectors[0].joint = 4;
    assert!(matches!(
        same_as_fresh_error(&mut solver, &bad, &goal),
        IkError::InvalidParameter {
            name: "effector joint",
            ..
        }
    ));
    // And the known shape solves as before.
    same_as_fresh(&mut solver, &arm, &goal);
}

fn same_as_fresh_error(solver: &mut Solver, skeleton: &Skeleton, goals: &[Goal]) -> IkError {
    let mut kept = skeleton.clone();
    let error = solver.solve(&mut kept, goals, &settings()).unwrap_err();
    let expected = Solver::default()
        .solve(&mut skeleton.clone(), goals, &settings())
        .unwrap_err();
    assert_eq!(error, expected);
    // Left as it was (compared as printed: a NaN is not equal to itself).
    assert_eq!(format!("{kept:?}"), format!("{skeleton:?}"));
    error
}
