//! Every method on the Kyle-like right arm: a seeded set of 1,000 random reachable
//! targets, solved from the rest pose to 1 mm. The asserted success rates are what each
//! method achieves (see the README's table); a regression in any method fails here.

use glam::Vec3;
use jacobian_ik::rigs::{kyle_right_arm, reachable_targets, seven_joint_arm};
use jacobian_ik::{Goal, JointModel, Method, Skeleton, SolveOutcome, SolveSettings, Solver};

const TARGETS: usize = 1_000;
const SEED: u64 = 2026;

struct Stats {
    success: f64,
    /// Solves that ended `Stalled` (every target is reachable).
    stalled: usize,
    mean_iterations: f64,
    p95_iterations: u32,
    max_iterations: u32,
}

fn run(rest: &Skeleton, method: Method, max_iterations: u32) -> Stats {
    let targets = reachable_targets(rest, TARGETS, SEED);
    let settings = SolveSettings {
        method,
        max_iterations,
        tolerance: 1e-3,
        ..SolveSettings::default()
    };
    let mut solver = Solver::default();
    let mut successes = 0;
    let mut stalled = 0;
    let mut iterations = Vec::new();
    for target in &targets {
        let mut chain = rest.clone();
        let report = solver
            .solve(&mut chain, &[Goal::position(*target)], &settings)
            .unwrap();
        let reached = chain.effector_position(0).distance(*target);
        stalled += usize::from(report.outcome == SolveOutcome::Stalled);
        // The report tells the truth about the pose it left.
        assert!((reached - report.error).abs() < 1e-5);
        // (The solver measures relative to the arm's base, this test in world
        // coordinates: they may differ in the last bits right at the tolerance.)
        if (reached - 1e-3).abs() > 1e-6 {
            assert_eq!(report.outcome == SolveOutcome::Converged, reached <= 1e-3);
        }
        for joint in &chain.joints {
            assert!(joint.rotation.is_finite() && joint.rotation.is_normalized());
        }
        if report.outcome == SolveOutcome::Converged {
            successes += 1;
            iterations.push(report.iterations);
        }
    }
    iterations.sort_unstable();
    let n = iterations.len().max(1);
    Stats {
        success: successes as f64 / TARGETS as f64,
        stalled,
        mean_iterations: iterations.iter().map(|&i| f64::from(i)).sum::<f64>() / n as f64,
        p95_iterations: iterations.get(n * 95 / 100).copied().unwrap_or(0),
        max_iterations: iterations.last().copied().unwrap_or(0),
    }
}

fn check(label: &str, rest: &Skeleton, method: Method, cap: u32, min_success: f64) {
    let stats = run(rest, method, cap);
    println!(
        "{label:<40} success {:>6.1}%  mean {:>5.1} it  p95 {:>3} it  max {:>3} it  (cap {cap}), {} stalled",
        stats.success * 100.0,
        stats.mean_iterations,
        stats.p95_iterations,
        stats.max_iterations,
        stats.stalled
    );
    // On the Kyle arm every target is reachable from the rest pose: one not reached
    // is still being approached, never reported out of reach (8 of 1,000 ended stalled
    // with the pseudo-inverse). The 7-joint arm's hinges have local minima.
    if label.starts_with("Kyle") {
        assert_eq!(stats.stalled, 0, "{label}");
    }
    assert!(
        stats.success >= min_success,
        "{label}: {:.1}% < {:.1}%",
        stats.success * 100.0,
        min_success * 100.0
    );
}

/// The arms, in the order of [`CASES`]' columns.
#[derive(Clone, Copy)]
enum Arm {
    /// Kyle's right arm with the coursework's joint model: one adaptive axis per joint.
    AdaptiveKyle,
    /// Kyle's right arm with ball joints.
    BallKyle,
    /// The 7-joint hinge arm.
    SevenJoints,
}

