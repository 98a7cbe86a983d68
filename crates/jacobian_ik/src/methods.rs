//! Step methods: joint angle changes `d` from the Jacobian `J` and the error `e`.
//!
//! All methods work through the 3x3 matrix `G = J J^T` (position goals have three
//! rows), so one iteration costs O(joints) whatever the method: for the SVD-based
//! methods, the SVD `J = U S V^T` gives `G = U S^2 U^T`, so nalgebra's symmetric
//! eigendecomposition of `G` yields `U` and `S` (without squaring `G` again, as a general
//! SVD of `G` would), and each right singular vector is `v_i = J^T u_i / s_i`.

use core::f32::consts::PI;

use glam::{DVec3, Vec3A};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, DimDiff, DimSub, Matrix3, OMatrix, OVector, U1, Vector3};

use crate::IkError;
use crate::jacobian::Jacobian;

/// How the solver turns the Jacobian and the error into joint angle changes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Jacobian transpose with a fixed factor: `d = alpha J^T e`
    /// (radians per square metre). Cheap, but `alpha` must be tuned to the chain's size.
    JacobianTranspose {
        /// Step factor, > 0.
        alpha: f32,
    },
    /// Jacobian transpose with Buss's adaptive factor
    /// `alpha = <e, J J^T e> / <J J^T e, J J^T e>` (Buss 2004, eq. 7): no tuning.
    AdaptiveTranspose,
    /// Pseudo-inverse by SVD: `d = sum (u_i . e) / s_i v_i` over the singular values
    /// above `threshold * s_max` (relative, so independent of the chain's size).
    PseudoInverse {
        /// Relative singular value cut-off, in (0, 1).
        threshold: f32,
    },
    /// Damped least squares: `d = J^T (J J^T + lambda^2 I)^-1 e` (Buss 2004, eq. 10),
    /// solved with a 3x3 Cholesky factorisation.
    DampedLeastSquares {
        /// Damping in metres, > 0. Larger is steadier near singularities, but slower.
        lambda: f32,
    },
    /// Levenberg-Marquardt with error-dependent damping (Sugihara 2011):
    /// damped least squares with `lambda^2 = |e|^2 / 2 + bias^2`, strong far from the
    /// target and vanishing near it, so it converges fast even at the edge of reach.
    LevenbergMarquardt {
        /// Damping that remains at zero error, in metres, > 0.
        bias: f32,
    },
    /// Selectively damped least squares (Buss & Kim 2005): each singular direction is
    /// damped by how far its step would move the effector, with `gamma_max` the largest
    /// joint change per iteration (radians).
    SelectivelyDamped {
        /// Largest angle change per singular direction, in radians, in (0, pi].
        gamma_max: f32,
    },
}

impl Default for Method {
    /// [`Method::LEVENBERG_MARQUARDT`]: the fastest to converge on the tested arms.
    fn default() -> Self {
        Method::LEVENBERG_MARQUARDT
    }
}

impl Method {
    /// The coursework's recommended transpose factor: 16, which its code applied in
    /// degrees, so `16 * pi / 180` here.
    pub const COURSEWORK_TRANSPOSE: Method = Method::JacobianTranspose {
        alpha: 16.0 * PI / 180.0,
    };
    /// The coursework's recommended damped least squares: `lambda = 0.1` m.
    pub const COURSEWORK_DLS: Method = Method::DampedLeastSquares { lambda: 0.1 };
    /// Pseudo-inverse with a relative cut-off of 1e-2.
    pub const PSEUDO_INVERSE: Method = Method::PseudoInverse { threshold: 1e-2 };
    /// Levenberg-Marquardt with a 1 cm damping floor.
    pub const LEVENBERG_MARQUARDT: Method = Method::LevenbergMarquardt { bias: 0.01 };
    /// Selectively damped least squares with Buss & Kim's `gamma_max = pi / 4`.
    pub const SDLS: Method = Method::SelectivelyDamped {
        gamma_max: PI / 4.0,
    };

