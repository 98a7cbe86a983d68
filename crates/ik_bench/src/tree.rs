//! Several effectors: both of Kyle's hands solved together on a shared ribs joint.

use std::time::Instant;

use jacobian_ik::rigs::{kyle_arms_tree, reachable_tree_targets};
use jacobian_ik::{Goal, JointModel, Method, SolveOutcome, SolveSettings, Solver};

use crate::{METHODS, Options, convergence_cells};

/// Success rate, iterations and time per solve of both hands over seeded target pairs
/// both hands reach together (the ribs turned by at most 0.5 rad, the arm joints by at
/// most 1.5 rad), 1 mm for each hand, from the rest pose.
pub fn run(options: &Options) {
    let count = if options.smoke { 20 } else { 1000 };
    println!(
        "## Several effectors: both hands on the shared ribs, {count} seeded reachable pairs, 1 mm each, from the rest pose\n"
    );
    println!("| joints | method | cap | success | mean it. | p95 it. | mean time | p95 time |");
    println!("|---|---|---|---|---|---|---|---|");
    for (label, model) in [
        ("adaptive", JointModel::Adaptive),
        ("ball", JointModel::Ball),
    ] {
        let rest = kyle_arms_tree(model, true);
        let targets = reachable_tree_targets(&rest, count, 2026, 0.5, 1.5);
        for (name, method) in METHODS {
            let cap = match method {
                Method::JacobianTranspose { .. } => 1000,
                Method::AdaptiveTranspose => 200,
                _ => 100,
            };
            let settings = SolveSettings {
                method,
                max_iterations: cap,
                tolerance: 1e-3,
                ..SolveSettings::default()
            };
            let mut solver = Solver::default();
            let mut iterations = Vec::new();
            let mut times = Vec::new();
            let mut successes = 0;
            for pair in &targets {
                let goals = [Goal::position(pair[0]), Goal::position(pair[1])];
                let mut tree = rest.clone();
                let start = Instant::now();
                let report = solver.solve(&mut tree, &goals, &settings).unwrap();
                times.push(start.elapsed().as_secs_f64());
                if report.outcome == SolveOutcome::Converged {
                    successes += 1;
                    iterations.push(f64::from(report.iterations));
                }
            }
            println!(
                "| Kyle arms + ribs ({label}) | {name} | {cap} | {} |",
                convergence_cells(successes, count, &mut iterations, &mut times)
            );
        }
    }
    println!(
        "\nSeven joints (ribs, two arms of three), six rows. Iterations over the successful solves; times over all solves (failures run to the cap).\n"
    );
}
