//! Peers on the same problems in the same run: the `k` crate's `JacobianIkSolver`
//! (openrr; pseudo-inverse by SVD) and rapier3d's multibody `inverse_kinematics`
//! (damped least squares), on the same chains converted exactly, the same targets, the
//! same start pose and the same 1 mm tolerance.

use std::time::Instant;

use glam::{Quat, Vec3};
use jacobian_ik::rigs::{kyle_right_arm, reachable_targets, seven_joint_arm};
use jacobian_ik::{Chain, Goal, JointModel, Method, Skeleton, SolveOutcome, SolveSettings};
use k::nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};
use k::prelude::*;
use k::{Constraints, JacobianIkSolver, JointType, NodeBuilder};

use crate::harness::summarize;
use crate::limb::{Hinge, Line, hinges, line};
use crate::rapier::{self, RapierArm};
use crate::{Options, timed_solves};

/// rapier3d tuned for 1 mm on these arms: damping 0.1 (its default is 1.0; 0.02 to 0.4
/// all end near 85% at 100 iterations) and 1000 iterations, which its success needs.
const RAPIER_TUNED_DAMPING: f32 = 0.1;
const RAPIER_TUNED_ITERATIONS: usize = 1000;

fn translation(v: Vec3) -> Translation3<f64> {
    Translation3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

fn rotation(q: Quat) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(q.w),
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
    ))
}

/// The chain as a `k::SerialChain` from its base to a fixed effector link.
fn to_k(chain: &Skeleton, hinges: &[Hinge]) -> k::SerialChain<f64> {
    let chain = line(chain);
    let (_, base_rotation, base_translation) = chain.base.to_scale_rotation_translation();
    let base: k::Node<f64> = NodeBuilder::new()
        .name("base")
        .joint_type(JointType::Fixed)
        .translation(translation(base_translation))
        .rotation(rotation(base_rotation))
        .finalize()
        .into();
    let mut parent = base.clone();
    for (i, hinge) in hinges.iter().enumerate() {
        let axis = Unit::new_normalize(Vector3::new(
            f64::from(hinge.axis.x),
            f64::from(hinge.axis.y),
            f64::from(hinge.axis.z),
        ));
        let node: k::Node<f64> = NodeBuilder::new()
            .name(&format!("joint{i}"))
            .joint_type(JointType::Rotational { axis })
            .translation(translation(hinge.translation))
            .rotation(rotation(hinge.rotation))
            .finalize()
            .into();
        node.set_parent(&parent);
        parent = node;
    }
    let effector: k::Node<f64> = NodeBuilder::new()
        .name("effector")
        .joint_type(JointType::Fixed)
        .translation(translation(chain.effector))
        .finalize()
        .into();
    effector.set_parent(&parent);
    k::SerialChain::from_end(&effector)
}

fn k_effector(arm: &k::SerialChain<f64>) -> Vec3 {
    arm.update_transforms();
    let p = arm.end_transform().translation.vector;
    Vec3::new(p.x as f32, p.y as f32, p.z as f32)
}

/// Checks that a peer's forward kinematics (`theirs`: hinge angles to effector) matches
/// ours to 1e-6 m at rest and in random poses of the hinges.
fn check_conversion(
    peer: &str,
    chain: &Skeleton,
    hinges: &[Hinge],
    mut theirs: impl FnMut(&[f64]) -> Vec3,
) {
    let mut random = jacobian_ik::rigs::SplitMix64::new(7);
    for pose in 0..20 {
        let angles: Vec<f64> = if pose == 0 {
            vec![0.0; hinges.len()]
        } else {
            (0..hinges.len())
                .map(|_| f64::from(random.range(-3.0, 3.0)))
                .collect()
        };
        let theirs = theirs(&angles);
        // Ours: the same hinges as a chain of hinge joints.
        let Line { base, effector } = line(chain);
        let mut ours = Chain::new(base, effector);
        for (hinge, angle) in hinges.iter().zip(&angles) {
            ours = ours.with_joint(
                jacobian_ik::Joint::new(hinge.translation, JointModel::Hinge { axis: hinge.axis })
                    .with_rotation(
                        hinge.rotation * Quat::from_axis_angle(hinge.axis, *angle as f32),
                    ),
            );
        }
        let mine = ours.build().effector_position(0);
        assert!(
            mine.distance(theirs) < 1e-6,
            "{peer}: conversion differs by {} m",
            mine.distance(theirs)
        );
        if pose == 0 {
            assert!(mine.distance(chain.effector_position(0)) < 1e-6);
        }
    }
}

/// One table row from the solve times and the number of solves that ended within 1 mm.
fn row(
    arm: &str,
    solver: &str,
    count: usize,
    successes: usize,
    times: &mut [f64],
    ours: f64,
) -> f64 {
    let summary = summarize(times);
    println!(
        "| {arm} | {solver} | {:.1}% | {:.2} µs | {:.2} µs | {:.1}x |",
        100.0 * successes as f64 / count as f64,
        summary.mean * 1e6,
        summary.p95 * 1e6,
        if ours > 0.0 { summary.mean / ours } else { 1.0 }
    );
    summary.mean
}

