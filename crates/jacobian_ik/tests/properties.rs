//! Property tests over random chains and targets: the solver never panics, never writes
//! a non-finite rotation, never changes a bone, and never ends farther from the target
//! than it started.

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::{
    Chain, Goal, Joint, JointModel, Method, Skeleton, SolveOutcome, SolveSettings, Solver,
};
use proptest::prelude::*;

fn vec3(range: f32) -> impl Strategy<Value = Vec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn rotation() -> impl Strategy<Value = Quat> {
    (vec3(1.0), -3.1f32..3.1).prop_map(|(axis, angle)| {
        Quat::from_axis_angle(axis.try_normalize().unwrap_or(Vec3::Y), angle)
    })
}

fn model() -> impl Strategy<Value = JointModel> {
    prop_oneof![
        Just(JointModel::Adaptive),
        Just(JointModel::Ball),
        vec3(1.0).prop_map(|axis| JointModel::Hinge {
            axis: axis.try_normalize().unwrap_or(Vec3::X)
        }),
    ]
}

fn joint() -> impl Strategy<Value = Joint> {
    (
        vec3(0.5),
        rotation(),
        model(),
        prop::bool::weighted(0.2),
        vec3(1.0),
    )
        .prop_map(|(translation, rotation, model, scaled, scale)| {
            let joint = Joint::new(translation, model).with_rotation(rotation);
            if scaled {
                joint.with_scale(scale.abs() + Vec3::splat(0.2))
            } else {
                joint
            }
        })
}

fn chain() -> impl Strategy<Value = Skeleton> {
    (
        prop::collection::vec(joint(), 1..8),
        vec3(0.3),
        vec3(2.0),
        rotation(),
        0.1f32..3.0,
    )
        .prop_map(|(joints, effector, origin, rotation, scale)| {
            let base =
                Affine3A::from_scale_rotation_translation(Vec3::splat(scale), rotation, origin);
            joints
                .into_iter()
                .fold(
                    Chain::new(base, effector + Vec3::X * 0.05),
                    Chain::with_joint,
                )
                .with_effector_rotation(Quat::IDENTITY)
                .build()
        })
}

fn method() -> impl Strategy<Value = Method> {
    prop_oneof![
        (0.01f32..5.0).prop_map(|alpha| Method::JacobianTranspose { alpha }),
        Just(Method::AdaptiveTranspose),
        (1e-4f32..0.5).prop_map(|threshold| Method::PseudoInverse { threshold }),
        (1e-3f32..1.0).prop_map(|lambda| Method::DampedLeastSquares { lambda }),
        (1e-3f32..0.5).prop_map(|bias| Method::LevenbergMarquardt { bias }),
        (0.05f32..3.0).prop_map(|gamma_max| Method::SelectivelyDamped { gamma_max }),
    ]
}

fn bone_lengths(chain: &Skeleton) -> Vec<f32> {
    // The joints, then the effector.
    let mut points = chain.joint_positions();
    points.push(chain.effector_position(0));
    points.windows(2).map(|w| w[0].distance(w[1])).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn solving_is_safe(chain in chain(), target in vec3(4.0), method in method(), iterations in 1u32..40) {
        let settings = SolveSettings { method, max_iterations: iterations, ..SolveSettings::default() };
        let before = bone_lengths(&chain);
        let start_error = chain.effector_position(0).distance(target);
        let mut solved = chain.clone();
        match Solver::default().solve(&mut solved, &[Goal::position(target)], &settings) {
            Ok(report) => {
                for joint in &solved.joints {
                    prop_assert!(joint.rotation.is_finite());
                    prop_assert!(joint.rotation.is_normalized());
                }
                for (joint, original) in solved.joints.iter().zip(&chain.joints) {
                    prop_assert_eq!(joint.translation, original.translation);
                    prop_assert_eq!(joint.scale, original.scale);
                }
                // World bone lengths are invariant unless a joint scales non-uniformly
                // (rotating inside a stretched frame legitimately shears the children).
                let uniform = chain.joints.iter().all(|j| (j.scale - Vec3::splat(j.scale.x)).abs().max_element() < 1e-6);
                if uniform {
                    for (a, b) in bone_lengths(&solved).iter().zip(&before) {
                        prop_assert!((a - b).abs() <= 1e-4 * b.max(1.0), "bone {} -> {}", b, a);
                    }
                }
                prop_assert!(report.error.is_finite());
                prop_assert!(report.error <= start_error * (1.0 + 1e-5) + 1e-6);
                prop_assert!(report.iterations <= iterations);
            }
            Err(error) => {
                // Rejected chains (e.g. an effector on the tip joint) are left untouched.
                prop_assert_eq!(&solved, &chain, "{}", error);
            }
        }
    }

    #[test]
    fn bad_targets_are_rejected_and_leave_the_chain(chain in chain(), bad in prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)]) {
        let mut solved = chain.clone();
        let result = Solver::default().solve(&mut solved, &[Goal::position(Vec3::new(0.0, bad, 0.0))], &SolveSettings::default());
        prop_assert_eq!(result, Err(jacobian_ik::IkError::NonFiniteTarget));
        prop_assert_eq!(solved, chain);
    }
}

