//! The axes reported for debug drawing belong to the pose the solve left.

use glam::Vec3;
use jacobian_ik::rigs::kyle_right_arm;
use jacobian_ik::{JointModel, SolveSettings, Solver};

#[test]
fn axes_follow_the_last_solve_and_can_be_refreshed_at_rest() {
    let mut chain = kyle_right_arm(JointModel::Ball);
    let mut solver = Solver::default();
    let target = Vec3::new(-0.4, 1.1, 0.3);
    let settings = SolveSettings::default();
    let report = solver.solve(&mut chain, target, &settings).unwrap();
    assert!(report.iterations > 0);
    assert_eq!(solver.axes_and_columns().count(), chain.dofs());

    // Converged already: no iteration, so no Jacobian until asked for one.
    let report = solver.solve(&mut chain, target, &settings).unwrap();
    assert_eq!(report.iterations, 0);
    assert_eq!(solver.axes_and_columns().count(), 0);
    solver.refresh_axes(&chain, target);
    let axes: Vec<(Vec3, Vec3)> = solver.axes_and_columns().collect();
    assert_eq!(axes.len(), chain.dofs());
    assert!(
        axes.iter()
            .all(|(axis, column)| (axis.length() - 1.0).abs() < 1e-4 && column.is_finite())
    );

    // A chain that lost a joint since the last solve is not indexed out of bounds.
    chain.joints.pop();
    solver.refresh_axes(&chain, target);
    assert!(solver.axes_and_columns().count() <= 9);
}
