//! The analytic two-bone limb (`Method::TwoBone`): exact in one step for reachable
//! targets, the bend plane from a pole or the pose, the pole's fade, determinism, soft
//! reach, stretch, limits, trees, scaled and mirrored frames, and what it rejects.

use std::fmt::Display;

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::rigs::{SplitMix64, kyle_right_arm, reachable_targets};
use jacobian_ik::{
    Chain, Goal, IkError, Joint, JointLimits, JointModel, Method, Skeleton, SolveOutcome,
    SolveReport, SolveSettings, Solver,
};
use proptest::prelude::*;

const THIGH: f32 = 0.45;
const SHIN: f32 = 0.42;

fn settings(method: Method) -> SolveSettings {
    SolveSettings {
        method,
        tolerance: 1e-5,
        ..SolveSettings::default()
    }
}

/// A leg hanging from `base`: a hip of `hip` at its origin, a knee of `knee` `THIGH`
/// below bent forward by 0.4 rad (about X), and the effector (the ankle) `SHIN` below
/// the knee.
fn leg(base: Affine3A, hip: JointModel, knee: JointModel) -> Skeleton {
    Chain::new(base, Vec3::NEG_Y * SHIN)
        .with_joint(Joint::new(Vec3::ZERO, hip))
        .with_joint(Joint::new(Vec3::NEG_Y * THIGH, knee).with_rotation(Quat::from_rotation_x(0.4)))
        .build()
}

fn ball_leg() -> Skeleton {
    leg(
        Affine3A::from_translation(Vec3::new(0.1, 1.0, 0.0)),
        JointModel::Ball,
        JointModel::Ball,
    )
}

fn solve(limb: &mut Skeleton, goals: &[Goal], method: Method) -> SolveReport {
    Solver::default()
        .solve(limb, goals, &settings(method))
        .unwrap()
}

/// A solved limb and its report.
type Solved = (Skeleton, SolveReport);

/// A copy of `rest` solved by `method` towards `goal`, asserting that the solve ended
/// `outcome` (a failure names `case`).
fn solved(
    rest: &Skeleton,
    goal: Goal,
    method: Method,
    outcome: SolveOutcome,
    case: impl Display,
) -> Solved {
    let mut limb = rest.clone();
    let report = solve(&mut limb, &[goal], method);
    assert_eq!(report.outcome, outcome, "{case}: {report:?}");
    (limb, report)
}

/// [`solved`], which must converge.
fn converged(rest: &Skeleton, goal: Goal, method: Method, case: impl Display) -> Solved {
    solved(rest, goal, method, SolveOutcome::Converged, case)
}

/// [`solved`], which must stall.
fn stalled(rest: &Skeleton, goal: Goal, method: Method, case: impl Display) -> Solved {
    solved(rest, goal, method, SolveOutcome::Stalled, case)
}

/// `v` without its component along `axis` (unit).
fn reject(v: Vec3, axis: Vec3) -> Vec3 {
    v - axis * axis.dot(v)
}

/// The elbow's direction from the line through the root and the target.
fn elbow_side(limb: &Skeleton, upper: usize, lower: usize, target: Vec3) -> Vec3 {
    let points = limb.joint_positions();
    let axis = (target - points[upper]).normalize();
    reject(points[lower] - points[upper], axis).normalize()
}

#[test]
fn reachable_targets_are_met_in_one_step_with_no_iteration() {
    let base = Affine3A::from_translation(Vec3::new(0.1, 1.0, 0.0));
    for (hip, knee) in [
        (JointModel::Ball, JointModel::Ball),
        (JointModel::Adaptive, JointModel::Adaptive),
        (JointModel::Ball, JointModel::Hinge { axis: Vec3::X }),
        // A planar limb: the hip only turns the leg in its plane.
        (
            JointModel::Hinge { axis: Vec3::X },
            JointModel::Hinge { axis: Vec3::X },
        ),
    ] {
        let rest = leg(base, hip, knee);
        let mut solver = Solver::default();
        for target in reachable_targets(&rest, 300, 11) {
            let mut limb = rest.clone();
            let report = solver
                .solve(
                    &mut limb,
                    &[Goal::position(target)],
                    &settings(Method::TWO_BONE),
                )
                .unwrap();
            let error = limb.effector_position(0).distance(target);
            assert!(error < 1e-5, "{hip:?}/{knee:?}: {error} m from {target}");
            assert_eq!(report.outcome, SolveOutcome::Converged);
            assert_eq!(report.iterations, 0);
            assert!((report.error - error).abs() < 1e-6);
        }
    }
}

#[test]
fn the_kyle_arm_bends_at_the_elbow_and_holds_its_wrist() {
    let rest = kyle_right_arm(JointModel::Ball);
    let mut bent = rest.clone();
    bent.joints[2].rotation = Quat::from_rotation_z(0.3);
    for target in reachable_targets(&rest, 100, 5) {
        let mut arm = bent.clone();
        let report = solve(&mut arm, &[Goal::position(target)], Method::TWO_BONE);
        // A target of the straight wrist's arm may be out of the bent wrist's reach.
        let shoulder = arm.joint_positions()[0];
        let points = bent.joint_positions();
        let (a, b) = (
            points[1].distance(points[0]),
            bent.effector_position(0).distance(points[1]),
        );
        let d = target.distance(shoulder);
        if d < (a + b) * 0.999 && d > (a - b).abs() * 1.001 {
            assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
            assert_eq!(report.iterations, 0);
        }
        assert_eq!(arm.joints[2].rotation, bent.joints[2].rotation);
    }
}

#[test]
fn the_elbow_goes_to_the_poles_side_in_the_plane_through_the_pole() {
    let rest = ball_leg();
    let hip = rest.joint_positions()[0];
    let mut random = SplitMix64::new(3);
    for target in reachable_targets(&rest, 200, 8) {
        let pole = hip
            + Vec3::new(
                random.range(-1.0, 1.0),
                random.range(-1.0, 1.0),
                random.range(-1.0, 1.0),
            );
        let axis = (target - hip).normalize();
        // Well off the line (the fade is over at 0.25 rad).
        if reject(pole - hip, axis).length() < 0.3 * (pole - hip).length() {
            continue;
        }
        let goal = Goal::position(target).with_pole(pole, 1);
        let (limb, _) = converged(&rest, goal, Method::TWO_BONE, target);
        let side = elbow_side(&limb, 0, 1, target);
        let towards = reject(pole - hip, axis).normalize();
        assert!(side.dot(towards) > 1.0 - 1e-4, "{side} vs {towards}");
    }
}

#[test]
fn without_a_pole_the_pose_keeps_its_bend_plane() {
    let rest = ball_leg();
    let points = rest.joint_positions();
    let hip = points[0];
    // The pose's bend plane, oriented so that the knee is on the side `normal x line`.
    let normal = (hip - points[1])
        .cross(rest.effector_position(0) - points[1])
        .normalize();
    // Targets in the plane of the bent leg (x = 0.1): the knee stays in it, in front.
    for target in [
        hip + Vec3::new(0.0, -0.6, 0.2),
        hip + Vec3::new(0.0, -0.3, -0.5),
        hip + Vec3::new(0.0, -0.85, 0.0),
    ] {
        let mut limb = rest.clone();
        solve(&mut limb, &[Goal::position(target)], Method::TWO_BONE);
        let knee = limb.joint_positions()[1];
        assert!((knee.x - hip.x).abs() < 1e-5, "{knee}");
        // On the same side of the hip-ankle line as in the pose.
        let side = elbow_side(&limb, 0, 1, target);
        let expected = normal.cross((target - hip).normalize());
        assert!(side.dot(expected) > 1.0 - 1e-6, "{side} vs {expected}");
    }
}

