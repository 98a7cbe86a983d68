//! What a solve takes in and how far its pose is from the goals: the checks of the
//! skeleton and the goals, and the measures of each effector's error.

use glam::Quat;

use super::{ON_EYE, SolveSettings, Solver, clamp_all};
use crate::IkError;
use crate::goal::{EffectorError, Goal, GoalKind};
use crate::jacobian::Pose;
use crate::skeleton::Skeleton;

impl Solver {
    /// Takes `skeleton` in for a solve, in one pass over its joints: with
    /// `check_values` every joint's and effector's values are checked (see
    /// [`Joint::values_pass`](crate::skeleton::Joint::values_pass)), and each joint's
    /// rotation is noted (to reset to, and to blend over) and its frame (see
    /// [`Pose::prepare`]). Then the goals are checked, and only then (the skeleton
    /// untouched on any error) a pose outside the limits (animation, or limits just
    /// added) is brought inside them. Returns whether any joint has limits.
    pub(super) fn take_in(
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

    /// Rejects an effector on its own joint with a goal of position only (the joint could
    /// not move it; one that orients or aims turns it), and records each effector's reach
    /// and root.
    pub(super) fn check_bones(
        &mut self,
        skeleton: &Skeleton,
        goals: &[Goal],
    ) -> Result<(), IkError> {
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
            // bone): their columns stay well defined. The last bone may not vanish, but
            // for a goal that turns the effector (a hand's rotation, a head's aim).
            let turns = goals
                .get(k)
                .is_some_and(|goal| goal.kind != GoalKind::Reach);
            if last <= 1e-6 * reach && !turns {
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

    /// Every effector's error in the evaluated pose into `errors`; returns the weighted
    /// cost of the active ones (see [`measure`]).
    #[inline]
    pub(super) fn measure_errors(&mut self, skeleton: &Skeleton, goals: &[Goal]) -> f32 {
        measure(
            skeleton,
            goals,
            &self.pose,
            &self.layout.active,
            &mut self.errors,
        )
    }

    /// The pose evaluated for `skeleton`'s rotations, then [`Solver::measure_errors`].
    #[inline]
    pub(super) fn evaluate_errors(&mut self, skeleton: &Skeleton, goals: &[Goal]) -> f32 {
        self.pose.evaluate(skeleton);
        self.measure_errors(skeleton, goals)
    }

    /// Every effector's errors in the evaluated pose, into `errors` (all made active).
    pub(super) fn measure_all(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        // A single root's layout has every effector active already.
        let active = &mut self.layout.active;
        if active.len() == skeleton.effectors.len() {
            active.fill(true);
        } else {
            self.shape.laid_out = false;
            active.clear();
            active.resize(skeleton.effectors.len(), true);
        }
        self.measure_errors(skeleton, goals);
    }

    /// The largest position and angle errors in `errors` of the effectors that count.
    pub(super) fn largest_errors(&self, goals: &[Goal]) -> (f32, f32) {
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
    pub fn effector_errors(&self) -> impl ExactSizeIterator<Item = (f32, f32)> + '_ {
        self.errors.iter().map(|e| (e.distance, e.angle))
    }

    /// Whether every active effector meets its goal in `errors`.
    pub(super) fn within(
        &self,
        goals: &[Goal],
        settings: &SolveSettings,
        errors: &[EffectorError],
    ) -> bool {
        errors
            .iter()
            .zip(goals)
            .zip(&self.layout.active)
            .all(|((e, goal), active)| {
                !active || e.within(goal, settings.tolerance, settings.angular_tolerance)
            })
    }
}

/// Evaluates `pose` for `skeleton`'s rotations and measures it (see [`measure`]).
pub(super) fn evaluate(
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
pub(super) fn measure(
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
pub(super) fn check_goals(skeleton: &Skeleton, goals: &[Goal]) -> Result<(), IkError> {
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
