//! Step methods: joint angle changes `d` from the Jacobian `J` and the error `e`; and
//! the analytic two-bone limb, which needs no step (see [`Method::TwoBone`]).
//!
//! All methods work through the matrix `G = J J^T`, 3x3 for one position goal (6x6 with
//! an orientation, a block per effector for several), so one iteration costs O(joints)
//! whatever the method: for the SVD-based
//! methods, the SVD `J = U S V^T` gives `G = U S^2 U^T`, so nalgebra's symmetric
//! eigendecomposition of `G` yields `U` and `S` (without squaring `G` again, as a general
//! SVD of `G` would), and each right singular vector is `v_i = J^T u_i / s_i`.

use core::f32::consts::PI;

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::{Reflect, std_traits::ReflectDefault};
use nalgebra::allocator::Allocator;
use nalgebra::storage::Storage;
use nalgebra::{
    Const, DefaultAllocator, Dim, DimDiff, DimSub, Dyn, OMatrix, U1, Vector, VectorView,
};

use crate::IkError;

/// The reach (metres) from which a limb's damping is the method's `lambda` or `bias` as
/// given: the coursework's Scene1 arm, shoulder to fingertip. A shorter limb is damped in
/// proportion to its reach (see [`Method::DampedLeastSquares`]).
pub const DAMPING_REACH: f32 = 0.7;