#[test]
fn a_straight_limb_bends_about_its_hinge_or_deterministically() {
    let base = Affine3A::from_translation(Vec3::new(0.0, 1.0, 0.0));
    // A straight leg whose knee hinges about Z: it bends in the XY plane.
    let mut straight = leg(base, JointModel::Ball, JointModel::Hinge { axis: Vec3::Z });
    straight.joints[1].rotation = Quat::IDENTITY;
    let hip = straight.joint_positions()[0];
    for target in [
        hip + Vec3::new(0.0, -0.7, 0.0),
        hip + Vec3::new(0.2, -0.5, 0.0),
    ] {
        let goal = Goal::position(target);
        let (limb, _) = converged(&straight, goal, Method::TWO_BONE, target);
        let knee = limb.joint_positions()[1];
        assert!(knee.z.abs() < 1e-5, "{knee}");
        assert!(reject(knee - hip, (target - hip).normalize()).length() > 0.1);
    }
    // A straight ball knee bends some way across its line, the same way every time.
    let mut straight = ball_leg();
    straight.joints[1].rotation = Quat::IDENTITY;
    let target = straight.joint_positions()[0] + Vec3::new(0.0, -0.7, 0.0);
    let mut first = straight.clone();
    let mut second = straight.clone();
    solve(&mut first, &[Goal::position(target)], Method::TWO_BONE);
    solve(&mut second, &[Goal::position(target)], Method::TWO_BONE);
    assert!(first.effector_position(0).distance(target) < 1e-5);
    assert_eq!(first.joints, second.joints);
}

#[test]
fn a_barely_bent_limb_is_exact_in_one_step() {
    // Knees bent by a few times the straight threshold (a sine of 1e-5), whose bend
    // plane is known only roughly from the bones' cross product, turned every way.
    let mut random = SplitMix64::new(17);
    for angle in [1.2e-5, 3e-5, 1e-4, 3e-4, 1e-3] {
        for _ in 0..20 {
            let mut rest = ball_leg();
            rest.joints[0].rotation = random.rotation();
            rest.joints[1].rotation = Quat::from_axis_angle(random.rotation() * Vec3::X, angle);
            for target in reachable_targets(&rest, 20, 6) {
                let mut limb = rest.clone();
                let report = solve(&mut limb, &[Goal::position(target)], Method::TWO_BONE);
                let error = limb.effector_position(0).distance(target);
                assert!(error < 2e-6, "bent by {angle}: {error} m");
                assert_eq!(report.iterations, 0, "bent by {angle}");
            }
        }
    }
}

#[test]
fn the_same_input_gives_bit_identical_rotations() {
    let rest = ball_leg();
    let hip = rest.joint_positions()[0];
    let goal = Goal::position(hip + Vec3::new(0.2, -0.6, 0.3)).with_pole(hip + Vec3::Z, 1);
    let mut once = rest.clone();
    solve(&mut once, &[goal], Method::TWO_BONE);
    // The same solver after other solves, on a copy of the same input pose.
    let mut solver = Solver::default();
    for target in reachable_targets(&rest, 20, 2) {
        let mut other = rest.clone();
        solver
            .solve(
                &mut other,
                &[Goal::position(target)],
                &settings(Method::TWO_BONE),
            )
            .unwrap();
    }
    let mut again = rest.clone();
    solver
        .solve(&mut again, &[goal], &settings(Method::TWO_BONE))
        .unwrap();
    for (a, b) in once.joints.iter().zip(&again.joints) {
        assert_eq!(a.rotation.to_array(), b.rotation.to_array());
    }
}

/// The elbow positions of `rest` solved towards targets swept across the line from its
/// root through `pole` (from `-range` to `range` metres across it, 1 mm apart, 0.6 m
/// along it), each from `rest`.
fn swept_elbows(rest: &Skeleton, pole: Vec3, across: Vec3, range: f32) -> Vec<(Vec3, Vec3)> {
    let hip = rest.joint_positions()[0];
    let along = (pole - hip).normalize();
    let steps = (range * 1000.0) as i32;
    (-steps..=steps)
        .map(|step| {
            let target = hip + along * 0.6 + across * (step as f32 * 1e-3);
            let goal = Goal::position(target).with_pole(pole, 1);
            let (limb, _) = converged(rest, goal, Method::TWO_BONE, target);
            (target, limb.joint_positions()[1])
        })
        .collect()
}

#[test]
fn the_elbow_never_flips_as_the_target_crosses_the_poles_line() {
    let base = Affine3A::from_translation(Vec3::new(0.1, 1.0, 0.0));
    let planar = leg(base, JointModel::Ball, JointModel::Ball);
    // The same leg with its bend plane turned out of the pole's plane.
    let mut tilted = planar.clone();
    tilted.joints[0].rotation = Quat::from_rotation_y(0.6);
    let hinged = leg(base, JointModel::Ball, JointModel::Hinge { axis: Vec3::X });
    for (name, rest) in [("planar", planar), ("tilted", tilted), ("hinge", hinged)] {
        let hip = rest.joint_positions()[0];
        // A pole in front of and below the hip, in the leg's plane; the target crosses
        // the hip-pole line sideways in that plane.
        let pole = hip + Vec3::new(0.0, -0.8, 0.5);
        let across = Vec3::X.cross(pole - hip).normalize();
        let elbows = swept_elbows(&rest, pole, across, 0.3);
        let largest = elbows
            .windows(2)
            .map(|w| w[1].1.distance(w[0].1))
            .fold(0.0f32, f32::max);
        println!("{name}: largest elbow move for a 1 mm target step: {largest} m");
        // The knee, 0.3 m from the line, swings over within the fade; a flip would move
        // it 0.6 m in one step.
        assert!(largest < 0.02, "{name}: {largest}");
        // Beyond the fade, on both sides, the knee is on the pole's side.
        for &(target, elbow) in [elbows[0], elbows[elbows.len() - 1]].iter() {
            let axis = (target - hip).normalize();
            let side = reject(elbow - hip, axis).normalize();
            let towards = reject(pole - hip, axis).normalize();
            assert!(side.dot(towards) > 0.999, "{name}: {side} vs {towards}");
        }
    }
}

#[test]
fn soft_reach_eases_the_limb_straight_without_a_kink() {
    let soft = 0.2;
    let rest = ball_leg();
    let hip = rest.joint_positions()[0];
    let reach = THIGH + SHIN;
    let ds = (1.0 - soft) * reach;
    let direction = Vec3::new(0.3, -1.0, 0.2).normalize();
    let method = Method::TwoBone { soft, stretch: 0.0 };
    let step = 1e-3;
    let distances: Vec<(f32, f32)> = (0..800)
        .map(|i| {
            let d = 0.5 + i as f32 * step;
            let target = hip + direction * d;
            let mut limb = rest.clone();
            let report = solve(&mut limb, &[Goal::position(target)], method);
            let effector = limb.effector_position(0);
            // The report is the real target's, Stalled only beyond the reach.
            assert!((report.error - effector.distance(target)).abs() < 1e-6);
            // (At the reach itself, either, by rounding.)
            if (d - reach).abs() > 1e-5 {
                let expected = if d < reach {
                    SolveOutcome::Converged
                } else {
                    SolveOutcome::Stalled
                };
                assert_eq!(report.outcome, expected, "{d}: {report:?}");
            }
            assert_eq!(report.iterations, 0);
            (d, effector.distance(hip))
        })
        .collect();
    for pair in distances.windows(2) {
        let ((d0, e0), (d1, e1)) = (pair[0], pair[1]);
        assert!(e1 >= e0 - 1e-6, "not monotone at {d0}: {e0} then {e1}");
        assert!(
            e1 - e0 <= (d1 - d0) + 1e-5,
            "a jump at {d0}: {e0} then {e1}"
        );
        assert!(e1 < reach);
    }
    // Up to ds the target is met; the slope just before and just after ds is 1.
    let slope = |from: f32| {
        let i = ((from - 0.5) / step).round() as usize;
        (distances[i + 10].1 - distances[i].1) / (distances[i + 10].0 - distances[i].0)
    };
    let (before, after) = (slope(ds - 0.01), slope(ds));
    assert!((before - 1.0).abs() < 2e-3, "{before}");
    assert!((after - 1.0).abs() < 0.05, "{after}");
    assert!((before - after).abs() < 0.05);
    for &(d, reached) in &distances {
        if d < ds {
            assert!((reached - d).abs() < 2e-5);
        }
    }
}

