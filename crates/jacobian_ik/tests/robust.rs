//! Poses and settings a game produces that used to stall or report what did not happen:
//! straight limbs with targets on their line, targets kilometres (or 1e20 m) away,
//! fingers and millimetre chains with the coursework's damping, quaternions off unit
//! length, long chains, and extreme but valid settings.

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::rigs::{SplitMix64, kyle_right_arm, reachable_targets};
use jacobian_ik::{
    Chain, Goal, IkError, Joint, JointLimits, JointModel, Method, Skeleton, SolveOutcome,
    SolveReport, SolveSettings, Solver,
};

mod common;

/// Every method but the coursework's fixed transpose.
const METHODS: &[(&str, Method)] = common::METHODS.split_first().unwrap().1;

/// A straight chain of `joints` joints along `direction`, `link` metres apart, with the
/// effector one link beyond the last.
fn straight(joints: usize, link: f32, direction: Vec3, model: JointModel) -> Skeleton {
    let mut chain = Chain::new(Affine3A::IDENTITY, direction * link);
    for i in 0..joints {
        let offset = if i == 0 { Vec3::ZERO } else { direction * link };
        chain = chain.with_joint(Joint::new(offset, model));
    }
    chain.build()
}

/// Solves `arm` towards `target` for up to five frames of 100 iterations, until a frame
/// ends `until`; every frame's report.
fn frames(
    arm: &mut Skeleton,
    target: Vec3,
    method: Method,
    until: SolveOutcome,
) -> Vec<SolveReport> {
    let mut solver = Solver::default();
    let mut reports = Vec::new();
    for _ in 0..5 {
        let report = solver
            .solve(arm, &[Goal::position(target)], &settings(method, 100))
            .unwrap();
        reports.push(report);
        if report.outcome == until {
            break;
        }
    }
    reports
}

fn settings(method: Method, max_iterations: u32) -> SolveSettings {
    SolveSettings {
        method,
        max_iterations,
        ..SolveSettings::default()
    }
}

#[test]
fn a_straight_limb_bends_for_targets_on_its_line() {
    // Three 0.3 m bones along X; targets on the line inside the reach, on the elbow and
    // on the wrist included. Every joint model that can bend the limb, every method.
    let models = [
        JointModel::Ball,
        JointModel::Adaptive,
        JointModel::Hinge { axis: Vec3::Z },
    ];
    for model in models {
        let rest = straight(3, 0.3, Vec3::X, model);
        for along in [0.05, 0.3, 0.45, 0.6, 0.85] {
            for &(name, method) in METHODS {
                // Frames of 100 iterations: the transpose crawls near full stretch, but
                // it is moving, not stuck.
                let target = Vec3::X * along;
                let mut arm = rest.clone();
                let reports = frames(&mut arm, target, method, SolveOutcome::Converged);
                assert!(
                    reports.iter().all(|r| r.outcome != SolveOutcome::Stalled),
                    "{model:?}, {name}, {along} m: {reports:?}"
                );
                let last = reports.last().unwrap();
                assert_eq!(
                    last.outcome,
                    SolveOutcome::Converged,
                    "{model:?}, {name}, target at {along} m: {last:?}"
                );
                assert!(arm.effector_position(0).distance(target) <= 1e-3);
            }
        }
    }
}

#[test]
fn targets_just_off_a_straight_limbs_line_are_reached() {
    // 1 to 3 cm off the line of a straight arm (the pseudo-inverse's cut-off stalled
    // 0.40 m short there).
    let rest = straight(3, 0.3, Vec3::X, JointModel::Ball);
    for off in [0.01, 0.02, 0.03] {
        for &(name, method) in METHODS {
            let target = Vec3::new(0.5, off, 0.0);
            let mut arm = rest.clone();
            let report = Solver::default()
                .solve(&mut arm, &[Goal::position(target)], &settings(method, 100))
                .unwrap();
            assert_eq!(
                report.outcome,
                SolveOutcome::Converged,
                "{name}, {off} m off"
            );
        }
    }
}

