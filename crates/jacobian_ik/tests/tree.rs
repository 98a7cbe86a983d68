//! Several effectors on one tree: both of Kyle's hands on a shared spine joint, over
//! seeded random pairs of targets the robot can reach together; weights when they
//! cannot; trees that share nothing; a pole on one arm; bad input.

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::rigs::{SplitMix64, kyle_arms_tree, kyle_right_arm, reachable_tree_targets};
use jacobian_ik::{
    Goal, GoalKind, IkError, Joint, JointLimits, JointModel, Method, Skeleton, SolveOutcome,
    SolveSettings, Solver,
};

mod common;
use common::{METHODS, random_turn};

/// Target pairs both hands reach at once: the fingertips of random poses (a root joint
/// turned by at most 0.5 rad when it is the spine, every arm joint by at most 1.5 rad).
fn reachable_pairs(tree: &Skeleton, count: usize, seed: u64) -> Vec<[Vec3; 2]> {
    let root_turn = if tree.joints.len() == 7 { 0.5 } else { 1.5 };
    reachable_tree_targets(tree, count, seed, root_turn, 1.5)
        .into_iter()
        .map(|targets| [targets[0], targets[1]])
        .collect()
}

fn settings(method: Method, iterations: u32) -> SolveSettings {
    SolveSettings {
        method,
        max_iterations: iterations,
        ..Default::default()
    }
}

/// Solves `count` random reachable pairs from the rest pose, each as one solve of up to
/// `iterations` iterations; returns how many reached both targets to 1 mm.
fn both_hands_reached(model: JointModel, method: Method, count: usize, iterations: u32) -> usize {
    let rest = kyle_arms_tree(model, true);
    let mut solver = Solver::default();
    reachable_pairs(&rest, count, 17)
        .into_iter()
        .filter(|targets| {
            let mut tree = rest.clone();
            let goals = targets.map(Goal::position);
            let report = solver
                .solve(&mut tree, &goals, &settings(method, iterations))
                .unwrap();
            let reached = (0..2).all(|k| tree.effector_position(k).distance(targets[k]) < 1e-3);
            assert_eq!(reached, report.outcome == SolveOutcome::Converged);
            reached
        })
        .count()
}

#[test]
fn both_hands_reach_random_pairs_with_the_spine_shared() {
    let count = 200;
    for (name, method) in METHODS {
        // The coursework's fixed transpose factor needs many small steps.
        let iterations = if name == "transpose" { 500 } else { 100 };
        let ball = both_hands_reached(JointModel::Ball, method, count, iterations);
        let adaptive = both_hands_reached(JointModel::Adaptive, method, count, iterations);
        println!("{name}: ball {ball}/{count}, adaptive {adaptive}/{count}");
        // Measured: 200/200 for the four below, 144 for the adaptive transpose and 57
        // for the coursework's fixed transpose (the transpose's steps are the same with
        // both joint models: the adaptive axis is the direction a ball joint's three
        // transpose columns turn). The floors sit just below, so a regression shows.
        let floor = match name {
            "LM" | "SDLS" | "DLS" | "pseudo-inverse" => 199,
            "adaptive transpose" => 142,
            _ => 55,
        };
        assert!(ball >= floor, "{name} with ball joints: {ball}/{count}");
        assert!(
            adaptive >= floor,
            "{name} with adaptive joints: {adaptive}/{count}"
        );
    }
}

#[test]
fn the_shared_spine_extends_what_the_hands_reach() {
    // The right hand 8 cm beyond its arm's reach from the shoulder, straight out to the
    // side: only a spine that leans over gets it there, while the left hand holds still.
    let spine = kyle_arms_tree(JointModel::Ball, true);
    let arm = kyle_right_arm(JointModel::Ball);
    let shoulder = arm.joint_positions()[0];
    let target = shoulder + Vec3::new(-(arm.reach(0) + 0.08), 0.0, 0.0);
    let left = spine.effector_position(1);
    let goals = [Goal::position(target), Goal::position(left)];
    let settings = settings(Method::LEVENBERG_MARQUARDT, 100);
    let mut solver = Solver::default();
    let mut tree = spine.clone();
    let report = solver.solve(&mut tree, &goals, &settings).unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
    assert!(tree.joints[0].rotation.angle_between(Quat::IDENTITY) > 0.1);

    // Without the spine the same target is out of reach.
    let mut arms = kyle_arms_tree(JointModel::Ball, false);
    let report = solver.solve(&mut arms, &goals, &settings).unwrap();
    assert_eq!(report.outcome, SolveOutcome::Stalled, "{report:?}");
    assert!(report.error > 0.05, "{report:?}");
}