/// How the solver moves the joints: one of the iterative step methods, which turn the
/// Jacobian and the error into joint angle changes until the goal is met, or the
/// closed-form two-bone limb ([`Method::TwoBone`]), which poses an upper and a lower
/// joint in one go and iterates (with Levenberg-Marquardt) only when joint limits spoil
/// that pose.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Default, Debug, PartialEq))]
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
    /// solved with a 3x3 `L D L^T` factorisation (Cholesky's without its square roots).
    ///
    /// The damping follows the limb's size: `lambda` is in metres for limbs of
    /// [`DAMPING_REACH`] (the coursework's arm, where the coursework's 0.1 means what it
    /// meant there) or longer, and is scaled by `reach / DAMPING_REACH` for shorter ones,
    /// so the preset damps a 3 cm finger as lightly for its size as it damps the arm.
    DampedLeastSquares {
        /// Damping in metres (for limbs shorter than [`DAMPING_REACH`], in proportion
        /// to their reach), in (0, 100]. Larger is steadier near singularities, but
        /// slower.
        lambda: f32,
    },
    /// Levenberg-Marquardt with error-dependent damping (Sugihara 2011):
    /// damped least squares with `lambda^2 = |e|^2 / 2 + bias^2`, strong far from the
    /// target and vanishing near it, so it converges fast even at the edge of reach.
    /// `bias` follows the limb's size as `lambda` does.
    LevenbergMarquardt {
        /// Damping that remains at zero error, in metres (for limbs shorter than
        /// [`DAMPING_REACH`], in proportion to their reach), in (0, 100].
        bias: f32,
    },
    /// Selectively damped least squares (Buss & Kim 2005): each singular direction is
    /// damped by how far its step would move the effector, with `gamma_max` the largest
    /// joint change per iteration (radians).
    SelectivelyDamped {
        /// Largest angle change per singular direction, in radians, in (0, pi].
        gamma_max: f32,
    },
    /// The analytic two-bone limb (law of cosines), for arms and legs: each effector's
    /// `lower` joint is its pole's joint (the elbow, the knee) and its `upper` joint the
    /// one that joint hangs under; without a pole, the `upper` joint is the highest
    /// joint on the path that moves this effector only (a chain's first joint, a hip
    /// below a shared pelvis) and the `lower` joint the next one down
    /// ([`crate::Skeleton::two_bone_limb`]). Both must move this effector only. In a
    /// tree whose arms start at a clavicle, the pole on the elbow makes the limb the
    /// upper arm and the forearm (without it, the clavicle and the upper arm).
    ///
    /// The lower joint bends so that the effector is as far from the upper joint as the
    /// target, `cos C = (a^2 + b^2 - d^2) / (2ab)` with the bone lengths
    /// `a`, `b` measured in the pose (scaled and mirrored frames included), the distance
    /// clamped to `[|a - b|, a + b]`; the upper joint then turns the limb onto the
    /// target. Joints below the lower one on the path (a wrist, a foot) keep their
    /// rotations; joints above the upper one do not move. Every goal needs a position
    /// only (no rotation, no aim), and a pole, if any, on a joint whose parent moves the
    /// effector only too: the [`IkError::InvalidParameter`] `"method"` or `"pole joint"`
    /// says which is missing.
    ///
    /// The bend plane: with a [`crate::Pole`], the plane through the upper joint, the
    /// target and the pole, the elbow on the pole's side; as the pole nears the line
    /// from the upper joint to the target (within 0.25 rad), its direction fades into
    /// the pose's, so the elbow never flips when the target crosses that line. Without
    /// a pole, the plane of the pose (upper joint, lower joint, effector) turned onto
    /// the target. A straight limb has no plane: a hinge lower joint bends about its
    /// axis, a ball or adaptive one towards the pole, or without a pole about
    /// `any_orthonormal_vector` of the limb's line (deterministic, but arbitrary: pass a
    /// bent pose, such as the rest pose, or a pole). The result depends only on the
    /// pose given, the target and the pole, so a caller that passes the same input pose
    /// every frame gets the same rotations for the same goal.
    ///
    /// A reachable target is met in one step, with no Jacobian: the report gives 0
    /// iterations. Joint limits are clamped after it; if the goal is then not met (a
    /// knee that may not bend that way), Levenberg-Marquardt ([`Method::LEVENBERG_MARQUARDT`])
    /// iterates on the upper and lower joints, up to `max_iterations`, towards the point
    /// the closed form aimed at. The same happens where the closed form is not exact: a
    /// hinge upper joint (it only turns about its axis), non-uniform scale on the upper
    /// joint or between the two joints. A limb with a locked joint
    /// ([`crate::Joint::stiffness`] 1) has no closed form: the iterations take it, the
    /// locked joint held still. A stiffness below 1 changes nothing here: the limb's pose
    /// in its bend plane is the only one that reaches, so there is no share to weigh.
    ///
    /// With `soft`, the limb straightens smoothly instead of snapping straight as the
    /// target nears its reach; with `stretch`, its bones lengthen to reach further.
    /// Status: [`crate::SolveOutcome::Converged`] when every effector is where the closed
    /// form puts it (within `tolerance`) and its target is within the limb's reach
    /// (stretched as far as allowed), even where soft reach holds it short of the target;
    /// [`crate::SolveOutcome::Stalled`] when a target is out of reach (beyond it, or
    /// nearer the upper joint than `|a - b|`). The report's `error` is always the distance
    /// to the real target.
    TwoBone {
        /// Soft reach (Andy Nicholas's soft IK), a fraction of the reach `a + b` in
        /// `[0, 1)`, 0 for none: with `ds = (1 - soft)(a + b)` and `s = soft (a + b)`, a
        /// target at a distance `d > ds` from the upper joint is reached for at
        /// `ds + s (1 - exp(-(d - ds) / s))`, which approaches `a + b` with no kink, so
        /// the knee does not pop straight.
        soft: f32,
        /// The largest extra bone length, a fraction in `[0, 10]`, 0 for none: a target
        /// beyond what the limb reaches lengthens both bones by the same factor, up to
        /// `1 + stretch`, so that the effector reaches it; with `soft`, the limb's reach
        /// grows from the start of the soft zone by `d / soft(d)`, so the effector stays
        /// on the target until the stretch runs out. The solver then changes two
        /// translations: the lower joint's [`crate::Joint::translation`] (the upper
        /// bone) and that of the next joint on the effector's path (the lower bone), or
        /// the [`crate::Effector::offset`] when the effector hangs on the lower joint.
        /// What hangs below the lower bone (a hand, a foot, the effector's offset from
        /// the wrist or ankle) keeps its size. The bones' world lengths scale exactly
        /// when no fixed bones with a translation ([`crate::Joint::frame`]) lie between
        /// the joints. Pass the unstretched lengths to every solve: stretched ones would
        /// stretch again.
        stretch: f32,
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
    /// The analytic two-bone limb with neither soft reach nor stretch.
    pub const TWO_BONE: Method = Method::TwoBone {
        soft: 0.0,
        stretch: 0.0,
    };

    /// The step formula the solver iterates with: the method's own, or for
    /// [`Method::TwoBone`] the Levenberg-Marquardt refinement's.
    pub(crate) fn iterative(self) -> Step {
        match self {
            Method::JacobianTranspose { alpha } => Step::JacobianTranspose { alpha },
            Method::AdaptiveTranspose => Step::AdaptiveTranspose,
            Method::PseudoInverse { threshold } => Step::PseudoInverse { threshold },
            Method::DampedLeastSquares { lambda } => Step::DampedLeastSquares { lambda },
            Method::LevenbergMarquardt { bias } => Step::LevenbergMarquardt { bias },
            Method::SelectivelyDamped { gamma_max } => Step::SelectivelyDamped { gamma_max },
            Method::TwoBone { .. } => Method::LEVENBERG_MARQUARDT.iterative(),
        }
    }

    /// The method with its damping (`lambda`, `bias`) scaled to a limb of `reach`
    /// metres: the damping values are metres for limbs of [`DAMPING_REACH`] (the reach
    /// of the coursework's Scene1 arm, so its presets keep their meaning there) and
    /// longer, and shrink in proportion for shorter limbs, so a finger is damped as
    /// lightly for its size as the arm is (0.1 m would hold a 3 cm finger still).
    pub(crate) fn for_reach(self, reach: f32) -> Step {
        let scale = (reach / DAMPING_REACH).min(1.0);
        match self.iterative() {
            Step::DampedLeastSquares { lambda } => Step::DampedLeastSquares {
                lambda: lambda * scale,
            },
            Step::LevenbergMarquardt { bias } => Step::LevenbergMarquardt { bias: bias * scale },
            other => other,
        }
    }

    /// Checks the method's parameters.
    pub fn validate(&self) -> Result<(), IkError> {
        match *self {
            Method::JacobianTranspose { alpha } => crate::error::positive("alpha", alpha),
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
            Method::DampedLeastSquares { lambda } => damping("lambda", lambda),
            Method::LevenbergMarquardt { bias } => damping("bias", bias),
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
            Method::TwoBone { soft, stretch } => {
                if !(0.0..1.0).contains(&soft) {
                    return Err(IkError::InvalidParameter {
                        name: "soft",
                        requirement: "in [0, 1) (a fraction of the limb's reach)",
                    });
                }
                if !(0.0..=MAX_STRETCH).contains(&stretch) {
                    return Err(IkError::InvalidParameter {
                        name: "stretch",
                        requirement: "in [0, 10] (the largest extra bone length, a fraction)",
                    });
                }
                Ok(())
            }
        }
    }

    /// [`Step::step`] of the method's step formula ([`Method::iterative`]): the tests'
    /// way to a step (the solver's goes through [`Method::for_reach`]).
    #[cfg(test)]
    pub(crate) fn step(&self, columns: &[f64], error: &[f64], delta: &mut [f32]) -> bool {
        self.iterative().step(columns, error, delta)
    }
}