/// (label, method, iteration cap, minimum success rate on each arm: the Kyle arm with
/// adaptive joints, the Kyle arm with ball joints, the 7-joint hinge arm; `None` where
/// that arm is not checked at that cap)
#[rustfmt::skip]
const CASES: [(&str, Method, u32, [Option<f64>; 3]); 8] = [
    ("Levenberg-Marquardt", Method::LEVENBERG_MARQUARDT, 50, [Some(1.0), Some(1.0), Some(1.0)]),
    // Damped methods crawl on the targets that need an almost straight arm (on the
    // adaptive arm): damping is strongest in the stretch direction there.
    ("DLS lambda 0.1", Method::COURSEWORK_DLS, 50, [Some(0.96), Some(1.0), Some(0.99)]),
    ("DLS lambda 0.1", Method::COURSEWORK_DLS, 200, [Some(0.99), None, None]),
    ("SDLS", Method::SDLS, 50, [Some(0.955), Some(1.0), Some(0.99)]),
    ("SDLS", Method::SDLS, 200, [Some(0.99), None, None]),
    ("pseudo-inverse", Method::PSEUDO_INVERSE, 50, [Some(0.93), Some(1.0), Some(0.99)]),
    ("adaptive transpose", Method::AdaptiveTranspose, 200, [Some(0.99), Some(0.99), Some(0.945)]),
    ("transpose alpha 16 deg", Method::COURSEWORK_TRANSPOSE, 1000, [Some(0.955), Some(0.955), Some(0.84)]),
];

/// Checks every case of [`CASES`] that has a minimum for `arm`.
fn check_all(arm: Arm) {
    let (rig, rest) = match arm {
        Arm::AdaptiveKyle => ("Kyle arm (adaptive)", kyle_right_arm(JointModel::Adaptive)),
        Arm::BallKyle => ("Kyle arm (ball)", kyle_right_arm(JointModel::Ball)),
        Arm::SevenJoints => ("7-joint hinge arm", seven_joint_arm()),
    };
    for (label, method, cap, minimums) in CASES {
        if let Some(min_success) = minimums[arm as usize] {
            check(&format!("{rig}, {label}"), &rest, method, cap, min_success);
        }
    }
}

#[test]
fn every_method_converges_on_the_coursework_right_arm() {
    check_all(Arm::AdaptiveKyle);
}

#[test]
fn every_method_converges_on_the_right_arm_with_ball_joints() {
    check_all(Arm::BallKyle);
}

#[test]
fn every_method_converges_on_the_seven_joint_arm() {
    check_all(Arm::SevenJoints);
}

#[test]
fn unreachable_targets_stretch_the_arm_and_hold_still() {
    let rest = kyle_right_arm(JointModel::Adaptive);
    let shoulder = rest.joint_positions()[0];
    let far = shoulder + Vec3::new(-2.0, 0.5, 1.0);
    for method in [
        Method::COURSEWORK_DLS,
        Method::SDLS,
        Method::PSEUDO_INVERSE,
        Method::AdaptiveTranspose,
        Method::COURSEWORK_TRANSPOSE,
    ] {
        let mut chain = rest.clone();
        let settings = SolveSettings {
            method,
            ..SolveSettings::default()
        };
        let mut solver = Solver::default();
        let mut last_error = f32::INFINITY;
        let mut poses = Vec::new();
        for _frame in 0..300 {
            let report = solver
                .solve(&mut chain, &[Goal::position(far)], &settings)
                .unwrap();
            // Monotone: the error never grows from one frame to the next.
            assert!(report.error <= last_error + 1e-6, "{method:?}");
            last_error = report.error;
            poses.push(chain.effector_position(0));
        }
        // Stretched: the effector is close to the best reachable distance...
        let best = far.distance(shoulder) - rest.reach(0);
        assert!(
            last_error < best + 0.02,
            "{method:?}: {last_error} vs {best}"
        );
        // ...and still over the last frames (no jitter).
        let settled = &poses[poses.len() - 30..];
        let drift = settled
            .iter()
            .map(|p| p.distance(settled[0]))
            .fold(0.0, f32::max);
        assert!(drift < 1e-3, "{method:?} drifts {drift} m");
        let report = solver
            .solve(&mut chain, &[Goal::position(far)], &settings)
            .unwrap();
        assert_eq!(report.outcome, SolveOutcome::Stalled, "{method:?}");
    }
}