#[test]
fn an_arm_beside_an_ignored_arm_solves_like_the_chain_alone() {
    // There is one solver now, so this compares skeletons rather than solvers: the right
    // arm of the two-root tree (the left hand's weight at 0, its arm a second root) takes
    // the same steps as the right arm built as a one-effector chain.
    for model in [JointModel::Ball, JointModel::Adaptive] {
        for (name, method) in METHODS {
            let rest_tree = kyle_arms_tree(model, false);
            let rest_chain = kyle_right_arm(model);
            for [target, _] in reachable_pairs(&rest_tree, 10, 5) {
                let mut chain = rest_chain.clone();
                let mut tree = rest_tree.clone();
                let settings = settings(method, 3);
                let chain_report = Solver::default()
                    .solve(&mut chain, &[Goal::position(target)], &settings)
                    .unwrap();
                let mut left = Goal::position(Vec3::ZERO);
                left.position_weight = 0.0;
                let tree_report = Solver::default()
                    .solve(&mut tree, &[Goal::position(target), left], &settings)
                    .unwrap();
                assert_eq!(chain_report.iterations, tree_report.iterations, "{name}");
                for (a, b) in chain.joints.iter().zip(&tree.joints) {
                    assert!(
                        a.rotation.angle_between(b.rotation) < 1e-3,
                        "{name} {model:?}: {chain:?} vs {tree:?}"
                    );
                }
                assert!((chain_report.error - tree_report.error).abs() < 1e-4);
            }
        }
    }
}

#[test]
fn weights_decide_which_hand_wins_when_both_cannot() {
    // Hands 2.5 m apart: no pose reaches both, so the solve settles on the weighted
    // compromise, nearer the hand that weighs more.
    let rest = kyle_arms_tree(JointModel::Ball, true);
    let right = Vec3::new(-1.3, 1.3, 0.3);
    let left = Vec3::new(1.2, 1.3, 0.3);
    let errors = |right_weight: f32, left_weight: f32| {
        let mut goals = [Goal::position(right), Goal::position(left)];
        goals[0].position_weight = right_weight;
        goals[1].position_weight = left_weight;
        let mut tree = rest.clone();
        let mut solver = Solver::default();
        for _frame in 0..20 {
            solver
                .solve(
                    &mut tree,
                    &goals,
                    &settings(Method::LEVENBERG_MARQUARDT, 20),
                )
                .unwrap();
        }
        let errors: Vec<f32> = solver.effector_errors().map(|(d, _)| d).collect();
        assert!((errors[0] - tree.effector_position(0).distance(right)).abs() < 1e-5);
        (errors[0], errors[1])
    };
    let (right_heavy, left_light) = errors(1.0, 0.2);
    let (right_light, left_heavy) = errors(0.2, 1.0);
    let (even_right, even_left) = errors(1.0, 1.0);
    println!(
        "right 1, left 0.2: {right_heavy} {left_light}; even: {even_right} {even_left}; \
         right 0.2, left 1: {right_light} {left_heavy}"
    );
    assert!(right_heavy < even_right && even_right < right_light);
    assert!(left_heavy < even_left && even_left < left_light);
    assert!(right_heavy < left_light && left_heavy < right_light);
    // A zero weight leaves that hand wherever the other one takes it: the right hand
    // gets as close as it does in a tree without the left hand.
    let (alone, _) = errors(1.0, 0.0);
    let mut right_only = rest.clone();
    right_only.effectors.truncate(1);
    let mut solver = Solver::default();
    for _frame in 0..20 {
        solver
            .solve(
                &mut right_only,
                &[Goal::position(right)],
                &settings(Method::LEVENBERG_MARQUARDT, 20),
            )
            .unwrap();
    }
    let without_left = right_only.effector_position(0).distance(right);
    assert!(alone <= right_heavy, "{alone} {right_heavy}");
    assert!(
        (alone - without_left).abs() < 1e-3,
        "{alone} {without_left}"
    );
}