    /// Checks the method's parameters.
    pub fn validate(&self) -> Result<(), IkError> {
        let positive = |name, value: f32| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(IkError::InvalidParameter {
                    name,
                    requirement: "finite and greater than 0",
                })
            }
        };
        match *self {
            Method::JacobianTranspose { alpha } => positive("alpha", alpha),
            Method::AdaptiveTranspose => Ok(()),
            Method::PseudoInverse { threshold } => {
                if threshold > 0.0 && threshold < 1.0 {
                    Ok(())
                } else {
                    Err(IkError::InvalidParameter {
                        name: "threshold",
                        requirement: "between 0 and 1 (exclusive)",
                    })
                }
            }
            Method::DampedLeastSquares { lambda } => positive("lambda", lambda),
            Method::LevenbergMarquardt { bias } => positive("bias", bias),
            Method::SelectivelyDamped { gamma_max } => {
                if gamma_max > 0.0 && gamma_max <= PI {
                    Ok(())
                } else {
                    Err(IkError::InvalidParameter {
                        name: "gamma_max",
                        requirement: "in (0, pi] radians",
                    })
                }
            }
        }
    }

    /// Writes the joint angle changes for `jacobian` and `error` into `delta` (one per
    /// column). Returns `false` when no finite step exists.
    pub(crate) fn step(&self, jacobian: &Jacobian, error: Vec3A, delta: &mut [f32]) -> bool {
        let columns = &jacobian.column;
        if !(error.is_finite() && columns.iter().all(|c| c.is_finite())) {
            return false;
        }
        let e = to_f64(error);
        match *self {
            Method::JacobianTranspose { alpha } => {
                for (d, c) in delta.iter_mut().zip(columns) {
                    *d = alpha * c.dot(error);
                }
            }
            Method::AdaptiveTranspose => {
                // J J^T e = sum_k c_k (c_k . e)
                let mut jjte = DVec3::ZERO;
                for c in columns {
                    let c = to_f64(*c);
                    jjte += c * c.dot(e);
                }
                let denominator = jjte.length_squared();
                let alpha = (e.dot(jjte) / denominator) as f32;
                if !alpha.is_finite() {
                    // J J^T e vanishes: no descent direction along the gradient.
                    delta.fill(0.0);
                    return true;
                }
                for (d, c) in delta.iter_mut().zip(columns) {
                    *d = alpha * c.dot(error);
                }
            }
            Method::PseudoInverse { threshold } => {
                // d = J^T U S^-2 U^T e over the kept singular values.
                let Some((u, s)) = singular_triples(columns) else {
                    // The decomposition did not converge (never seen): a lightly
                    // damped solve is the closest well-defined step.
                    let g = gram(columns);
                    let damping = f64::from(threshold).powi(2) * g.trace();
                    return damped(columns, e, damping, delta);
                };
                let cutoff = f64::from(threshold) * s[0];
                let mut y = DVec3::ZERO;
                for i in 0..3 {
                    if s[i] > cutoff && s[i] > 0.0 {
                        y += u[i] * (u[i].dot(e) / (s[i] * s[i]));
                    }
                }
                transpose_times(columns, y, delta);
            }
            Method::DampedLeastSquares { lambda } => {
                let damping = f64::from(lambda) * f64::from(lambda);
                if !damped(columns, e, damping, delta) {
                    return false;
                }
            }
            Method::LevenbergMarquardt { bias } => {
                let damping = 0.5 * e.length_squared() + f64::from(bias) * f64::from(bias);
                if !damped(columns, e, damping, delta) {
                    return false;
                }
            }
            Method::SelectivelyDamped { gamma_max } => {
                selectively_damped(columns, e, f64::from(gamma_max), delta);
            }
        }
        delta.iter().all(|d| d.is_finite())
    }
}

