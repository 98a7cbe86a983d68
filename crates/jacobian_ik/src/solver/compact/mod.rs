//! The solver's path for a short chain: one effector at the end of at most
//! [`COMPACT_JOINTS`] joints in a line, a position goal (with or without a rotation), no
//! limits, no pole and no aim. That is what an arm or a leg of a game character is, and
//! the general loop's bookkeeping (layouts, paths, blocks, one buffer per quantity) costs
//! it more than its arithmetic does.
//!
//! The same iteration as the general loop, in the same order of operations, on data
//! that fits in registers and in the solver's own fixed arrays: the same pose, the same
//! Jacobian columns, the same step of the same method, the same acceptance rule and the
//! same report. Whatever the general loop would do beyond the plain case (a target out
//! of reach, a step that makes no progress, a crawl near a singular pose, bad input) is
//! left to it: the skeleton is put back as it came and the general loop solves it from
//! the start. So the result is the general loop's, bit for bit (the tests compare them).

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};

use super::{
    ANGULAR_RESOLUTION, CRAWL, FAR, MAX_HALVINGS, MIN_TURN, POSITION_RESOLUTION, SolveOutcome,
    SolveReport, SolveSettings, Solver, joint_turn,
};
use crate::Method;
use crate::goal::{EffectorError, Goal};
use crate::skeleton::{JointModel, Skeleton};

/// The most joints the compact path takes.
pub(crate) const COMPACT_JOINTS: usize = 8;
/// Its most columns (every joint a ball).
const COLUMNS: usize = 3 * COMPACT_JOINTS;
/// Cross products below this (relative to the lengths involved) count as zero (the
/// Jacobian's own threshold).
const DEGENERATE: f32 = 1e-6;

/// The compact path's state, kept in the solver so that a solve neither allocates nor
/// clears large arrays on the stack.
#[derive(Clone, Debug)]
pub(crate) struct Compact {
    /// Each joint's local transform, its parent frame's and its own world transform
    /// (relative to the first joint's frame origin, as the general pose).
    local: [Affine3A; COMPACT_JOINTS],
    parent_world: [Affine3A; COMPACT_JOINTS],
    world: [Affine3A; COMPACT_JOINTS],
    /// The effector's position in that frame.
    effector: Vec3A,
    /// The rotations the solve was given (put back when the general loop takes over).
    given: [Quat; COMPACT_JOINTS],
    /// The rotations before the current iteration.
    saved: [Quat; COMPACT_JOINTS],
    /// Each hinge's unit axis in its joint's frame.
    hinge: [Vec3A; COMPACT_JOINTS],
    /// The effector in each joint's parent frame.
    to_effector: [Vec3A; COMPACT_JOINTS],
    /// Each column's axis, and the columns, `rows` values each.
    axis: [Vec3A; COLUMNS],
    values: [f64; 6 * COLUMNS],
    error: [f64; 6],
    delta: [f32; COLUMNS],
    /// Each joint's rotation vector in the step.
    turn: [Vec3A; COMPACT_JOINTS],
}

impl Default for Compact {
    fn default() -> Self {
        Self {
            local: [Affine3A::IDENTITY; COMPACT_JOINTS],
            parent_world: [Affine3A::IDENTITY; COMPACT_JOINTS],
            world: [Affine3A::IDENTITY; COMPACT_JOINTS],
            effector: Vec3A::ZERO,
            given: [Quat::IDENTITY; COMPACT_JOINTS],
            saved: [Quat::IDENTITY; COMPACT_JOINTS],
            hinge: [Vec3A::ZERO; COMPACT_JOINTS],
            to_effector: [Vec3A::ZERO; COMPACT_JOINTS],
            axis: [Vec3A::ZERO; COLUMNS],
            values: [0.0; 6 * COLUMNS],
            error: [0.0; 6],
            delta: [0.0; COLUMNS],
            turn: [Vec3A::ZERO; COMPACT_JOINTS],
        }
    }
}

