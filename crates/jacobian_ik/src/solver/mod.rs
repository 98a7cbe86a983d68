//! The solver: one iteration loop for every skeleton and goal (Jacobian, step, clamps,
//! and a monotone acceptance rule). A solve goes through these rooms, in this order:
//!
//! - `measure`: the skeleton and the goals taken in and checked, and each effector's
//!   error measured (the goal kinds' errors are `goal::EffectorError`'s);
//! - `limbs` or `bend`: the first stage, the two-bone limbs' closed form, or the poles'
//!   swivel (with the bend out of a singular pose the iterations call);
//! - `iterate`: the iterations on each root's effectors, and the step's parts;
//! - `compact`: the same iterations on fixed arrays for short plain chains, which the
//!   solve tries first;
//! - `shape`: what the layout depends on, so a skeleton rebuilt the same every frame is
//!   laid out once.

mod bend;
mod compact;
mod iterate;
mod limbs;
mod measure;
mod settings;
mod shape;

pub use settings::{SolveOutcome, SolveReport, SolveSettings};

use iterate::{joint_turn, set_rotations};
use measure::{check_goals, evaluate, measure};
use shape::Shape;

use glam::{Quat, Vec3, Vec3A};

use crate::goal::{EffectorError, Goal};
use crate::jacobian::{Jacobian, Layout, Pose};
use crate::skeleton::Skeleton;
use crate::two_bone::{Geometry, Limb, Original, Reach};
use crate::{IkError, Method};

/// An aim goal's eye this close to its effector (in the joint's local units) is on it.
const ON_EYE: f32 = 1e-6;
/// A step whose error shrinks by less than this fraction counts as no progress.
const STALL_FRACTION: f32 = 1e-5;
/// The smallest turn worth trying, in radians: below it an `f32` rotation barely
/// changes. A step that made the error worse is halved until its largest turn is this
/// small (a step too large for a long chain, or a large transpose factor, still finds
/// its way down).
const MIN_TURN: f32 = 1e-6;
/// A guard on the halvings (a step of at most pi reaches `MIN_TURN` in 22).
const MAX_HALVINGS: u32 = 40;
/// Errors below this fraction of the coordinates in play (the limb's distance from the
/// origin plus its reach) are below what `f32` poses resolve: a smaller tolerance counts
/// as this.
const POSITION_RESOLUTION: f32 = 16.0 * f32::EPSILON;
/// Angles below this (radians) are below what `f32` rotations resolve.
const ANGULAR_RESOLUTION: f32 = 4e-6;
/// A step that improves the error by less than this fraction is a crawl: near a singular
/// pose, the limb is bent out of it (see `KICK`).
const CRAWL: f32 = 1e-3;
/// A target further than this times its limb's reach is aimed at through a point this
/// far along the same line: the closest pose is the same, and the error stays in the
/// range where `f32` distances still change as the limb turns.
const FAR: f32 = 1.1;
/// Reusable solver state: the pose, the Jacobian and the step of a [`Skeleton`] with one
/// or several effectors. Keep one per thread (or per skeleton) and call
/// [`Solver::solve`] every frame: once its buffers have grown to the skeleton's size it
/// does not allocate (for up to 24 rows: eight position goals, or four with rotations).
///
/// ```
/// use glam::{Affine3A, Vec3};
/// use jacobian_ik::{Chain, Goal, Joint, JointModel, SolveOutcome, SolveSettings, Solver};
///
/// let mut arm = Chain::new(Affine3A::IDENTITY, Vec3::Y * 0.3)
///     .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
///     .with_joint(Joint::new(Vec3::Y * 0.3, JointModel::Ball))
///     .build();
/// let target = Vec3::new(0.2, 0.3, 0.1);
/// let report = Solver::default()
///     .solve(&mut arm, &[Goal::position(target)], &SolveSettings::default())
///     .unwrap();
/// assert_eq!(report.outcome, SolveOutcome::Converged);
/// assert!(arm.effector_position(0).distance(target) < 1e-3);
/// ```
#[derive(Clone, Debug, Default)]
pub struct Solver {
    pose: Pose,
    layout: Layout,
    jacobian: Jacobian,
    /// Each effector's reach: the bone lengths from its path's root to it.
    reach: Vec<f32>,
    /// Each effector's root joint.
    root: Vec<usize>,
    /// The distinct roots, in effector order.
    roots: Vec<usize>,
    /// Each effector's errors in the accepted pose, aimed at, and in a trial step.
    errors: Vec<EffectorError>,
    aim: Vec<EffectorError>,
    candidate: Vec<EffectorError>,
    /// The weighted error of the rows.
    error: Vec<f64>,
    delta: Vec<f32>,
    /// Each moving joint's rotation vector in the step (world axes in its parent frame),
    /// in the order of `Layout::moving`.
    turn: Vec<Vec3A>,
    /// Rotations before the current iteration (restored when it fails).
    saved: Vec<Quat>,
    /// Rotations the step is applied to: `saved` with clamped joints at their limits.
    step_from: Vec<Quat>,
    /// Joints removed from the Jacobian for the rest of the iteration.
    locked: Vec<bool>,
    initial: Vec<Quat>,
    /// The caller's goals relative to the pose's origin.
    relative: Vec<Goal>,
    /// The goals iterated on: the relative ones, with targets far out of reach brought
    /// in along their line (see [`FAR`]).
    aimed: Vec<Goal>,
    /// The best rotations found before a kick out of a singular pose.
    best: Vec<Quat>,
    /// The rotations when the current root's iterations began.
    group_start: Vec<Quat>,
    /// The largest joint turn of the current step, radians.
    largest_turn: f32,
    /// The largest reach of the effectors being solved (for the damping's scale).
    group_reach: f32,
    /// With [`Method::TwoBone`]: each effector's limb (those of `shape` when it is laid
    /// out), its geometry, where the closed form put it, and the translations a stretch
    /// changed (put back if the solve fails).
    limbs: Vec<Limb>,
    geometries: Vec<Geometry>,
    reaches: Vec<Reach>,
    originals: Vec<Original>,
    /// The shape the layout was last worked out for.
    shape: Shape,
    /// The short chains' path (see `compact`).
    compact: compact::Compact,
}