#[test]
fn a_nearly_straight_limb_and_a_straight_leg_bend_too() {
    // An elbow bent by 1e-4 rad (which stalled as the straight one did), and a straight
    // leg hanging down whose foot target is raised on its line.
    let mut elbow = straight(3, 0.3, Vec3::X, JointModel::Ball);
    elbow.joints[1].rotation = Quat::from_rotation_z(1e-4);
    let leg = straight(2, 0.45, Vec3::NEG_Y, JointModel::Ball);
    for (label, rest, target) in [
        ("nearly straight arm", elbow, Vec3::X * 0.5),
        ("straight leg", leg, Vec3::NEG_Y * 0.7),
    ] {
        for &(name, method) in METHODS {
            let mut limb = rest.clone();
            let report = Solver::default()
                .solve(&mut limb, &[Goal::position(target)], &settings(method, 100))
                .unwrap();
            assert_eq!(report.outcome, SolveOutcome::Converged, "{label}, {name}");
        }
    }
}

#[test]
fn a_straight_limb_bends_towards_its_pole() {
    let rest = straight(2, 0.3, Vec3::X, JointModel::Ball);
    for pole in [Vec3::new(0.3, 1.0, 0.0), Vec3::new(0.3, 0.0, -1.0)] {
        let goal = Goal::position(Vec3::X * 0.4).with_pole(pole, 1);
        let mut arm = rest.clone();
        let report = Solver::default()
            .solve(&mut arm, &[goal], &SolveSettings::default())
            .unwrap();
        assert_eq!(report.outcome, SolveOutcome::Converged);
        let elbow = arm.joint_positions()[1];
        let side = (elbow - Vec3::X * elbow.x).normalize();
        let towards = (pole - Vec3::X * pole.x).normalize();
        assert!(side.dot(towards) > 0.99, "elbow {elbow} for pole {pole}");
    }
}

#[test]
fn a_hinge_limited_to_bend_one_way_bends_that_way() {
    // A knee that bends backwards only: straight, its target raised on the line.
    let mut leg = straight(2, 0.45, Vec3::NEG_Y, JointModel::Hinge { axis: Vec3::X });
    leg.joints[1].limits = Some(JointLimits::hinge(0.0, 2.5));
    let target = Vec3::NEG_Y * 0.6;
    let report = Solver::default()
        .solve(
            &mut leg,
            &[Goal::position(target)],
            &settings(Method::default(), 100),
        )
        .unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
    let knee = leg.joints[1].rotation;
    let limits = leg.joints[1].limits.unwrap();
    assert!(limits.contains(leg.joints[1].model, knee), "{knee}");
}

#[test]
fn far_targets_are_pointed_at_whatever_their_distance() {
    for model in [JointModel::Ball, JointModel::Adaptive] {
        far_targets_are_pointed_at(kyle_right_arm(model));
    }
}

/// Every method points `rest` at targets 10 m to 1e20 m away and holds the closest pose
/// (the error is the distance less the reach).
fn far_targets_are_pointed_at(rest: Skeleton) {
    let root = rest.joint_positions()[0];
    let reach = reach(&rest);
    let direction = Vec3::new(-1.0, 0.3, 0.5).normalize();
    let mut worst = 0.0f32;
    for distance in [10.0, 1e3, 1e4, 3e4, 1e6, 1e20] {
        for &(name, method) in METHODS {
            // A few frames: the transpose is still closing in after the first.
            let target = root + direction * distance;
            let mut arm = rest.clone();
            let report = *frames(&mut arm, target, method, SolveOutcome::Stalled)
                .last()
                .unwrap();
            let pointing = (arm.effector_position(0) - root).angle_between(direction);
            worst = worst.max(pointing.to_degrees());
            assert!(
                pointing.to_degrees() < 0.05,
                "{name}, {distance} m: {:.3} degrees off",
                pointing.to_degrees()
            );
            // Out of reach, holding the closest pose; the error is the real distance.
            assert_eq!(
                report.outcome,
                SolveOutcome::Stalled,
                "{name}, {distance} m"
            );
            assert!(report.error.is_finite());
            let closest = distance - reach;
            assert!(
                (report.error - closest).abs() <= 1e-3 * closest.max(1.0),
                "{name}, {distance} m: error {} for {closest}",
                report.error
            );
        }
    }
    println!("far targets: at most {worst:.3} degrees off");
}

/// The length of the arm's path from its first joint to the effector, straightened.
fn reach(skeleton: &Skeleton) -> f32 {
    let points = skeleton.joint_positions();
    let bones: f32 = points.windows(2).map(|p| p[0].distance(p[1])).sum();
    bones
        + points
            .last()
            .unwrap()
            .distance(skeleton.effector_position(0))
}

