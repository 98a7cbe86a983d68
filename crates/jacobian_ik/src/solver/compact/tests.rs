//! The unit tests of `compact`.

use glam::{Affine3A, Quat, Vec3};

use super::COMPACT_JOINTS;
use crate::rigs::SplitMix64;
use crate::skeleton::{Chain, Joint, JointModel, Skeleton};
use crate::{Goal, Method, SolveSettings, Solver};

/// A random short chain: joints of every model, bones of random lengths, stiffness,
/// and a root frame (and frames between joints) that rotate, scale (also
/// non-uniformly) and mirror.
fn chain(random: &mut SplitMix64) -> Skeleton {
    let frame = |random: &mut SplitMix64| {
        let scale = match random.next_u64() % 4 {
            0 => Vec3::ONE,
            1 => Vec3::splat(random.range(0.5, 2.0)),
            2 => Vec3::new(random.range(0.5, 2.0), random.range(0.5, 2.0), 1.0),
            _ => Vec3::new(-1.0, 1.0, 1.0),
        };
        let position = Vec3::new(
            random.range(-50.0, 50.0),
            random.range(-2.0, 2.0),
            random.range(-50.0, 50.0),
        );
        Affine3A::from_scale_rotation_translation(scale, random.rotation(), position)
    };
    let root = frame(random);
    let joints = 1 + (random.next_u64() % COMPACT_JOINTS as u64) as usize;
    let tip = Vec3::new(0.0, random.range(0.05, 0.5), 0.0);
    let mut arm = Chain::new(root, tip);
    for i in 0..joints {
        let model = match random.next_u64() % 3 {
            0 => JointModel::Adaptive,
            1 => JointModel::Ball,
            _ => JointModel::Hinge {
                axis: Vec3::new(random.range(-1.0, 1.0), random.range(-1.0, 1.0), 0.5),
            },
        };
        let bone = if i == 0 { 0.0 } else { random.range(0.0, 0.5) };
        let mut joint =
            Joint::new(Vec3::new(0.0, bone, 0.0), model).with_rotation(random.rotation());
        if random.next_u64().is_multiple_of(4) {
            joint.stiffness = random.range(0.0, 1.0);
        }
        arm = arm.with_joint(joint);
    }
    let mut arm = arm.build();
    for joint in arm.joints.iter_mut().skip(1) {
        if random.next_u64().is_multiple_of(5) {
            joint.frame = Affine3A::from_rotation_translation(
                random.rotation(),
                Vec3::new(0.0, random.range(0.0, 0.2), 0.0),
            );
        }
    }
    arm
}

/// Each joint's rotation, to the bit.
fn bits(skeleton: &Skeleton) -> Vec<[u32; 4]> {
    skeleton
        .joints
        .iter()
        .map(|j| j.rotation.to_array().map(f32::to_bits))
        .collect()
}