/// A step formula: what each iteration of a [`Method`] computes (the two-bone method's
/// refinement steps as Levenberg-Marquardt), with its damping scaled to the limb (see
/// [`Method::for_reach`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Step {
    JacobianTranspose { alpha: f32 },
    AdaptiveTranspose,
    PseudoInverse { threshold: f32 },
    DampedLeastSquares { lambda: f32 },
    LevenbergMarquardt { bias: f32 },
    SelectivelyDamped { gamma_max: f32 },
}

impl Step {
    /// Writes the joint angle changes into `delta` (one per column) for the weighted
    /// Jacobian `columns` (column-major, `rows` values a column: three for a position,
    /// three more for an orientation, a block of each per effector) and the weighted
    /// error `error`. Returns `false` when no finite step exists.
    ///
    /// The row count is a type: fixed-size matrices up to 24 rows (eight position
    /// effectors, or four with orientations) live on the stack; beyond that the
    /// decompositions use heap matrices.
    pub(crate) fn step(&self, columns: &[f64], error: &[f64], delta: &mut [f32]) -> bool {
        if let &[e0, e1, e2] = error
            && let Some(done) = self.damped_three(columns, [e0, e1, e2], delta)
        {
            return done;
        }
        macro_rules! fixed {
            ($($n:literal)*) => {
                match error.len() {
                    $($n => self.step_rows(Const::<$n>, columns, error, delta),)*
                    rows => self.step_rows(Dyn(rows), columns, error, delta),
                }
            };
        }
        fixed!(3 6 9 12 15 18 21 24)
    }