#[test]
fn fingers_and_millimetre_chains_converge_with_the_coursework_damping() {
    // The damping follows the limb's size below the coursework arm's: lambda 0.1 m
    // held a 3 cm finger still, as bias 0.01 m did a 3 mm chain (3 and 3 of 200).
    for (link, method) in [
        (0.01, Method::COURSEWORK_DLS),
        (0.01, Method::LEVENBERG_MARQUARDT),
        (0.001, Method::LEVENBERG_MARQUARDT),
        (0.001, Method::COURSEWORK_DLS),
    ] {
        let mut finger = straight(3, link, Vec3::X, JointModel::Ball);
        for joint in finger.joints.iter_mut().skip(1) {
            joint.rotation = Quat::from_rotation_z(0.4);
        }
        let targets = reachable_targets(&finger, 200, 5);
        let settings = SolveSettings {
            method,
            tolerance: link * 0.01,
            max_iterations: 100,
            ..SolveSettings::default()
        };
        let reached = targets
            .iter()
            .filter(|target| {
                let mut chain = finger.clone();
                let report = Solver::default()
                    .solve(&mut chain, &[Goal::position(**target)], &settings)
                    .unwrap();
                report.outcome == SolveOutcome::Converged
            })
            .count();
        println!("{link} m links, {method:?}: {reached} / 200");
        assert!(
            reached >= 199,
            "{link} m links, {method:?}: {reached} / 200"
        );
    }
}

#[test]
fn a_quaternion_off_unit_length_is_taken_as_its_rotation() {
    let mut unit = straight(3, 0.3, Vec3::X, JointModel::Ball);
    for joint in &mut unit.joints {
        joint.rotation = Quat::from_rotation_z(0.3);
    }
    let mut scaled = unit.clone();
    for joint in &mut scaled.joints {
        joint.rotation *= 1.01;
    }
    let goal = [Goal::position(Vec3::new(0.4, 0.4, 0.1))];
    let settings = SolveSettings::default();
    let unit_report = Solver::default()
        .solve(&mut unit, &goal, &settings)
        .unwrap();
    let report = Solver::default()
        .solve(&mut scaled, &goal, &settings)
        .unwrap();
    assert_eq!(report.outcome, SolveOutcome::Converged);
    assert_eq!(report.iterations, unit_report.iterations);
    assert!(scaled.effector_position(0).distance(goal[0].position) <= 1e-3);
    for (a, b) in scaled.joints.iter().zip(&unit.joints) {
        assert!(a.rotation.abs_diff_eq(b.rotation, 1e-6), "{a:?} vs {b:?}");
    }
}

#[test]
fn extreme_settings_are_rejected_with_a_reason_or_solve() {
    let mut rest = straight(3, 0.3, Vec3::X, JointModel::Ball);
    rest.joints[1].rotation = Quat::from_rotation_z(0.5);
    let goal = Goal::position(Vec3::new(0.4, 0.4, 0.1));
    let solve = |settings: SolveSettings, goal: Goal| {
        let mut arm = rest.clone();
        let report = Solver::default().solve(&mut arm, &[goal], &settings);
        (report, arm)
    };
    // Tolerances finer than f32 resolves count as what it resolves: converged.
    let (report, arm) = solve(
        SolveSettings {
            tolerance: 1e-30,
            ..SolveSettings::default()
        },
        goal,
    );
    assert_eq!(report.unwrap().outcome, SolveOutcome::Converged);
    assert!(arm.effector_position(0).distance(goal.position) < 1e-5);
    let mut posed = rest.clone();
    posed.joints[0].rotation = Quat::from_rotation_y(0.3);
    let oriented =
        Goal::position(posed.effector_position(0)).with_rotation(posed.effector_rotation(0), 0.2);
    let (report, _) = solve(
        SolveSettings {
            tolerance: 1e-30,
            angular_tolerance: 1e-30,
            max_iterations: 100,
            ..SolveSettings::default()
        },
        oriented,
    );
    assert_eq!(report.unwrap().outcome, SolveOutcome::Converged);
    // A huge transpose factor: the step is capped and halved until it helps.
    let (report, arm) = solve(
        SolveSettings {
            method: Method::JacobianTranspose { alpha: 1e30 },
            max_iterations: 100,
            ..SolveSettings::default()
        },
        goal,
    );
    let report = report.unwrap();
    assert_ne!(report.outcome, SolveOutcome::Stalled, "{report:?}");
    assert!(arm.effector_position(0).distance(goal.position) < 0.05);
    // Steps too small to move a joint are refused up front.
    for (settings, name) in [
        (
            SolveSettings {
                max_joint_step: 1e-30,
                ..SolveSettings::default()
            },
            "max_joint_step",
        ),
        (
            SolveSettings {
                method: Method::DampedLeastSquares { lambda: 1e30 },
                ..SolveSettings::default()
            },
            "lambda",
        ),
        (
            SolveSettings {
                method: Method::LevenbergMarquardt { bias: 1e30 },
                ..SolveSettings::default()
            },
            "bias",
        ),
    ] {
        let (report, arm) = solve(settings, goal);
        assert!(
            matches!(report, Err(IkError::InvalidParameter { name: n, .. }) if n == name),
            "{name}: {report:?}"
        );
        assert_eq!(arm, rest);
    }
}