impl Solver {
    /// Moves `skeleton`'s joints so that every effector approaches its goal (`goals[k]`
    /// for effector `k`): a position, optionally a rotation of the effector frame or an
    /// aim, and a pole. When the goals cannot all be met, a weighted least-squares
    /// compromise (`Goal::position_weight`, `Goal::rotation_weight` say which matters
    /// more; a zero weight takes that error out). Joint limits are enforced. Effectors
    /// under different roots share no joint and are solved one after the other, so one
    /// that cannot reach does not hold up the others. On error the skeleton is left
    /// exactly as it was.
    ///
    /// The report gives the largest position and angle errors of the effectors that
    /// count, and the iterations of all subtrees together;
    /// [`Solver::effector_errors`] gives each effector's errors.
    ///
    /// ```
    /// use glam::Quat;
    /// use jacobian_ik::rigs::seven_joint_arm;
    /// use jacobian_ik::{Goal, SolveOutcome, SolveSettings, Solver};
    ///
    /// let mut arm = seven_joint_arm();
    /// // A pose the arm can take: its own effector frame after some joint turns.
    /// let mut posed = arm.clone();
    /// for (i, joint) in posed.joints.iter_mut().enumerate() {
    ///     joint.rotation *= Quat::from_rotation_z(0.2 * i as f32);
    /// }
    /// let goal = Goal::position(posed.effector_position(0))
    ///     .with_rotation(posed.effector_rotation(0), 0.2);
    /// let settings = SolveSettings { max_iterations: 100, ..Default::default() };
    /// let report = Solver::default().solve(&mut arm, &[goal], &settings).unwrap();
    /// assert_eq!(report.outcome, SolveOutcome::Converged);
    /// assert!(report.error < 1e-3 && report.angle_error < 1e-3);
    /// ```
    pub fn solve(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
    ) -> Result<SolveReport, IkError> {
        settings.validate()?;
        if let Some(report) = self.solve_compact(skeleton, goals, settings) {
            return Ok(report);
        }
        self.solve_general(skeleton, goals, settings)
    }