    /// [`Step::step`] of a damped method for one position effector (three rows: an arm,
    /// a leg), the most common step: the same arithmetic in the same order as
    /// [`Step::step_rows`] and [`Columns::damped`], unrolled and without the matrix
    /// views. `None` for the other methods.
    fn damped_three(&self, columns: &[f64], e: [f64; 3], delta: &mut [f32]) -> Option<bool> {
        let damping = match *self {
            Step::DampedLeastSquares { lambda } => f64::from(lambda) * f64::from(lambda),
            Step::LevenbergMarquardt { bias } => {
                // (`norm_squared`: a sum from zero.)
                let norm_squared = 0.0 + (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
                0.5 * norm_squared + f64::from(bias) * f64::from(bias)
            }
            _ => return None,
        };
        let finite = |values: &[f64]| values.iter().fold(true, |ok, x| ok & x.is_finite());
        if !(finite(&e) & finite(columns)) {
            return Some(false);
        }
        // `J J^T` over the lower triangle, zeros skipped, then mirrored (see `gram`).
        let mut g = [0.0f64; 9];
        for c in columns.chunks_exact(3) {
            for j in 0..3 {
                let cj = c[j];
                if cj == 0.0 {
                    continue;
                }
                for i in j..3 {
                    g[j * 3 + i] += c[i] * cj;
                }
            }
        }
        (g[3], g[6], g[7]) = (g[1], g[2], g[5]);
        // (`trace`: a sum from zero.)
        let trace = 0.0 + g[0] + g[4] + g[8];
        let damping = damping.max(1e-12 * trace).max(f64::MIN_POSITIVE);
        for i in [0, 4, 8] {
            g[i] += damping;
        }
        let mut y = e;
        if !ldl_solve(Const::<3>, &mut g, &mut y) {
            return Some(false);
        }
        for (d, c) in delta.iter_mut().zip(columns.chunks_exact(3)) {
            *d = (c[0] * y[0] + c[1] * y[1] + c[2] * y[2]) as f32;
        }
        Some(delta.iter().fold(true, |ok, d| ok & d.is_finite()))
    }

    /// [`Step::step`] for `rows` rows. Not inlined: each row count gets a stack frame
    /// of its own size, instead of every step paying for the largest one's.
    #[inline(never)]
    fn step_rows<R>(&self, rows: R, columns: &[f64], error: &[f64], delta: &mut [f32]) -> bool
    where
        R: DimSub<U1>,
        DefaultAllocator: Allocator<R> + Allocator<R, R> + Allocator<DimDiff<R, U1>>,
    {
        // Without early exits, so the check runs in vector registers.
        let finite = |values: &[f64]| values.iter().fold(true, |ok, x| ok & x.is_finite());
        if !(finite(error) & finite(columns)) {
            return false;
        }
        let n = rows.value();
        let e = VectorView::<f64, R>::from_slice_generic(error, rows, U1);
        let columns = Columns {
            rows,
            n,
            values: columns,
        };
        match *self {
            Step::JacobianTranspose { alpha } => {
                columns.transpose_times(&(e * f64::from(alpha)), delta);
            }
            Step::AdaptiveTranspose => {
                // Buss 2004, eq. 7: alpha = <e, J J^T e> / |J J^T e|^2.
                let mut jjte = e.clone_owned() * 0.0;
                for c in columns.iter() {
                    jjte.axpy(c.dot(&e), &c, 1.0);
                }
                let alpha = e.dot(&jjte) / jjte.norm_squared();
                if !alpha.is_finite() {
                    // J J^T e vanishes: no descent direction along the gradient.
                    delta.fill(0.0);
                    return true;
                }
                columns.transpose_times(&(e * alpha), delta);
            }
            Step::PseudoInverse { threshold } => {
                // d = J^T U S^-2 U^T e over the kept singular values.
                let g = columns.gram();
                let trace = g.trace();
                let Some(eigen) = g.try_symmetric_eigen(f64::EPSILON, 1000) else {
                    // The decomposition did not converge (never seen): a lightly damped
                    // solve is the closest well-defined step.
                    let damping = f64::from(threshold).powi(2) * trace;
                    return columns.damped(&e, damping, delta);
                };
                let s_max = eigen.eigenvalues.max().max(0.0).sqrt();
                let cutoff = f64::from(threshold) * s_max;
                let mut y = e.clone_owned() * 0.0;
                for i in 0..n {
                    let s = eigen.eigenvalues[i].max(0.0).sqrt();
                    if s > cutoff && s > 0.0 {
                        let u = eigen.eigenvectors.column(i);
                        y.axpy(u.dot(&e) / (s * s), &u, 1.0);
                    }
                }
                columns.transpose_times(&y, delta);
            }
            Step::DampedLeastSquares { lambda } => {
                let damping = f64::from(lambda) * f64::from(lambda);
                if !columns.damped(&e, damping, delta) {
                    return false;
                }
            }
            Step::LevenbergMarquardt { bias } => {
                let damping = 0.5 * e.norm_squared() + f64::from(bias) * f64::from(bias);
                if !columns.damped(&e, damping, delta) {
                    return false;
                }
            }
            Step::SelectivelyDamped { gamma_max } => {
                columns.selectively_damped(&e, f64::from(gamma_max), delta);
            }
        }
        delta.iter().fold(true, |ok, d| ok & d.is_finite())
    }
}

/// The largest [`Method::TwoBone`] stretch accepted: bones eleven times their length.
const MAX_STRETCH: f32 = 10.0;

/// The largest damping accepted: a hundred times the limb's size already makes steps of
/// a few hundred-thousandths of a radian; beyond, no step would move a joint.
const MAX_DAMPING: f32 = 100.0;

/// `Ok` for a damping in `(0, MAX_DAMPING]`.
fn damping(name: &'static str, value: f32) -> Result<(), IkError> {
    if value.is_finite() && value > 0.0 && value <= MAX_DAMPING {
        Ok(())
    } else {
        Err(IkError::InvalidParameter {
            name,
            requirement: "greater than 0 and at most 100 (more leaves steps too small to move a joint)",
        })
    }
}

/// The Jacobian's columns as views into the solver's flat buffer.
struct Columns<'a, R> {
    rows: R,
    n: usize,
    values: &'a [f64],
}