impl Method {
    /// The same methods for any number of rows in blocks of three (a position and an
    /// orientation block per effector): `columns` are the weighted Jacobian columns and
    /// `e` the weighted error, with six rows for one oriented effector and a dynamic
    /// number for several effectors. The 3-row [`Method::step`] is the same arithmetic
    /// on one position block; a test checks that both agree when the other rows are zero.
    pub(crate) fn step_rows<R>(
        &self,
        columns: &[OVector<f64, R>],
        e: &OVector<f64, R>,
        delta: &mut [f32],
    ) -> bool
    where
        R: DimSub<U1>,
        DefaultAllocator: Allocator<R> + Allocator<R, R> + Allocator<DimDiff<R, U1>>,
    {
        if !(e.iter().all(|x| x.is_finite())
            && columns.iter().all(|c| c.iter().all(|x| x.is_finite())))
        {
            return false;
        }
        let transpose_times = |y: &OVector<f64, R>, delta: &mut [f32]| {
            for (d, c) in delta.iter_mut().zip(columns) {
                *d = c.dot(y) as f32;
            }
        };
        match *self {
            Method::JacobianTranspose { alpha } => {
                transpose_times(&(e * f64::from(alpha)), delta);
            }
            Method::AdaptiveTranspose => {
                let mut jjte = e.clone_owned() * 0.0;
                for c in columns {
                    jjte += c * c.dot(e);
                }
                let alpha = e.dot(&jjte) / jjte.norm_squared();
                if !alpha.is_finite() {
                    delta.fill(0.0);
                    return true;
                }
                transpose_times(&(e * alpha), delta);
            }
            Method::PseudoInverse { threshold } => {
                let g = gram_rows(columns, e);
                let trace = g.trace();
                let Some(eigen) = g.try_symmetric_eigen(f64::EPSILON, 1000) else {
                    let damping = f64::from(threshold).powi(2) * trace;
                    return damped_rows(columns, e, damping, delta);
                };
                let s_max = eigen.eigenvalues.max().max(0.0).sqrt();
                let cutoff = f64::from(threshold) * s_max;
                let mut y = e.clone_owned() * 0.0;
                for i in 0..e.nrows() {
                    let s = eigen.eigenvalues[i].max(0.0).sqrt();
                    if s > cutoff && s > 0.0 {
                        let u = eigen.eigenvectors.column(i);
                        y += u * (u.dot(e) / (s * s));
                    }
                }
                transpose_times(&y, delta);
            }
            Method::DampedLeastSquares { lambda } => {
                let damping = f64::from(lambda) * f64::from(lambda);
                if !damped_rows(columns, e, damping, delta) {
                    return false;
                }
            }
            Method::LevenbergMarquardt { bias } => {
                let damping = 0.5 * e.norm_squared() + f64::from(bias) * f64::from(bias);
                if !damped_rows(columns, e, damping, delta) {
                    return false;
                }
            }
            Method::SelectivelyDamped { gamma_max } => {
                selectively_damped_rows(columns, e, f64::from(gamma_max), delta);
            }
        }
        delta.iter().all(|d| d.is_finite())
    }
}

/// `G = J J^T` for the rows of `e`.
fn gram_rows<R>(columns: &[OVector<f64, R>], e: &OVector<f64, R>) -> OMatrix<f64, R, R>
where
    R: DimSub<U1>,
    DefaultAllocator: Allocator<R> + Allocator<R, R>,
{
    let rows = e.shape_generic().0;
    let mut g = OMatrix::<f64, R, R>::zeros_generic(rows, rows);
    for c in columns {
        g.ger(1.0, c, c, 1.0);
    }
    g
}

/// `delta = J^T (J J^T + damping I)^-1 e` for the rows of `e`, by Cholesky.
fn damped_rows<R>(
    columns: &[OVector<f64, R>],
    e: &OVector<f64, R>,
    damping: f64,
    delta: &mut [f32],
) -> bool
where
    R: DimSub<U1>,
    DefaultAllocator: Allocator<R> + Allocator<R, R>,
{
    let mut g = gram_rows(columns, e);
    let damping = damping.max(1e-12 * g.trace()).max(f64::MIN_POSITIVE);
    for i in 0..e.nrows() {
        g[(i, i)] += damping;
    }
    let Some(cholesky) = g.cholesky() else {
        return false;
    };
    let y = cholesky.solve(e);
    for (d, c) in delta.iter_mut().zip(columns) {
        *d = c.dot(&y) as f32;
    }
    true
}

/// Sum of the lengths of the 3-row blocks of `v` (Buss & Kim's `N_i` and `rho_j` for
/// several goal blocks).
fn block_norms<R>(v: &OVector<f64, R>) -> f64
where
    R: DimSub<U1>,
    DefaultAllocator: Allocator<R>,
{
    (0..v.nrows() / 3)
        .map(|b| v.fixed_rows::<3>(3 * b).norm())
        .sum()
}