/// The world lengths of a two-joint limb's bones.
fn bones(limb: &Skeleton) -> (f32, f32) {
    let points = limb.joint_positions();
    (
        points[1].distance(points[0]),
        limb.effector_position(0).distance(points[1]),
    )
}

#[test]
fn stretch_lengthens_both_bones_up_to_its_limit() {
    let rest = ball_leg();
    let hip = rest.joint_positions()[0];
    let reach = THIGH + SHIN;
    let direction = Vec3::new(0.2, -1.0, 0.1).normalize();
    let method = Method::TwoBone {
        soft: 0.0,
        stretch: 0.1,
    };
    // 5% beyond the reach: the bones lengthen by 5% and the ankle gets there.
    let target = hip + direction * reach * 1.05;
    let (limb, _) = converged(&rest, Goal::position(target), method, "5% beyond");
    assert!(limb.effector_position(0).distance(target) < 1e-5);
    let (thigh, shin) = bones(&limb);
    assert!((thigh / THIGH - 1.05).abs() < 1e-5 && (shin / SHIN - 1.05).abs() < 1e-5);
    // The translation and the offset that make the bones, scaled.
    let scaled = limb.joints[1].translation;
    assert!(
        scaled.distance(rest.joints[1].translation * 1.05) < 1e-6,
        "{scaled}"
    );
    let scaled = limb.effectors[0].offset;
    assert!(
        scaled.distance(rest.effectors[0].offset * 1.05) < 1e-6,
        "{scaled}"
    );
    // 20% beyond: the bones stop at 1.1 times their length, short of it.
    let target = hip + direction * reach * 1.2;
    let (limb, report) = stalled(&rest, Goal::position(target), method, "20% beyond");
    let (thigh, shin) = bones(&limb);
    assert!((thigh / THIGH - 1.1).abs() < 1e-5 && (shin / SHIN - 1.1).abs() < 1e-5);
    let short = limb.effector_position(0).distance(target);
    assert!((short - reach * 0.1).abs() < 1e-5, "{short}");
    assert!((report.error - short).abs() < 1e-6);
    // Within the reach nothing stretches.
    let target = hip + direction * reach * 0.9;
    let mut limb = rest.clone();
    solve(&mut limb, &[Goal::position(target)], method);
    assert_eq!(limb.joints[1].translation, rest.joints[1].translation);
    assert_eq!(limb.effectors[0].offset, rest.effectors[0].offset);
}

/// A leg with its ankle as a joint (ball joints, the ankle turned 0.3 rad) and the
/// effector at the toes, `FOOT` ahead of and below the ankle: the two-bone limb is the
/// hip and the knee, the foot hangs rigid below the shin.
fn leg_with_foot(hinge_knee: bool) -> Skeleton {
    let knee = match hinge_knee {
        true => JointModel::Hinge { axis: Vec3::X },
        false => JointModel::Ball,
    };
    Chain::new(Affine3A::from_translation(Vec3::new(0.1, 1.0, 0.0)), FOOT)
        .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
        .with_joint(Joint::new(Vec3::NEG_Y * THIGH, knee).with_rotation(Quat::from_rotation_x(0.4)))
        .with_joint(
            Joint::new(Vec3::NEG_Y * SHIN, JointModel::Ball)
                .with_rotation(Quat::from_rotation_y(0.3)),
        )
        .build()
}

const FOOT: Vec3 = Vec3::new(0.02, -0.06, 0.15);

#[test]
fn stretch_lengthens_the_two_bones_and_keeps_the_foot() {
    let method = Method::TwoBone {
        soft: 0.0,
        stretch: 0.1,
    };
    for hinge_knee in [false, true] {
        let rest = leg_with_foot(hinge_knee);
        let hip = rest.joint_positions()[0];
        // How far the toes reach with the leg straight: past it the bones must grow.
        let mut straight = rest.clone();
        let far = hip + Vec3::new(0.3, -1.0, 0.2).normalize() * 5.0;
        solve(&mut straight, &[Goal::position(far)], Method::TWO_BONE);
        let reach = straight.effector_position(0).distance(hip);
        let direction = (straight.effector_position(0) - hip).normalize();
        for beyond in [1.01, 1.04, 1.07] {
            let target = hip + direction * reach * beyond;
            let (limb, report) = converged(&rest, Goal::position(target), method, beyond);
            let missed = limb.effector_position(0).distance(target);
            assert!(missed < 1e-5, "{hinge_knee} {beyond}: {missed}");
            assert_eq!(report.iterations, 0);
            // Both bones by the same factor, more than the reach grew (the foot does not
            // grow), within the limit; the foot, the ankle's turn and the offset as they were.
            let thigh = limb.joints[1].translation.length() / THIGH;
            let shin = limb.joints[2].translation.length() / SHIN;
            assert!((thigh - shin).abs() < 1e-6, "{thigh} {shin}");
            assert!(thigh > beyond && thigh <= 1.1 + 1e-6, "{beyond}: {thigh}");
            assert_eq!(limb.effectors[0].offset, FOOT);
            assert_eq!(limb.joints[2].rotation, rest.joints[2].rotation);
        }
        // Well beyond: the bones stop at 1.1 and the toes end short, honestly.
        let target = hip + direction * reach * 1.3;
        let (limb, report) = stalled(&rest, Goal::position(target), method, 1.3);
        let thigh = limb.joints[1].translation.length() / THIGH;
        assert!((thigh - 1.1).abs() < 1e-5, "{thigh}");
        let short = limb.effector_position(0).distance(target);
        assert!((report.error - short).abs() < 1e-5 && short > 0.1 * reach);
    }
}

#[test]
fn a_locked_joint_stays_still_and_the_other_one_reaches_what_it_can() {
    let rest = ball_leg();
    let hip = rest.joint_positions()[0];
    let method = Method::TWO_BONE;
    for locked in [0, 1] {
        let mut stiff = rest.clone();
        stiff.joints[locked].stiffness = 1.0;
        let other = 1 - locked;
        // A target the free joint alone can bring the ankle to: turned by it, from the rest.
        let mut posed = rest.clone();
        posed.joints[other].rotation *= Quat::from_rotation_x(0.3) * Quat::from_rotation_z(0.2);
        let target = posed.effector_position(0);
        let (limb, _) = converged(&stiff, Goal::position(target), method, locked);
        assert!(limb.effector_position(0).distance(target) < 1e-5);
        assert_eq!(limb.joints[locked].rotation, rest.joints[locked].rotation);
        // One the free joint cannot reach (nearer the hip than a knee bent as it is
        // allows, or off the circle the knee sweeps): out of reach, the locked joint
        // still, and no farther than the closed form of a free limb got.
        let target = hip + Vec3::new(0.1, -0.5, 0.2);
        let (limb, report) = stalled(&stiff, Goal::position(target), method, locked);
        assert_eq!(limb.joints[locked].rotation, rest.joints[locked].rotation);
        let missed = limb.effector_position(0).distance(target);
        assert!(
            missed > 1e-3 && (report.error - missed).abs() < 1e-5,
            "{missed}"
        );
    }
}

#[test]
fn soft_reach_with_stretch_keeps_the_effector_on_the_target() {
    let rest = ball_leg();
    let hip = rest.joint_positions()[0];
    let reach = THIGH + SHIN;
    let method = Method::TwoBone {
        soft: 0.2,
        stretch: 0.3,
    };
    let direction = Vec3::new(-0.2, -1.0, 0.3).normalize();
    let mut previous = 1.0;
    for i in 0..60 {
        // From the start of the soft zone to the end of the stretch.
        let d = reach * (0.8 + i as f32 * 0.005);
        let target = hip + direction * d;
        let (limb, _) = converged(&rest, Goal::position(target), method, d);
        assert!(limb.effector_position(0).distance(target) < 1e-5);
        let factor = bones(&limb).0 / THIGH;
        assert!(
            factor >= previous - 1e-6 && factor <= 1.3 + 1e-5,
            "{factor}"
        );
        previous = factor;
    }
}

