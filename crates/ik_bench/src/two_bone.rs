//! The analytic two-bone limb against Levenberg-Marquardt on the same two-joint limb,
//! over the same reachable targets from the same input pose.

use std::hint::black_box;
use std::time::Instant;

use jacobian_ik::rigs::{kyle_right_arm, reachable_targets};
use jacobian_ik::{Chain, Goal, JointModel, Method, Skeleton, SolveOutcome, SolveSettings, Solver};

use crate::Options;
use crate::harness::{Summary, summarize};

/// The first two joints of Scene1's arm (shoulder and elbow, ball joints) with the
/// effector at the middle fingertip, fixed in the forearm's frame: a two-bone limb of
/// the arm's size (0.24 m and 0.46 m).
pub fn two_bone_arm() -> Skeleton {
    let arm = kyle_right_arm(JointModel::Ball);
    let elbow = arm.joint_positions()[1];
    // The rest rotations are identities, so world offsets are the local ones.
    let tip = arm.effector_position(0) - elbow;
    Chain::new(arm.joints[0].frame, tip)
        .with_joint(arm.joints[0])
        .with_joint(arm.joints[1])
        .build()
}

/// What the solves of one method gave.
pub struct Run {
    /// Seconds per solve, sorted.
    pub times: Summary,
    /// The share of solves that converged within the tolerance of the real target.
    pub success: f64,
    /// Mean iterations over all solves.
    pub iterations: f64,
}

/// Solves in a timed batch: the clock's own cost (some 20 ns on this machine, a tenth
/// of a closed-form solve) is spread over the batch instead of added to each solve.
const BATCH: usize = 25;

/// Solves `limb` towards every target in turn, each from the same input pose (`limb`
/// itself, copied back before each solve, inside the timing), `passes` times over the
/// targets after a warm-up pass over the first tenth; every batch of [`BATCH`]
/// consecutive solves is one sample of the time per solve.
pub fn measure(limb: &Skeleton, targets: &[Goal], settings: &SolveSettings, passes: usize) -> Run {
    let mut solver = Solver::default();
    let mut posed = limb.clone();
    let mut times = Vec::with_capacity(targets.len() * passes / BATCH + 1);
    let (mut solves, mut successes, mut iterations) = (0usize, 0usize, 0u64);
    let mut outcomes = Vec::with_capacity(BATCH);
    let warm_up = targets.len().div_ceil(10);
    for (pass, goals) in core::iter::once(&targets[..warm_up])
        .chain(core::iter::repeat_n(targets, passes))
        .enumerate()
    {
        for batch in goals.chunks(BATCH) {
            outcomes.clear();
            let start = Instant::now();
            for goal in batch {
                posed.joints.copy_from_slice(&limb.joints);
                let report = solver
                    .solve(
                        black_box(&mut posed),
                        black_box(core::slice::from_ref(goal)),
                        settings,
                    )
                    .unwrap();
                // The report's error is the distance to the real target (checked against
                // the skeleton's own forward kinematics in the math crate's tests).
                outcomes.push((report, report.error));
            }
            let elapsed = start.elapsed().as_secs_f64();
            if pass > 0 {
                times.push(elapsed / batch.len() as f64);
                for (report, reached) in &outcomes {
                    solves += 1;
                    iterations += u64::from(report.iterations);
                    if report.outcome == SolveOutcome::Converged && *reached <= settings.tolerance {
                        successes += 1;
                    }
                }
            }
        }
    }
    let solves = solves.max(1) as f64;
    Run {
        times: summarize(&mut times),
        success: successes as f64 / solves,
        iterations: iterations as f64 / solves,
    }
}

/// Time per solve of `Method::TwoBone` and of Levenberg-Marquardt on the same two-bone
/// arm, towards the same seeded reachable targets (with and without a pole behind the
/// elbow), from the rest pose.
pub fn run(options: &Options) {
    let count = if options.smoke { 20 } else { 1000 };
    let passes = if options.smoke { 2 } else { 20 };
    let limb = two_bone_arm();
    let shoulder = limb.joint_positions()[0];
    let targets = reachable_targets(&limb, count, 2026);
    println!(
        "## Two-bone limb: closed form against Levenberg-Marquardt, {count} seeded reachable targets, 1 mm\n"
    );
    println!(
        "Scene1's shoulder and elbow as a two-joint limb (ball joints, 0.24 m and 0.46 m to the fingertip); every solve from the rest pose; {passes} passes over the targets after a warm-up, timed in batches of {BATCH} solves (each from the rest pose, copied back inside the timing).\n"
    );
    println!("| method | pole | success | mean it. | time per solve | speed-up |");
    println!("|---|---|---|---|---|---|");
    let lm = SolveSettings {
        method: Method::LEVENBERG_MARQUARDT,
        ..SolveSettings::default()
    };
    let two_bone = SolveSettings {
        method: Method::TWO_BONE,
        ..SolveSettings::default()
    };
    let soft = SolveSettings {
        method: Method::TwoBone {
            soft: 0.05,
            stretch: 0.0,
        },
        ..SolveSettings::default()
    };
    // Behind and below the shoulder, where an elbow points.
    let pole = shoulder + glam::Vec3::new(0.0, -0.3, -0.4);
    for with_pole in [false, true] {
        let goals: Vec<Goal> = targets
            .iter()
            .map(|&target| match with_pole {
                true => Goal::position(target).with_pole(pole, 1),
                false => Goal::position(target),
            })
            .collect();
        let runs: Vec<(&str, Run)> = [
            ("Levenberg-Marquardt (20 it.)", &lm),
            ("two-bone", &two_bone),
            ("two-bone, soft 0.05", &soft),
        ]
        .into_iter()
        .map(|(name, settings)| (name, measure(&limb, &goals, settings, passes)))
        .collect();
        let baseline = runs[0].1.times.median;
        for (name, run) in &runs {
            println!(
                "| {name} | {} | {:.1}% | {:.2} | {:.3} µs ({:.3}-{:.3}) | {:.1}x |",
                if with_pole { "yes" } else { "no" },
                100.0 * run.success,
                run.iterations,
                run.times.median * 1e6,
                run.times.p10 * 1e6,
                run.times.p90 * 1e6,
                baseline / run.times.median,
            );
        }
    }
    println!(
        "\nTimes: median (10th-90th percentile) over the batches of the time per solve. Success: converged within 1 mm of the target (with soft reach, targets in its zone are held short of it by design and count as misses here). The speed-up is Levenberg-Marquardt's median over the method's.\n"
    );
}