/// What one solve on the compact path works with besides its arrays.
struct Plain<'a> {
    /// The goal relative to the pose's origin.
    goal: Goal,
    settings: SolveSettings,
    /// The reach of the chain (its bones' lengths), for the error clamp and the damping.
    reach: f32,
    /// The columns of each joint, and the rows (3, or 6 with a rotation goal).
    dofs: [usize; COMPACT_JOINTS],
    rows: usize,
    skeleton: &'a mut Skeleton,
}

impl Solver {
    /// The compact path's solve of `skeleton` towards `goals`, or `None` when the
    /// general loop is to solve it (the skeleton then as it came).
    pub(super) fn solve_compact(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
    ) -> Option<SolveReport> {
        let [goal] = goals else { return None };
        if !plain(skeleton, goal, settings) {
            return None;
        }
        let (dofs, unnormalised) = self.compact.take_in(skeleton)?;
        // (The general checks name what is wrong.)
        if goal.validate().is_err() {
            return None;
        }
        if unnormalised {
            for joint in &mut skeleton.joints {
                if (joint.rotation.length_squared() - 1.0).abs() > 1e-6 {
                    joint.rotation = joint.rotation.normalize();
                }
            }
        }
        let origin = skeleton.joints[0].frame.translation;
        let mut relative = *goal;
        relative.position -= Vec3::from(origin);
        let mut plain = Plain {
            goal: relative,
            settings: *settings,
            reach: 0.0,
            dofs,
            rows: goal.kind.rows(),
            skeleton,
        };
        let n = plain.skeleton.joints.len();
        match self.compact_iterations(&mut plain, origin) {
            Some(report) => {
                self.initial.clear();
                self.initial.extend_from_slice(&self.compact.given[..n]);
                Some(report)
            }
            None => {
                for (joint, given) in plain.skeleton.joints.iter_mut().zip(&self.compact.given) {
                    joint.rotation = *given;
                }
                None
            }
        }
    }

    /// The iterations of [`Solver::solve_compact`] once the input is taken in; `None` to
    /// leave the solve to the general loop.
    fn compact_iterations(&mut self, plain: &mut Plain, origin: Vec3A) -> Option<SolveReport> {
        self.compact.evaluate(plain.skeleton, origin);
        self.compact.take_reach(plain)?;
        let goal = plain.goal;
        let settings = plain.settings;
        let mut errors = self.compact.errors(plain);
        let mut cost = errors.cost(&goal).sqrt();
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Moving;
        while !errors.within(&goal, settings.tolerance, settings.angular_tolerance) {
            if iterations == settings.max_iterations {
                break;
            }
            iterations += 1;
            for (saved, joint) in self.compact.saved.iter_mut().zip(&plain.skeleton.joints) {
                *saved = joint.rotation;
            }
            let mut aim = errors;
            if let Some(fraction) = settings.error_clamp {
                clamp(&mut aim, fraction, plain.reach);
            }
            self.compact.build(plain, &aim);
            let largest_turn = self.compact.step(plain, &aim)?;
            // No progress, or a crawl short of the target: the general loop bends the
            // limb out of its singular pose.
            let (candidate, trial) = self.compact.halve(plain, origin, largest_turn, cost)?;
            let crawling = cost - candidate < CRAWL * cost;
            cost = candidate;
            errors = trial;
            if crawling && !errors.within(&goal, settings.tolerance, settings.angular_tolerance) {
                return None;
            }
        }
        if errors.within(&goal, settings.tolerance, settings.angular_tolerance) {
            outcome = SolveOutcome::Converged;
        }
        self.errors.clear();
        self.errors.push(errors);
        let counted = |weight: f32, value: f32| if weight > 0.0 { value } else { 0.0 };
        Some(SolveReport {
            error: 0.0f32.max(counted(goal.position_weight, errors.distance)),
            angle_error: 0.0f32.max(counted(goal.rotation_weight, errors.angle)),
            iterations,
            outcome,
        })
    }
}

