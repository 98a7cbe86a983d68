//! The iterations on one root's effectors: the clamped step (Baerlocher & Boulic's
//! clamping loop), the halvings that keep every method monotone, the stall rule towards
//! targets out of reach, and the kick out of a singular pose; and the step's parts (the
//! rows and columns selected, the method's step, the joints turned by it).

use glam::{Quat, Vec3A};

use super::{
    CRAWL, MAX_HALVINGS, MIN_TURN, STALL_FRACTION, SolveOutcome, SolveSettings, Solver, clamp_all,
    compact, evaluate,
};
use crate::IkError;
use crate::goal::Goal;
use crate::skeleton::Skeleton;

/// The one kick out of a singular pose a group may take (see `Solver::kick`).
#[derive(Clone, Copy, Debug, Default)]
struct Kicked {
    /// The cost before the kick, once kicked (its pose is in `Solver::best`).
    before: Option<f32>,
    /// Whether the kick was for a stall (no step helped), not a crawl.
    stalled: bool,
}

impl Solver {
    /// Iterates on the active effectors (one root's subtree) and returns the iterations
    /// used and how they ended.
    pub(super) fn solve_group(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        limited: bool,
    ) -> Result<(u32, SolveOutcome), IkError> {
        let out_of_reach = self.out_of_reach(goals);
        let mut cost = self.measure_errors(skeleton, goals);
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Moving;
        let mut kicked = Kicked::default();
        while !self.within(goals, settings, &self.errors) {
            if iterations == settings.max_iterations {
                break;
            }
            iterations += 1;
            self.clamped_step(skeleton, goals, settings, limited)?;
            // Towards a target out of reach, a step that improves by less than a sliver
            // is not taken either: the limb has stretched as far as it can, and creeping
            // on would only shuffle the joints. Towards a reachable target any strict
            // improvement is kept, however slow.
            match self.halve_until_better(skeleton, goals, limited, cost) {
                Some(candidate)
                    if !out_of_reach
                        || self.within(goals, settings, &self.candidate)
                        || cost - candidate > STALL_FRACTION * cost =>
                {
                    cost = self.take_step(
                        skeleton,
                        goals,
                        settings,
                        limited,
                        (cost, candidate),
                        &mut kicked,
                    );
                }
                _ => {
                    set_rotations(skeleton, &self.saved);
                    // No step helps, short of a target within reach: a straight limb
                    // (a T-pose, a target on its line) is singular there. Bend it once
                    // and iterate on; the best pose is kept if that finds nothing better.
                    if kicked.before.is_none() && self.kick(skeleton, goals, settings, false) {
                        self.best.clone_from(&self.saved);
                        cost = self.after_kick(skeleton, goals, limited, cost, true, &mut kicked);
                        continue;
                    }
                    self.pose.evaluate(skeleton);
                    outcome = SolveOutcome::Stalled;
                    break;
                }
            }
        }
        if let Some(best) = kicked.before
            && best < cost
        {
            set_rotations(skeleton, &self.best);
            self.evaluate_errors(skeleton, goals);
            // A crawl that found nothing better is still a crawl.
            outcome = if kicked.stalled {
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

    /// Whether an active effector's target is beyond the reach of its straightened path:
    /// then progress can only be a creep.
    fn out_of_reach(&self, goals: &[Goal]) -> bool {
        goals.iter().enumerate().any(|(k, goal)| {
            self.layout.active[k]
                && goal.eye().is_none()
                && goal.position_weight > 0.0
                && Vec3A::from(goal.position).distance(self.pose.world[self.root[k]].translation)
                    > self.reach[k]
        })
    }

    /// The step of one iteration into `delta` and `turn`, from the rotations it starts
    /// at (kept in `saved`): with joint limits, the joints that would leave theirs are
    /// clamped there and removed from the Jacobian, so the others take up the error
    /// (Baerlocher & Boulic's clamping loop; each pass locks at least one more joint, so
    /// this ends), and the step starts from the clamped rotations (`step_from`).
    fn clamped_step(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        limited: bool,
    ) -> Result<(), IkError> {
        let n = skeleton.joints.len();
        self.saved.clear();
        self.saved
            .extend(skeleton.joints.iter().map(|j| j.rotation));
        if limited {
            self.step_from.clear();
            self.step_from.extend_from_slice(&self.saved);
            self.locked.clear();
            self.locked.resize(n, false);
        }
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
            if !limited || !self.lock_clamped(skeleton) {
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
        Ok(())
    }

    /// Applies the whole step, then locks each joint it would take out of its limits at
    /// the limit (in `step_from` and `locked`). Returns whether any was.
    fn lock_clamped(&mut self, skeleton: &mut Skeleton) -> bool {
        self.rotate(skeleton, 1.0, true);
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
        clamped_any
    }

    /// Tries the step, halving it while it does not make the weighted error smaller than
    /// `cost` (until its largest turn is below `MIN_TURN`): the accepting rule that keeps
    /// every method monotone, so an unreachable target is approached and then held still
    /// instead of oscillated around. Returns the cost of the step taken, with its errors
    /// in `candidate` and the skeleton in its pose; `None` when no step helped.
    fn halve_until_better(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        limited: bool,
        cost: f32,
    ) -> Option<f32> {
        let mut scale = 1.0;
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
                return Some(candidate);
            }
            scale *= 0.5;
        }
        None
    }

    /// Takes a step that brought the cost from `costs.0` to `costs.1` (its errors in
    /// `candidate`), and returns the cost now. A step barely moving short of a target
    /// within reach is a nearly straight limb crawling off its singular pose: it is
    /// bent as a stalled one is (once: see [`Kicked`]).
    fn take_step(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        limited: bool,
        (cost, candidate): (f32, f32),
        kicked: &mut Kicked,
    ) -> f32 {
        let crawling = cost - candidate < CRAWL * cost;
        core::mem::swap(&mut self.errors, &mut self.candidate);
        if crawling && !self.within(goals, settings, &self.errors) && kicked.before.is_none() {
            self.best.clear();
            self.best
                .extend(skeleton.joints.iter().map(|joint| joint.rotation));
            if self.kick(skeleton, goals, settings, true) {
                return self.after_kick(skeleton, goals, limited, candidate, false, kicked);
            }
        }
        candidate
    }

    /// Notes a kick from a pose of `cost` (for a stall when `stalled`, else a crawl),
    /// brings the kicked pose into the limits and returns its cost.
    fn after_kick(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        limited: bool,
        cost: f32,
        stalled: bool,
        kicked: &mut Kicked,
    ) -> f32 {
        *kicked = Kicked {
            before: Some(cost),
            stalled,
        };
        if limited {
            clamp_all(skeleton);
        }
        self.evaluate_errors(skeleton, goals)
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
    pub(super) fn select(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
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
}

/// Sets every joint's rotation from `rotations` (in the skeleton's order).
pub(super) fn set_rotations(skeleton: &mut Skeleton, rotations: &[Quat]) {
    for (joint, rotation) in skeleton.joints.iter_mut().zip(rotations) {
        joint.rotation = *rotation;
    }
}

/// A joint's rotation vector in a step: its columns' axes times their step, back in the
/// joint's own variable by its `mobility` (weighted least squares: a stiff joint's share
/// shrinks twice, column and turn).
pub(super) fn joint_turn(axes: &[Vec3A], deltas: &[f32], mobility: f32) -> Vec3A {
    let mut turn = Vec3A::ZERO;
    for (axis, delta) in axes.iter().zip(deltas) {
        turn += *axis * *delta;
    }
    turn * mobility
}