/// Selectively damped least squares (Buss & Kim 2005) for several goal blocks:
/// `N_i = sum_b |u_i,b|`, `M_i = (1/s_i) sum_j |v_ji| rho_j`, `rho_j = sum_b |c_j,b|`.
fn selectively_damped_rows<R>(
    columns: &[OVector<f64, R>],
    e: &OVector<f64, R>,
    gamma_max: f64,
    delta: &mut [f32],
) where
    R: DimSub<U1>,
    DefaultAllocator: Allocator<R> + Allocator<R, R> + Allocator<DimDiff<R, U1>>,
{
    delta.fill(0.0);
    let Some(eigen) = gram_rows(columns, e).try_symmetric_eigen(f64::EPSILON, 1000) else {
        return;
    };
    let s_max = eigen.eigenvalues.max().max(0.0).sqrt();
    let floor = 1e-6 * s_max;
    for i in 0..e.nrows() {
        let s = eigen.eigenvalues[i].max(0.0).sqrt();
        if !(s > floor && s > 1e-10) {
            continue;
        }
        let u: OVector<f64, R> = eigen.eigenvectors.column(i).into_owned();
        let alpha = u.dot(e);
        let n = block_norms(&u);
        let mut m = 0.0;
        let mut v_max: f64 = 0.0;
        for c in columns {
            let v = c.dot(&u) / s;
            m += v.abs() * block_norms(c);
            v_max = v_max.max(v.abs());
        }
        m /= s;
        let gamma = if m > n { gamma_max * n / m } else { gamma_max };
        let phi_scale = alpha / s;
        let phi_max = phi_scale.abs() * v_max;
        let scale = phi_scale * gamma / (gamma + phi_max) / s;
        for (d, c) in delta.iter_mut().zip(columns) {
            *d += (scale * c.dot(&u)) as f32;
        }
    }
    let largest = delta.iter().fold(0.0f32, |m, d| m.max(d.abs()));
    let gamma_max = gamma_max as f32;
    if largest > gamma_max {
        let shrink = gamma_max / (gamma_max + largest);
        delta.iter_mut().for_each(|d| *d *= shrink);
    }
}