    /// [`Solver::solve`] by the general loop (every skeleton and goal), with `settings`
    /// valid.
    fn solve_general(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
    ) -> Result<SolveReport, IkError> {
        self.originals.clear();
        let two_bone = matches!(settings.method, Method::TwoBone { .. });
        let same_shape = self.shape.matches(skeleton, goals, two_bone);
        if same_shape {
            self.layout.refresh_hinges(skeleton);
        } else {
            self.shape.laid_out = false;
            check_goals(skeleton, goals)?;
        }
        // (With the same shape the structure was validated: only the values may be bad.)
        let limited = self.take_in(skeleton, goals, same_shape)?;
        // Room for the poses a kick or a far target may keep, so neither allocates
        // mid-solve.
        for buffer in [&mut self.best, &mut self.group_start] {
            buffer.clear();
            buffer.reserve(skeleton.joints.len());
        }
        // Everything from here on is relative to the skeleton's first root, so a limb
        // 10 km from the origin solves as precisely as one at it.
        let relative = self.relative_goals(goals);
        let result = self.solve_relative(skeleton, &relative, settings, same_shape, limited);
        self.relative = relative;
        if result.is_err() {
            // The one place a failed solve puts the skeleton back.
            self.reset(skeleton);
        }
        result
    }

    /// [`Solver::solve`] once the skeleton is checked and prepared, with `goals` relative
    /// to the pose's origin. On error the caller resets the skeleton.
    fn solve_relative(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        same_shape: bool,
        limited: bool,
    ) -> Result<SolveReport, IkError> {
        if !same_shape {
            self.layout.paths(skeleton);
        }
        self.pose.evaluate(skeleton);
        self.check_bones(skeleton, goals)?;
        let settings = &self.resolvable(settings);
        if !same_shape {
            self.find_roots();
        }
        // The first stage: with the two-bone method the closed form poses the limbs
        // (and is done when that meets every goal); otherwise the poles swivel their
        // limbs. The iterations then take up whatever is left.
        let two_bone = match settings.method {
            Method::TwoBone { soft, stretch } => Some((soft, stretch)),
            _ => None,
        };
        let evaluated = match two_bone {
            Some(two_bone) => {
                match self.closed_form(skeleton, goals, settings, two_bone, same_shape, limited)? {
                    limbs::ClosedForm::Met(report) => return Ok(report),
                    limbs::ClosedForm::Iterate { evaluated } => evaluated,
                }
            }
            None => {
                self.layout.held.clear();
                self.swivel_poles(skeleton, goals, settings.max_joint_step, limited)?;
                true
            }
        };
        let closed_form = two_bone.is_some();
        if !evaluated {
            // The iterations need every joint's world transform.
            self.pose.evaluate(skeleton);
        }
        let (iterations, outcome) =
            self.iterate_roots(skeleton, goals, settings, same_shape, closed_form, limited)?;
        // Every effector's error in the final pose (with one group, the group's last
        // measure already has them all).
        if self.roots.len() > 1 {
            self.measure_all(skeleton, goals);
        } else if !same_shape {
            self.shape.record(skeleton, goals, closed_form);
        }
        let (error, angle_error) = self.largest_errors(goals);
        Ok(SolveReport {
            error,
            angle_error,
            iterations,
            outcome,
        })
    }