/// Solves 50 random reachable position and orientation goals for both hands of `rest`;
/// returns how many met both goals.
fn both_hands_with_orientation(rest: &Skeleton) -> usize {
    let mut random = SplitMix64::new(23);
    let mut solver = Solver::default();
    let count = 50;
    let mut reached = 0;
    for _ in 0..count {
        let mut posed = rest.clone();
        for joint in &mut posed.joints {
            joint.rotation = random_turn(&mut random, 1.0) * joint.rotation;
        }
        let goals = [0, 1].map(|k| {
            Goal::position(posed.effector_position(k))
                .with_rotation(posed.effector_rotation(k), 0.2)
        });
        let mut tree = rest.clone();
        let report = solver
            .solve(
                &mut tree,
                &goals,
                &settings(Method::LEVENBERG_MARQUARDT, 200),
            )
            .unwrap();
        if report.outcome == SolveOutcome::Converged {
            for (k, goal) in goals.iter().enumerate() {
                assert!(tree.effector_position(k).distance(goal.position) < 1e-3);
                let angle = tree
                    .effector_rotation(k)
                    .angle_between(goal.rotation().unwrap());
                assert!(angle < 2e-3, "{angle}");
            }
            reached += 1;
        }
    }
    reached
}

#[test]
fn orientation_goals_on_both_hands() {
    let reached = both_hands_with_orientation(&kyle_arms_tree(JointModel::Ball, true));
    println!("both hands with orientation: {reached}/50");
    assert!(reached >= 49, "{reached}/50");
}

#[test]
fn orientation_goals_on_both_hands_of_a_mirrored_rig() {
    // A rig mirrored at its root (negative scale, as some exporters leave it), and one
    // whose left arm alone hangs in a mirrored frame.
    let mut mirrored = kyle_arms_tree(JointModel::Ball, true);
    mirrored.joints[0].frame *= Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    let mut left_mirrored = kyle_arms_tree(JointModel::Ball, true);
    let left = left_mirrored
        .joints
        .iter()
        .rposition(|joint| joint.parent == Some(0))
        .unwrap();
    left_mirrored.joints[left].frame *= Affine3A::from_scale(Vec3::new(1.0, 1.0, -1.0));
    for (label, rest) in [("mirrored", mirrored), ("left arm mirrored", left_mirrored)] {
        let reached = both_hands_with_orientation(&rest);
        println!("{label}: both hands with orientation: {reached}/50");
        assert!(reached >= 49, "{label}: {reached}/50");
    }
}

#[test]
fn limits_hold_in_a_tree() {
    let mut rest = kyle_arms_tree(JointModel::Ball, true);
    // The spine may lean 0.2 rad at most.
    rest.joints[0].limits = Some(JointLimits::cone(Vec3::Y, 0.2, -0.2, 0.2));
    let mut solver = Solver::default();
    // Pairs reached with the spine turned by at most 0.15 rad, inside its limits.
    let free = kyle_arms_tree(JointModel::Ball, true);
    let pairs = reachable_tree_targets(&free, 50, 3, 0.15, 1.5);
    let mut reached = 0;
    for targets in pairs {
        let mut tree = rest.clone();
        let goals = [Goal::position(targets[0]), Goal::position(targets[1])];
        let report = solver
            .solve(&mut tree, &goals, &settings(Method::SDLS, 100))
            .unwrap();
        let limits = tree.joints[0].limits.unwrap();
        assert!(limits.contains(JointModel::Ball, tree.joints[0].rotation));
        reached += usize::from(report.outcome == SolveOutcome::Converged);
    }
    println!("inside the spine's limits: {reached}/50");
    assert!(reached >= 49, "{reached}/50");
}