impl<'a, R: Dim> Columns<'a, R> {
    fn iter(&self) -> impl Iterator<Item = VectorView<'a, f64, R>> + '_ {
        self.values
            .chunks_exact(self.n)
            .map(|c| VectorView::<f64, R>::from_slice_generic(c, self.rows, U1))
    }

    /// `delta = J^T y`.
    fn transpose_times<S>(&self, y: &Vector<f64, R, S>, delta: &mut [f32])
    where
        S: Storage<f64, R>,
    {
        for (d, c) in delta.iter_mut().zip(self.iter()) {
            *d = c.dot(y) as f32;
        }
    }

    /// `G = J J^T`, accumulated over the lower triangle (zero entries of a column, the
    /// rows of effectors its joint does not move, are skipped) and mirrored.
    fn gram(&self) -> OMatrix<f64, R, R>
    where
        DefaultAllocator: Allocator<R, R>,
    {
        // A constant for fixed row counts, so the loops unroll.
        let n = self.rows.value();
        let mut g = OMatrix::<f64, R, R>::zeros_generic(self.rows, self.rows);
        let values = g.as_mut_slice();
        for c in self.values.chunks_exact(n) {
            for (j, &cj) in c.iter().enumerate() {
                if cj == 0.0 {
                    continue;
                }
                for i in j..n {
                    values[j * n + i] += c[i] * cj;
                }
            }
        }
        for j in 0..n {
            for i in j + 1..n {
                values[i * n + j] = values[j * n + i];
            }
        }
        g
    }