#[test]
fn scaled_and_mirrored_frames_are_exact() {
    let mirror_x = Vec3::new(-1.0, 1.0, 1.0);
    let bases = [
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(2.5),
            Quat::from_rotation_z(0.4),
            Vec3::new(1.0, 2.0, 0.0),
        ),
        Affine3A::from_scale_rotation_translation(
            Vec3::new(0.5, 1.7, 1.1),
            Quat::from_rotation_y(0.7),
            Vec3::Y,
        ),
        Affine3A::from_scale_rotation_translation(mirror_x, Quat::from_rotation_x(0.3), Vec3::Y),
        Affine3A::from_scale_rotation_translation(
            Vec3::new(0.8, -1.6, 1.2),
            Quat::IDENTITY,
            Vec3::Y,
        ),
    ];
    for (b, base) in bases.into_iter().enumerate() {
        for knee in [JointModel::Ball, JointModel::Hinge { axis: Vec3::X }] {
            // Also a mirrored hip (the knee's parent frame turns the other way).
            for hip_scale in [Vec3::ONE, mirror_x * 1.3, Vec3::new(1.2, 1.2, -1.2)] {
                let mut rest = leg(base, JointModel::Ball, knee);
                rest.joints[0].scale = hip_scale;
                let hip = rest.joint_positions()[0];
                for target in reachable_targets(&rest, 60, 4) {
                    let pole = hip + base.transform_vector3(Vec3::new(0.3, 0.0, 1.0));
                    let mut limb = rest.clone();
                    let goal = Goal::position(target).with_pole(pole, 1);
                    let report = solve(&mut limb, &[goal], Method::TWO_BONE);
                    let error = limb.effector_position(0).distance(target);
                    let scale = base.matrix3.determinant().abs().cbrt();
                    assert!(
                        error < 1e-5 * scale.max(1.0),
                        "base {b}, {knee:?}, {hip_scale}: {error}"
                    );
                    assert_eq!(report.iterations, 0, "base {b}, {knee:?}, {hip_scale}");
                    let axis = (target - hip).normalize();
                    let towards = reject(pole - hip, axis);
                    // Well off the line in the world, and still beyond the fade in the
                    // base's squeezed frame.
                    if towards.length() > 0.85 * (pole - hip).length() {
                        let side = elbow_side(&limb, 0, 1, target);
                        assert!(side.dot(towards) > 0.0, "base {b}, {knee:?}, {hip_scale}");
                    }
                }
            }
        }
    }
}

#[test]
fn a_non_uniformly_scaled_hip_is_finished_by_the_refinement() {
    let mut rest = ball_leg();
    rest.joints[0].scale = Vec3::new(1.0, 1.4, 0.8);
    let mut solver = Solver::default();
    let settings = SolveSettings {
        max_iterations: 50,
        ..settings(Method::TWO_BONE)
    };
    for target in reachable_targets(&rest, 100, 9) {
        let mut limb = rest.clone();
        let report = solver
            .solve(&mut limb, &[Goal::position(target)], &settings)
            .unwrap();
        let error = limb.effector_position(0).distance(target);
        assert!((report.error - error).abs() < 1e-6);
        if report.outcome == SolveOutcome::Converged {
            assert!(error <= 1e-5);
        }
    }
}

fn within_limits(limb: &Skeleton) -> bool {
    limb.joints.iter().all(|joint| {
        joint
            .limits
            .is_none_or(|limits| limits.contains(joint.model, joint.rotation))
    })
}

#[test]
fn a_knee_bends_the_way_its_limits_allow() {
    // A knee that bends only one way (negative or positive angles about X), from a
    // straight leg: the closed form bends it that way and turns the hip, with no
    // iteration.
    for (min, max) in [(-2.8, 0.0), (0.0, 2.8)] {
        let mut rest = leg(
            Affine3A::from_translation(Vec3::Y),
            JointModel::Ball,
            JointModel::Hinge { axis: Vec3::X },
        );
        rest.joints[1].rotation = Quat::IDENTITY;
        rest.joints[1].limits = Some(JointLimits::hinge(min, max));
        let hip = rest.joint_positions()[0];
        for target in [
            hip + Vec3::new(0.1, -0.6, 0.2),
            hip + Vec3::new(-0.3, -0.3, -0.2),
        ] {
            for pole in [None, Some(hip + Vec3::new(0.0, -0.4, 1.0))] {
                let mut goal = Goal::position(target);
                if let Some(pole) = pole {
                    goal = goal.with_pole(pole, 1);
                }
                let mut limb = rest.clone();
                let report = solve(&mut limb, &[goal], Method::TWO_BONE);
                assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
                assert_eq!(report.iterations, 0, "[{min}, {max}]");
                assert!(within_limits(&limb));
                let angle = limb.joints[1].rotation.to_scaled_axis().x;
                assert!(angle.abs() > 0.1 && (min..=max).contains(&angle), "{angle}");
            }
        }
    }
}

#[test]
fn a_target_that_needs_the_forbidden_bend_is_refined_and_reported_honestly() {
    // A planar limb: both joints hinge about Z, the shoulder within 0.4 rad of
    // straight, the elbow bending one way only (positive angles). The target is the
    // effector's position with the shoulder at 0.3 and the elbow at -1.2: the other
    // elbow sense would need the shoulder at -0.81, beyond its limit.
    let hinge = JointModel::Hinge { axis: Vec3::Z };
    let mut rest = Chain::new(Affine3A::IDENTITY, Vec3::Y * 0.35)
        .with_joint(Joint::new(Vec3::ZERO, hinge).with_limits(JointLimits::hinge(-0.4, 0.4)))
        .with_joint(
            Joint::new(Vec3::Y * 0.4, hinge)
                .with_rotation(Quat::from_rotation_z(0.5))
                .with_limits(JointLimits::hinge(0.0, 2.8)),
        )
        .build();
    let mut posed = rest.clone();
    posed.joints[0].rotation = Quat::from_rotation_z(0.3);
    posed.joints[1].rotation = Quat::from_rotation_z(-1.2);
    let target = posed.effector_position(0);
    let settings = SolveSettings {
        max_iterations: 50,
        ..settings(Method::TWO_BONE)
    };
    let report = Solver::default()
        .solve(&mut rest, &[Goal::position(target)], &settings)
        .unwrap();
    println!("{report:?}");
    assert!(within_limits(&rest));
    assert!(rest.joints[1].rotation.to_scaled_axis().z >= -1e-5);
    assert!(report.iterations > 0, "the refinement ran");
    let error = rest.effector_position(0).distance(target);
    assert!((report.error - error).abs() < 1e-6);
    assert!(error > 0.01);
    assert_ne!(report.outcome, SolveOutcome::Converged);
}

#[test]
fn a_knee_that_cannot_fold_far_enough_is_refined() {
    // A knee that folds at most 1 rad, towards a target near the hip.
    let mut rest = ball_leg();
    rest.joints[1].model = JointModel::Hinge { axis: Vec3::X };
    rest.joints[1].limits = Some(JointLimits::hinge(0.0, 1.0));
    let hip = rest.joint_positions()[0];
    let target = hip + Vec3::new(0.0, -0.3, 0.1);
    let report = solve(&mut rest, &[Goal::position(target)], Method::TWO_BONE);
    assert!(within_limits(&rest));
    assert!(report.iterations > 0);
    assert_ne!(report.outcome, SolveOutcome::Converged, "{report:?}");
    assert!((report.error - rest.effector_position(0).distance(target)).abs() < 1e-6);
}

