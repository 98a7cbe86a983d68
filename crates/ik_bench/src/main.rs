//! Benchmarks of the solver and the plugin. Run them in release:
//!
//! ```text
//! cargo run --release -p ik_bench -- all          # everything, a few minutes
//! cargo run --release -p ik_bench -- all --smoke  # a few targets and frames (CI)
//! cargo run --release -p ik_bench -- kernel | convergence | tree | two-bone | peers | scale | scale-trees | frame-MM | arms | steady [--threads N]
//! ```
//!
//! Timing: every figure is the median of many samples after a warm-up, with the 10th
//! and 90th percentiles as the spread. Markdown tables go to standard output; `--svg DIR`
//! also writes the plots.

mod arms;
mod frame;
mod harness;
mod humanoids;
mod limb;
mod peers;
mod rapier;
mod robots;
mod scale;
mod svg;
mod tree;
mod two_bone;

use std::hint::black_box;
use std::time::Instant;

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::rigs::{kyle_right_arm, reachable_targets, seven_joint_arm};
use jacobian_ik::{
    Chain, Goal, Joint, JointModel, Method, Skeleton, SolveOutcome, SolveReport, SolveSettings,
    Solver,
};

use harness::{Summary, fit_exponent, summarize};

/// Every method, with the parameters the README recommends.
pub(crate) const METHODS: [(&str, Method); 6] = [
    ("transpose (alpha 16 deg)", Method::COURSEWORK_TRANSPOSE),
    ("adaptive transpose", Method::AdaptiveTranspose),
    ("pseudo-inverse 0.01", Method::PSEUDO_INVERSE),
    ("DLS lambda 0.1", Method::COURSEWORK_DLS),
    ("Levenberg-Marquardt", Method::LEVENBERG_MARQUARDT),
    ("SDLS", Method::SDLS),
];

pub(crate) struct Options {
    smoke: bool,
    threads: Option<usize>,
    svg: Option<std::path::PathBuf>,
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
    };
    let options = Options {
        smoke: args.iter().any(|a| a == "--smoke"),
        threads: value("--threads").and_then(|t| t.parse().ok()),
        svg: value("--svg").map(Into::into),
    };
    let mode = args.first().map_or("all", String::as_str);
    if cfg!(debug_assertions) && !options.smoke {
        eprintln!("warning: benchmarks built without optimisations; use --release");
    }
    match mode {
        "kernel" => kernel(&options),
        "convergence" => convergence(&options),
        "tree" => tree::run(&options),
        "two-bone" => two_bone::run(&options),
        "scale" => scale::run(&options, scale::Kind::Chains),
        "scale-trees" => scale::run(&options, scale::Kind::Trees),
        "peers" => peers::run(&options),
        "arms" => arms::run(&args),
        "humanoids" => humanoids::run(&args),
        "steady" => steady(&options),
        "frame" => frame::run(&options, 4.5),
        m if m.starts_with("frame-") => match m["frame-".len()..].parse() {
            Ok(millimetres) => frame::run(&options, millimetres),
            Err(_) => {
                eprintln!("frame-MM takes a distance in millimetres a frame, e.g. frame-4.5");
                std::process::exit(2);
            }
        },
        "all" => {
            kernel(&options);
            convergence(&options);
            tree::run(&options);
            two_bone::run(&options);
            peers::run(&options);
            scale::run(&options, scale::Kind::Chains);
            scale::run(&options, scale::Kind::Trees);
            frame::run(&options, 4.5);
            frame::run(&options, 1.5);
            arms::run(&args);
            humanoids::run(&args);
            steady(&options);
        }
        other => {
            eprintln!(
                "unknown mode {other}: kernel, convergence, tree, two-bone, peers, scale, scale-trees, frame-MM, arms, humanoids, steady or all"
            );
            std::process::exit(2);
        }
    }
}

/// A chain of `n` hinge joints with alternating axes and a total length of 1 m,
/// bent in its start pose.
fn hinge_chain(n: usize) -> Skeleton {
    let link = 1.0 / n as f32;
    let mut chain = Chain::new(Affine3A::IDENTITY, Vec3::Y * link);
    for i in 0..n {
        let axis = [Vec3::Z, Vec3::X, Vec3::Y][i % 3];
        let offset = if i == 0 { Vec3::ZERO } else { Vec3::Y * link };
        chain = chain.with_joint(
            Joint::new(offset, JointModel::Hinge { axis })
                .with_rotation(Quat::from_axis_angle(axis, 0.3 / (1.0 + i as f32 * 0.1))),
        );
    }
    chain.build()
}