    /// The iterations, root after root (each root's subtree a group of its own): the
    /// iterations used in all, and how they ended.
    fn iterate_roots(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        same_shape: bool,
        closed_form: bool,
        limited: bool,
    ) -> Result<(u32, SolveOutcome), IkError> {
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Converged;
        for group in 0..self.roots.len() {
            // With a single root the rows and columns of the same shape are those laid
            // out last time.
            if !(same_shape && self.roots.len() == 1) {
                let root = self.roots[group];
                self.layout.active.clear();
                self.layout
                    .active
                    .extend(self.root.iter().map(|r| *r == root));
                self.select(skeleton, goals);
            }
            let (used, ended) = self.solve_root(skeleton, goals, settings, closed_form, limited)?;
            iterations += used;
            outcome = outcome.and(ended);
        }
        Ok((iterations, outcome))
    }

    /// The distinct roots of the effectors' paths, in effector order.
    fn find_roots(&mut self) {
        self.roots.clear();
        for &root in &self.root {
            if !self.roots.contains(&root) {
                self.roots.push(root);
            }
        }
    }

    /// Iterates on the active effectors (one root's subtree) towards the goals as aimed
    /// at (a far target through a nearer point on its line, a two-bone limb's through the
    /// point its closed form aimed at), then measures the real targets: returns the
    /// iterations used and how they ended.
    fn solve_root(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        closed_form: bool,
        limited: bool,
    ) -> Result<(u32, SolveOutcome), IkError> {
        let far = if closed_form {
            self.aim_two_bone(goals);
            false
        } else {
            self.aim_goals(goals)
        };
        // The real cost before: aiming through a point nearer than the target must
        // not leave the limb farther from the target than it was.
        let start = if far {
            self.group_start.clear();
            self.group_start
                .extend(skeleton.joints.iter().map(|joint| joint.rotation));
            measure(
                skeleton,
                goals,
                &self.pose,
                &self.layout.active,
                &mut self.candidate,
            )
        } else {
            0.0
        };
        let aimed = core::mem::take(&mut self.aimed);
        let result = self.solve_group(skeleton, &aimed, settings, limited);
        self.aimed = aimed;
        let (used, mut ended) = result?;
        if far {
            // The errors to report are the real targets'. A limb whose reach grows
            // as it turns (non-uniform scale) may meet the point it aimed through
            // and not the target: it goes on next time, from its longer reach.
            let cost = self.measure_errors(skeleton, goals);
            if cost > start {
                // A limb that cannot point (a hinge off the target's line) came
                // closer to that point but not to the target: its joints go back.
                for moving in &self.layout.moving {
                    skeleton.joints[moving.joint].rotation = self.group_start[moving.joint];
                }
                self.evaluate_errors(skeleton, goals);
                ended = SolveOutcome::Stalled;
            }
            if ended == SolveOutcome::Converged && !self.within(goals, settings, &self.errors) {
                ended = SolveOutcome::Moving;
            }
        }
        if closed_form {
            // The errors to report are the real targets'; the limbs met the points
            // the closed form aimed at, which is all a target out of reach gets.
            self.measure_errors(skeleton, goals);
            if ended == SolveOutcome::Converged && !self.limbs_reach(goals, settings) {
                ended = SolveOutcome::Stalled;
            }
        }
        Ok((used, ended))
    }

    /// `goals` with their positions (and poles) relative to the pose's origin, in a
    /// buffer taken from the solver (give it back after use: no allocation once grown).
    fn relative_goals(&mut self, goals: &[Goal]) -> Vec<Goal> {
        let origin = Vec3::from(self.pose.origin);
        let mut relative = core::mem::take(&mut self.relative);
        relative.clear();
        relative.extend(goals.iter().map(|goal| {
            let mut goal = *goal;
            goal.position -= origin;
            if let Some(pole) = &mut goal.pole {
                pole.position -= origin;
            }
            goal
        }));
        relative
    }