/// Whether the shape of `skeleton`, `goal` and `settings` is one the compact path takes:
/// one effector at the end of a short chain, no pole, no aim, an iterative method.
fn plain(skeleton: &Skeleton, goal: &Goal, settings: &SolveSettings) -> bool {
    let n = skeleton.joints.len();
    (1..=COMPACT_JOINTS).contains(&n)
        && skeleton.effectors.len() == 1
        && skeleton.effectors[0].joint == n - 1
        && goal.pole.is_none()
        && goal.eye().is_none()
        && !matches!(settings.method, Method::TwoBone { .. })
}

impl Compact {
    /// Takes in the joints of a plain chain: each joint's columns and hinge axis, the
    /// rotations given; with whether some rotation is off unit length. `None` when the
    /// chain is not plain (not a line, limits, a bad axis) or a value is out of range
    /// (the general checks name what is wrong; a non-finite one shows in the evaluated
    /// pose, see `take_reach`).
    fn take_in(&mut self, skeleton: &Skeleton) -> Option<([usize; COMPACT_JOINTS], bool)> {
        let mut dofs = [0; COMPACT_JOINTS];
        let mut valid = true;
        let mut unnormalised = false;
        for (j, joint) in skeleton.joints.iter().enumerate() {
            let line = if j == 0 {
                joint.parent.is_none()
            } else {
                joint.parent == Some(j - 1)
            };
            if !line || joint.limits.is_some() {
                return None;
            }
            dofs[j] = joint.model.dofs();
            self.hinge[j] = match joint.model {
                JointModel::Hinge { axis } => {
                    // (The general checks name a bad axis.)
                    if !(axis.is_finite() && axis.length_squared() > 1e-12) {
                        return None;
                    }
                    Vec3A::from(axis).normalize()
                }
                _ => Vec3A::ZERO,
            };
            // (Finiteness shows in the evaluated pose: see `take_reach`.)
            valid &= joint.ranges_pass();
            self.given[j] = joint.rotation;
            unnormalised |= (joint.rotation.length_squared() - 1.0).abs() > 1e-6;
        }
        let effector = skeleton.effectors[0];
        valid &= Vec3A::from(effector.offset).is_finite()
            & glam::Vec4::from(effector.rotation).is_finite()
            & (effector.rotation.length_squared() > 1e-12);
        valid.then_some((dofs, unnormalised))
    }

    /// The chain's reach in the evaluated pose into `plain`, with the tolerances no finer
    /// than `f32` resolves there; `None` for the general loop's cases (a non-finite pose,
    /// a last bone of no length, a far target or one out of reach).
    fn take_reach(&self, plain: &mut Plain) -> Option<()> {
        let n = plain.skeleton.joints.len();
        let world = &self.world;
        // A non-finite joint value (or a pose that overflows) gives a non-finite world
        // transform; the general checks name it. One sum is finite only if every term is.
        let mut sum = self.effector;
        for world in &world[..n] {
            sum += world.matrix3.x_axis + world.matrix3.y_axis + world.matrix3.z_axis;
            sum += world.translation;
        }
        if !sum.is_finite() {
            return None;
        }
        // The chain's reach; a last bone of no length is an error the general checks
        // name.
        let last = self.effector.distance(world[n - 1].translation);
        let mut reach = last;
        // (Summed from the effector up, as the general checks do.)
        for j in (1..n).rev() {
            reach += world[j].translation.distance(world[j - 1].translation);
        }
        if last <= 1e-6 * reach {
            return None;
        }
        plain.reach = reach;
        let root = world[0].translation;
        let extent = root.abs().max_element() + reach;
        let settings = &mut plain.settings;
        settings.tolerance = settings.tolerance.max(POSITION_RESOLUTION * extent);
        settings.angular_tolerance = settings.angular_tolerance.max(ANGULAR_RESOLUTION);
        let goal = &plain.goal;
        if goal.position_weight > 0.0 {
            let offset = Vec3A::from(goal.position) - root;
            // Far (aimed at through a nearer point) or out of reach (progress is a
            // creep, with its own acceptance rule): the general loop's cases.
            if crate::goal::length(offset) > FAR * reach
                || Vec3A::from(goal.position).distance(root) > reach
            {
                return None;
            }
        }
        Some(())
    }

