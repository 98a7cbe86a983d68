//! Several effectors: both of Kyle's hands solved together on a shared ribs joint.

use jacobian_ik::rigs::{kyle_arms_tree, reachable_tree_targets};
use jacobian_ik::{Goal, JointModel};

use crate::{METHODS, Options, convergence_cells, convergence_settings, timed_solves};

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
        // Each pair's goals are made before the timing.
        let goals: Vec<[Goal; 2]> = targets
            .iter()
            .map(|pair| [Goal::position(pair[0]), Goal::position(pair[1])])
            .collect();
        for (name, method) in METHODS {
            let settings = convergence_settings(method);
            let solves = timed_solves(&rest, &goals, |solver, tree, goals| {
                solver.solve(tree, goals, &settings).unwrap()
            });
            println!(
                "| Kyle arms + ribs ({label}) | {name} | {} | {} |",
                settings.max_iterations,
                convergence_cells(&solves)
            );
        }
    }
    println!(
        "\nSeven joints (ribs, two arms of three), six rows. Iterations over the successful solves; times over all solves (failures run to the cap).\n"
    );
}