#[test]
fn bad_input_is_rejected_and_the_tree_kept() {
    let rest = kyle_arms_tree(JointModel::Ball, true);
    let good = [
        Goal::position(Vec3::new(-0.5, 1.2, 0.3)),
        Goal::position(Vec3::new(0.5, 1.2, 0.3)),
    ];
    let settings = SolveSettings::default();
    let mut solver = Solver::default();
    let check = |tree: &mut Skeleton, goals: &[Goal], expected: IkError, solver: &mut Solver| {
        let before = tree.clone();
        assert_eq!(solver.solve(tree, goals, &settings), Err(expected));
        // Debug output, since a NaN put in on purpose never equals itself.
        assert_eq!(format!("{tree:?}"), format!("{before:?}"));
    };
    let mut tree = rest.clone();
    let mut nan = good;
    nan[1].position.y = f32::NAN;
    check(&mut tree, &nan, IkError::NonFiniteTarget, &mut solver);
    check(
        &mut tree,
        &good[..1],
        IkError::InvalidParameter {
            name: "goals",
            requirement: "one per effector",
        },
        &mut solver,
    );
    // Poles work on trees (see `a_pole_on_one_arm_of_the_tree_turns_its_elbow`), but the pole
    // joint must be on its effector's path below a joint that moves that effector only:
    // not the shared spine (0), not the right shoulder that hangs from it (1), not the
    // left elbow (5) for the right hand.
    for joint in [0, 1, 5] {
        let mut pole = good;
        pole[0] = pole[0].with_pole(Vec3::ZERO, joint);
        let before = tree.clone();
        assert!(
            matches!(
                solver.solve(&mut tree, &pole, &settings),
                Err(IkError::InvalidParameter {
                    name: "pole joint",
                    ..
                })
            ),
            "pole on joint {joint}"
        );
        assert_eq!(tree, before);
    }
    let mut negative = good;
    negative[0].position_weight = -1.0;
    assert!(matches!(
        solver.solve(&mut tree, &negative, &settings),
        Err(IkError::InvalidParameter {
            name: "position_weight",
            ..
        })
    ));

    let mut cycle = rest.clone();
    cycle.joints[1].parent = Some(4);
    assert!(matches!(
        solver.solve(&mut cycle, &good, &settings),
        Err(IkError::InvalidParameter { name: "parent", .. })
    ));
    let mut stray = rest.clone();
    stray.effectors[1].joint = 40;
    assert!(matches!(
        solver.solve(&mut stray, &good, &settings),
        Err(IkError::InvalidParameter {
            name: "effector joint",
            ..
        })
    ));
    // An aim goal whose eye is on its effector: no line of sight.
    let mut blind = good;
    blind[0].kind = GoalKind::Aim {
        from: rest.effectors[0].offset,
    };
    check(
        &mut tree,
        &blind,
        IkError::InvalidParameter {
            name: "aim_from",
            requirement: "away from the effector (the line of sight runs from the eye through it)",
        },
        &mut solver,
    );
    // Broken copies of the tree, each with the error that names what is broken.
    let broken = |edit: fn(&mut Skeleton)| {
        let mut tree = rest.clone();
        edit(&mut tree);
        tree
    };
    let cases = [
        // A zero or NaN hinge axis is named as such.
        (
            broken(|tree| tree.joints[2].model = JointModel::Hinge { axis: Vec3::ZERO }),
            IkError::DegenerateAxis { joint: 2 },
        ),
        (
            broken(|tree| {
                tree.joints[2].model = JointModel::Hinge {
                    axis: Vec3::new(f32::NAN, 1.0, 0.0),
                }
            }),
            IkError::DegenerateAxis { joint: 2 },
        ),
        // A base whose scale collapses to zero leaves nothing to move.
        (
            broken(|tree| tree.joints[0].frame *= Affine3A::from_scale(Vec3::ZERO)),
            IkError::DegenerateScale { joint: 0 },
        ),
        (
            broken(|tree| tree.effectors[0].offset = Vec3::ZERO),
            IkError::ZeroLengthBone { joint: 3 },
        ),
        (
            broken(|tree| tree.joints[2].rotation = Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0)),
            IkError::NonFiniteJoint { joint: 2 },
        ),
        (
            broken(|tree| tree.joints[0].frame = Affine3A::from_translation(Vec3::INFINITY)),
            IkError::NonFiniteBase,
        ),
        (
            broken(|tree| tree.joints[4].frame = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0))),
            IkError::DegenerateScale { joint: 4 },
        ),
    ];
    for (mut tree, expected) in cases {
        check(&mut tree, &good, expected, &mut solver);
    }
    assert_eq!(
        solver.solve(&mut Skeleton::default(), &[], &settings),
        Err(IkError::EmptyChain)
    );
    let mut no_effector = rest.clone();
    no_effector.effectors.clear();
    assert!(solver.solve(&mut no_effector, &[], &settings).is_err());

    // After all that, the same solver still solves.
    let mut tree = rest.clone();
    let report = solver
        .solve(
            &mut tree,
            &good,
            &SolveSettings {
                max_iterations: 50,
                ..settings
            },
        )
        .unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged);
}

#[test]
fn a_tree_with_one_joint_and_two_effectors() {
    // One ball joint turning two points: both reached when the targets are a rotation of
    // them.
    let mut tree = Skeleton::default();
    let joint = tree.add_root(Affine3A::IDENTITY, Joint::new(Vec3::ZERO, JointModel::Ball));
    tree.add_effector(joint, Vec3::X);
    tree.add_effector(joint, Vec3::Y);
    let turn = Quat::from_euler(glam::EulerRot::XYZ, 0.4, -0.7, 1.1);
    let goals = [
        Goal::position(turn * Vec3::X),
        Goal::position(turn * Vec3::Y),
    ];
    let report = Solver::default()
        .solve(&mut tree, &goals, &settings(Method::SDLS, 50))
        .unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged);
    assert!(tree.joints[0].rotation.angle_between(turn) < 2e-3);
}

