//! The axes reported for debug drawing are the Jacobian of the skeleton's current pose:
//! one unit axis per degree of freedom, and each position column is how fast the
//! effector moves when its joint turns about that axis (checked against central finite
//! differences), also under a non-uniformly scaled base, on a tree, and after the pose
//! changed since the last solve.

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::rigs::{
    kyle_arms_tree, kyle_right_arm, reachable_targets, reachable_tree_targets, seven_joint_arm,
};
use jacobian_ik::{Goal, IkError, JointModel, Skeleton, SolveSettings, Solver};

/// Step of the central differences, in radians.
const H: f32 = 1e-2;
/// Largest error of a column against its finite difference, relative to the column's
/// length (or 1% of the effector's reach, for a column that vanishes: an axis along the
/// lever).
const RELATIVE: f32 = 2e-3;

/// Effector `k`'s position with joint `joint` turned by `angle` about `world_axis`, given
/// in world space and converted into the joint's parent frame.
fn turned_effector(
    skeleton: &Skeleton,
    joint: usize,
    world_axis: Vec3,
    angle: f32,
    k: usize,
) -> Vec3 {
    let world = skeleton.world_transforms();
    let j = skeleton.joints[joint];
    let parent_frame = match j.parent {
        Some(parent) => world[parent] * j.frame,
        None => j.frame,
    };
    let local_axis = (parent_frame.matrix3.inverse() * glam::Vec3A::from(world_axis)).normalize();
    let mut turned = skeleton.clone();
    turned.joints[joint].rotation =
        (Quat::from_axis_angle(local_axis.into(), angle) * j.rotation).normalize();
    turned.effector_position(k)
}

/// Checks every axis and column of `skeleton`'s current pose towards `goals`; returns the
/// largest relative error of a column.
fn check_axes(label: &str, solver: &mut Solver, skeleton: &Skeleton, goals: &[Goal]) -> f32 {
    let axes: Vec<(usize, Vec3, Vec3)> = solver.axes(skeleton, goals).unwrap().collect();
    assert_eq!(axes.len(), skeleton.dofs(), "{label}");
    // Every joint's degrees of freedom, in skeleton order.
    let mut expected = Vec::new();
    for (index, joint) in skeleton.joints.iter().enumerate() {
        expected.extend(core::iter::repeat_n(index, joint.model.dofs()));
    }
    let joints: Vec<usize> = axes.iter().map(|(joint, _, _)| *joint).collect();
    assert_eq!(joints, expected, "{label}");
    let mut worst: f32 = 0.0;
    for &(joint, axis, column) in &axes {
        assert!(
            (axis.length() - 1.0).abs() < 1e-4,
            "{label}: joint {joint} axis {axis}"
        );
        assert!(column.is_finite(), "{label}: joint {joint} column {column}");
        // The column belongs to the first effector the joint moves.
        let k = (0..skeleton.effectors.len())
            .find(|&k| skeleton.path(k).any(|j| j == joint))
            .unwrap();
        let plus = turned_effector(skeleton, joint, axis, H, k);
        let minus = turned_effector(skeleton, joint, axis, -H, k);
        let difference = (plus - minus) / (2.0 * H);
        let scale = column.length().max(0.01 * skeleton.reach(k));
        let relative = (difference - column).length() / scale;
        assert!(
            relative <= RELATIVE,
            "{label}: joint {joint} about {axis}: column {column}, finite difference \
             {difference} ({relative} relative)"
        );
        worst = worst.max(relative);
    }
    worst
}

/// Solves towards `goals`, then checks the axes after the solve, after a second solve
/// (already converged: no iteration), and after the pose was moved by hand.
fn solve_and_check(label: &str, mut skeleton: Skeleton, goals: &[Goal]) {
    skeleton.validate().unwrap();
    let mut solver = Solver::default();
    let settings = SolveSettings {
        max_iterations: 100,
        ..SolveSettings::default()
    };
    let report = solver.solve(&mut skeleton, goals, &settings).unwrap();
    assert!(report.iterations > 0, "{label}: {report:?}");
    let mut worst = check_axes(label, &mut solver, &skeleton, goals);

    // Converged already: no iteration, yet the axes are still there, fresh.
    let report = solver.solve(&mut skeleton, goals, &settings).unwrap();
    assert_eq!(report.iterations, 0, "{label}: {report:?}");
    worst = worst.max(check_axes(label, &mut solver, &skeleton, goals));

    // A pose the solver never saw: the axes follow it, not the last iteration.
    for (index, joint) in skeleton.joints.iter_mut().enumerate() {
        joint.rotation = (Quat::from_rotation_y(0.3 + 0.1 * index as f32)
            * Quat::from_rotation_x(0.2)
            * joint.rotation)
            .normalize();
    }
    worst = worst.max(check_axes(label, &mut solver, &skeleton, goals));
    println!("{label}: columns within {worst:.2e} of the finite differences");
}

/// The chain with joint 0's frame scaled by (1, 2, 0.5) under its original frame.
fn scaled(mut chain: Skeleton) -> Skeleton {
    chain.joints[0].frame *= Affine3A::from_scale(Vec3::new(1.0, 2.0, 0.5));
    chain
}

#[test]
fn axes_are_the_jacobian_of_the_current_pose_on_chains() {
    for (label, chain) in [
        ("Kyle arm (ball)", kyle_right_arm(JointModel::Ball)),
        ("Kyle arm (adaptive)", kyle_right_arm(JointModel::Adaptive)),
        ("7-joint hinge arm", seven_joint_arm()),
        (
            "Kyle arm (ball), scaled base",
            scaled(kyle_right_arm(JointModel::Ball)),
        ),
        (
            "Kyle arm (adaptive), scaled base",
            scaled(kyle_right_arm(JointModel::Adaptive)),
        ),
        ("7-joint hinge arm, scaled base", scaled(seven_joint_arm())),
    ] {
        for (index, target) in reachable_targets(&chain, 5, 3).into_iter().enumerate() {
            solve_and_check(
                &format!("{label}, target {index}"),
                chain.clone(),
                &[Goal::position(target)],
            );
        }
    }
}

#[test]
fn axes_are_the_jacobian_of_the_current_pose_on_a_tree() {
    // Both hands on the shared spine: the spine's columns are the right hand's (effector
    // 0, the first it moves), the left arm's the left hand's.
    let tree = kyle_arms_tree(JointModel::Ball, true);
    for (index, targets) in reachable_tree_targets(&tree, 5, 3, 0.5, 1.5)
        .into_iter()
        .enumerate()
    {
        let goals: Vec<Goal> = targets.into_iter().map(Goal::position).collect();
        solve_and_check(
            &format!("Kyle arms tree, targets {index}"),
            tree.clone(),
            &goals,
        );
    }
}

#[test]
fn axes_reject_a_skeleton_that_changed_shape() {
    // A chain that lost a joint since the last solve is not indexed out of bounds: its
    // effector's joint is gone, so the skeleton is rejected.
    let mut chain = kyle_right_arm(JointModel::Ball);
    let goals = [Goal::position(Vec3::new(-0.4, 1.1, 0.3))];
    let mut solver = Solver::default();
    solver
        .solve(&mut chain, &goals, &SolveSettings::default())
        .unwrap();
    chain.joints.pop();
    assert!(matches!(
        solver.axes(&chain, &goals).map(|axes| axes.count()),
        Err(IkError::InvalidParameter {
            name: "effector joint",
            ..
        })
    ));
    // One goal too many.
    let chain = kyle_right_arm(JointModel::Ball);
    let two = [goals[0], goals[0]];
    assert!(solver.axes(&chain, &two).is_err());
}