/// A pelvis (a ball joint) with two legs, each a ball hip, a hinge knee and a held ankle
/// joint, the effectors under the ankles.
fn legs() -> Skeleton {
    let mut skeleton = Skeleton::default();
    let pelvis = skeleton.add_root(
        Affine3A::from_translation(Vec3::new(0.0, 1.0, 0.0)),
        Joint::new(Vec3::ZERO, JointModel::Ball).with_rotation(Quat::from_rotation_y(0.2)),
    );
    for side in [-1.0, 1.0] {
        let hip = skeleton.add_joint_in(
            pelvis,
            Affine3A::from_translation(Vec3::new(0.1 * side, 0.0, 0.0)),
            Joint::new(Vec3::ZERO, JointModel::Ball),
        );
        let knee = skeleton.add_joint(
            hip,
            Joint::new(Vec3::NEG_Y * THIGH, JointModel::Hinge { axis: Vec3::X })
                .with_rotation(Quat::from_rotation_x(0.3)),
        );
        let ankle = skeleton.add_joint(
            knee,
            Joint::new(Vec3::NEG_Y * SHIN, JointModel::Ball)
                .with_rotation(Quat::from_rotation_x(-0.3)),
        );
        skeleton.add_effector(ankle, Vec3::new(0.0, -0.05, 0.1));
    }
    skeleton
}

#[test]
fn both_legs_under_a_shared_pelvis_get_their_limbs_solved() {
    let rest = legs();
    let mut random = SplitMix64::new(21);
    for _ in 0..50 {
        let targets = [3usize, 6].map(|ankle| {
            // Within the leg's reach from its hip, around where the foot hangs.
            let hip = rest.joint_positions()[ankle - 2];
            hip + Vec3::new(
                random.range(-0.2, 0.2),
                random.range(-0.8, -0.4),
                random.range(-0.2, 0.3),
            )
        });
        // Poles in front of the knees.
        let goals = [(targets[0], 2), (targets[1], 5)]
            .map(|(t, knee)| Goal::position(t).with_pole(t + Vec3::new(0.0, 0.5, 1.0), knee));
        let mut tree = rest.clone();
        let report = Solver::default()
            .solve(&mut tree, &goals, &settings(Method::TWO_BONE))
            .unwrap();
        assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
        assert_eq!(report.iterations, 0);
        for (k, target) in targets.iter().enumerate() {
            assert!(tree.effector_position(k).distance(*target) < 1e-5);
        }
        // The pelvis and the ankles hold.
        for j in [0, 3, 6] {
            assert_eq!(tree.joints[j].rotation, rest.joints[j].rotation);
        }
    }
}

#[test]
fn targets_out_of_reach_are_pointed_at_and_stalled() {
    let rest = ball_leg();
    let hip = rest.joint_positions()[0];
    let reach = THIGH + SHIN;
    for (d, direction) in [
        (1.5 * reach, Vec3::new(0.4, -1.0, 0.0)),
        (1e30, Vec3::new(-0.1, 0.2, 1.0)),
        // Nearer than the bones' difference allows.
        (0.01, Vec3::new(0.0, -1.0, 0.3)),
    ] {
        let direction = direction.normalize();
        let target = hip + direction * d;
        let goal = Goal::position(target);
        let (limb, _) = stalled(&rest, goal, Method::TWO_BONE, d);
        for joint in &limb.joints {
            assert!(joint.rotation.is_finite() && joint.rotation.is_normalized());
        }
        let reached = limb.effector_position(0) - hip;
        assert!(reached.normalize().dot(direction) > 1.0 - 1e-5, "{d}");
        let expected = if d > reach { reach } else { THIGH - SHIN };
        assert!(
            (reached.length() - expected).abs() < 1e-5,
            "{d}: {}",
            reached.length()
        );
    }
}

#[test]
fn what_the_closed_form_cannot_solve_is_rejected_and_the_skeleton_kept() {
    let method_error = |result: Result<SolveReport, IkError>| {
        matches!(
            result,
            Err(IkError::InvalidParameter { name: "method", .. })
        )
    };
    let leg = ball_leg();
    let target = leg.effector_position(0) + Vec3::new(0.1, 0.1, 0.0);
    let cases: [(&str, Skeleton, Goal, &str); 5] = [
        (
            "rotation",
            leg.clone(),
            Goal::position(target).with_rotation(Quat::IDENTITY, 0.2),
            "method",
        ),
        ("aim", leg.clone(), Goal::aim(target, Vec3::ZERO), "method"),
        (
            "pole on the hip",
            leg.clone(),
            Goal::position(target).with_pole(Vec3::Z, 0),
            "pole joint",
        ),
        (
            "one joint",
            Chain::new(Affine3A::IDENTITY, Vec3::Y)
                .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
                .build(),
            Goal::position(target),
            "method",
        ),
        (
            "a zero bone",
            Chain::new(Affine3A::IDENTITY, Vec3::Y)
                .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
                .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
                .build(),
            Goal::position(target),
            "method",
        ),
    ];
    for (case, skeleton, goal, name) in cases {
        let mut solved = skeleton.clone();
        let result = Solver::default().solve(&mut solved, &[goal], &settings(Method::TWO_BONE));
        assert!(
            matches!(result, Err(IkError::InvalidParameter { name: n, .. }) if n == name),
            "{case}: {result:?}"
        );
        assert_eq!(solved, skeleton, "{case}");
    }
    // An arm on a shared spine with a single joint of its own.
    let mut tree = Skeleton::default();
    let spine = tree.add_root(Affine3A::IDENTITY, Joint::new(Vec3::ZERO, JointModel::Ball));
    for side in [-1.0, 1.0] {
        let arm = tree.add_joint(
            spine,
            Joint::new(Vec3::new(0.2 * side, 0.5, 0.0), JointModel::Ball),
        );
        tree.add_effector(arm, Vec3::new(0.3 * side, 0.0, 0.0));
    }
    let goals = [
        Goal::position(Vec3::new(-0.4, 0.4, 0.1)),
        Goal::position(Vec3::new(0.4, 0.4, 0.1)),
    ];
    let mut solved = tree.clone();
    assert!(method_error(Solver::default().solve(
        &mut solved,
        &goals,
        &settings(Method::TWO_BONE)
    )));
    assert_eq!(solved, tree);
    // Non-finite goals and bad parameters, the stretched limb left unstretched.
    let mut solved = leg.clone();
    let stretch = Method::TwoBone {
        soft: 0.0,
        stretch: 1.0,
    };
    for goal in [
        Goal::position(Vec3::new(f32::NAN, 0.0, 0.0)),
        Goal::position(target).with_pole(Vec3::splat(f32::INFINITY), 1),
    ] {
        let result = Solver::default().solve(&mut solved, &[goal], &settings(stretch));
        assert_eq!(result, Err(IkError::NonFiniteTarget));
        assert_eq!(solved, leg);
    }
    let result = Solver::default().solve(
        &mut solved,
        &[Goal::position(target)],
        &settings(Method::TwoBone {
            soft: 1.0,
            stretch: 0.0,
        }),
    );
    assert!(matches!(
        result,
        Err(IkError::InvalidParameter { name: "soft", .. })
    ));
    assert_eq!(solved, leg);
}

#[test]
fn switching_methods_on_one_solver_keeps_each_ones_joints() {
    // The Kyle arm: the two-bone limb holds the wrist, Levenberg-Marquardt turns it.
    let rest = kyle_right_arm(JointModel::Ball);
    let target = rest.joint_positions()[0] + Vec3::new(-0.3, -0.3, 0.2);
    let mut solver = Solver::default();
    for round in 0..3 {
        for (method, wrist_moves) in [
            (Method::TWO_BONE, false),
            (Method::LEVENBERG_MARQUARDT, true),
        ] {
            let mut arm = rest.clone();
            let settings = SolveSettings {
                max_iterations: 50,
                ..settings(method)
            };
            let report = solver
                .solve(&mut arm, &[Goal::position(target)], &settings)
                .unwrap();
            assert_eq!(
                report.outcome,
                SolveOutcome::Converged,
                "{round} {method:?}"
            );
            assert_eq!(
                arm.joints[2].rotation != rest.joints[2].rotation,
                wrist_moves,
                "{round} {method:?}"
            );
        }
    }
}

