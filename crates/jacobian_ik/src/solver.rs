//! The iteration loop: Jacobian, step, clamps, and a monotone acceptance rule.

use core::f32::consts::FRAC_PI_4;

use glam::{Quat, Vec3, Vec3A};

use crate::chain::{Chain, Pose};
use crate::jacobian::Jacobian;
use crate::{IkError, Method};

/// Parameters of one solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveSettings {
    /// The step method and its parameters.
    pub method: Method,
    /// Largest number of iterations (Jacobian evaluations), >= 1.
    pub max_iterations: u32,
    /// Distance between effector and target at which the solve stops, in metres, > 0.
    pub tolerance: f32,
    /// Largest change of any joint angle in one iteration, in radians, > 0. The whole
    /// step is scaled down when it would exceed this (Buss uses 5 to 45 degrees).
    pub max_joint_step: f32,
    /// Largest error aimed at in one iteration, as a fraction of the chain's reach
    /// (Buss & Kim's `D_max`); `None` uses the full error. Keeps the linearisation valid
    /// when the target is far away.
    pub error_clamp: Option<f32>,
}

impl Default for SolveSettings {
    fn default() -> Self {
        Self {
            method: Method::default(),
            max_iterations: 20,
            tolerance: 1e-3,
            max_joint_step: FRAC_PI_4,
            error_clamp: Some(0.5),
        }
    }
}

impl SolveSettings {
    /// Checks every parameter, the method's included.
    pub fn validate(&self) -> Result<(), IkError> {
        self.method.validate()?;
        if self.max_iterations == 0 {
            return Err(IkError::InvalidParameter {
                name: "max_iterations",
                requirement: "at least 1",
            });
        }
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
        positive("tolerance", self.tolerance)?;
        positive("max_joint_step", self.max_joint_step)?;
        if let Some(clamp) = self.error_clamp {
            positive("error_clamp", clamp)?;
        }
        Ok(())
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveOutcome {
    /// The effector is within tolerance of the target.
    Converged,
    /// The iteration budget ran out while the error was still shrinking.
    Moving,
    /// The error stopped shrinking: the target is out of reach (no step gains more than
    /// a sliver), or no step reduces the error at all (a singular pose). The pose is the
    /// closest one found.
    Stalled,
}

/// The result of a successful solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Distance from the effector to the target after the solve, in metres.
    pub error: f32,
    /// Iterations (Jacobian evaluations) used.
    pub iterations: u32,
    /// How the solve ended.
    pub outcome: SolveOutcome,
}

/// A step whose error shrinks by less than this fraction counts as no progress.
const STALL_FRACTION: f32 = 1e-5;
/// How many times a step that made the error worse is halved before giving up.
const MAX_HALVINGS: u32 = 4;

/// Reusable solver state. Keep one per thread (or per chain) and call [`Solver::solve`]
/// every frame: once its buffers have grown to the chain's size it does not allocate.
///
/// ```
/// use glam::{Affine3A, Vec3};
/// use jacobian_ik::{Chain, Joint, JointModel, SolveOutcome, SolveSettings, Solver};
///
/// let mut chain = Chain::new(Affine3A::IDENTITY, Vec3::Y * 0.3)
///     .with_joint(Joint::new(Vec3::ZERO, JointModel::Ball))
///     .with_joint(Joint::new(Vec3::Y * 0.3, JointModel::Ball));
/// let target = Vec3::new(0.2, 0.3, 0.1);
/// let report = Solver::default()
///     .solve(&mut chain, target, &SolveSettings::default())
///     .unwrap();
/// assert_eq!(report.outcome, SolveOutcome::Converged);
/// assert!(chain.end_effector_position().distance(target) < 1e-3);
/// ```
#[derive(Clone, Debug, Default)]
pub struct Solver {
    pose: Pose,
    jacobian: Jacobian,
    delta: Vec<f32>,
    saved: Vec<Quat>,
    initial: Vec<Quat>,
}

impl Solver {
    /// Moves `chain`'s joint rotations so that its end effector approaches `target`
    /// (world space). On error the chain is left exactly as it was.
    pub fn solve(
        &mut self,
        chain: &mut Chain,
        target: Vec3,
        settings: &SolveSettings,
    ) -> Result<SolveReport, IkError> {
        settings.validate()?;
        if !target.is_finite() {
            return Err(IkError::NonFiniteTarget);
        }
        chain.check_transforms()?;
        // The Jacobian describes the pose of the last iteration of this solve only.
        self.jacobian.clear();
        self.pose.evaluate(chain);
        let reach = self.pose.check_bones()?;
        let target = Vec3A::from(target);
        // Beyond the reach of the straightened chain: progress can only be a creep.
        let out_of_reach = target.distance(self.pose.joint_world[0]) > reach;
        self.initial.clear();
        self.initial.extend(chain.joints.iter().map(|j| j.rotation));

        let mut error = target - self.pose.effector;
        let mut distance = error.length();
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Moving;
        let max_error = settings.error_clamp.map(|f| f * reach);

        while distance > settings.tolerance {
            if iterations == settings.max_iterations {
                break;
            }
            iterations += 1;
            self.jacobian.build(chain, &self.pose, error);
            let aim = match max_error {
                Some(limit) if distance > limit => error * (limit / distance),
                _ => error,
            };
            self.delta.clear();
            self.delta.resize(self.jacobian.len(), 0.0);
            if !settings.method.step(&self.jacobian, aim, &mut self.delta) {
                for (joint, rotation) in chain.joints.iter_mut().zip(&self.initial) {
                    joint.rotation = *rotation;
                }
                return Err(IkError::NumericalFailure);
            }
            let largest = self.largest_turn();
            if largest > settings.max_joint_step {
                let shrink = settings.max_joint_step / largest;
                self.delta.iter_mut().for_each(|d| *d *= shrink);
            }

            // Accept the step only if it brings the effector closer; otherwise halve it.
            // This keeps every method monotone, so an unreachable target is approached
            // and then held still instead of oscillated around.
            self.saved.clear();
            self.saved.extend(chain.joints.iter().map(|j| j.rotation));
            let mut scale = 1.0;
            let mut accepted = None;
            for _ in 0..=MAX_HALVINGS {
                self.rotate(chain, scale);
                self.pose.evaluate(chain);
                let new_error = target - self.pose.effector;
                let new_distance = new_error.length();
                if new_distance < distance {
                    accepted = Some((new_error, new_distance));
                    break;
                }
                scale *= 0.5;
            }
            // Towards a target out of reach, a step that improves by less than a sliver
            // is not taken either: the arm has stretched as far as it can, and creeping
            // on would only shuffle the joints. Towards a reachable target any strict
            // improvement is kept, however slow.
            match accepted {
                Some((new_error, new_distance))
                    if !out_of_reach
                        || new_distance <= settings.tolerance
                        || distance - new_distance > STALL_FRACTION * distance =>
                {
                    error = new_error;
                    distance = new_distance;
                }
                _ => {
                    self.restore(chain);
                    self.pose.evaluate(chain);
                    outcome = SolveOutcome::Stalled;
                    break;
                }
            }
        }
        if distance <= settings.tolerance {
            outcome = SolveOutcome::Converged;
        }
        Ok(SolveReport {
            error: distance,
            iterations,
            outcome,
        })
    }