pub fn run(options: &Options) {
    let count = if options.smoke { 20 } else { 1000 };
    println!("## Peers: the same {count} targets, start pose and 1 mm tolerance\n");
    println!(
        "Every peer solves position only, on the chain converted to revolute joints (a ball joint as three coincident hinges); each peer's forward kinematics is checked against ours to 1e-6 m in 20 poses before timing. A solve succeeds when the peer's own forward kinematics puts the effector within 1 mm of the target.\n\n\
         - The `k` crate (0.32, openrr) `JacobianIkSolver` (pseudo-inverse), `Constraints` without rotation. Defaults: `JacobianIkSolver::default()` (1 mm, multiplier 0.5, 10 tries); tuned: multiplier 1.0 and 100 tries.\n\
         - rapier3d (0.36.1) `Multibody::inverse_kinematics` (damped least squares), `constrained_axes` = the three linear axes. Defaults: `InverseKinematicsOption::default()` otherwise (damping 1.0, 10 iterations, 1 mm); tuned: damping {RAPIER_TUNED_DAMPING} and {RAPIER_TUNED_ITERATIONS} iterations. Its masked angular rows stay in its 6x6 system with a zero goal, so \"rotation free\" behaves as \"do not rotate\" each iteration, which is why it needs so many.\n\
         - Ours: Levenberg-Marquardt, cap 100.\n"
    );
    println!("| arm | solver | success | mean time | p95 time | mean time vs ours |");
    println!("|---|---|---|---|---|---|");
    let arms = [
        ("Kyle arm", kyle_right_arm(JointModel::Ball)),
        ("7-joint hinge arm", seven_joint_arm()),
    ];
    for (name, rest) in &arms {
        let targets = reachable_targets(rest, count, 2026);
        let joints = hinges(rest);
        let arm = to_k(rest, &joints);
        check_conversion("k", rest, &joints, |angles| {
            arm.set_joint_positions(angles).expect("no limits");
            k_effector(&arm)
        });
        let zeros = vec![0.0; joints.len()];
        arm.set_joint_positions(&zeros).expect("no limits");
        let multibody = RapierArm::new(rest, &joints);
        check_conversion("rapier3d", rest, &joints, |angles| {
            let angles: Vec<f32> = angles.iter().map(|a| *a as f32).collect();
            multibody.effector(&angles)
        });

        // Ours, on the arm as we model it.
        let settings = SolveSettings {
            method: Method::LEVENBERG_MARQUARDT,
            max_iterations: 100,
            ..SolveSettings::default()
        };
        let solves = timed_solves(rest, &targets, |solver, chain, target| {
            solver
                .solve(chain, &[Goal::position(*target)], &settings)
                .expect("valid")
        });
        let successes = solves
            .iter()
            .filter(|(report, _)| report.outcome == SolveOutcome::Converged)
            .count();
        let mut times: Vec<f64> = solves.iter().map(|&(_, time)| time).collect();
        let ours = row(
            name,
            "ours (Levenberg-Marquardt)",
            count,
            successes,
            &mut times,
            0.0,
        );

        let constraints = Constraints {
            rotation_x: false,
            rotation_y: false,
            rotation_z: false,
            ..Constraints::default()
        };
        for (label, peer) in [
            ("k, defaults", JacobianIkSolver::default()),
            ("k, tuned", JacobianIkSolver::new(0.001, 0.005, 1.0, 100)),
        ] {
            let mut times = Vec::new();
            let mut successes = 0;
            for target in &targets {
                arm.set_joint_positions(&zeros).expect("no limits");
                let goal = Isometry3::from_parts(translation(*target), UnitQuaternion::identity());
                let start = Instant::now();
                let _ = peer.solve_with_constraints(&arm, &goal, &constraints);
                times.push(start.elapsed().as_secs_f64());
                successes += usize::from(k_effector(&arm).distance(*target) <= 1e-3);
            }
            row(name, label, count, successes, &mut times, ours);
        }

        for (label, peer) in [
            ("rapier3d, defaults", rapier::options(1.0, 10)),
            (
                "rapier3d, tuned",
                rapier::options(RAPIER_TUNED_DAMPING, RAPIER_TUNED_ITERATIONS),
            ),
        ] {
            let mut times = Vec::new();
            let mut successes = 0;
            let mut displacements = multibody.rest();
            for target in &targets {
                displacements.fill(0.0);
                let start = Instant::now();
                multibody.solve(*target, &peer, &mut displacements);
                times.push(start.elapsed().as_secs_f64());
                let reached = multibody.effector(displacements.as_slice());
                successes += usize::from(reached.distance(*target) <= 1e-3);
            }
            row(name, label, count, successes, &mut times, ours);
        }
    }
    println!();
}