#[test]
fn long_chains_reach_their_targets() {
    // 500 one-centimetre bones, straight up; targets reachable: one 4.9 m straight up
    // (on the line), the others the tips of random gentle curls. 20 iterations a frame
    // for 150 frames.
    let rest = straight(500, 0.01, Vec3::Y, JointModel::Ball);
    let mut random = SplitMix64::new(3);
    let mut reached = 0;
    for k in 0..8 {
        let target = if k == 0 {
            Vec3::Y * 4.9
        } else {
            let mut curled = rest.clone();
            for joint in &mut curled.joints {
                let axis = Vec3::new(random.range(-1.0, 1.0), 0.0, random.range(-1.0, 1.0));
                joint.rotation = Quat::from_axis_angle(axis.normalize_or(Vec3::X), 0.01);
            }
            curled.effector_position(0)
        };
        let mut chain = rest.clone();
        let mut solver = Solver::default();
        for _ in 0..150 {
            let report = solver
                .solve(
                    &mut chain,
                    &[Goal::position(target)],
                    &settings(Method::default(), 20),
                )
                .unwrap();
            if report.outcome == SolveOutcome::Converged {
                reached += 1;
                break;
            }
        }
    }
    assert_eq!(reached, 8, "{reached} of 8");
}

#[test]
fn a_fixed_transpose_factor_keeps_closing_in_on_a_long_chain() {
    // The coursework's transpose factor on 200 joints: a step that is too large is
    // halved until it helps, so the chain keeps closing in instead of stopping short.
    let mut chain = straight(200, 0.01, Vec3::Y, JointModel::Ball);
    for joint in chain.joints.iter_mut().skip(1) {
        joint.rotation = Quat::from_rotation_z(0.01);
    }
    let target = Vec3::new(0.8, 1.2, 0.3);
    let mut solver = Solver::default();
    let mut last = f32::INFINITY;
    for frame in 0..300 {
        let report = solver
            .solve(
                &mut chain,
                &[Goal::position(target)],
                &settings(Method::COURSEWORK_TRANSPOSE, 20),
            )
            .unwrap();
        if report.outcome == SolveOutcome::Converged {
            return;
        }
        assert_ne!(
            report.outcome,
            SolveOutcome::Stalled,
            "frame {frame}: {report:?}"
        );
        assert!(report.error < last, "frame {frame}: {report:?}");
        last = report.error;
    }
    panic!("still {last} m off after 300 frames");
}

#[test]
fn a_limb_far_from_the_origin_solves_as_precisely_as_at_it() {
    // The arm and its targets moved 1 km to 100 km away: the solver works relative to
    // the arm's base, so every method reaches as many targets to 1 mm as at the origin
    // (adaptive transpose reached 101 instead of 197 of 200 at 10 km in world
    // coordinates).
    let rest = kyle_right_arm(JointModel::Adaptive);
    let targets = reachable_targets(&rest, 200, 41);
    let reached = |offset: Vec3, method: Method| {
        let mut moved = rest.clone();
        moved.joints[0].frame.translation += glam::Vec3A::from(offset);
        let mut solver = Solver::default();
        targets
            .iter()
            .filter(|target| {
                let mut arm = moved.clone();
                let goal = Goal::position(**target + offset);
                let report = solver
                    .solve(&mut arm, &[goal], &settings(method, 200))
                    .unwrap();
                report.outcome == SolveOutcome::Converged
            })
            .count()
    };
    for &(name, method) in METHODS {
        let home = reached(Vec3::ZERO, method);
        for distance in [1e3, 1e4, 1e5] {
            let away = reached(Vec3::new(distance, 0.3 * distance, -0.5 * distance), method);
            println!("{name}: {home} / 200 at the origin, {away} / 200 at {distance} m");
            assert!(away + 1 >= home, "{name} at {distance} m: {away} of {home}");
        }
    }
}