    /// `delta = J^T (J J^T + damping I)^-1 e`, by `L D L^T`.
    fn damped(&self, e: &VectorView<f64, R>, damping: f64, delta: &mut [f32]) -> bool
    where
        DefaultAllocator: Allocator<R> + Allocator<R, R>,
    {
        let mut g = self.gram();
        // A floor relative to the matrix keeps the factorisation defined for any damping.
        let damping = damping.max(1e-12 * g.trace()).max(f64::MIN_POSITIVE);
        for i in 0..self.n {
            g[(i, i)] += damping;
        }
        let mut y = e.clone_owned();
        if !ldl_solve(self.rows, g.as_mut_slice(), y.as_mut_slice()) {
            return false;
        }
        self.transpose_times(&y, delta);
        true
    }

    /// Selectively damped least squares (Buss & Kim 2005) with the rows in blocks of
    /// three (a position or an orientation of one effector):
    /// `N_i = sum_b |u_i,b|`, `M_i = (1/s_i) sum_j |v_ji| rho_j`, `rho_j = sum_b |c_j,b|`.
    fn selectively_damped(&self, e: &VectorView<f64, R>, gamma_max: f64, delta: &mut [f32])
    where
        R: DimSub<U1>,
        DefaultAllocator: Allocator<R> + Allocator<R, R> + Allocator<DimDiff<R, U1>>,
    {
        delta.fill(0.0);
        let Some(eigen) = self.gram().try_symmetric_eigen(f64::EPSILON, 1000) else {
            return;
        };
        let s_max = eigen.eigenvalues.max().max(0.0).sqrt();
        // Singular values below this are noise: the columns come from f32.
        let floor = 1e-6 * s_max;
        for i in 0..self.n {
            let s = eigen.eigenvalues[i].max(0.0).sqrt();
            if !(s > floor && s > 1e-10) {
                continue;
            }
            let u = eigen.eigenvectors.column(i);
            let alpha = u.dot(e);
            let n = block_norms(&u);
            let mut m = 0.0;
            let mut v_max: f64 = 0.0;
            for c in self.iter() {
                let v = c.dot(&u) / s;
                m += v.abs() * block_norms(&c);
                v_max = v_max.max(v.abs());
            }
            m /= s;
            let gamma = if m > n { gamma_max * n / m } else { gamma_max };
            // phi_i = (alpha_i / s_i) v_i, scaled by gamma_i / (gamma_i + max|phi_i|).
            let phi_scale = alpha / s;
            let phi_max = phi_scale.abs() * v_max;
            let scale = phi_scale * gamma / (gamma + phi_max) / s;
            for (d, c) in delta.iter_mut().zip(self.iter()) {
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
}

/// Solves `G x = b` in place for a symmetric positive definite `G` (`rows` by `rows`,
/// column-major; its lower triangle is overwritten by the factors of `G = L D L^T`, `L`
/// unit lower triangular below the diagonal and `D` on it), `b` becoming `x`. `false`
/// when `G` is not positive definite. `L D L^T` rather than Cholesky's `L L^T`: no
/// square roots, and the triangular solves only multiply (the divisions by `D` are
/// independent of each other), so the small systems of a step (three or six rows) do
/// not wait on a chain of square roots and divisions.
#[inline]
fn ldl_solve<R: Dim>(rows: R, g: &mut [f64], b: &mut [f64]) -> bool {
    let n = rows.value();
    // L[i][j] (i > j) lives at g[j * n + i], D[j] at g[j * n + j].
    for j in 0..n {
        let mut d = g[j * n + j];
        for k in 0..j {
            let l = g[k * n + j];
            d -= l * l * g[k * n + k];
        }
        // Not positive, or NaN.
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        g[j * n + j] = d;
        let rcp = d.recip();
        for i in j + 1..n {
            let mut s = g[j * n + i];
            for k in 0..j {
                s -= g[k * n + i] * g[k * n + j] * g[k * n + k];
            }
            g[j * n + i] = s * rcp;
        }
    }
    // L z = b, D y = z, then L^T x = y.
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= g[k * n + i] * b[k];
        }
        b[i] = s;
    }
    for i in 0..n {
        b[i] /= g[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= g[i * n + k] * b[k];
        }
        b[i] = s;
    }
    true
}

/// Sum of the lengths of the 3-row blocks of `v`.
fn block_norms<R: Dim, S: Storage<f64, R>>(v: &Vector<f64, R, S>) -> f64 {
    (0..v.nrows() / 3)
        .map(|b| v.fixed_rows::<3>(3 * b).norm())
        .sum()
}

#[cfg(test)]
mod tests;