/// A random two-bone limb: bones of 1 cm to 3 m, a base with any rotation, a scale of
/// 0.1 to 3 times a non-uniform factor of 0.6 to 1.6 per axis and any signs (mirrored
/// or not), a hip with a uniform scale (mirrored or not), and a ball, adaptive or hinge
/// knee, posed at random.
fn random_limb() -> impl Strategy<Value = Skeleton> {
    let unit =
        || (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0).prop_map(|(x, y, z)| Vec3::new(x, y, z));
    (
        (-2.0f32..0.48, -2.0f32..0.48),
        (0.1f32..3.0, (0.6f32..1.6, 0.6f32..1.6, 0.6f32..1.6), 0u8..8),
        (unit(), -3.1f32..3.1, unit()),
        (0.5f32..2.0, 0u8..8),
        0u8..3,
        (unit(), -3.1f32..3.1, -3.0f32..3.0),
        unit(),
    )
        .prop_map(
            |(
                (a, b),
                (scale, (sx, sy, sz), signs),
                (axis, angle, origin),
                (hip_scale, hip_signs),
                knee,
                (hip_axis, hip_angle, knee_angle),
                sideways,
            )| {
                let (a, b) = (10f32.powf(a), 10f32.powf(b));
                let sign = |bits: u8, bit: u8| if bits & (1 << bit) != 0 { -1.0 } else { 1.0 };
                let base_scale = Vec3::new(
                    sx * sign(signs, 0),
                    sy * sign(signs, 1),
                    sz * sign(signs, 2),
                ) * scale;
                let rotation =
                    Quat::from_axis_angle(axis.try_normalize().unwrap_or(Vec3::Y), angle);
                let base =
                    Affine3A::from_scale_rotation_translation(base_scale, rotation, origin * 2.0);
                let knee_model = [
                    JointModel::Ball,
                    JointModel::Adaptive,
                    JointModel::Hinge { axis: Vec3::Z },
                ][knee as usize];
                let knee_rotation = match knee_model {
                    JointModel::Hinge { .. } => Quat::from_rotation_z(knee_angle),
                    _ => Quat::from_axis_angle(
                        sideways.try_normalize().unwrap_or(Vec3::Z),
                        knee_angle,
                    ),
                };
                // The effector off the shin's line, across the hinge's axis only.
                let offset = Vec3::new(sideways.x * 0.3 * b, b, 0.0);
                let hip_rotation =
                    Quat::from_axis_angle(hip_axis.try_normalize().unwrap_or(Vec3::X), hip_angle);
                Chain::new(base, offset)
                    .with_joint(
                        Joint::new(Vec3::ZERO, JointModel::Ball)
                            .with_rotation(hip_rotation)
                            .with_scale(
                                Vec3::new(
                                    sign(hip_signs, 0),
                                    sign(hip_signs, 1),
                                    sign(hip_signs, 2),
                                ) * hip_scale,
                            ),
                    )
                    .with_joint(Joint::new(Vec3::Y * a, knee_model).with_rotation(knee_rotation))
                    .build()
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1024))]

    /// One solve of a random limb towards a random reachable target meets it, with the
    /// elbow on the pole's side whenever the pole is well off the line to the target.
    #[test]
    fn random_limbs_reach_random_targets_in_one_step(
        limb in random_limb(),
        seed in 0u64..1_000_000,
        pole_offset in (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0),
        with_pole in any::<bool>(),
    ) {
        let target = reachable_targets(&limb, 1, seed)[0];
        let reach = limb.reach(0);
        let hip = limb.joint_positions()[0];
        let pole = hip + Vec3::new(pole_offset.0, pole_offset.1, pole_offset.2) * reach;
        let mut goal = Goal::position(target);
        if with_pole {
            goal = goal.with_pole(pole, 1);
        }
        // Finer than the world coordinates (up to 4 m from the origin) resolve for the
        // smallest limbs.
        let tolerance = (1e-4 * reach).max(2e-5);
        let settings = SolveSettings { tolerance, ..settings(Method::TWO_BONE) };
        let mut solved = limb.clone();
        let report = Solver::default().solve(&mut solved, &[goal], &settings).unwrap();
        let error = solved.effector_position(0).distance(target);
        prop_assert!(error <= tolerance, "{} m of {}: {:?}", error, reach, report);
        prop_assert_eq!(report.outcome, SolveOutcome::Converged);
        prop_assert_eq!(report.iterations, 0);
        for joint in &solved.joints {
            prop_assert!(joint.rotation.is_finite() && joint.rotation.is_normalized());
        }
        let axis = (target - hip).normalize();
        let towards = reject(pole - hip, axis);
        // Well off the line: more than 0.8 rad in the world, more than the fade in the
        // base's frame (which squeezes angles by at most 1.6 / 0.6).
        // And the limb bent: a target at full reach (a random pose within 1e-7 of
        // straight) leaves the elbow on the line, on no side.
        let elbow = reject(solved.joint_positions()[1] - hip, axis);
        if with_pole
            && towards.length() > 0.8f32.sin() * (pole - hip).length()
            && elbow.length() > 1e-3 * reach
        {
            prop_assert!(elbow.dot(towards) > 0.0, "elbow {} vs pole {}", elbow, towards);
        }
    }
}

