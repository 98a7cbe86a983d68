//! The two-bone limbs in the solve ([`Method::TwoBone`](crate::Method::TwoBone)): each
//! effector's limb found and posed in closed form, and the report when that met every
//! goal (the iterations take over when limits spoil the pose).

use super::{SolveOutcome, SolveReport, SolveSettings, Solver, clamp_all};
use crate::IkError;
use crate::goal::Goal;
use crate::skeleton::Skeleton;
use crate::two_bone::{self, Reach};

/// How the closed-form stage of a two-bone solve ended.
pub(super) enum ClosedForm {
    /// Every limb met the point it aimed at: the solve's report, without iterations.
    Met(SolveReport),
    /// Limits spoiled the pose (or a target moved off the limb's plane): the iterations
    /// go on from it. `evaluated`: whether the pose is evaluated for every joint.
    Iterate { evaluated: bool },
}

impl Solver {
    /// The closed-form stage of a two-bone solve: each effector's limb found (see
    /// [`Solver::find_limbs`]) and posed (see [`Solver::pose_limbs`]), every other joint
    /// held out of the Jacobian.
    pub(super) fn closed_form(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        (soft, stretch): (f32, f32),
        same_shape: bool,
        limited: bool,
    ) -> Result<ClosedForm, IkError> {
        self.find_limbs(skeleton, goals, same_shape)?;
        let evaluated = self.pose_limbs(skeleton, goals, soft, stretch, limited)?;
        if self.limbs_met(goals, settings) {
            let report = self.closed_form_report(skeleton, goals, settings, same_shape);
            return Ok(ClosedForm::Met(report));
        }
        Ok(ClosedForm::Iterate { evaluated })
    }

    /// Fills `aimed` with the active goals as a two-bone solve iterates on them: each
    /// target replaced by the point the closed form aimed at (the target itself, unless
    /// soft reach, the limb's reach or the stretch limit hold the effector short of it).
    pub(super) fn aim_two_bone(&mut self, goals: &[Goal]) {
        self.aimed.clear();
        self.aimed.extend_from_slice(goals);
        self.group_reach = 0.0;
        for (k, goal) in self.aimed.iter_mut().enumerate() {
            if self.layout.active[k] {
                self.group_reach = self.group_reach.max(self.reach[k]);
                goal.position = self.reaches[k].aimed.into();
            }
        }
    }

    /// Whether every active effector's target is within its limb's reach, or met.
    pub(super) fn limbs_reach(&self, goals: &[Goal], settings: &SolveSettings) -> bool {
        (0..goals.len()).all(|k| {
            !self.layout.active[k]
                || self.reaches[k].reachable
                || self.errors[k].within(&goals[k], settings.tolerance, settings.angular_tolerance)
        })
    }

    /// Whether every effector is within tolerance of the point the closed form aimed at
    /// (see [`Solver::aim_two_bone`]): then there is nothing to iterate on.
    fn limbs_met(&self, goals: &[Goal], settings: &SolveSettings) -> bool {
        goals
            .iter()
            .zip(&self.reaches)
            .zip(&self.pose.effector)
            .all(|((goal, reach), effector)| {
                goal.position_weight == 0.0
                    || crate::goal::length(reach.aimed - *effector) <= settings.tolerance
            })
    }

    /// The report of a two-bone solve whose closed form met every point it aimed at (see
    /// [`Solver::limbs_met`]): no iteration, the real targets' errors, and stalled where
    /// a target is out of its limb's reach and not met. Position goals are measured from
    /// the effectors' positions only, which are up to date (the joints' world transforms
    /// may not be: see [`Solver::pose_limbs`]).
    fn closed_form_report(
        &mut self,
        skeleton: &Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        same_shape: bool,
    ) -> SolveReport {
        if !same_shape && self.roots.len() == 1 {
            // Laid out as for iterating, so that a later solve of this shape which needs
            // the iterations finds its rows and columns.
            self.layout.active.clear();
            self.layout.active.resize(skeleton.effectors.len(), true);
            self.select(skeleton, goals);
            self.shape.record(skeleton, goals, true);
        }
        self.measure_all(skeleton, goals);
        let outcome = if self.limbs_reach(goals, settings) {
            SolveOutcome::Converged
        } else {
            SolveOutcome::Stalled
        };
        let (error, angle_error) = self.largest_errors(goals);
        SolveReport {
            error,
            angle_error,
            iterations: 0,
            outcome,
        }
    }

    /// Finds every effector's two-bone limb (see
    /// [`Method::TwoBone`](crate::Method::TwoBone); with `same_shape`, those found for
    /// this shape before, checked against the goals and the values) and holds every other
    /// joint out of the Jacobian.
    fn find_limbs(
        &mut self,
        skeleton: &Skeleton,
        goals: &[Goal],
        same_shape: bool,
    ) -> Result<(), IkError> {
        two_bone::limbs(
            skeleton,
            &self.layout,
            &self.pose,
            goals,
            same_shape,
            &mut self.limbs,
            &mut self.geometries,
        )?;
        if !same_shape {
            // (With the same shape, the limbs and the joints held are those laid out.)
            let held = &mut self.layout.held;
            held.clear();
            held.resize(skeleton.joints.len(), true);
            for limb in &self.limbs {
                held[limb.upper] = false;
                held[limb.lower] = false;
            }
        }
        Ok(())
    }

    /// Poses every limb in closed form and clamps the limits. With limits or a stretch
    /// the pose is evaluated (and a stretched limb's reach measured again); otherwise
    /// only the effectors' positions are updated, from the closed form, and the joints'
    /// world transforms are those of the pose before. Returns whether it evaluated.
    fn pose_limbs(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        soft: f32,
        stretch: f32,
        limited: bool,
    ) -> Result<bool, IkError> {
        self.reaches.clear();
        for (k, goal) in goals.iter().enumerate() {
            let limb = self.limbs[k];
            let locked = |j: usize| skeleton.joints[j].stiffness >= 1.0;
            if goal.position_weight == 0.0 || locked(limb.upper) || locked(limb.lower) {
                // No position to reach: the limb stays as it is. A joint that may not
                // turn leaves no closed form: the iterations take the limb, the locked
                // joint's columns zero, and a target the other joint cannot bring the
                // effector to is out of reach.
                self.reaches.push(Reach {
                    aimed: goal.position.into(),
                    reachable: goal.position_weight == 0.0,
                    effector: self.pose.effector[k],
                });
                continue;
            }
            let parent = self.pose.parent_world[limb.upper];
            let reach = two_bone::pose(
                skeleton,
                &parent,
                limb,
                &self.geometries[k],
                goal,
                soft,
                stretch,
                &mut self.originals,
            );
            self.reaches.push(reach);
        }
        let stretched = !self.originals.is_empty();
        if limited {
            clamp_all(skeleton);
        }
        if limited || stretched {
            self.pose.evaluate(skeleton);
            if stretched {
                self.check_bones(skeleton, goals)?;
            }
            return Ok(true);
        }
        for (position, reach) in self.pose.effector.iter_mut().zip(&self.reaches) {
            *position = reach.effector;
        }
        Ok(false)
    }
}
