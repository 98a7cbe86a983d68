//! The solver: one iteration loop for every skeleton and goal (Jacobian, step, clamps,
//! and a monotone acceptance rule). Straight limbs and poles are in `bend`, the
//! two-bone limbs' part of a solve in `limbs`.

mod bend;
mod compact;
mod limbs;
mod settings;

pub use settings::{SolveOutcome, SolveReport, SolveSettings};

use glam::{Quat, Vec3, Vec3A};

use crate::goal::{EffectorError, Goal};
use crate::jacobian::{Jacobian, Layout, Pose};
use crate::skeleton::{JointModel, Skeleton};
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

/// What the layout of a solve depends on: each joint's parent and model, each
/// effector's joint, and each goal's rows and weights. A caller that rebuilds the same
/// skeleton every frame (clearing and pushing its joints) solves the same shape again:
/// then the last solve's paths, rows, columns and sizes still hold, and the skeleton's
/// structure is known to be valid, so only its values are checked.
#[derive(Clone, Debug, Default)]
struct Shape {
    /// Whether the layout (paths, and the rows and columns of a single root's
    /// effectors, with the buffers sized for them) is the one of the shape below.
    laid_out: bool,
    joints: Vec<(Option<usize>, JointModel)>,
    effectors: Vec<usize>,
    /// Each goal's orientation rows (whether it has them), weights and pole joint (which
    /// names a two-bone limb).
    goals: Vec<(bool, f32, f32, Option<usize>)>,
    /// Whether the method is [`Method::TwoBone`] (which holds the joints outside the
    /// limbs).
    two_bone: bool,
}

impl Shape {
    /// Whether `skeleton` and `goals` have the shape laid out last.
    fn matches(&self, skeleton: &Skeleton, goals: &[Goal], two_bone: bool) -> bool {
        self.laid_out
            && self.two_bone == two_bone
            && self.joints.len() == skeleton.joints.len()
            && self.effectors.len() == skeleton.effectors.len()
            && self.goals.len() == goals.len()
            && self
                .joints
                .iter()
                .zip(&skeleton.joints)
                .all(|(&(parent, model), joint)| parent == joint.parent && model == joint.model)
            && self
                .effectors
                .iter()
                .zip(&skeleton.effectors)
                .all(|(&joint, effector)| joint == effector.joint)
            && self
                .goals
                .iter()
                .zip(goals)
                .all(|(&(rotation, wp, wr, pole), goal)| {
                    rotation == goal.is_oriented()
                        && wp == goal.position_weight
                        && wr == goal.rotation_weight
                        && pole == goal.pole.map(|pole| pole.joint)
                })
    }