    /// Sets every joint to its saved rotation turned by `scale * delta` about the
    /// columns' axes (all joints from the same Jacobian: a simultaneous step).
    fn rotate(&self, chain: &mut Chain, scale: f32) {
        let mut k = 0;
        for (index, joint) in chain.joints.iter_mut().enumerate() {
            let mut rotation_vector = Vec3A::ZERO;
            while k < self.jacobian.len() && self.jacobian.joint[k] == index {
                rotation_vector += self.jacobian.axis[k] * (self.delta[k] * scale);
                k += 1;
            }
            let turn = Quat::from_scaled_axis(rotation_vector.into());
            joint.rotation = (turn * self.saved[index]).normalize();
        }
    }

    /// The largest rotation angle any joint makes in the step (a ball joint turns by the
    /// length of its rotation vector, not by its largest component).
    fn largest_turn(&self) -> f32 {
        let mut largest = 0.0f32;
        let mut k = 0;
        while k < self.jacobian.len() {
            let joint = self.jacobian.joint[k];
            let mut rotation_vector = Vec3A::ZERO;
            while k < self.jacobian.len() && self.jacobian.joint[k] == joint {
                rotation_vector += self.jacobian.axis[k] * self.delta[k];
                k += 1;
            }
            largest = largest.max(rotation_vector.length());
        }
        largest
    }

    fn restore(&self, chain: &mut Chain) {
        for (joint, rotation) in chain.joints.iter_mut().zip(&self.saved) {
            joint.rotation = *rotation;
        }
    }

    /// Builds the Jacobian of the pose the last solve left, if that solve needed no
    /// iteration (so [`Solver::axes_and_columns`] has something to show at rest). Only
    /// for debug drawing: the solve itself never needs it.
    pub fn refresh_axes(&mut self, chain: &Chain, target: Vec3) {
        if self.jacobian.len() == 0
            && !chain.joints.is_empty()
            && self.pose.parent_world.len() == chain.joints.len()
            && target.is_finite()
        {
            self.jacobian
                .build(chain, &self.pose, Vec3A::from(target) - self.pose.effector);
        }
    }

    /// World-space rotation axis and Jacobian column of every degree of freedom, from the
    /// last iteration of the last solve (see [`Solver::refresh_axes`]; for debug drawing).
    pub fn axes_and_columns(&self) -> impl Iterator<Item = (Vec3, Vec3)> + '_ {
        self.jacobian
            .axis
            .iter()
            .zip(&self.jacobian.column)
            .zip(&self.jacobian.joint)
            .map(|((axis, column), &joint)| {
                let world_axis =
                    (self.pose.parent_world[joint].matrix3 * *axis).normalize_or_zero();
                (world_axis.into(), (*column).into())
            })
    }
}