fn vec3(range: f32) -> impl Strategy<Value = Vec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A random chain of one to six joints of any model, any rotation, some with a
/// (non-uniform) scale, on a base that may be mirrored.
fn random_chain() -> impl Strategy<Value = Skeleton> {
    let model = prop_oneof![
        Just(JointModel::Adaptive),
        Just(JointModel::Ball),
        vec3(1.0).prop_map(|axis| JointModel::Hinge {
            axis: axis.try_normalize().unwrap_or(Vec3::X)
        }),
    ];
    let joint = (
        vec3(0.5),
        vec3(1.0),
        -3.1f32..3.1,
        model,
        prop::option::weighted(0.2, vec3(1.0)),
    )
        .prop_map(|(translation, axis, angle, model, scale)| {
            let rotation = Quat::from_axis_angle(axis.try_normalize().unwrap_or(Vec3::Y), angle);
            let joint = Joint::new(translation, model).with_rotation(rotation);
            match scale {
                Some(scale) => joint.with_scale(scale.abs() + Vec3::splat(0.2)),
                None => joint,
            }
        });
    (
        prop::collection::vec(joint, 1..7),
        vec3(0.3),
        vec3(2.0),
        0usize..4,
    )
        .prop_map(|(joints, effector, origin, mirror)| {
            let mut flip = Vec3::ONE;
            if mirror < 3 {
                flip[mirror] = -1.0;
            }
            let base = Affine3A::from_translation(origin) * Affine3A::from_scale(flip);
            joints
                .into_iter()
                .fold(
                    Chain::new(base, effector + Vec3::X * 0.05),
                    Chain::with_joint,
                )
                .build()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Whatever the chain, target, pole, soft reach and stretch: no panic, no
    /// non-finite rotation, a truthful report, and a rejected solve leaves the chain as
    /// it was (stretched bones included).
    #[test]
    fn two_bone_solves_of_any_chain_are_safe_and_truthful(
        chain in random_chain(),
        target in vec3(4.0),
        pole in prop::option::of(vec3(4.0)),
        soft in prop_oneof![Just(0.0f32), 0.0f32..0.99],
        stretch in prop_oneof![Just(0.0f32), 0.0f32..2.0],
        iterations in 1u32..30,
    ) {
        let mut goal = Goal::position(target);
        if let Some(pole) = pole {
            goal = goal.with_pole(pole, 1.min(chain.joints.len() - 1));
        }
        let settings = SolveSettings {
            method: Method::TwoBone { soft, stretch },
            max_iterations: iterations,
            ..SolveSettings::default()
        };
        let mut solved = chain.clone();
        match Solver::default().solve(&mut solved, &[goal], &settings) {
            Ok(report) => {
                for joint in &solved.joints {
                    prop_assert!(joint.rotation.is_finite() && joint.rotation.is_normalized());
                }
                let reached = solved.effector_position(0).distance(target);
                prop_assert!((reached - report.error).abs() <= 1e-4 * reached.max(1.0));
                prop_assert!(report.iterations <= iterations);
                if report.outcome == SolveOutcome::Converged && soft == 0.0 && stretch == 0.0 {
                    prop_assert!(reached <= settings.tolerance * 1.001 + 1e-6, "{}", reached);
                }
                if stretch == 0.0 {
                    for (joint, original) in solved.joints.iter().zip(&chain.joints) {
                        prop_assert_eq!(joint.translation, original.translation);
                    }
                }
            }
            Err(error) => prop_assert_eq!(&solved, &chain, "{}", error),
        }
    }
}

#[test]
fn both_legs_of_a_pelvis_stretch_each_by_its_own_factor() {
    let rest = legs();
    let method = Method::TwoBone {
        soft: 0.0,
        stretch: 0.1,
    };
    // Where each straight leg reaches, towards a far target below and ahead of its hip.
    let hips = [1usize, 4].map(|hip| rest.joint_positions()[hip]);
    let far = hips.map(|hip| Goal::position(hip + Vec3::new(0.1, -1.0, 0.3).normalize() * 5.0));
    let mut straight = rest.clone();
    solve(&mut straight, &far, Method::TWO_BONE);
    let targets = [(0, 1.03), (1, 1.06)].map(|(k, beyond)| {
        let toes = straight.effector_position(k);
        hips[k] + (toes - hips[k]) * beyond
    });
    let mut limb = rest.clone();
    let goals = targets.map(Goal::position);
    let report = solve(&mut limb, &goals, method);
    assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
    assert_eq!(report.iterations, 0);
    let mut factors = [0.0; 2];
    for (k, (knee, ankle)) in [(2usize, 3usize), (5, 6)].into_iter().enumerate() {
        let missed = limb.effector_position(k).distance(targets[k]);
        assert!(missed < 1e-5, "{k}: {missed}");
        let thigh = limb.joints[knee].translation.length() / THIGH;
        let shin = limb.joints[ankle].translation.length() / SHIN;
        assert!(
            (thigh - shin).abs() < 1e-6 && thigh <= 1.1 + 1e-6,
            "{thigh} {shin}"
        );
        factors[k] = thigh;
        assert_eq!(limb.effectors[k].offset, rest.effectors[k].offset);
    }
    // The farther target stretched its leg more; the pelvis and the hips' places held.
    assert!(
        factors[1] > factors[0] + 0.02 && factors[0] > 1.03,
        "{factors:?}"
    );
    assert_eq!(limb.joints[0], rest.joints[0]);
}

/// Both arms on a spine, each with a clavicle above the shoulder and a wrist below the
/// elbow, the effector at a fingertip in the wrist's frame: joints `[spine, then per side
/// clavicle, shoulder, elbow, wrist]`, effector `k` on joint `4 + 4k`.
fn arms_with_clavicles() -> Skeleton {
    let mut skeleton = Skeleton::default();
    let spine = skeleton.add_root(
        Affine3A::from_translation(Vec3::new(0.0, 1.2, 0.0)),
        Joint::new(Vec3::ZERO, JointModel::Ball),
    );
    for side in [-1.0, 1.0] {
        let clavicle = skeleton.add_joint(
            spine,
            Joint::new(Vec3::new(0.05 * side, 0.25, 0.0), JointModel::Ball),
        );
        let shoulder = skeleton.add_joint(
            clavicle,
            Joint::new(Vec3::new(0.15 * side, 0.0, 0.0), JointModel::Ball),
        );
        let elbow = skeleton.add_joint(
            shoulder,
            Joint::new(Vec3::new(0.0, -0.28, 0.0), JointModel::Ball)
                .with_rotation(Quat::from_rotation_x(0.5)),
        );
        let wrist = skeleton.add_joint(
            elbow,
            Joint::new(Vec3::new(0.0, -0.25, 0.0), JointModel::Ball)
                .with_rotation(Quat::from_rotation_z(0.2)),
        );
        skeleton.add_effector(wrist, Vec3::new(0.0, -0.15, 0.02));
    }
    skeleton
}

#[test]
fn a_pole_on_the_elbow_makes_the_limb_below_a_clavicle() {
    let rest = arms_with_clavicles();
    // Without poles each limb starts at the highest joint that moves its hand only.
    assert_eq!(rest.two_bone_limb(0, None), Some((1, 2)));
    assert_eq!(rest.two_bone_limb(1, None), Some((5, 6)));
    // The pole's joint names the lower joint; the joint above it is the upper one.
    assert_eq!(rest.two_bone_limb(0, Some(3)), Some((2, 3)));
    assert_eq!(rest.two_bone_limb(1, Some(7)), Some((6, 7)));
    // A pole on a joint whose parent moves the other hand too names no limb.
    assert_eq!(rest.two_bone_limb(0, Some(1)), None);
    // Nor does one off the effector's path, nor one the skeleton does not have.
    assert_eq!(rest.two_bone_limb(0, Some(7)), None);
    assert_eq!(rest.two_bone_limb(0, Some(9)), None);
    assert_eq!(rest.two_bone_limb(2, None), None);
    // A skeleton whose indices are out of range has no limbs (and does not panic).
    let mut broken = rest.clone();
    broken.effectors[0].joint = 20;
    assert_eq!(broken.two_bone_limb(0, None), None);
    let mut broken = rest.clone();
    broken.joints[3].parent = Some(30);
    assert_eq!(broken.two_bone_limb(0, Some(3)), None);
    let mut random = SplitMix64::new(12);
    let mut solved = 0;
    for _ in 0..100 {
        let shoulders = [2usize, 6].map(|j| rest.joint_positions()[j]);
        let targets = shoulders.map(|shoulder| {
            shoulder
                + Vec3::new(
                    random.range(-0.4, 0.4),
                    random.range(-0.55, 0.2),
                    random.range(-0.1, 0.5),
                )
        });
        let poles = shoulders.map(|shoulder| shoulder + Vec3::new(0.0, -0.3, -0.5));
        let goals = [0, 1].map(|k| Goal::position(targets[k]).with_pole(poles[k], 3 + 4 * k));
        let mut arms = rest.clone();
        let report = Solver::default()
            .solve(&mut arms, &goals, &settings(Method::TWO_BONE))
            .unwrap();
        // A target the forearm and hand cannot reach from the shoulder is pointed at.
        let reachable = (0..2).all(|k| {
            let (a, b) = (
                rest.joint_positions()[3 + 4 * k].distance(shoulders[k]),
                rest.effector_position(k)
                    .distance(rest.joint_positions()[3 + 4 * k]),
            );
            let d = targets[k].distance(shoulders[k]);
            d < (a + b) * 0.999 && d > (a - b).abs() * 1.001
        });
        if !reachable {
            continue;
        }
        solved += 1;
        assert_eq!(report.outcome, SolveOutcome::Converged, "{report:?}");
        assert_eq!(report.iterations, 0);
        for k in 0..2 {
            assert!(arms.effector_position(k).distance(targets[k]) < 1e-5);
            // The elbow on the pole's side of the shoulder-target line.
            let side = elbow_side(&arms, 2 + 4 * k, 3 + 4 * k, targets[k]);
            let axis = (targets[k] - shoulders[k]).normalize();
            assert!(side.dot(reject(poles[k] - shoulders[k], axis)) > 0.0);
        }
        // The spine, the clavicles and the wrists hold; the shoulders and elbows move.
        for j in [0, 1, 4, 5, 8] {
            assert_eq!(
                arms.joints[j].rotation, rest.joints[j].rotation,
                "joint {j}"
            );
        }
        for j in [2, 3, 6, 7] {
            assert_ne!(
                arms.joints[j].rotation, rest.joints[j].rotation,
                "joint {j}"
            );
        }
    }
    assert!(solved > 50, "{solved} of 100 pairs within reach");
    // A pole on the clavicle, which hangs under the shared spine, is rejected.
    let mut arms = rest.clone();
    let goals = [
        Goal::position(rest.effector_position(0)).with_pole(Vec3::Z, 1),
        Goal::position(rest.effector_position(1)),
    ];
    let result = Solver::default().solve(&mut arms, &goals, &settings(Method::TWO_BONE));
    assert!(
        matches!(
            result,
            Err(IkError::InvalidParameter {
                name: "pole joint",
                ..
            })
        ),
        "{result:?}"
    );
    assert_eq!(arms, rest);
}

/// The methods whose swivel towards a pole is checked on the arms with clavicles.
const SWIVELLING: [Method; 2] = [
    Method::LEVENBERG_MARQUARDT,
    Method::DampedLeastSquares { lambda: 0.05 },
];

/// `rest` (the arms with clavicles) after 30 solves of `method` as 30 frames (each
/// swivels a little more) towards a random target in front of and below each shoulder
/// (up to `across` to either side, 0.1 to `forward` in front), with a pole behind each
/// arm, against the way the rest pose bends it: the arms, the targets and the poles.
fn swivelled_arms(
    rest: &Skeleton,
    method: Method,
    random: &mut SplitMix64,
    across: f32,
    forward: f32,
) -> (Skeleton, [Vec3; 2], [Vec3; 2]) {
    let shoulders = [2usize, 6].map(|j| rest.joint_positions()[j]);
    let targets = shoulders.map(|shoulder| {
        shoulder
            + Vec3::new(
                random.range(-across, across),
                random.range(-0.45, -0.25),
                random.range(0.1, forward),
            )
    });
    let poles = shoulders.map(|shoulder| shoulder + Vec3::new(0.0, -0.2, -0.6));
    let goals = [0, 1].map(|k| Goal::position(targets[k]).with_pole(poles[k], 3 + 4 * k));
    let mut arms = rest.clone();
    let mut solver = Solver::default();
    let settings = SolveSettings {
        method,
        max_iterations: 50,
        ..settings(method)
    };
    for _ in 0..30 {
        solver.solve(&mut arms, &goals, &settings).unwrap();
    }
    (arms, targets, poles)
}

/// 20 [`swivelled_arms`] of `rest` for each of [`SWIVELLING`]: asserts that both hands
/// reach their targets (to 0.1 mm; a failure names `case`, the method and the arm), then
/// gives `check` the method, the arms, the targets and the poles.
fn check_swivels(
    rest: &Skeleton,
    random: &mut SplitMix64,
    (across, forward): (f32, f32),
    case: &str,
    mut check: impl FnMut(Method, &Skeleton, [Vec3; 2], [Vec3; 2]),
) {
    for method in SWIVELLING {
        for _ in 0..20 {
            let (arms, targets, poles) = swivelled_arms(rest, method, random, across, forward);
            for (k, target) in targets.iter().enumerate() {
                let reached = arms.effector_position(k).distance(*target);
                assert!(reached < 1e-4, "{case} {method:?}, arm {k}: {reached}");
            }
            check(method, &arms, targets, poles);
        }
    }
}

#[test]
fn every_method_swivels_the_joint_above_the_poles_elbow() {
    // A locked spine and locked clavicles: only the shoulders below them can swivel the
    // arms to the poles. Then locked shoulders (twist bones held still, say): the
    // clavicles above them swivel instead.
    let mut random = SplitMix64::new(31);
    for locked in [[0, 1, 5], [0, 2, 6]] {
        let mut rest = arms_with_clavicles();
        for j in locked {
            rest.joints[j].stiffness = 1.0;
        }
        let case = format!("{locked:?}");
        check_swivels(
            &rest,
            &mut random,
            (0.3, 0.35),
            &case,
            |method, arms, targets, poles| {
                for k in 0..2 {
                    // The elbow's side of the line from the shoulder (where the arm hangs) to
                    // the target.
                    let shoulder = arms.joint_positions()[2 + 4 * k];
                    let axis = (targets[k] - shoulder).normalize();
                    let side = elbow_side(arms, 2 + 4 * k, 3 + 4 * k, targets[k]);
                    let towards = reject(poles[k] - shoulder, axis).normalize();
                    let cos = side.dot(towards);
                    assert!(cos > 0.9, "{locked:?} {method:?}, arm {k}: {cos}");
                }
                for j in locked {
                    assert_eq!(
                        arms.joints[j].rotation, rest.joints[j].rotation,
                        "joint {j}"
                    );
                }
            },
        );
    }
}

#[test]
fn a_straight_arm_below_a_locked_clavicle_bends_at_its_elbow_towards_the_pole() {
    let mut rest = arms_with_clavicles();
    for locked in [0, 1, 5] {
        rest.joints[locked].stiffness = 1.0;
    }
    // Straight arms, hanging down.
    for elbow in [3, 7] {
        rest.joints[elbow].rotation = Quat::IDENTITY;
    }
    for wrist in [4, 8] {
        rest.joints[wrist].rotation = Quat::IDENTITY;
    }
    for effector in &mut rest.effectors {
        effector.offset = Vec3::new(0.0, -0.15, 0.0);
    }
    let points = rest.joint_positions();
    for method in SWIVELLING {
        let goals = [0, 1].map(|k| {
            let shoulder = points[2 + 4 * k];
            // On the straight arm's line, at 80% of its reach: singular there.
            let target = shoulder.lerp(rest.effector_position(k), 0.8);
            Goal::position(target).with_pole(shoulder + Vec3::new(0.0, -0.2, 0.6), 3 + 4 * k)
        });
        let mut arms = rest.clone();
        let mut solver = Solver::default();
        let settings = SolveSettings {
            max_iterations: 100,
            ..settings(method)
        };
        // Both straight limbs are bent in the one solve.
        let report = solver.solve(&mut arms, &goals, &settings).unwrap();
        assert_eq!(
            report.outcome,
            SolveOutcome::Converged,
            "{method:?}: {report:?}"
        );
        for (k, goal) in goals.iter().enumerate() {
            assert!(arms.effector_position(k).distance(goal.position) < 1e-5);
            // Bent at the elbow, towards the pole (in front).
            let elbow = arms.joint_positions()[3 + 4 * k] - points[2 + 4 * k];
            assert!(elbow.z > 0.02, "{method:?}, arm {k}: {elbow}");
        }
        for j in [0, 1, 5] {
            assert_eq!(arms.joints[j].rotation, rest.joints[j].rotation);
        }
    }
}

#[test]
fn a_hinge_above_the_elbow_keeps_its_axis_and_the_joint_above_it_swivels() {
    // Hinged shoulders (a robot's, swinging forward and back about X) below free
    // clavicles, on a locked spine: a swivel about the line to the hand is no turn a
    // hinge can make, so the clavicle above it swivels the arm to the pole.
    let mut rest = arms_with_clavicles();
    rest.joints[0].stiffness = 1.0;
    for shoulder in [2, 6] {
        rest.joints[shoulder].model = JointModel::Hinge { axis: Vec3::X };
    }
    let mut random = SplitMix64::new(47);
    check_swivels(
        &rest,
        &mut random,
        (0.2, 0.3),
        "hinged shoulders",
        |method, arms, targets, poles| {
            for k in 0..2 {
                // A hinge's rotation from its rest one (the identity) is about its axis.
                let turn = arms.joints[2 + 4 * k].rotation;
                let off_axis = Vec3::new(turn.x, turn.y, turn.z).cross(Vec3::X).length();
                assert!(off_axis < 1e-5, "{method:?}, arm {k}: {off_axis}");
                let clavicle = arms.joint_positions()[1 + 4 * k];
                let axis = (targets[k] - clavicle).normalize();
                let side = reject(arms.joint_positions()[3 + 4 * k] - clavicle, axis).normalize();
                let towards = reject(poles[k] - clavicle, axis).normalize();
                let cos = side.dot(towards);
                assert!(cos > 0.9, "{method:?}, arm {k}: {cos}");
            }
        },
    );
}