/// The compact path against the general loop on many random chains, goals and
/// settings: where the compact path solves, the rotations, the report and the
/// effector's errors are the general loop's to the bit; where it declines, the
/// skeleton is as it came.
#[test]
fn the_compact_path_is_the_general_loop_bit_for_bit() {
    let methods = [
        Method::default(),
        Method::COURSEWORK_DLS,
        Method::COURSEWORK_TRANSPOSE,
        Method::AdaptiveTranspose,
        Method::PSEUDO_INVERSE,
        Method::SDLS,
    ];
    let mut random = SplitMix64::new(24);
    let (mut compact, mut general) = (Solver::default(), Solver::default());
    let (mut solved, mut iterated, mut declined) = (0, 0, 0);
    for case in 0..20_000usize {
        let arm = chain(&mut random);
        // A pose the chain can take, a turn away (as a game's targets move) or
        // anywhere; and now and then a target beyond its reach.
        let mut posed = arm.clone();
        let turn = if case.is_multiple_of(2) { 0.05 } else { 3.0 };
        for joint in &mut posed.joints {
            let axis = random.rotation() * Vec3::X;
            joint.rotation = Quat::from_axis_angle(axis, random.range(0.0, turn)) * joint.rotation;
        }
        let mut target = posed.effector_position(0);
        if case.is_multiple_of(5) {
            let base = Vec3::from(arm.joints[0].frame.translation);
            target = base + (target - base) * random.range(1.0, 3.0);
        }
        let mut goal = Goal::position(target);
        if case.is_multiple_of(3) {
            let rotation = posed.effector_rotation(0);
            goal = goal.with_rotation(rotation, random.range(0.0, 1.0));
        }
        if case.is_multiple_of(7) {
            goal.position_weight = random.range(0.0, 2.0);
        }
        let settings = SolveSettings {
            method: methods[case % methods.len()],
            max_iterations: 1 + (random.next_u64() % 20) as u32,
            error_clamp: (case % 5 != 0).then_some(0.5),
            ..Default::default()
        };
        let mut fast = arm.clone();
        let Some(report) = compact.solve_compact(&mut fast, &[goal], &settings) else {
            declined += 1;
            assert_eq!(bits(&fast), bits(&arm), "case {case}: declined but moved");
            continue;
        };
        solved += 1;
        iterated += usize::from(report.iterations > 0);
        let mut slow = arm.clone();
        let expected = general
            .solve_general(&mut slow, &[goal], &settings)
            .unwrap();
        assert_eq!(bits(&fast), bits(&slow), "case {case}: rotations");
        assert_eq!(report, expected, "case {case}: report");
        let errors = |s: &Solver| -> Vec<(u32, u32)> {
            s.effector_errors()
                .map(|(d, a)| (d.to_bits(), a.to_bits()))
                .collect()
        };
        assert_eq!(errors(&compact), errors(&general), "case {case}: errors");
        assert_eq!(compact.initial_rotations(), general.initial_rotations());
    }
    // Both paths are exercised, and the compact one mostly iterates.
    // (Measured: 15,769 solved, 15,688 of them iterating; 4,231 declined.)
    assert!(
        solved > 15_000 && declined > 3_800,
        "{solved} solved, {declined} declined"
    );
    assert!(
        iterated > solved * 99 / 100,
        "{iterated} of {solved} iterated"
    );
}

/// A non-finite value anywhere in a joint (its translation, rotation, scale or frame;
/// NaN or either infinity) is declined, the skeleton left as it came, and the general
/// checks then name it: the compact path checks finiteness in the evaluated pose, not
/// value by value.
#[test]
fn a_non_finite_joint_value_is_left_to_the_general_checks() {
    let mut random = SplitMix64::new(25);
    let mut solver = Solver::default();
    for case in 0..2_000usize {
        let mut arm = chain(&mut random);
        let goal = Goal::position(arm.effector_position(0) + Vec3::new(0.0, 0.01, 0.0));
        let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY][case % 3];
        let n = arm.joints.len();
        let joint = &mut arm.joints[(random.next_u64() as usize) % n];
        let component = (random.next_u64() % 3) as usize;
        match (case / 3) % 5 {
            0 => joint.translation[component] = bad,
            1 => {
                let mut rotation = joint.rotation.to_array();
                rotation[(random.next_u64() % 4) as usize] = bad;
                joint.rotation = Quat::from_array(rotation);
            }
            2 => joint.scale[component] = bad,
            3 => joint.frame.matrix3.y_axis[component] = bad,
            _ => joint.frame.translation[component] = bad,
        }
        let given = arm.clone();
        let settings = SolveSettings::default();
        let mut fast = arm.clone();
        assert!(
            solver
                .solve_compact(&mut fast, &[goal], &settings)
                .is_none(),
            "case {case}: solved a non-finite joint"
        );
        assert_eq!(bits(&fast), bits(&given), "case {case}: declined but moved");
        assert!(
            solver.solve(&mut fast, &[goal], &settings).is_err(),
            "case {case}"
        );
    }
}
