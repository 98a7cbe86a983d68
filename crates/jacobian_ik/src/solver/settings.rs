//! What a solve is asked to do and what it reports.

use core::f32::consts::FRAC_PI_4;

use super::MIN_TURN;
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
    /// With an orientation goal, the angle between effector and target frames at which
    /// the solve may stop (with `tolerance` met too), in radians, > 0.
    pub angular_tolerance: f32,
    /// Largest change of any joint angle in one iteration, in radians, > 0. The whole
    /// step is scaled down when it would exceed this (Buss uses 5 to 45 degrees).
    pub max_joint_step: f32,
    /// Largest error aimed at in one iteration, as a fraction of each effector's reach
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
            angular_tolerance: 1e-3,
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
        crate::error::positive("tolerance", self.tolerance)?;
        crate::error::positive("angular_tolerance", self.angular_tolerance)?;
        crate::error::positive("max_joint_step", self.max_joint_step)?;
        if self.max_joint_step < MIN_TURN {
            return Err(IkError::InvalidParameter {
                name: "max_joint_step",
                requirement: "at least 1e-6 radians (a smaller turn does not move an f32 rotation)",
            });
        }
        if let Some(clamp) = self.error_clamp {
            crate::error::positive("error_clamp", clamp)?;
        }
        Ok(())
    }
}

/// How a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveOutcome {
    /// The effector is within tolerance of the target (with [`Method::TwoBone`]'s soft
    /// reach or stretch limit, of the point they hold it at, the target being within the
    /// limb's reach).
    Converged,
    /// The iteration budget ran out while the error was still shrinking.
    Moving,
    /// The error stopped shrinking: the target is out of reach (no step gains more than
    /// a sliver), or no pose nearby is better (limits, or a compromise between goals). A
    /// straight limb short of a target within its reach, where no step helps, is bent
    /// out of that singular pose first. The pose is the closest one found.
    Stalled,
}

impl SolveOutcome {
    /// The outcome of two subtrees solved together: stalled if either stalled, else
    /// moving if either is, else converged.
    pub(crate) fn and(self, other: SolveOutcome) -> SolveOutcome {
        match (self, other) {
            (SolveOutcome::Stalled, _) | (_, SolveOutcome::Stalled) => SolveOutcome::Stalled,
            (SolveOutcome::Moving, _) | (_, SolveOutcome::Moving) => SolveOutcome::Moving,
            _ => SolveOutcome::Converged,
        }
    }
}

/// The result of a successful solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Distance from the effector to the target after the solve, in metres.
    pub error: f32,
    /// Angle between the effector frame and the target rotation after the solve, in
    /// radians (0 without an orientation goal).
    pub angle_error: f32,
    /// Iterations (Jacobian evaluations) used: 0 when [`Method::TwoBone`]'s closed form
    /// met the goal.
    pub iterations: u32,
    /// How the solve ended.
    pub outcome: SolveOutcome,
}