#[inline]
fn to_f64(v: Vec3A) -> DVec3 {
    DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// `G = J J^T = sum_k c_k c_k^T`, accumulated in f64.
fn gram(columns: &[Vec3A]) -> Matrix3<f64> {
    let mut g = Matrix3::zeros();
    for c in columns {
        let c = to_f64(*c);
        let v = Vector3::new(c.x, c.y, c.z);
        g += v * v.transpose();
    }
    g
}

/// `delta = J^T (J J^T + damping I)^-1 e`, by Cholesky.
fn damped(columns: &[Vec3A], e: DVec3, damping: f64, delta: &mut [f32]) -> bool {
    let mut g = gram(columns);
    // A floor relative to the matrix keeps the factorisation defined for any damping.
    let damping = damping.max(1e-12 * g.trace()).max(f64::MIN_POSITIVE);
    for i in 0..3 {
        g[(i, i)] += damping;
    }
    let Some(cholesky) = g.cholesky() else {
        return false;
    };
    let y = cholesky.solve(&Vector3::new(e.x, e.y, e.z));
    transpose_times(columns, DVec3::new(y.x, y.y, y.z), delta);
    true
}

/// `delta = J^T y`.
#[inline]
fn transpose_times(columns: &[Vec3A], y: DVec3, delta: &mut [f32]) {
    for (d, c) in delta.iter_mut().zip(columns) {
        *d = to_f64(*c).dot(y) as f32;
    }
}

/// Left singular vectors `u_i` and singular values `s_i` of `J` (largest first), from
/// the symmetric eigendecomposition `J J^T = U S^2 U^T`.
fn singular_triples(columns: &[Vec3A]) -> Option<([DVec3; 3], [f64; 3])> {
    let eigen = gram(columns).try_symmetric_eigen(f64::EPSILON, 1000)?;
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let mut vectors = [DVec3::ZERO; 3];
    let mut values = [0.0; 3];
    for (slot, &i) in order.iter().enumerate() {
        let column = eigen.eigenvectors.column(i);
        vectors[slot] = DVec3::new(column[0], column[1], column[2]);
        values[slot] = eigen.eigenvalues[i].max(0.0).sqrt();
    }
    values
        .iter()
        .all(|s| s.is_finite())
        .then_some((vectors, values))
}

/// Buss & Kim 2005, "Selectively damped least squares for inverse kinematics", with one
/// end effector: `N_i = |u_i| = 1`, `M_i = (1/s_i) sum_j |v_ji| |c_j|`.
fn selectively_damped(columns: &[Vec3A], e: DVec3, gamma_max: f64, delta: &mut [f32]) {
    delta.fill(0.0);
    let Some((u, s)) = singular_triples(columns) else {
        return;
    };
    // Singular values below this are noise: the columns are f32.
    let floor = 1e-6 * s[0];
    for i in 0..3 {
        if !(s[i] > floor && s[i] > 1e-10) {
            continue;
        }
        let alpha = u[i].dot(e);
        // v_ji = (c_j . u_i) / s_i; M_i = (1/s_i) sum_j |v_ji| |c_j|.
        let mut m = 0.0;
        let mut v_max: f64 = 0.0;
        for c in columns {
            let c = to_f64(*c);
            let v = c.dot(u[i]) / s[i];
            m += v.abs() * c.length();
            v_max = v_max.max(v.abs());
        }
        m /= s[i];
        let gamma = if m > 1.0 { gamma_max / m } else { gamma_max };
        // phi_i = (alpha_i / s_i) v_i, scaled by gamma_i / (gamma_i + max|phi_i|).
        let phi_scale = alpha / s[i];
        let phi_max = phi_scale.abs() * v_max;
        let scale = phi_scale * gamma / (gamma + phi_max) / s[i];
        for (d, c) in delta.iter_mut().zip(columns) {
            *d += (scale * to_f64(*c).dot(u[i])) as f32;
        }
    }
    let largest = delta.iter().fold(0.0f32, |m, d| m.max(d.abs()));
    let gamma_max = gamma_max as f32;
    if largest > gamma_max {
        let shrink = gamma_max / (gamma_max + largest);
        delta.iter_mut().for_each(|d| *d *= shrink);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DVector, Vector6};

    fn jacobian(columns: &[[f32; 3]]) -> Jacobian {
        Jacobian {
            joint: (0..columns.len()).collect(),
            axis: core::iter::repeat_n(Vec3A::X, columns.len()).collect(),
            column: columns.iter().map(|c| Vec3A::from_array(*c)).collect(),
            angular: Vec::new(),
        }
    }

    fn apply(j: &Jacobian, d: &[f32]) -> Vec3A {
        j.column.iter().zip(d).map(|(c, d)| *c * *d).sum()
    }

    #[test]
    fn pseudo_inverse_solves_full_rank_systems_exactly() {
        let j = jacobian(&[
            [1.0, 0.2, 0.0],
            [0.0, 0.5, 0.1],
            [0.3, 0.0, 0.8],
            [0.1, 0.1, 0.1],
        ]);
        let e = Vec3A::new(0.01, -0.02, 0.015);
        let mut d = vec![0.0; 4];
        assert!(Method::PSEUDO_INVERSE.step(&j, e, &mut d));
        assert!(apply(&j, &d).distance(e) < 1e-6);
        // Minimum norm: d lies in the row space of J, so it is J^T y for some y.
        let mut g = gram(&j.column);
        g.try_inverse_mut();
        let y = g * Vector3::new(1e-2f64, -2e-2, 1.5e-2);
        for (k, c) in j.column.iter().enumerate() {
            let expected = to_f64(*c).dot(DVec3::new(y.x, y.y, y.z));
            assert!((f64::from(d[k]) - expected).abs() < 1e-5);
        }
    }

    #[test]
    fn pseudo_inverse_drops_tiny_singular_values() {
        // Two nearly parallel columns: the tiny singular direction is cut off.
        let j = jacobian(&[[1.0, 0.0, 0.0], [1.0, 1e-5, 0.0]]);
        let e = Vec3A::new(0.0, 0.01, 0.0);
        let mut d = vec![0.0; 2];
        assert!(Method::PSEUDO_INVERSE.step(&j, e, &mut d));
        assert!(d.iter().all(|d| d.abs() < 1e-3), "{d:?}");
    }

    #[test]
    fn damped_least_squares_matches_the_svd_formula() {
        let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1], [0.2, 0.0, 0.25]]);
        let e = Vec3A::new(0.05, -0.02, 0.03);
        let lambda = 0.1f64;
        let mut d = vec![0.0; 3];
        assert!(Method::DampedLeastSquares { lambda: 0.1 }.step(&j, e, &mut d));
        // sum_i s_i / (s_i^2 + lambda^2) (u_i . e) v_i with v_i = J^T u_i / s_i.
        let (u, s) = singular_triples(&j.column).unwrap();
        let e64 = to_f64(e);
        for (k, c) in j.column.iter().enumerate() {
            let c = to_f64(*c);
            let expected: f64 = (0..3)
                .map(|i| {
                    s[i] / (s[i] * s[i] + lambda * lambda) * u[i].dot(e64) * c.dot(u[i]) / s[i]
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
        let e = Vec3A::new(0.05, -0.02, 0.03);
        let mut d = vec![0.0; 2];
        assert!(Method::AdaptiveTranspose.step(&j, e, &mut d));
        // The residual after the step is orthogonal to the achieved motion J d.
        let moved = apply(&j, &d);
        assert!((e - moved).dot(moved).abs() < 1e-7);
    }

    #[test]
    fn selectively_damped_steps_are_bounded() {
        let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1], [1e-4, 0.0, 1e-4]]);
        let e = Vec3A::new(5.0, -3.0, 4.0);
        let mut d = vec![0.0; 3];
        assert!(Method::SDLS.step(&j, e, &mut d));
        assert!(d.iter().all(|d| d.abs() <= PI / 4.0), "{d:?}");
        // And it reduces a small error like a Newton step.
        let e = Vec3A::new(1e-3, -2e-3, 5e-4);
        let j = jacobian(&[[0.3, 0.1, 0.0], [0.0, 0.2, 0.1], [0.2, 0.0, 0.25]]);
        assert!(Method::SDLS.step(&j, e, &mut d));
        assert!(apply(&j, &d).distance(e) < 0.05 * e.length());
    }

    #[test]
    fn six_and_dynamic_rows_agree_with_three_when_the_other_rows_are_zero() {
        let j = jacobian(&[
            [0.3, 0.1, 0.0],
            [0.0, 0.2, 0.1],
            [0.2, 0.0, 0.25],
            [0.05, -0.1, 0.02],
        ]);
        let rows: Vec<Vector6<f64>> = j
            .column
            .iter()
            .map(|c| Vector6::new(c.x.into(), c.y.into(), c.z.into(), 0.0, 0.0, 0.0))
            .collect();
        // Three effectors' rows, the first two all zero.
        let padded = |v: Vector6<f64>| {
            let mut rows = DVector::zeros(9);
            rows.fixed_rows_mut::<3>(6).copy_from(&v.fixed_rows::<3>(0));
            rows
        };
        let dynamic: Vec<DVector<f64>> = rows.iter().map(|c| padded(*c)).collect();
        for e in [Vec3A::new(0.05, -0.02, 0.03), Vec3A::new(2.0, 1.0, -3.0)] {
            let e_rows = Vector6::new(e.x.into(), e.y.into(), e.z.into(), 0.0, 0.0, 0.0);
            for method in [
                Method::COURSEWORK_TRANSPOSE,
                Method::AdaptiveTranspose,
                Method::PSEUDO_INVERSE,
                Method::COURSEWORK_DLS,
                Method::LEVENBERG_MARQUARDT,
                Method::SDLS,
            ] {
                let mut fast = vec![0.0; 4];
                let mut general = vec![0.0; 4];
                assert!(method.step(&j, e, &mut fast));
                assert!(method.step_rows(&rows, &e_rows, &mut general));
                let mut many = vec![0.0; 4];
                assert!(method.step_rows(&dynamic, &padded(e_rows), &mut many));
                for ((a, b), c) in fast.iter().zip(&general).zip(&many) {
                    assert!(
                        (a - b).abs() < 1e-5 * (1.0 + a.abs()),
                        "{method:?}: {fast:?} vs {general:?}"
                    );
                    assert!(
                        (a - c).abs() < 1e-5 * (1.0 + a.abs()),
                        "{method:?}: {fast:?} vs {many:?}"
                    );
                }
            }
        }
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
        ] {
            assert_eq!(good.validate(), Ok(()));
        }
    }
}