    /// `settings` with tolerances no finer than `f32` resolves for this skeleton's
    /// coordinates (a tolerance of 1e-30 m would otherwise never be met).
    fn resolvable(&self, settings: &SolveSettings) -> SolveSettings {
        let extent = self
            .root
            .iter()
            .zip(&self.reach)
            .map(|(&root, reach)| self.pose.world[root].translation.abs().max_element() + reach)
            .fold(0.0f32, f32::max);
        SolveSettings {
            tolerance: settings.tolerance.max(POSITION_RESOLUTION * extent),
            angular_tolerance: settings.angular_tolerance.max(ANGULAR_RESOLUTION),
            ..*settings
        }
    }

    /// Fills `aimed` with the active goals as iterated on: a target further than `FAR`
    /// times its limb's reach is replaced by the point at that distance on the line from
    /// the limb's root through it. Returns whether any was.
    fn aim_goals(&mut self, goals: &[Goal]) -> bool {
        self.aimed.clear();
        self.aimed.extend_from_slice(goals);
        self.group_reach = 0.0;
        let mut far = false;
        for (k, goal) in self.aimed.iter_mut().enumerate() {
            if !self.layout.active[k] {
                continue;
            }
            let reach = self.reach[k];
            self.group_reach = self.group_reach.max(reach);
            if goal.eye().is_some() || goal.position_weight == 0.0 {
                continue;
            }
            let root = self.pose.world[self.root[k]].translation;
            let offset = Vec3A::from(goal.position) - root;
            let distance = crate::goal::length(offset);
            if distance > FAR * reach {
                // Normalised by its largest component first, so a target at 1e20 m
                // still gives a direction.
                let direction = (offset / offset.abs().max_element()).normalize();
                goal.position = (root + direction * (FAR * reach)).into();
                far = true;
            }
        }
        far
    }

    /// The joints' rotations when the last solve began (before any clamp into limits).
    #[cfg(test)]
    pub(crate) fn initial_rotations(&self) -> &[Quat] {
        &self.initial
    }

    /// Puts the skeleton back as it was when the solve began.
    fn reset(&self, skeleton: &mut Skeleton) {
        set_rotations(skeleton, &self.initial);
        // Stretched bones back, the last change first.
        for original in self.originals.iter().rev() {
            original.restore(skeleton);
        }
    }

    /// The Jacobian of `skeleton`'s current pose towards `goals`, for debug drawing: for
    /// every degree of freedom its joint, its world rotation axis, and its world position
    /// column for the first effector that joint moves. The pose is not changed.
    pub fn axes<'a>(
        &'a mut self,
        skeleton: &Skeleton,
        goals: &'a [Goal],
    ) -> Result<impl Iterator<Item = (usize, Vec3, Vec3)> + 'a, IkError> {
        check_goals(skeleton, goals)?;
        self.shape.laid_out = false;
        self.pose.prepare(skeleton);
        self.layout.paths(skeleton);
        self.layout.held.clear();
        self.layout.active.clear();
        self.layout.active.resize(skeleton.effectors.len(), true);
        self.select(skeleton, goals);
        self.pose.evaluate(skeleton);
        let relative = self.relative_goals(goals);
        measure(
            skeleton,
            &relative,
            &self.pose,
            &self.layout.active,
            &mut self.aim,
        );
        self.jacobian.build(
            skeleton,
            &self.pose,
            &self.layout,
            &relative,
            &self.aim,
            None,
        );
        self.relative = relative;
        let (layout, jacobian, pose) = (&self.layout, &self.jacobian, &self.pose);
        Ok(layout.column_joint.iter().enumerate().map(move |(c, &j)| {
            let axis = (pose.parent_world[j].matrix3 * jacobian.axis[c]).normalize_or_zero();
            let k = (0..goals.len()).find(|&k| layout.moves(k, j)).unwrap_or(0);
            let column =
                jacobian.position_column(layout.rows, c, layout.row[k], goals[k].position_weight);
            (j, axis.into(), column.into())
        }))
    }
}

/// Clamps every limited joint into its limits.
fn clamp_all(skeleton: &mut Skeleton) {
    for joint in &mut skeleton.joints {
        if let Some(limits) = joint.limits {
            joint.rotation = limits.clamp(joint.model, joint.rotation).0;
        }
    }
}
