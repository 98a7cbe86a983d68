//! Per-joint stiffness: a stiff joint takes a smaller share of every step (its columns
//! and turns scaled by `1 - stiffness`), a locked one none, and the others take up the
//! rest: both of Kyle's hands still reach with a stiff spine, which leans less.

use glam::{Quat, Vec3};
use jacobian_ik::rigs::{kyle_arms_tree, kyle_right_arm, reachable_tree_targets};
use jacobian_ik::{Goal, IkError, JointModel, Method, SolveOutcome, SolveSettings, Solver};

const METHODS: [(&str, Method); 4] = [
    ("pseudo-inverse", Method::PSEUDO_INVERSE),
    ("DLS", Method::COURSEWORK_DLS),
    ("LM", Method::LEVENBERG_MARQUARDT),
    ("SDLS", Method::SDLS),
];

/// Solves both hands towards `count` reachable pairs from rest with the spine's
/// `stiffness`: how many converged, and the spine's mean turn (radians).
fn spine_runs(method: Method, stiffness: f32, count: usize) -> (usize, f32) {
    let rest = kyle_arms_tree(JointModel::Ball, true);
    let settings = SolveSettings {
        method,
        max_iterations: 200,
        ..Default::default()
    };
    let mut solver = Solver::default();
    let mut converged = 0;
    let mut lean = 0.0;
    for targets in reachable_tree_targets(&rest, count, 41, 0.5, 1.5) {
        let mut tree = rest.clone();
        tree.joints[0].stiffness = stiffness;
        let goals = [Goal::position(targets[0]), Goal::position(targets[1])];
        let report = solver.solve(&mut tree, &goals, &settings).unwrap();
        if report.outcome == SolveOutcome::Converged {
            converged += 1;
            for (k, goal) in goals.iter().enumerate() {
                assert!(tree.effector_position(k).distance(goal.position) <= settings.tolerance);
            }
        }
        lean += tree.joints[0]
            .rotation
            .angle_between(rest.joints[0].rotation);
    }
    (converged, lean / count as f32)
}

#[test]
fn a_stiff_spine_leans_less_and_the_hands_still_reach() {
    const COUNT: usize = 50;
    for (name, method) in METHODS {
        let (free_reached, free_lean) = spine_runs(method, 0.0, COUNT);
        let (stiff_reached, stiff_lean) = spine_runs(method, 0.8, COUNT);
        println!(
            "{name}: free spine {free_reached}/{COUNT} reached, leans {free_lean:.3} rad; stiffness 0.8 {stiff_reached}/{COUNT}, leans {stiff_lean:.3} rad"
        );
        // The targets need the spine to lean (up to 0.5 rad), so a stiff spine leans
        // less but not nothing, and the arms take up the rest.
        assert!(
            stiff_reached >= free_reached && stiff_reached + 1 >= COUNT,
            "{name}: {stiff_reached} vs {free_reached}"
        );
        assert!(
            stiff_lean < 0.4 * free_lean,
            "{name}: the stiff spine leans {stiff_lean} rad, the free one {free_lean}"
        );
        assert!(stiff_lean > 0.0, "{name}");
    }
}

#[test]
fn a_locked_joint_never_turns_and_the_others_reach() {
    let rest = kyle_right_arm(JointModel::Ball);
    let elbow = 1;
    let settings = SolveSettings {
        max_iterations: 100,
        ..Default::default()
    };
    let mut solver = Solver::default();
    // Targets the arm reaches with its elbow as it is: the other joints' random turns.
    let mut posed = rest.clone();
    let mut reached = 0;
    for i in 0..20 {
        let i = i as f32;
        posed.joints[0].rotation = Quat::from_euler(glam::EulerRot::XYZ, 0.1 * i, -0.05 * i, 0.3);
        posed.joints[2].rotation = Quat::from_rotation_x(0.04 * i);
        let target = posed.effector_position(0);
        let mut arm = rest.clone();
        arm.joints[elbow].stiffness = 1.0;
        let report = solver
            .solve(&mut arm, &[Goal::position(target)], &settings)
            .unwrap();
        assert_eq!(arm.joints[elbow].rotation, rest.joints[elbow].rotation);
        reached += usize::from(report.outcome == SolveOutcome::Converged);
    }
    assert_eq!(reached, 20);
}

#[test]
fn a_straight_arm_with_a_locked_joint_is_bent_by_the_free_ones() {
    // The kick out of a straight pose does not move a locked joint either.
    let mut arm = kyle_right_arm(JointModel::Ball);
    for joint in &mut arm.joints {
        joint.rotation = Quat::IDENTITY;
    }
    let start = arm.joints[0].rotation;
    arm.joints[0].stiffness = 1.0;
    let root = arm.joints[0].frame.translation;
    let tip = arm.effector_position(0);
    // On the line from the shoulder to the fingertip: only the elbow and wrist may bend.
    let target = Vec3::from(root).lerp(tip, 0.8);
    let report = Solver::default()
        .solve(
            &mut arm,
            &[Goal::position(target)],
            &SolveSettings {
                max_iterations: 200,
                ..Default::default()
            },
        )
        .unwrap();
    assert_eq!(arm.joints[0].rotation, start);
    assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
}

#[test]
fn stiffness_outside_zero_to_one_is_rejected_and_nothing_moves() {
    for stiffness in [-0.1, 1.5, f32::NAN] {
        let mut arm = kyle_right_arm(JointModel::Ball);
        arm.joints[1].stiffness = stiffness;
        let before = arm.clone();
        let result = Solver::default().solve(
            &mut arm,
            &[Goal::position(Vec3::new(0.3, 1.2, 0.3))],
            &SolveSettings::default(),
        );
        assert!(
            matches!(
                result,
                Err(IkError::InvalidParameter {
                    name: "stiffness",
                    ..
                })
            ),
            "{stiffness}: {result:?}"
        );
        assert_eq!(arm.joints[1].rotation, before.joints[1].rotation);
    }
}
