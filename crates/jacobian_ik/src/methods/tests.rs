//! The unit tests of `methods`.

use super::*;
use nalgebra::{Matrix3, Vector3};

/// Flat 3-row columns.
fn jacobian(columns: &[[f64; 3]]) -> Vec<f64> {
    columns.iter().flatten().copied().collect()
}

fn apply(j: &[f64], d: &[f32]) -> Vector3<f64> {
    j.chunks_exact(3)
        .zip(d)
        .map(|(c, d)| Vector3::new(c[0], c[1], c[2]) * f64::from(*d))
        .sum()
}

fn gram(j: &[f64]) -> Matrix3<f64> {
    j.chunks_exact(3)
        .map(|c| {
            let c = Vector3::new(c[0], c[1], c[2]);
            c * c.transpose()
        })
        .sum()
}

#[test]
fn pseudo_inverse_solves_full_rank_systems_exactly() {
    let j = jacobian(&[
        [1.0, 0.2, 0.0],
        [0.0, 0.5, 0.1],
        [0.3, 0.0, 0.8],
        [0.1, 0.1, 0.1],
    ]);
    let e = [0.01, -0.02, 0.015];
    let mut d = vec![0.0; 4];
    assert!(Method::PSEUDO_INVERSE.step(&j, &e, &mut d));
    assert!((apply(&j, &d) - Vector3::from(e)).norm() < 1e-6);
    // Minimum norm: d lies in the row space of J, so it is J^T y for some y.
    let y = gram(&j).try_inverse().unwrap() * Vector3::from(e);
    for (k, c) in j.chunks_exact(3).enumerate() {
        let expected = Vector3::new(c[0], c[1], c[2]).dot(&y);
        assert!((f64::from(d[k]) - expected).abs() < 1e-5);
    }
}

#[test]
fn pseudo_inverse_drops_tiny_singular_values() {
    // Two nearly parallel columns: the tiny singular direction is cut off.
    let j = jacobian(&[[1.0, 0.0, 0.0], [1.0, 1e-5, 0.0]]);
    let mut d = vec![0.0; 2];
    assert!(Method::PSEUDO_INVERSE.step(&j, &[0.0, 0.01, 0.0], &mut d));
    assert!(d.iter().all(|d| d.abs() < 1e-3), "{d:?}");
}

#[test]
fn damped_least_squares_matches_the_svd_formula() {
    let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1], [0.2, 0.0, 0.25]]);
    let e = Vector3::new(0.05, -0.02, 0.03);
    let lambda = 0.1f64;
    let mut d = vec![0.0; 3];
    assert!(Method::DampedLeastSquares { lambda: 0.1 }.step(&j, e.as_slice(), &mut d));
    // sum_i s_i / (s_i^2 + lambda^2) (u_i . e) v_i with v_i = J^T u_i / s_i.
    let eigen = gram(&j).symmetric_eigen();
    for (k, c) in j.chunks_exact(3).enumerate() {
        let c = Vector3::new(c[0], c[1], c[2]);
        let expected: f64 = (0..3)
            .map(|i| {
                let s = eigen.eigenvalues[i].sqrt();
                let u = eigen.eigenvectors.column(i);
                s / (s * s + lambda * lambda) * u.dot(&e) * c.dot(&u) / s
            })
            .sum();
        assert!(
            (f64::from(d[k]) - expected).abs() < 1e-5,
            "{} vs {expected}",
            d[k]
        );
    }
}

#[test]
fn adaptive_transpose_minimises_along_the_gradient() {
    let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1]]);
    let e = Vector3::new(0.05, -0.02, 0.03);
    let mut d = vec![0.0; 2];
    assert!(Method::AdaptiveTranspose.step(&j, e.as_slice(), &mut d));
    // The residual after the step is orthogonal to the achieved motion J d.
    let moved = apply(&j, &d);
    assert!((e - moved).dot(&moved).abs() < 1e-7);
}

#[test]
fn selectively_damped_steps_are_bounded() {
    let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1], [1e-4, 0.0, 1e-4]]);
    let mut d = vec![0.0; 3];
    assert!(Method::SDLS.step(&j, &[5.0, -3.0, 4.0], &mut d));
    assert!(d.iter().all(|d| d.abs() <= PI / 4.0), "{d:?}");
    // And it reduces a small error like a Newton step.
    let e = Vector3::new(1e-3, -2e-3, 5e-4);
    let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1], [0.2, 0.0, 0.25]]);
    assert!(Method::SDLS.step(&j, e.as_slice(), &mut d));
    assert!((apply(&j, &d) - e).norm() < 0.05 * e.norm());
}

