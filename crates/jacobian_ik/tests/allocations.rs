//! No heap allocation in a solve once the solver's buffers have grown: a chain and a
//! tree rebuilt every frame (as a caller gathering them from a scene does) and solved
//! towards a moving target.

mod counting;

use std::cell::Cell;

use glam::Vec3;
use jacobian_ik::rigs::{kyle_arms_tree, kyle_right_arm, reachable_targets};
use jacobian_ik::{Goal, JointModel, Method, Skeleton, SolveSettings, Solver};

use counting::Counting;

thread_local! {
    /// Allocations by this thread while counting (other test threads do not count).
    static ALLOCATIONS: Cell<Option<u64>> = const { Cell::new(None) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|a| {
        if let Some(n) = a.get() {
            a.set(Some(n + 1));
        }
    });
}

#[global_allocator]
static GLOBAL: Counting = Counting(count);

/// Heap allocations in `frames` solves of `rest` rebuilt every frame, its goals moved a
/// little each time.
fn allocations(rest: &Skeleton, method: Method, frames: usize) -> u64 {
    let settings = SolveSettings {
        method,
        max_iterations: 20,
        ..SolveSettings::default()
    };
    let targets: Vec<Vec3> = (0..rest.effectors.len())
        .map(|k| rest.effector_position(k) + Vec3::new(0.05, -0.05, 0.1))
        .collect();
    let mut solver = Solver::default();
    let mut skeleton = rest.clone();
    let mut goals: Vec<Goal> = targets.iter().map(|t| Goal::position(*t)).collect();
    let mut pose = rest.clone();
    let mut counted = 0;
    for frame in 0..frames + 10 {
        skeleton.joints.clear();
        skeleton.effectors.clear();
        skeleton.joints.extend(pose.joints.iter().copied());
        skeleton.effectors.extend(pose.effectors.iter().copied());
        for (goal, target) in goals.iter_mut().zip(&targets) {
            goal.position = *target + Vec3::new(0.0015 * frame as f32, 0.0, 0.0);
        }
        // The first frames grow the buffers.
        let measuring = frame >= 10;
        ALLOCATIONS.with(|a| a.set(measuring.then_some(0)));
        solver.solve(&mut skeleton, &goals, &settings).unwrap();
        counted += ALLOCATIONS.with(|a| a.replace(None)).unwrap_or(0);
        pose.joints.copy_from_slice(&skeleton.joints);
    }
    counted
}

#[test]
fn solving_does_not_allocate_once_the_buffers_have_grown() {
    // The counter counts.
    ALLOCATIONS.with(|a| a.set(Some(0)));
    drop(std::hint::black_box(Vec::<u64>::with_capacity(4)));
    assert_eq!(ALLOCATIONS.with(|a| a.replace(None)), Some(1));
    let chain = kyle_right_arm(JointModel::Adaptive);
    let tree = kyle_arms_tree(JointModel::Ball, true);
    let two_roots = kyle_arms_tree(JointModel::Ball, false);
    for method in [
        Method::LEVENBERG_MARQUARDT,
        Method::SDLS,
        Method::PSEUDO_INVERSE,
        Method::TWO_BONE,
    ] {
        for (name, rig) in [
            ("chain", &chain),
            ("tree", &tree),
            ("two roots", &two_roots),
        ] {
            assert_eq!(allocations(rig, method, 200), 0, "{name}, {method:?}");
        }
    }
    // From rest to random targets, one solver for all.
    let mut solver = Solver::default();
    let settings = SolveSettings::default();
    let targets = reachable_targets(&chain, 60, 1);
    for (i, target) in targets.iter().enumerate() {
        let mut arm = chain.clone();
        ALLOCATIONS.with(|a| a.set((i >= 10).then_some(0)));
        solver
            .solve(&mut arm, &[Goal::position(*target)], &settings)
            .unwrap();
        assert_eq!(ALLOCATIONS.with(|a| a.replace(None)).unwrap_or(0), 0);
    }
}