/// A straight chain of `joints` ball or adaptive joints `link` metres apart along
/// `direction`, its second joint bent by `bend` radians, its base at `origin`.
fn straight_chain(
    joints: usize,
    link: f32,
    direction: Vec3,
    bend: f32,
    model: JointModel,
    origin: Vec3,
) -> Skeleton {
    let across = direction.any_orthonormal_vector();
    (0..joints)
        .fold(
            Chain::new(Affine3A::from_translation(origin), direction * link),
            |chain, i| {
                let offset = if i == 0 { Vec3::ZERO } else { direction * link };
                let rotation = if i == 1 {
                    Quat::from_axis_angle(across, bend)
                } else {
                    Quat::IDENTITY
                };
                chain.with_joint(Joint::new(offset, model).with_rotation(rotation))
            },
        )
        .build()
}

fn unit_vector() -> impl Strategy<Value = Vec3> {
    vec3(1.0).prop_map(|v| v.try_normalize().unwrap_or(Vec3::Y))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Straight and nearly straight limbs, 1 cm to 3 m bones, at the origin or up to
    /// 100 km from it, reach targets on their own line and on their joints.
    #[test]
    fn straight_limbs_reach_targets_on_their_line(
        joints in 2usize..6,
        link_exponent in -2.0f32..0.5,
        direction in unit_vector(),
        bend in prop_oneof![Just(0.0f32), Just(1e-4), Just(1e-3)],
        adaptive in any::<bool>(),
        distance in prop_oneof![Just(0.0f32), Just(1e3), Just(1e4), Just(1e5)],
        away in unit_vector(),
        on_joint in any::<bool>(),
        fraction in 0.05f32..0.95,
        joint in 1usize..6,
        method in prop_oneof![
            Just(Method::LEVENBERG_MARQUARDT),
            Just(Method::COURSEWORK_DLS),
            Just(Method::PSEUDO_INVERSE),
            Just(Method::SDLS),
        ],
    ) {
        let link = 10f32.powf(link_exponent);
        let model = if adaptive { JointModel::Adaptive } else { JointModel::Ball };
        let origin = away * distance;
        let rest = straight_chain(joints, link, direction, bend, model, origin);
        let reach = link * joints as f32;
        let along = if on_joint { link * joint.min(joints - 1) as f32 } else { fraction * reach };
        let target = origin + direction * along;
        // Far from the origin the target's coordinates round (by 8 mm at 100 km): one
        // that rounds out of a small limb's reach is not a target on its line.
        let rounded = (target.as_dvec3() - rest.joints[0].frame.translation.as_dvec3()).length();
        prop_assume!(rounded < f64::from(reach) * 0.999);
        let settings = SolveSettings {
            method,
            max_iterations: 100,
            tolerance: 1e-3 * link,
            ..SolveSettings::default()
        };
        let mut chain = rest.clone();
        let mut solver = Solver::default();
        let mut outcome = SolveOutcome::Moving;
        for _ in 0..5 {
            let report = solver.solve(&mut chain, &[Goal::position(target)], &settings).unwrap();
            prop_assert_ne!(report.outcome, SolveOutcome::Stalled, "{:?}", report);
            outcome = report.outcome;
            if outcome == SolveOutcome::Converged {
                break;
            }
        }
        prop_assert_eq!(outcome, SolveOutcome::Converged);
    }

    /// Mirrored bases, joints whose quaternions are off unit length, and solves that
    /// tell the truth: the reported error is the real distance, and a converged solve
    /// is within the tolerance.
    #[test]
    fn mirrored_and_unnormalised_chains_solve_safely_and_truthfully(
        chain in chain(),
        mirror in 0usize..4,
        stretch in 0.9f32..1.1,
        target in vec3(4.0),
        method in method(),
    ) {
        let mut chain = chain;
        if mirror < 3 {
            let mut flip = Vec3::ONE;
            flip[mirror] = -1.0;
            chain.joints[0].frame *= Affine3A::from_scale(flip);
        }
        for joint in &mut chain.joints {
            joint.rotation *= stretch;
        }
        let settings = SolveSettings { method, max_iterations: 30, ..SolveSettings::default() };
        let mut solved = chain.clone();
        match Solver::default().solve(&mut solved, &[Goal::position(target)], &settings) {
            Ok(report) => {
                for joint in &solved.joints {
                    prop_assert!(joint.rotation.is_finite() && joint.rotation.is_normalized());
                }
                let reached = solved.effector_position(0).distance(target);
                prop_assert!((reached - report.error).abs() <= 1e-4 * reached.max(1.0));
                if report.outcome == SolveOutcome::Converged {
                    prop_assert!(reached <= settings.tolerance * 1.001 + 1e-6);
                }
            }
            Err(error) => prop_assert_eq!(&solved, &chain, "{}", error),
        }
    }

    /// A base collapsed to zero scale on some axis is rejected, the chain untouched.
    #[test]
    fn collapsed_bases_are_rejected(chain in chain(), axis in 0usize..3) {
        let mut collapsed = chain;
        let mut scale = Vec3::ONE;
        scale[axis] = 0.0;
        collapsed.joints[0].frame *= Affine3A::from_scale(scale);
        let mut solved = collapsed.clone();
        let result = Solver::default().solve(&mut solved, &[Goal::position(Vec3::ONE)], &SolveSettings::default());
        prop_assert_eq!(result, Err(jacobian_ik::IkError::DegenerateScale { joint: 0 }));
        prop_assert_eq!(solved, collapsed);
    }
}