/// Time per iteration of each method on chains of 3, 7, 30 and 100 joints.
fn kernel(options: &Options) {
    println!("## Solver kernel: time per iteration\n");
    println!(
        "Hinge chains of 1 m with alternating axes; one solve of up to 10 iterations from a bent pose towards a target at 60% of the reach, timed {} times; the time of a solve divided by its iterations.\n",
        if options.smoke { 20 } else { 2000 }
    );
    println!("| method | 3 joints | 7 joints | 30 joints | 100 joints | growth exponent |");
    println!("|---|---|---|---|---|---|");
    let sizes = [3usize, 7, 30, 100];
    let mut series = Vec::new();
    for (name, method) in METHODS {
        let mut cells = Vec::new();
        let mut medians = Vec::new();
        for &n in &sizes {
            let rest = hinge_chain(n);
            let goals = [Goal::position(Vec3::new(0.35, 0.4, 0.2))];
            let settings = SolveSettings {
                method,
                max_iterations: 10,
                tolerance: 1e-7,
                ..SolveSettings::default()
            };
            let mut solver = Solver::default();
            let mut chain = rest.clone();
            let samples = if options.smoke { 20 } else { 2000 };
            let mut times = Vec::with_capacity(samples);
            for sample in 0..(samples + samples / 10) {
                chain.joints.copy_from_slice(&rest.joints);
                let start = Instant::now();
                let report = solver
                    .solve(black_box(&mut chain), black_box(&goals), &settings)
                    .unwrap();
                let elapsed = start.elapsed().as_secs_f64();
                if sample >= samples / 10 {
                    times.push(elapsed / f64::from(report.iterations.max(1)));
                }
            }
            let summary = summarize(&mut times);
            medians.push(summary.median);
            cells.push(summary.micros());
        }
        let exponent = fit_exponent(&sizes.map(|n| n as f64), &medians);
        println!("| {name} | {} | {exponent:.2} |", cells.join(" | "));
        series.push((
            name,
            sizes
                .iter()
                .map(|&n| n as f64)
                .zip(medians.iter().map(|m| m * 1e6))
                .collect::<Vec<_>>(),
        ));
    }
    println!(
        "\nTimes in microseconds: median (10th-90th percentile). The exponent is the slope of log(time) against log(joints).\n"
    );
    if let Some(dir) = &options.svg {
        svg::write(
            &dir.join("bench-time-vs-joints.svg"),
            "Time per iteration vs joints",
            "joints",
            "µs per iteration",
            &series,
        );
    }
}

/// Success rate, iterations and time per solve over 1,000 seeded reachable targets.
fn convergence(options: &Options) {
    let count = if options.smoke { 20 } else { 1000 };
    println!("## Convergence: {count} seeded random reachable targets, 1 mm, from the rest pose\n");
    println!("| arm | method | cap | success | mean it. | p95 it. | mean time | p95 time |");
    println!("|---|---|---|---|---|---|---|---|");
    let arms = [
        ("Kyle arm (adaptive)", kyle_right_arm(JointModel::Adaptive)),
        ("Kyle arm (ball)", kyle_right_arm(JointModel::Ball)),
        ("7-joint hinge arm", seven_joint_arm()),
    ];
    for (arm, rest) in &arms {
        let targets = reachable_targets(rest, count, 2026);
        for (name, method) in METHODS {
            let settings = convergence_settings(method);
            let solves = timed_solves(rest, &targets, |solver, chain, target| {
                solver
                    .solve(chain, &[Goal::position(*target)], &settings)
                    .unwrap()
            });
            println!(
                "| {arm} | {name} | {} | {} |",
                settings.max_iterations,
                convergence_cells(&solves)
            );
        }
    }
    println!(
        "\nIterations over the successful solves; times over all solves (failures run to the cap).\n"
    );
}

/// The settings of a convergence table's row: `method` to 1 mm, capped at 1,000
/// iterations for the fixed transpose, 200 for the adaptive one and 100 for the others.
pub(crate) fn convergence_settings(method: Method) -> SolveSettings {
    let cap = match method {
        Method::JacobianTranspose { .. } => 1000,
        Method::AdaptiveTranspose => 200,
        _ => 100,
    };
    SolveSettings {
        method,
        max_iterations: cap,
        tolerance: 1e-3,
        ..SolveSettings::default()
    }
}