    /// Notes the shape of `skeleton` and `goals`, now laid out.
    fn record(&mut self, skeleton: &Skeleton, goals: &[Goal], two_bone: bool) {
        self.joints.clear();
        self.joints
            .extend(skeleton.joints.iter().map(|j| (j.parent, j.model)));
        self.effectors.clear();
        self.effectors
            .extend(skeleton.effectors.iter().map(|e| e.joint));
        self.goals.clear();
        self.goals.extend(goals.iter().map(|g| {
            let pole = g.pole.map(|pole| pole.joint);
            (g.is_oriented(), g.position_weight, g.rotation_weight, pole)
        }));
        self.two_bone = two_bone;
        self.laid_out = true;
    }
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
        if !same_shape {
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
        self.check_bones(skeleton)?;
        let settings = &self.resolvable(settings);
        if !same_shape {
            self.roots.clear();
            for &root in &self.root {
                if !self.roots.contains(&root) {
                    self.roots.push(root);
                }
            }
        }
        // The first stage: with the two-bone method the closed form poses the limbs
        // (and is done when that meets every goal); otherwise the poles swivel their
        // limbs. The iterations then take up whatever is left.
        let two_bone = match settings.method {
            Method::TwoBone { soft, stretch } => Some((soft, stretch)),
            _ => None,
        };
        let evaluated = match two_bone {
            Some((soft, stretch)) => {
                match self.closed_form(
                    skeleton,
                    goals,
                    settings,
                    (soft, stretch),
                    same_shape,
                    limited,
                )? {
                    limbs::ClosedForm::Met(report) => return Ok(report),
                    limbs::ClosedForm::Iterate { evaluated } => evaluated,
                }
            }
            None => {
                self.layout.held.clear();
                self.swivel_poles(skeleton, goals, settings, limited)?;
                true
            }
        };
        if !evaluated {
            // The iterations need every joint's world transform.
            self.pose.evaluate(skeleton);
        }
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
            let far = match two_bone {
                Some(_) => {
                    self.aim_two_bone(goals);
                    false
                }
                None => self.aim_goals(goals),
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
                let cost = measure(
                    skeleton,
                    goals,
                    &self.pose,
                    &self.layout.active,
                    &mut self.errors,
                );
                if cost > start {
                    // A limb that cannot point (a hinge off the target's line) came
                    // closer to that point but not to the target: its joints go back.
                    for moving in &self.layout.moving {
                        skeleton.joints[moving.joint].rotation = self.group_start[moving.joint];
                    }
                    let active = &self.layout.active;
                    evaluate(skeleton, &mut self.pose, goals, active, &mut self.errors);
                    ended = SolveOutcome::Stalled;
                }
                if ended == SolveOutcome::Converged && !self.within(goals, settings, &self.errors) {
                    ended = SolveOutcome::Moving;
                }
            }
            if two_bone.is_some() {
                // The errors to report are the real targets'; the limbs met the points
                // the closed form aimed at, which is all a target out of reach gets.
                measure(
                    skeleton,
                    goals,
                    &self.pose,
                    &self.layout.active,
                    &mut self.errors,
                );
                if ended == SolveOutcome::Converged && !self.limbs_reach(goals, settings) {
                    ended = SolveOutcome::Stalled;
                }
            }
            iterations += used;
            outcome = match (outcome, ended) {
                (SolveOutcome::Stalled, _) | (_, SolveOutcome::Stalled) => SolveOutcome::Stalled,
                (SolveOutcome::Moving, _) | (_, SolveOutcome::Moving) => SolveOutcome::Moving,
                _ => SolveOutcome::Converged,
            };
        }
        // Every effector's error in the final pose (with one group, the group's last
        // measure already has them all).
        if self.roots.len() > 1 {
            self.measure_all(skeleton, goals);
        } else if !same_shape {
            self.shape.record(skeleton, goals, two_bone.is_some());
        }
        let (error, angle_error) = self.largest_errors(goals);
        Ok(SolveReport {
            error,
            angle_error,
            iterations,
            outcome,
        })
    }

    /// Iterates on the active effectors (one root's subtree) and returns the iterations
    /// used and how they ended.
    fn solve_group(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        limited: bool,
    ) -> Result<(u32, SolveOutcome), IkError> {
        // Beyond the reach of the straightened path: progress can only be a creep.
        let out_of_reach = goals.iter().enumerate().any(|(k, goal)| {
            self.layout.active[k]
                && goal.eye().is_none()
                && goal.position_weight > 0.0
                && Vec3A::from(goal.position).distance(self.pose.world[self.root[k]].translation)
                    > self.reach[k]
        });
        let n = skeleton.joints.len();
        let mut cost = measure(
            skeleton,
            goals,
            &self.pose,
            &self.layout.active,
            &mut self.errors,
        );
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Moving;
        // The cost before a kick out of a singular pose (see `kick`), once kicked, and
        // whether the kick was for a stall (or a crawl).
        let mut best_cost = None;
        let mut kicked_stalled = false;
        while !self.within(goals, settings, &self.errors) {
            if iterations == settings.max_iterations {
                break;
            }
            iterations += 1;
            self.saved.clear();
            self.saved
                .extend(skeleton.joints.iter().map(|j| j.rotation));
            if limited {
                self.step_from.clear();
                self.step_from.extend_from_slice(&self.saved);
                self.locked.clear();
                self.locked.resize(n, false);
            }

            // The step, with joints that would leave their limits clamped there and
            // removed from the Jacobian, so the others take up the error (Baerlocher &
            // Boulic's clamping loop). Each pass locks at least one more joint, so this
            // ends.
            self.aim.clone_from(&self.errors);
            for _pass in 0..=n {
                self.clamp_aim(settings);
                self.jacobian.build(
                    skeleton,
                    &self.pose,
                    &self.layout,
                    goals,
                    &self.aim,
                    limited.then_some(&self.locked[..]),
                );
                if !self.step(skeleton, settings) {
                    return Err(IkError::NumericalFailure);
                }
                if !limited {
                    break;
                }
                self.rotate(skeleton, 1.0, limited);
                let mut clamped_any = false;
                for (index, joint) in skeleton.joints.iter().enumerate() {
                    let Some(limits) = joint.limits else { continue };
                    if self.locked[index] {
                        continue;
                    }
                    let (clamped, changed) = limits.clamp(joint.model, joint.rotation);
                    if changed {
                        self.locked[index] = true;
                        self.step_from[index] = clamped;
                        clamped_any = true;
                    }
                }
                if !clamped_any {
                    break;
                }
                // Re-aim from the pose with the clamped joints at their limits.
                set_rotations(skeleton, &self.step_from);
                evaluate(
                    skeleton,
                    &mut self.pose,
                    goals,
                    &self.layout.active,
                    &mut self.aim,
                );
            }

            // Accept the step only if the weighted error shrinks; otherwise halve it.
            // This keeps every method monotone, so an unreachable target is approached
            // and then held still instead of oscillated around.
            let mut scale = 1.0;
            let mut accepted = None;
            for _ in 0..=MAX_HALVINGS {
                if scale * self.largest_turn < MIN_TURN && scale < 1.0 {
                    break;
                }
                self.rotate(skeleton, scale, limited);
                if limited {
                    clamp_all(skeleton);
                }
                let candidate = evaluate(
                    skeleton,
                    &mut self.pose,
                    goals,
                    &self.layout.active,
                    &mut self.candidate,
                );
                if candidate < cost {
                    accepted = Some(candidate);
                    break;
                }
                scale *= 0.5;
            }
            // Towards a target out of reach, a step that improves by less than a sliver
            // is not taken either: the limb has stretched as far as it can, and creeping
            // on would only shuffle the joints. Towards a reachable target any strict
            // improvement is kept, however slow.
            match accepted {
                Some(candidate)
                    if !out_of_reach
                        || self.within(goals, settings, &self.candidate)
                        || cost - candidate > STALL_FRACTION * cost =>
                {
                    let crawling = cost - candidate < CRAWL * cost;
                    cost = candidate;
                    core::mem::swap(&mut self.errors, &mut self.candidate);
                    // Barely moving short of a target within reach: a nearly straight
                    // limb crawls off its singular pose. Bend it as a stalled one is.
                    if crawling
                        && !self.within(goals, settings, &self.errors)
                        && best_cost.is_none()
                    {
                        self.best.clear();
                        self.best
                            .extend(skeleton.joints.iter().map(|joint| joint.rotation));
                        if self.kick(skeleton, goals, settings, true) {
                            best_cost = Some(cost);
                            kicked_stalled = false;
                            if limited {
                                clamp_all(skeleton);
                            }
                            let active = &self.layout.active;
                            cost =
                                evaluate(skeleton, &mut self.pose, goals, active, &mut self.errors);
                        }
                    }
                }
                _ => {
                    set_rotations(skeleton, &self.saved);
                    // No step helps, short of a target within reach: a straight limb
                    // (a T-pose, a target on its line) is singular there. Bend it once
                    // and iterate on; the best pose is kept if that finds nothing better.
                    if best_cost.is_none() && self.kick(skeleton, goals, settings, false) {
                        best_cost = Some(cost);
                        kicked_stalled = true;
                        self.best.clone_from(&self.saved);
                        if limited {
                            clamp_all(skeleton);
                        }
                        cost = evaluate(
                            skeleton,
                            &mut self.pose,
                            goals,
                            &self.layout.active,
                            &mut self.errors,
                        );
                        continue;
                    }
                    self.pose.evaluate(skeleton);
                    outcome = SolveOutcome::Stalled;
                    break;
                }
            }
        }
        if let Some(best) = best_cost
            && best < cost
        {
            set_rotations(skeleton, &self.best);
            evaluate(
                skeleton,
                &mut self.pose,
                goals,
                &self.layout.active,
                &mut self.errors,
            );
            // A crawl that found nothing better is still a crawl.
            outcome = if kicked_stalled {
                SolveOutcome::Stalled
            } else {
                SolveOutcome::Moving
            };
        }
        if self.within(goals, settings, &self.errors) {
            outcome = SolveOutcome::Converged;
        }
        Ok((iterations, outcome))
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

    /// Whether every active effector meets its goal in `errors`.
    fn within(&self, goals: &[Goal], settings: &SolveSettings, errors: &[EffectorError]) -> bool {
        errors
            .iter()
            .zip(goals)
            .zip(&self.layout.active)
            .all(|((e, goal), active)| {
                !active || e.within(goal, settings.tolerance, settings.angular_tolerance)
            })
    }

    /// Clamps each error aimed at (Buss & Kim's `D_max`: a fraction of the effector's
    /// reach, and of pi for rotations), for the adaptive axes and the step alike.
    fn clamp_aim(&mut self, settings: &SolveSettings) {
        let Some(fraction) = settings.error_clamp else {
            return;
        };
        for (e, reach) in self.aim.iter_mut().zip(&self.reach) {
            compact::clamp(e, fraction, *reach);
        }
    }

    /// The step for the current Jacobian and (clamped) `aim` errors into `delta`, scaled
    /// so that no joint turns more than `max_joint_step`. `false` when no finite step
    /// exists.
    fn step(&mut self, skeleton: &Skeleton, settings: &SolveSettings) -> bool {
        let layout = &self.layout;
        for block in &layout.blocks {
            let e = &self.aim[block.effector];
            let error = &mut self.error[block.row..];
            let wp = block.position_weight;
            for (row, value) in error[..3].iter_mut().zip(e.position.to_array()) {
                *row = wp * f64::from(value);
            }
            if let Some(wr) = block.rotation_weight {
                for (row, value) in error[3..6].iter_mut().zip(e.rotation.to_array()) {
                    *row = wr * f64::from(value);
                }
            }
        }
        if !settings.method.for_reach(self.group_reach).step(
            &self.jacobian.values,
            &self.error,
            &mut self.delta,
        ) {
            return false;
        }
        // Every moving joint's rotation vector (a ball joint turns by the length of its
        // rotation vector, not by its largest component).
        let mut largest = 0.0f32;
        for (turn, moving) in self.turn.iter_mut().zip(&layout.moving) {
            let columns = moving.column..moving.column + moving.dofs;
            *turn = joint_turn(
                &self.jacobian.axis[columns.clone()],
                &self.delta[columns],
                skeleton.joints[moving.joint].mobility(),
            );
            // Robust to a huge step (a transpose factor of 1e30) whose square overflows.
            largest = largest.max(crate::goal::length(*turn));
        }
        if largest > settings.max_joint_step {
            let shrink = settings.max_joint_step / largest;
            self.delta.iter_mut().for_each(|d| *d *= shrink);
            self.turn.iter_mut().for_each(|t| *t *= shrink);
        }
        self.largest_turn = largest.min(settings.max_joint_step);
        true
    }

    /// Selects the rows and columns of the active effectors and sizes the Jacobian and
    /// the step's buffers for them (no allocation once they have grown).
    fn select(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        self.layout.select(skeleton, goals);
        self.jacobian.prepare(skeleton, &self.layout);
        // Every row belongs to an active effector's block, so every value is written
        // in each step.
        self.error.clear();
        self.error.resize(self.layout.rows, 0.0);
        self.delta.clear();
        self.delta.resize(self.layout.column_joint.len(), 0.0);
        self.turn.clear();
        self.turn.resize(self.layout.moving.len(), Vec3A::ZERO);
    }

    /// Sets every moving joint to its step-start rotation (`saved`, or `step_from` with
    /// joint limits) turned by `scale * delta` about the columns' axes (all joints from
    /// the same Jacobian: a simultaneous step).
    fn rotate(&self, skeleton: &mut Skeleton, scale: f32, limited: bool) {
        let from = if limited {
            &self.step_from
        } else {
            &self.saved
        };
        if limited {
            // Joints clamped and locked keep their clamped rotation.
            for (joint, rotation) in skeleton.joints.iter_mut().zip(from) {
                joint.rotation = *rotation;
            }
        }
        for (moving, turn) in self.layout.moving.iter().zip(&self.turn) {
            let j = moving.joint;
            let turn = Quat::from_scaled_axis((*turn * scale).into());
            skeleton.joints[j].rotation = (turn * from[j]).normalize();
        }
    }

    /// Takes `skeleton` in for a solve, in one pass over its joints: with
    /// `check_values` every joint's and effector's values are checked (see
    /// [`Joint::values_pass`](crate::skeleton::Joint::values_pass)), and each joint's
    /// rotation is noted (to reset to, and to blend over) and its frame (see
    /// [`Pose::prepare`]). Then the goals are checked, and only then (the skeleton
    /// untouched on any error) a pose outside the limits (animation, or limits just
    /// added) is brought inside them. Returns whether any joint has limits.
    fn take_in(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        check_values: bool,
    ) -> Result<bool, IkError> {
        let n = skeleton.joints.len();
        self.pose.size(skeleton);
        self.initial.resize(n, Quat::IDENTITY);
        let (mut valid, mut unnormalised, mut limited) = (true, false, false);
        for ((joint, initial), framed) in skeleton
            .joints
            .iter()
            .zip(&mut self.initial)
            .zip(&mut self.pose.framed)
        {
            if check_values {
                valid &= joint.values_pass();
            }
            *initial = joint.rotation;
            *framed = Pose::is_framed(joint);
            unnormalised |= (joint.rotation.length_squared() - 1.0).abs() > 1e-6;
            limited |= joint.limits.is_some();
        }
        if check_values {
            skeleton.validate_values_with(valid)?;
        }
        for goal in goals {
            goal.validate()?;
        }
        if unnormalised {
            // A rotation left slightly off unit length (by a user or an importer) means
            // the rotation: unnormalised it would scale its joint, and the first step's
            // normalised rotations would jump.
            for joint in &mut skeleton.joints {
                if (joint.rotation.length_squared() - 1.0).abs() > 1e-6 {
                    joint.rotation = joint.rotation.normalize();
                }
            }
        }
        if limited {
            clamp_all(skeleton);
        }
        Ok(limited)
    }

    /// Rejects an effector on its own joint (which could not move it), and records each
    /// effector's reach and root.
    fn check_bones(&mut self, skeleton: &Skeleton) -> Result<(), IkError> {
        self.reach.clear();
        self.root.clear();
        let world = &self.pose.world;
        for (k, effector) in skeleton.effectors.iter().enumerate() {
            let last = self.pose.effector[k].distance(world[effector.joint].translation);
            let mut reach = last;
            let mut joint = effector.joint;
            while let Some(parent) = skeleton.joints[joint].parent {
                reach += world[joint].translation.distance(world[parent].translation);
                joint = parent;
            }
            // Consecutive joints may coincide (a ball joint split into hinges, a twist
            // bone): their columns stay well defined. The last bone may not vanish.
            if last <= 1e-6 * reach {
                return Err(IkError::ZeroLengthBone {
                    joint: effector.joint,
                });
            }
            self.reach.push(reach);
            self.root.push(joint);
        }
        Ok(())
    }

    /// Measures `skeleton`'s current pose against `goals` (after a blend, say) without
    /// moving it: the largest position and angle errors of the effectors that count, as
    /// a solve reports them. [`Solver::effector_errors`] then gives each one's.
    pub fn measure(&mut self, skeleton: &Skeleton, goals: &[Goal]) -> Result<(f32, f32), IkError> {
        check_goals(skeleton, goals)?;
        self.pose.prepare(skeleton);
        self.pose.evaluate(skeleton);
        let relative = self.relative_goals(goals);
        self.measure_all(skeleton, &relative);
        self.relative = relative;
        Ok(self.largest_errors(goals))
    }

    /// Every effector's errors in the evaluated pose, into `errors` (all made active).
    fn measure_all(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        // A single root's layout has every effector active already.
        let active = &mut self.layout.active;
        if active.len() == skeleton.effectors.len() {
            active.fill(true);
        } else {
            self.shape.laid_out = false;
            active.clear();
            active.resize(skeleton.effectors.len(), true);
        }
        measure(
            skeleton,
            goals,
            &self.pose,
            &self.layout.active,
            &mut self.errors,
        );
    }

    /// The largest position and angle errors in `errors` of the effectors that count.
    fn largest_errors(&self, goals: &[Goal]) -> (f32, f32) {
        let counted = |weight: f32, value: f32| if weight > 0.0 { value } else { 0.0 };
        self.errors
            .iter()
            .zip(goals)
            .fold((0.0f32, 0.0f32), |(distance, angle), (e, goal)| {
                (
                    distance.max(counted(goal.position_weight, e.distance)),
                    angle.max(counted(goal.rotation_weight, e.angle)),
                )
            })
    }

    /// Each effector's distance to its target (metres) and angle to its target rotation
    /// (radians, 0 without one) after the last solve.
    pub fn effector_errors(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        self.errors.iter().map(|e| (e.distance, e.angle))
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

/// Sets every joint's rotation from `rotations` (in the skeleton's order).
fn set_rotations(skeleton: &mut Skeleton, rotations: &[Quat]) {
    for (joint, rotation) in skeleton.joints.iter_mut().zip(rotations) {
        joint.rotation = *rotation;
    }
}

/// A joint's rotation vector in a step: its columns' axes times their step, back in the
/// joint's own variable by its `mobility` (weighted least squares: a stiff joint's share
/// shrinks twice, column and turn).
fn joint_turn(axes: &[Vec3A], deltas: &[f32], mobility: f32) -> Vec3A {
    let mut turn = Vec3A::ZERO;
    for (axis, delta) in axes.iter().zip(deltas) {
        turn += *axis * *delta;
    }
    turn * mobility
}

/// Evaluates `pose` for `skeleton`'s rotations and measures it (see [`measure`]).
fn evaluate(
    skeleton: &Skeleton,
    pose: &mut Pose,
    goals: &[Goal],
    active: &[bool],
    errors: &mut Vec<EffectorError>,
) -> f32 {
    pose.evaluate(skeleton);
    measure(skeleton, goals, pose, active, errors)
}

/// Measures every effector's error into `errors` and returns the weighted cost of the
/// `active` ones.
fn measure(
    skeleton: &Skeleton,
    goals: &[Goal],
    pose: &Pose,
    active: &[bool],
    errors: &mut Vec<EffectorError>,
) -> f32 {
    errors.clear();
    let mut cost = 0.0;
    for (k, (effector, goal)) in skeleton.effectors.iter().zip(goals).enumerate() {
        let error = EffectorError::measure(
            goal,
            &pose.world[effector.joint],
            pose.effector[k],
            effector.rotation,
        );
        if active[k] {
            cost += error.cost(goal);
        }
        errors.push(error);
    }
    cost.sqrt()
}

/// Checks `skeleton`, and that `goals` has one goal per effector.
fn check_goals(skeleton: &Skeleton, goals: &[Goal]) -> Result<(), IkError> {
    skeleton.validate()?;
    if goals.len() != skeleton.effectors.len() {
        return Err(IkError::InvalidParameter {
            name: "goals",
            requirement: "one per effector",
        });
    }
    // An eye on its effector has no line of sight to turn.
    for (goal, effector) in goals.iter().zip(&skeleton.effectors) {
        if let Some(eye) = goal.eye()
            && (effector.offset - eye).length_squared() <= ON_EYE * ON_EYE
        {
            return Err(IkError::InvalidParameter {
                name: "aim_from",
                requirement: "away from the effector (the line of sight runs from the eye through it)",
            });
        }
    }
    Ok(())
}

/// Clamps every limited joint into its limits.
fn clamp_all(skeleton: &mut Skeleton) {
    for joint in &mut skeleton.joints {
        if let Some(limits) = joint.limits {
            joint.rotation = limits.clamp(joint.model, joint.rotation).0;
        }
    }
}