#[test]
fn fixed_and_heap_row_counts_give_the_same_steps() {
    // One effector's three rows, padded with zero rows of other effectors: 30 rows
    // take the heap path, 9 the stack path; both agree with the 3-row step.
    let j = jacobian(&[
        [0.3, 0.1, 0.0],
        [0.0, 0.2, 0.1],
        [0.2, 0.0, 0.25],
        [0.05, -0.1, 0.02],
    ]);
    let padded = |values: &[f64], rows: usize| -> Vec<f64> {
        values
            .chunks_exact(3)
            .flat_map(|c| {
                let mut column = vec![0.0; rows];
                column[rows - 3..].copy_from_slice(c);
                column
            })
            .collect()
    };
    for e in [[0.05, -0.02, 0.03], [2.0, 1.0, -3.0]] {
        for method in [
            Method::COURSEWORK_TRANSPOSE,
            Method::AdaptiveTranspose,
            Method::PSEUDO_INVERSE,
            Method::COURSEWORK_DLS,
            Method::LEVENBERG_MARQUARDT,
            Method::SDLS,
        ] {
            let mut three = vec![0.0; 4];
            assert!(method.step(&j, &e, &mut three));
            for rows in [9, 30] {
                let mut many = vec![0.0; 4];
                assert!(method.step(&padded(&j, rows), &padded(&e, rows), &mut many));
                for (a, b) in three.iter().zip(&many) {
                    assert!(
                        (a - b).abs() < 1e-5 * (1.0 + a.abs()),
                        "{method:?}, {rows} rows: {three:?} vs {many:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn the_two_bone_refinement_steps_as_levenberg_marquardt() {
    let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1], [0.2, 0.0, 0.25]]);
    let e = [0.05, -0.02, 0.03];
    let (mut two_bone, mut lm) = (vec![0.0; 3], vec![0.0; 3]);
    assert!(Method::TWO_BONE.step(&j, &e, &mut two_bone));
    assert!(Method::LEVENBERG_MARQUARDT.step(&j, &e, &mut lm));
    assert_eq!(two_bone, lm);
    assert_eq!(
        Method::TWO_BONE.for_reach(0.35),
        Method::LEVENBERG_MARQUARDT.for_reach(0.35)
    );
}

#[test]
fn non_finite_input_gives_no_step() {
    let j = jacobian(&[[0.3, 0.1, f64::NAN]]);
    let mut d = vec![0.0; 1];
    assert!(!Method::LEVENBERG_MARQUARDT.step(&j, &[0.1, 0.0, 0.0], &mut d));
}

#[test]
fn parameters_are_validated() {
    for bad in [
        Method::JacobianTranspose { alpha: 0.0 },
        Method::JacobianTranspose { alpha: f32::NAN },
        Method::DampedLeastSquares { lambda: -0.1 },
        Method::DampedLeastSquares {
            lambda: f32::INFINITY,
        },
        Method::PseudoInverse { threshold: 1.5 },
        Method::SelectivelyDamped { gamma_max: 0.0 },
        Method::LevenbergMarquardt { bias: 0.0 },
        Method::TwoBone {
            soft: 1.0,
            stretch: 0.0,
        },
        Method::TwoBone {
            soft: -0.1,
            stretch: 0.0,
        },
        Method::TwoBone {
            soft: f32::NAN,
            stretch: 0.0,
        },
        Method::TwoBone {
            soft: 0.0,
            stretch: -0.01,
        },
        Method::TwoBone {
            soft: 0.0,
            stretch: 10.5,
        },
        Method::TwoBone {
            soft: 0.0,
            stretch: f32::INFINITY,
        },
        Method::TwoBone {
            soft: 0.0,
            stretch: f32::NAN,
        },
    ] {
        assert!(
            matches!(bad.validate(), Err(IkError::InvalidParameter { .. })),
            "{bad:?}"
        );
    }
    for good in [
        Method::COURSEWORK_TRANSPOSE,
        Method::COURSEWORK_DLS,
        Method::PSEUDO_INVERSE,
        Method::SDLS,
        Method::AdaptiveTranspose,
        Method::LEVENBERG_MARQUARDT,
        Method::TWO_BONE,
        Method::TwoBone {
            soft: 0.99,
            stretch: 10.0,
        },
    ] {
        assert_eq!(good.validate(), Ok(()));
    }
}

/// The unrolled three-row step of the damped methods against the general one on random
/// columns (some entries exactly zero, which the Gram matrix skips), errors and
/// dampings: the same steps to the bit, and the same verdicts on bad input.
#[cfg(feature = "rigs")]
#[test]
fn the_unrolled_damped_step_is_the_general_one_bit_for_bit() {
    let mut random = crate::rigs::SplitMix64::new(7);
    let value = |random: &mut crate::rigs::SplitMix64| match random.next_u64() % 8 {
        0 => 0.0,
        1 => -0.0,
        2 => f64::from(random.range(-1e-4, 1e-4)),
        _ => f64::from(random.range(-2.0, 2.0)),
    };
    let mut unrolled_steps = 0;
    for case in 0..20_000 {
        let columns = 1 + (random.next_u64() % 8) as usize;
        let mut j: Vec<f64> = (0..3 * columns).map(|_| value(&mut random)).collect();
        let mut e = [0.0; 3].map(|_| value(&mut random));
        match case % 100 {
            0 => j[0] = f64::NAN,
            1 => e[2] = f64::INFINITY,
            _ => {}
        }
        let damping = random.range(1e-6, 1.0);
        for step in [
            Step::DampedLeastSquares { lambda: damping },
            Step::LevenbergMarquardt { bias: damping },
        ] {
            let mut unrolled = vec![0.0f32; columns];
            let mut general = vec![0.0f32; columns];
            let done = step.damped_three(&j, e, &mut unrolled);
            assert_eq!(
                done,
                Some(step.step_rows(Const::<3>, &j, &e, &mut general)),
                "case {case}, {step:?}"
            );
            let bits = |d: &[f32]| d.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&unrolled), bits(&general), "case {case}, {step:?}");
            unrolled_steps += usize::from(done == Some(true));
        }
    }
    // Nearly every case steps (the bad inputs are 2%).
    assert!(unrolled_steps > 39_000, "{unrolled_steps}");
    // The other methods are the general step's.
    assert_eq!(
        Step::AdaptiveTranspose.damped_three(&[1.0; 3], [1.0; 3], &mut [0.0]),
        None
    );
}