    /// The effector's errors in the evaluated pose.
    #[inline]
    fn errors(&self, plain: &Plain) -> EffectorError {
        let n = plain.skeleton.joints.len();
        let rotation = plain.skeleton.effectors[0].rotation;
        EffectorError::measure(&plain.goal, &self.world[n - 1], self.effector, rotation)
    }

    /// The step taken from the saved rotations, halved until the error shrinks below
    /// `cost`: the new cost and errors (the pose then evaluated there), or `None` when no
    /// step of a useful size makes progress.
    #[inline]
    fn halve(
        &mut self,
        plain: &mut Plain,
        origin: Vec3A,
        largest_turn: f32,
        cost: f32,
    ) -> Option<(f32, EffectorError)> {
        let mut scale = 1.0;
        for _ in 0..=MAX_HALVINGS {
            if scale * largest_turn < MIN_TURN && scale < 1.0 {
                break;
            }
            self.rotate(plain.skeleton, scale);
            self.evaluate(plain.skeleton, origin);
            let trial = self.errors(plain);
            let candidate = trial.cost(&plain.goal).sqrt();
            if candidate < cost {
                return Some((candidate, trial));
            }
            scale *= 0.5;
        }
        None
    }

    /// Forward kinematics of the chain, relative to `origin` (the general pose's).
    fn evaluate(&mut self, skeleton: &Skeleton, origin: Vec3A) {
        let mut previous = Affine3A::IDENTITY;
        for (j, joint) in skeleton.joints.iter().enumerate() {
            let matrix = joint.local_matrix();
            let parent = if j == 0 {
                let mut base = joint.frame;
                base.translation -= origin;
                base
            } else if joint.frame != Affine3A::IDENTITY {
                previous * joint.frame
            } else {
                previous
            };
            previous = parent * matrix;
            self.local[j] = matrix;
            self.parent_world[j] = parent;
            self.world[j] = previous;
        }
        let effector = &skeleton.effectors[0];
        self.effector = previous.transform_point3a(effector.offset.into());
    }

    /// The Jacobian's columns in the evaluated pose, aimed at `aim` (the general
    /// Jacobian's, for one effector on every joint's path).
    fn build(&mut self, plain: &Plain, aim: &EffectorError) {
        let skeleton = &*plain.skeleton;
        let n = skeleton.joints.len();
        let mut local = Vec3A::from(skeleton.effectors[0].offset);
        for j in (0..n).rev() {
            let matrix = &self.local[j];
            let r = matrix.matrix3 * local;
            self.to_effector[j] = r;
            local = matrix.translation + r;
            let bone = &skeleton.joints[j];
            if j > 0 && bone.frame != Affine3A::IDENTITY {
                local = bone.frame.transform_point3a(local);
            }
        }
        let goal = &plain.goal;
        let rows = plain.rows;
        let oriented = goal.is_oriented();
        let wp = f64::from(goal.position_weight);
        let wr = f64::from(goal.rotation_weight);
        let mut column = 0;
        for (j, joint) in skeleton.joints.iter().enumerate() {
            let linear = self.parent_world[j].matrix3;
            let mut axes = [Vec3A::ZERO; 3];
            match joint.model {
                JointModel::Adaptive => {
                    axes[0] = adaptive_axis(self.to_effector[j], linear, aim, goal);
                }
                JointModel::Ball => axes = [Vec3A::X, Vec3A::Y, Vec3A::Z],
                JointModel::Hinge { .. } => axes[0] = joint.rotation * self.hinge[j],
            }
            let mobility = joint.mobility();
            let free = mobility > 0.0;
            let handedness = if oriented && linear.determinant() < 0.0 {
                -1.0
            } else {
                1.0
            };
            for axis in &axes[..plain.dofs[j]] {
                self.axis[column] = *axis;
                let values = &mut self.values[column * rows..(column + 1) * rows];
                let angular = if oriented && free {
                    (linear * *axis).normalize_or_zero() * (handedness * mobility)
                } else {
                    Vec3A::ZERO
                };
                let mut moved = Vec3A::ZERO;
                if free {
                    moved = linear * axis.cross(self.to_effector[j]) * mobility;
                }
                values[0] = wp * f64::from(moved.x);
                values[1] = wp * f64::from(moved.y);
                values[2] = wp * f64::from(moved.z);
                if oriented {
                    values[3] = wr * f64::from(angular.x);
                    values[4] = wr * f64::from(angular.y);
                    values[5] = wr * f64::from(angular.z);
                }
                column += 1;
            }
        }
    }