/// One solver solves a copy of `rest` towards each of `problems` by `solve`: each
/// report with the time (seconds) of its `solve` call, which is all that is timed.
pub(crate) fn timed_solves<P>(
    rest: &Skeleton,
    problems: &[P],
    mut solve: impl FnMut(&mut Solver, &mut Skeleton, &P) -> SolveReport,
) -> Vec<(SolveReport, f64)> {
    let mut solver = Solver::default();
    let mut solves = Vec::new();
    for problem in problems {
        let mut skeleton = rest.clone();
        let start = Instant::now();
        let report = solve(&mut solver, &mut skeleton, problem);
        let elapsed = start.elapsed().as_secs_f64();
        solves.push((report, elapsed));
    }
    solves
}

/// The success, iteration and time cells of a convergence table row: iterations over the
/// successful solves, times over all.
pub(crate) fn convergence_cells(solves: &[(SolveReport, f64)]) -> String {
    let mut iterations: Vec<f64> = solves
        .iter()
        .filter(|(report, _)| report.outcome == SolveOutcome::Converged)
        .map(|(report, _)| f64::from(report.iterations))
        .collect();
    let mut times: Vec<f64> = solves.iter().map(|&(_, time)| time).collect();
    let successes = iterations.len();
    let iterations = summarize(&mut iterations);
    let times = summarize(&mut times);
    format!(
        "{:.1}% | {:.1} | {:.0} | {:.2} µs | {:.2} µs",
        100.0 * successes as f64 / solves.len() as f64,
        iterations.mean,
        iterations.p95,
        times.mean * 1e6,
        times.p95 * 1e6
    )
}

impl Summary {
    fn micros(&self) -> String {
        format!(
            "{:.3} ({:.3}-{:.3})",
            self.median * 1e6,
            self.p10 * 1e6,
            self.p90 * 1e6
        )
    }
}

/// The solver's share of a frame of the bare arms of `-- arms`: a three-joint arm (upper
/// arm, forearm, hand; the default joint model) whose target moves 4.5 mm a call, solved
/// with the default settings from its last pose, the skeleton rebuilt before each call as
/// the plugin gathers it. Time per solve.
fn steady(options: &Options) {
    let bones = [0.3f32, 0.25, 0.08];
    let build = |rotations: &[Quat; 3]| {
        let mut chain = Chain::new(
            Affine3A::from_translation(Vec3::new(3.0, 1.5, 7.0)),
            Vec3::new(0.0, -bones[2], 0.0),
        );
        for (i, rotation) in rotations.iter().enumerate() {
            let offset = if i == 0 { 0.0 } else { -bones[i - 1] };
            chain = chain.with_joint(
                Joint::new(Vec3::new(0.0, offset, 0.0), JointModel::Adaptive)
                    .with_rotation(*rotation),
            );
        }
        chain.build()
    };
    let centre = Vec3::new(3.25, 1.2, 7.15);
    let target = |call: u32| {
        let turn = call as f32 * 0.0045 / 0.06;
        centre + Vec3::new(turn.cos(), turn.sin(), 0.5 * turn.cos()) * 0.06
    };
    let settings = SolveSettings::default();
    let mut solver = Solver::default();
    let mut rotations = [Quat::IDENTITY; 3];
    let calls = if options.smoke { 200 } else { 200_000 };
    let mut iterations = 0u64;
    let mut times = Vec::with_capacity(calls / 100);
    let warm = calls / 10;
    let mut batch = Instant::now();
    for call in 0..(calls + warm) as u32 {
        let mut arm = build(&rotations);
        let report = solver
            .solve(
                black_box(&mut arm),
                &[Goal::position(target(call))],
                &settings,
            )
            .unwrap();
        for (rotation, joint) in rotations.iter_mut().zip(&arm.joints) {
            *rotation = joint.rotation;
        }
        if call as usize >= warm {
            iterations += u64::from(report.iterations);
            if (call as usize - warm) % 100 == 99 {
                times.push(batch.elapsed().as_secs_f64() / 100.0);
                batch = Instant::now();
            }
        } else {
            batch = Instant::now();
        }
    }
    let summary = summarize(&mut times);
    println!("## The solver in the bare arms' steady state (`-- steady`)\n");
    println!(
        "A three-joint arm (default joint model and settings) whose target moves 4.5 mm a call, solved from its last pose, the skeleton rebuilt each call as the plugin gathers it; {calls} calls in batches of 100.\n"
    );
    println!("| time per solve | iterations per solve |");
    println!("|---|---|");
    println!(
        "| {} µs | {:.2} |\n",
        summary.micros(),
        iterations as f64 / calls as f64
    );
}