#[test]
fn arms_that_share_no_joint_are_solved_independently() {
    // Without the spine the arms are two roots. The left hand's target is out of reach:
    // its arm stalls, and the right hand still converges in the same solve, exactly as
    // it does alone.
    let rest = kyle_arms_tree(JointModel::Ball, false);
    let right = Vec3::new(-0.45, 1.15, 0.35);
    let goals = [
        Goal::position(right),
        Goal::position(Vec3::new(2.0, 1.3, 0.0)),
    ];
    let settings = settings(Method::LEVENBERG_MARQUARDT, 100);
    let mut tree = rest.clone();
    let mut solver = Solver::default();
    let report = solver.solve(&mut tree, &goals, &settings).unwrap();
    assert_eq!(report.outcome, SolveOutcome::Stalled);
    let errors: Vec<(f32, f32)> = solver.effector_errors().collect();
    assert!(errors[0].0 < 1e-3 && errors[1].0 > 1.0, "{errors:?}");

    let mut alone = rest.clone();
    let mut ignored = Goal::position(Vec3::ZERO);
    ignored.position_weight = 0.0;
    solver
        .solve(&mut alone, &[Goal::position(right), ignored], &settings)
        .unwrap();
    for index in 0..3 {
        assert_eq!(tree.joints[index], alone.joints[index]);
    }
    // The report counts the iterations of both arms.
    let right_alone = solver
        .solve(
            &mut rest.clone(),
            &[Goal::position(right), ignored],
            &settings,
        )
        .unwrap();
    let left_alone = solver
        .solve(&mut rest.clone(), &[ignored, goals[1]], &settings)
        .unwrap();
    assert!(right_alone.iterations > 1 && left_alone.iterations > 1);
    assert_eq!(
        report.iterations,
        right_alone.iterations + left_alone.iterations
    );
}

#[test]
fn a_pole_on_one_arm_of_the_tree_turns_its_elbow() {
    // Both hands on the shared spine, a pole for the right elbow (joint 2; its limb is
    // the right arm from the shoulder, joint 1, the highest joint that moves the right
    // hand only). Each pole is put on the side of the shoulder-hand line opposite to
    // where the elbow ends without one, so a pole that did nothing would fail.
    let rest = kyle_arms_tree(JointModel::Ball, true);
    let (shoulder, elbow) = (1, 2);
    let settings = settings(Method::LEVENBERG_MARQUARDT, 100);
    let mut solver = Solver::default();
    // The elbow's and the pole's offsets from the shoulder-hand line.
    let offsets = |tree: &Skeleton, pole: Vec3| {
        let points = tree.joint_positions();
        let axis = (tree.effector_position(0) - points[shoulder]).normalize();
        let reject = |v: Vec3| v - axis * axis.dot(v);
        (
            reject(points[elbow] - points[shoulder]),
            reject(pole - points[shoulder]),
        )
    };
    let count = 20;
    let mut smallest_cosine = f32::INFINITY;
    for targets in reachable_pairs(&rest, count, 29) {
        let goals = targets.map(Goal::position);
        // Without a pole.
        let mut free = rest.clone();
        solver.solve(&mut free, &goals, &settings).unwrap();
        let (bend, _) = offsets(&free, Vec3::ZERO);
        let points = free.joint_positions();
        let middle = (points[shoulder] + free.effector_position(0)) * 0.5;
        let away = (-bend)
            .try_normalize()
            .unwrap_or_else(|| bend.any_orthonormal_vector());
        let pole = middle + away * 0.3;

        let mut goals = goals;
        goals[0] = goals[0].with_pole(pole, elbow);
        let mut tree = rest.clone();
        // One solve per frame: the swivel turns at most 0.15 rad a frame, and half a turn
        // takes 21 frames.
        let mut report = solver.solve(&mut tree, &goals, &settings).unwrap();
        for _frame in 0..40 {
            report = solver.solve(&mut tree, &goals, &settings).unwrap();
        }
        assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
        for (k, target) in targets.iter().enumerate() {
            let distance = tree.effector_position(k).distance(*target);
            assert!(distance < 1e-3, "hand {k} is {distance} m from {target}");
        }
        let (bend, towards) = offsets(&tree, pole);
        assert!(
            bend.dot(towards) > 0.0,
            "elbow {bend} vs pole {towards} for {targets:?}"
        );
        smallest_cosine = smallest_cosine.min(bend.normalize().dot(towards.normalize()));
    }
    println!(
        "pole on a tree: elbow on the pole's side in {count}/{count}, smallest cosine {smallest_cosine}"
    );
}