    /// The step towards `aim` into `turn` (scaled so no joint turns more than the
    /// largest step); its largest turn, or `None` when no finite step exists (the
    /// general loop then reports it).
    fn step(&mut self, plain: &Plain, aim: &EffectorError) -> Option<f32> {
        let goal = &plain.goal;
        let settings = &plain.settings;
        let rows = plain.rows;
        let wp = f64::from(goal.position_weight);
        for (row, value) in self.error[..3].iter_mut().zip(aim.position.to_array()) {
            *row = wp * f64::from(value);
        }
        if rows == 6 {
            let wr = f64::from(goal.rotation_weight);
            for (row, value) in self.error[3..6].iter_mut().zip(aim.rotation.to_array()) {
                *row = wr * f64::from(value);
            }
        }
        let columns: usize = plain.dofs[..plain.skeleton.joints.len()].iter().sum();
        if !settings.method.for_reach(plain.reach).step(
            &self.values[..rows * columns],
            &self.error[..rows],
            &mut self.delta[..columns],
        ) {
            return None;
        }
        let mut largest = 0.0f32;
        let mut column = 0;
        for (j, joint) in plain.skeleton.joints.iter().enumerate() {
            let columns = column..column + plain.dofs[j];
            column = columns.end;
            let turn = joint_turn(
                &self.axis[columns.clone()],
                &self.delta[columns],
                joint.mobility(),
            );
            largest = largest.max(crate::goal::length(turn));
            self.turn[j] = turn;
        }
        let n = plain.skeleton.joints.len();
        if largest > settings.max_joint_step {
            let shrink = settings.max_joint_step / largest;
            self.delta[..column].iter_mut().for_each(|d| *d *= shrink);
            self.turn[..n].iter_mut().for_each(|t| *t *= shrink);
        }
        Some(largest.min(settings.max_joint_step))
    }

    /// Every joint at its saved rotation turned by `scale` times its step.
    fn rotate(&self, skeleton: &mut Skeleton, scale: f32) {
        for ((joint, turn), from) in skeleton.joints.iter_mut().zip(&self.turn).zip(&self.saved) {
            let turn = Quat::from_scaled_axis((*turn * scale).into());
            joint.rotation = (turn * *from).normalize();
        }
    }
}

/// Clamps one effector's error aimed at to `fraction` of its `reach` (and of pi for its
/// rotation): the clamp of both paths.
pub(super) fn clamp(e: &mut EffectorError, fraction: f32, reach: f32) {
    let limit = fraction * reach;
    // The step's own error (for an aim goal the sideways error, not the chord).
    let length = e.position.length();
    if length > limit {
        e.position *= limit / length;
    }
    let limit = fraction * core::f32::consts::PI;
    if e.angle > limit {
        e.rotation *= limit / e.angle;
        e.angle = limit;
    }
}

/// The general Jacobian's adaptive axis for one effector (see its documentation).
fn adaptive_axis(r: Vec3A, linear: Mat3A, aim: &EffectorError, goal: &Goal) -> Vec3A {
    let pulled = linear.transpose() * aim.position * goal.position_weight.powi(2);
    let sum = Vec3A::ZERO + r.cross(pulled);
    let scale = 0.0 + r.length() * pulled.length();
    let length = sum.length();
    if length > DEGENERATE * scale && length > 0.0 {
        sum / length
    } else if let Some(direction) = r.try_normalize() {
        direction.any_orthonormal_vector()
    } else {
        Vec3A::X
    }
}

#[cfg(test)]
mod tests;
