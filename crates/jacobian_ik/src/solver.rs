//! The iteration loop: Jacobian, step, clamps, and a monotone acceptance rule.

use core::f32::consts::FRAC_PI_4;

use glam::{Affine3A, Quat, Vec3, Vec3A};

use nalgebra::Vector6;

use crate::chain::{Chain, Pose, world_rotation};
use crate::jacobian::Jacobian;
use crate::{DofBuffer, IkError, JointBuffer, Method};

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
        positive("angular_tolerance", self.angular_tolerance)?;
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
    /// Angle between the effector frame and the target rotation after the solve, in
    /// radians (0 without an orientation goal).
    pub angle_error: f32,
    /// Iterations (Jacobian evaluations) used.
    pub iterations: u32,
    /// How the solve ended.
    pub outcome: SolveOutcome,
}

/// A step whose error shrinks by less than this fraction counts as no progress.
pub(crate) const STALL_FRACTION: f32 = 1e-5;
/// How many times a step that made the error worse is halved before giving up.
pub(crate) const MAX_HALVINGS: u32 = 4;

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
    delta: DofBuffer<f32>,
    /// Rotations before the current iteration (restored when it fails).
    saved: JointBuffer<Quat>,
    /// Rotations the step is applied to: `saved` with clamped joints at their limits.
    step_from: Vec<Quat>,
    /// Joints removed from the Jacobian for the rest of the iteration.
    locked: Vec<bool>,
    /// Weighted 6-row columns for orientation goals.
    rows: Vec<Vector6<f64>>,
    initial: JointBuffer<Quat>,
}

/// What the end effector should reach: a position, optionally an orientation of the
/// effector frame, and optionally a pole the chain's elbow turns towards.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// Target position, world space, metres.
    pub position: Vec3,
    /// Target world rotation of the effector frame, or `None` for position only.
    pub rotation: Option<Quat>,
    /// Weight of the position rows (>= 0). Only the ratio to `rotation_weight` matters
    /// for one effector.
    pub position_weight: f32,
    /// Weight of the orientation rows in metres per radian (>= 0): how many metres of
    /// position error one radian of orientation error is worth.
    pub rotation_weight: f32,
    /// The joint that should bend towards a point (an elbow towards a pole).
    pub pole: Option<Pole>,
    /// Aim instead of reach: an eye, in the tip joint's frame, such that the line from
    /// it through the effector should pass through `position` (a head looking at
    /// something: put the effector on the line of sight). Only the sideways error
    /// counts, so the eye may move freely; the error is the target's distance from the
    /// point on the line at the target's distance (metres at the target), and the angle
    /// of the line from the target is reported as the angle error.
    pub aim_from: Option<Vec3>,
}

/// A pole (hint) target: at the start of each solve the chain turns about the line from
/// its first joint to its effector, so that `joint` lies on the pole's side; the
/// iterations then restore whatever else the goal asks for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pole {
    /// Pole position, world space.
    pub position: Vec3,
    /// Index of the joint that points at the pole (the elbow), >= 1.
    pub joint: usize,
}

impl Goal {
    /// A position goal.
    pub fn position(position: Vec3) -> Self {
        Self {
            position,
            rotation: None,
            position_weight: 1.0,
            rotation_weight: DEFAULT_ROTATION_WEIGHT,
            pole: None,
            aim_from: None,
        }
    }

    /// The goal with a target rotation for the effector frame, weighted by `weight`
    /// metres per radian.
    pub fn with_rotation(mut self, rotation: Quat, weight: f32) -> Self {
        self.rotation = Some(rotation);
        self.rotation_weight = weight;
        self
    }

    /// An aim goal: the line from `eye` (in the tip joint's frame) through the effector
    /// should pass through `target`.
    pub fn aim(target: Vec3, eye: Vec3) -> Self {
        Self {
            aim_from: Some(eye),
            ..Self::position(target)
        }
    }

    /// The goal with a pole for joint `joint`.
    pub fn with_pole(mut self, position: Vec3, joint: usize) -> Self {
        self.pole = Some(Pole { position, joint });
        self
    }

    /// Checks the goal for a chain of `joints` joints.
    pub fn validate(&self, joints: usize) -> Result<(), IkError> {
        if !self.position.is_finite() {
            return Err(IkError::NonFiniteTarget);
        }
        if let Some(rotation) = self.rotation
            && !(rotation.is_finite() && rotation.length_squared() > 1e-12)
        {
            return Err(IkError::NonFiniteTarget);
        }
        let weight = |name, value: f32| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(IkError::InvalidParameter {
                    name,
                    requirement: "finite and at least 0",
                })
            }
        };
        weight("position_weight", self.position_weight)?;
        weight("rotation_weight", self.rotation_weight)?;
        if self.rotation.is_some() && self.position_weight + self.rotation_weight <= 0.0 {
            return Err(IkError::InvalidParameter {
                name: "position_weight",
                requirement: "with rotation_weight, not both 0",
            });
        }
        if let Some(eye) = self.aim_from {
            if !eye.is_finite() {
                return Err(IkError::NonFiniteEffector);
            }
            if self.rotation.is_some() {
                return Err(IkError::InvalidParameter {
                    name: "aim_from",
                    requirement: "not with a rotation goal",
                });
            }
        }
        if let Some(pole) = self.pole {
            if !pole.position.is_finite() {
                return Err(IkError::NonFiniteTarget);
            }
            if pole.joint == 0 || pole.joint >= joints {
                return Err(IkError::InvalidParameter {
                    name: "pole joint",
                    requirement: "a joint of the chain after the first",
                });
            }
        }
        Ok(())
    }
}

/// Metres of position error one radian of orientation error is worth by default.
pub const DEFAULT_ROTATION_WEIGHT: f32 = 0.2;
/// Below this angle between the pole and the root-to-effector line the pole fades out.
const POLE_FADE: f32 = 0.25;
/// Largest turn towards the pole in one solve, in radians: when the target crosses the
/// line through the first joint and the pole, the elbow swings over to the pole's new
/// side in about 20 frames instead of flipping in one.
const POLE_MAX_TURN: f32 = 0.15;

/// An aim goal's error for an eye and an effector point on its line of sight (world):
/// the sideways error (the target's offset from the line, perpendicular to it, scaled to
/// the effector's distance from the eye, where the Jacobian moves the line), the
/// chord from the target to the point on the line at the target's distance (which grows
/// with the angle all the way to pi, so looking away is never "close"), the line's angle
/// from the target, and the line's direction. Beyond 90 degrees the sideways error is
/// the whole distance, across the line (any way across for a target right behind), so
/// the step turns decisively.
pub(crate) fn aim_error(eye: Vec3A, effector: Vec3A, target: Vec3A) -> (Vec3A, f32, f32, Vec3A) {
    let sight = (effector - eye).normalize_or_zero();
    let to_target = target - eye;
    let along = sight.dot(to_target);
    let distance = to_target.length();
    let lever = (effector - eye).length();
    let scale = if distance > 0.0 {
        lever / distance
    } else {
        0.0
    };
    let mut sideways = (to_target - sight * along) * scale;
    let chord = (to_target - sight * distance).length();
    // atan2, not acos: exact at small angles in f32.
    let angle = sight.cross(to_target).length().atan2(along);
    if along < 0.0 && sight != Vec3A::ZERO {
        let across = sideways
            .try_normalize()
            .unwrap_or_else(|| sight.any_orthonormal_vector());
        sideways = across * lever;
    }
    (sideways, chord, angle, sight)
}

impl Goal {
    /// The position error of an effector at `effector` on a tip joint at `tip` (world):
    /// its distance to the target, or for an aim goal the chord from the target to the
    /// line of sight at the target's distance.
    pub fn position_error(&self, effector: Vec3, tip: &Affine3A) -> f32 {
        match self.aim_from {
            Some(eye) => {
                let eye = tip.transform_point3a(eye.into());
                aim_error(eye, effector.into(), self.position.into()).1
            }
            None => effector.distance(self.position),
        }
    }
}

/// The error of a pose against a goal.
#[derive(Clone, Copy, Debug)]
struct Residual {
    /// `target - effector`, world.
    position: Vec3A,
    /// Rotation vector from the effector frame to the target rotation, world (zero
    /// without an orientation goal).
    rotation: Vec3A,
    distance: f32,
    angle: f32,
    /// The weighted error the acceptance rule decreases (the distance for position
    /// goals).
    cost: f32,
    /// For an aim goal, the line of sight's direction (the position rows are projected
    /// across it); zero otherwise.
    sight: Vec3A,
}

impl Residual {
    fn measure(pose: &Pose, chain: &Chain, goal: &Goal) -> Self {
        if let Some(eye) = goal.aim_from {
            let eye = pose.tip_world.transform_point3a(eye.into());
            let (position, distance, angle, sight) =
                aim_error(eye, pose.effector, goal.position.into());
            return Self {
                position,
                rotation: Vec3A::ZERO,
                distance,
                angle,
                cost: distance,
                sight,
            };
        }
        let position = Vec3A::from(goal.position) - pose.effector;
        let distance = position.length();
        let (rotation, angle) = match goal.rotation {
            Some(target) => {
                let current = world_rotation(&pose.tip_world) * chain.effector_rotation;
                let mut difference = (target * current.inverse()).normalize();
                if difference.w < 0.0 {
                    difference = -difference;
                }
                let rotation = Vec3A::from(difference.to_scaled_axis());
                (rotation, rotation.length())
            }
            None => (Vec3A::ZERO, 0.0),
        };
        let cost = if goal.rotation.is_some() {
            (goal.position_weight * distance).hypot(goal.rotation_weight * angle)
        } else {
            distance
        };
        Self {
            position,
            rotation,
            distance,
            angle,
            cost,
            sight: Vec3A::ZERO,
        }
    }

    /// Whether the goal is met. A zero weight takes its error out of the goal.
    fn within(&self, settings: &SolveSettings, goal: &Goal) -> bool {
        let position = goal.rotation.is_some() && goal.position_weight == 0.0
            || self.distance <= settings.tolerance;
        let rotation = goal.rotation.is_none()
            || goal.rotation_weight == 0.0
            || self.angle <= settings.angular_tolerance;
        position && rotation
    }
}

/// Clamps every limited joint into its limits.
fn clamp_all(chain: &mut Chain) {
    for joint in &mut chain.joints {
        if let Some(limits) = joint.limits {
            joint.rotation = limits.clamp(joint.model, joint.rotation).0;
        }
    }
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
        self.solve_goal(chain, &Goal::position(target), settings)
    }

    /// Moves `chain`'s joints towards `goal`: a position, optionally an orientation of
    /// the end effector frame and a pole for the elbow. Joint limits are enforced.
    /// On error the chain is left exactly as it was.
    ///
    /// ```
    /// use glam::{Affine3A, Quat, Vec3};
    /// use jacobian_ik::rigs::seven_joint_arm;
    /// use jacobian_ik::{Goal, SolveOutcome, SolveSettings, Solver};
    ///
    /// let mut arm = seven_joint_arm();
    /// // A pose the arm can take: its own effector frame after some joint turns.
    /// let mut posed = arm.clone();
    /// for (i, joint) in posed.joints.iter_mut().enumerate() {
    ///     joint.rotation *= Quat::from_rotation_z(0.2 * i as f32);
    /// }
    /// let goal = Goal::position(posed.end_effector_position())
    ///     .with_rotation(posed.end_effector_rotation(), 0.2);
    /// let settings = SolveSettings { max_iterations: 100, ..Default::default() };
    /// let report = Solver::default().solve_goal(&mut arm, &goal, &settings).unwrap();
    /// assert_eq!(report.outcome, SolveOutcome::Converged);
    /// assert!(report.error < 1e-3 && report.angle_error < 1e-3);
    /// ```
    pub fn solve_goal(
        &mut self,
        chain: &mut Chain,
        goal: &Goal,
        settings: &SolveSettings,
    ) -> Result<SolveReport, IkError> {
        settings.validate()?;
        goal.validate(chain.joints.len())?;
        chain.check_transforms()?;
        self.initial.clear();
        self.initial.extend(chain.joints.iter().map(|j| j.rotation));
        // A pose outside the limits (animation, or limits just added) is brought inside
        // them first.
        let limited = chain.joints.iter().any(|j| j.limits.is_some());
        if limited {
            for joint in &mut chain.joints {
                if let Some(limits) = joint.limits {
                    joint.rotation = limits.clamp(joint.model, joint.rotation).0;
                }
            }
        }
        // The Jacobian describes the pose of the last iteration of this solve only.
        self.jacobian.clear();
        self.pose.evaluate(chain);
        let reach = match self.pose.check_bones() {
            Ok(reach) => reach,
            Err(error) => {
                self.reset(chain);
                return Err(error);
            }
        };
        // The pole first: the swivel keeps the effector in place, and the iterations
        // then take up what it changes (the effector's rotation, a clamped limit).
        if let Some(pole) = goal.pole
            && self.swivel(chain, pole, settings.max_joint_step)
        {
            if limited {
                clamp_all(chain);
            }
            self.pose.evaluate(chain);
        }
        let target = Vec3A::from(goal.position);
        // Beyond the reach of the straightened chain: progress can only be a creep.
        let out_of_reach =
            goal.aim_from.is_none() && target.distance(self.pose.joint_world[0]) > reach;
        let oriented = goal.rotation.is_some();

        let mut residual = Residual::measure(&self.pose, chain, goal);
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Moving;
        let max_error = settings.error_clamp.map(|f| f * reach);
        let max_angle = settings.error_clamp.map(|f| f * core::f32::consts::PI);

        while !residual.within(settings, goal) {
            if iterations == settings.max_iterations {
                break;
            }
            iterations += 1;
            self.saved.clear();
            self.saved.extend(chain.joints.iter().map(|j| j.rotation));
            if limited {
                // Each buffer is a separate heap block: touch these only when needed.
                self.step_from.clear();
                self.step_from.extend_from_slice(&self.saved);
                self.locked.clear();
                self.locked.resize(chain.joints.len(), false);
            }

            // The step, with joints that would leave their limits clamped there and
            // removed from the Jacobian, so the others take up the error. Each pass
            // locks at least one more joint, so this ends.
            let mut aim_from = residual;
            for _pass in 0..=chain.joints.len() {
                self.jacobian
                    .build_with(chain, &self.pose, aim_from.position, oriented);
                if limited {
                    for (joint, locked) in self.locked.iter().enumerate() {
                        if *locked {
                            self.jacobian.lock(joint);
                        }
                    }
                }
                // An aim goal moves the effector across its line of sight only.
                let sight = aim_from.sight;
                if sight != Vec3A::ZERO {
                    for column in &mut self.jacobian.column {
                        *column -= sight * sight.dot(*column);
                    }
                }
                if !self.step(settings, goal, &aim_from, max_error, max_angle) {
                    self.reset(chain);
                    return Err(IkError::NumericalFailure);
                }
                if !limited {
                    break;
                }
                self.rotate(chain, 1.0, limited);
                let mut clamped_any = false;
                for (index, joint) in chain.joints.iter().enumerate() {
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
                for (joint, rotation) in chain.joints.iter_mut().zip(&self.step_from) {
                    joint.rotation = *rotation;
                }
                self.pose.evaluate(chain);
                aim_from = Residual::measure(&self.pose, chain, goal);
            }

            // Accept the step only if it brings the effector closer; otherwise halve it.
            // This keeps every method monotone, so an unreachable target is approached
            // and then held still instead of oscillated around.
            let mut scale = 1.0;
            let mut accepted = None;
            for _ in 0..=MAX_HALVINGS {
                self.rotate(chain, scale, limited);
                if limited {
                    clamp_all(chain);
                }
                self.pose.evaluate(chain);
                let candidate = Residual::measure(&self.pose, chain, goal);
                if candidate.cost < residual.cost {
                    accepted = Some(candidate);
                    break;
                }
                scale *= 0.5;
            }
            // Towards a target out of reach, a step that improves by less than a sliver
            // is not taken either: the arm has stretched as far as it can, and creeping
            // on would only shuffle the joints. Towards a reachable target any strict
            // improvement is kept, however slow.
            match accepted {
                Some(candidate)
                    if !out_of_reach
                        || candidate.within(settings, goal)
                        || residual.cost - candidate.cost > STALL_FRACTION * residual.cost =>
                {
                    residual = candidate;
                }
                _ => {
                    self.restore(chain);
                    self.pose.evaluate(chain);
                    outcome = SolveOutcome::Stalled;
                    break;
                }
            }
        }
        if residual.within(settings, goal) {
            outcome = SolveOutcome::Converged;
        }
        Ok(SolveReport {
            error: residual.distance,
            angle_error: residual.angle,
            iterations,
            outcome,
        })
    }

    /// Computes the step for the current Jacobian into `delta`, scaled so that no joint
    /// turns more than `max_joint_step`. `false` when no finite step exists.
    fn step(
        &mut self,
        settings: &SolveSettings,
        goal: &Goal,
        residual: &Residual,
        max_error: Option<f32>,
        max_angle: Option<f32>,
    ) -> bool {
        let clamp = |v: Vec3A, length: f32, limit: Option<f32>| match limit {
            Some(limit) if length > limit => v * (limit / length),
            _ => v,
        };
        // The step's own error (for an aim goal the sideways error, not the distance).
        let aim = clamp(residual.position, residual.position.length(), max_error);
        self.delta.clear();
        self.delta.resize(self.jacobian.len(), 0.0);
        let finite = if goal.rotation.is_some() {
            let turn = clamp(residual.rotation, residual.angle, max_angle);
            let (wp, wr) = (
                f64::from(goal.position_weight),
                f64::from(goal.rotation_weight),
            );
            let rows = |p: Vec3A, r: Vec3A| {
                Vector6::new(
                    wp * f64::from(p.x),
                    wp * f64::from(p.y),
                    wp * f64::from(p.z),
                    wr * f64::from(r.x),
                    wr * f64::from(r.y),
                    wr * f64::from(r.z),
                )
            };
            self.rows.clear();
            self.rows.extend(
                self.jacobian
                    .column
                    .iter()
                    .zip(&self.jacobian.angular)
                    .map(|(p, r)| rows(*p, *r)),
            );
            settings
                .method
                .step_rows(&self.rows, &rows(aim, turn), &mut self.delta)
        } else {
            settings.method.step(&self.jacobian, aim, &mut self.delta)
        };
        if !finite {
            return false;
        }
        let largest = self.largest_turn();
        if largest > settings.max_joint_step {
            let shrink = settings.max_joint_step / largest;
            self.delta.iter_mut().for_each(|d| *d *= shrink);
        }
        true
    }

    /// Turns the chain about the line from its first joint to its effector (which keeps
    /// the effector in place) so that `pole.joint` points towards `pole.position`.
    /// The turn fades out as the pole nears that line, where its direction is undefined,
    /// and is at most `POLE_MAX_TURN` (and `max_turn`), so the elbow never flips in one
    /// frame. Returns whether the chain moved.
    fn swivel(&mut self, chain: &mut Chain, pole: Pole, max_turn: f32) -> bool {
        let root = self.pose.joint_world[0];
        let Some(axis) = (self.pose.effector - root).try_normalize() else {
            return false;
        };
        let reject = |v: Vec3A| v - axis * axis.dot(v);
        let elbow = reject(self.pose.joint_world[pole.joint] - root);
        let to_pole = Vec3A::from(pole.position) - root;
        let towards = reject(to_pole);
        let (elbow_length, towards_length) = (elbow.length(), towards.length());
        // The elbow on the line (a straight arm) has no direction to turn.
        if elbow_length <= 1e-4 * self.pose.effector.distance(root) || towards_length <= 0.0 {
            return false;
        }
        // Full strength once the pole is more than POLE_FADE radians off the line,
        // fading quadratically towards it.
        let sine = towards_length / to_pole.length();
        let strength = (sine / POLE_FADE.sin()).min(1.0).powi(2);
        let angle = axis.dot(elbow.cross(towards)).atan2(elbow.dot(towards));
        let max_turn = max_turn.min(POLE_MAX_TURN);
        let turn = (angle * strength).clamp(-max_turn, max_turn);
        if turn.abs() < 1e-6 {
            return false;
        }
        // The world axis in the first joint's parent frame.
        let linear = self.pose.parent_world[0].matrix3;
        let local_axis = (linear.inverse() * axis).normalize_or_zero();
        if local_axis == Vec3A::ZERO {
            return false;
        }
        let joint = &mut chain.joints[0];
        joint.rotation =
            (Quat::from_axis_angle(local_axis.into(), turn) * joint.rotation).normalize();
        true
    }

    /// The joints' rotations when the last solve began (before any clamp into limits):
    /// the pose an IK result can be blended over.
    pub fn initial_rotations(&self) -> &[Quat] {
        &self.initial
    }

    /// Puts the chain back as it was when the solve began.
    fn reset(&self, chain: &mut Chain) {
        for (joint, rotation) in chain.joints.iter_mut().zip(&self.initial) {
            joint.rotation = *rotation;
        }
    }

    /// Sets every joint to its step-start rotation (`saved`, or `step_from` with joint
    /// limits) turned by `scale * delta` about the
    /// columns' axes (all joints from the same Jacobian: a simultaneous step).
    #[inline]
    fn rotate(&self, chain: &mut Chain, scale: f32, limited: bool) {
        let from: &[Quat] = if limited {
            &self.step_from
        } else {
            &self.saved
        };
        let mut k = 0;
        for (index, joint) in chain.joints.iter_mut().enumerate() {
            let mut rotation_vector = Vec3A::ZERO;
            while k < self.jacobian.len() && self.jacobian.joint[k] == index {
                rotation_vector += self.jacobian.axis[k] * (self.delta[k] * scale);
                k += 1;
            }
            let turn = Quat::from_scaled_axis(rotation_vector.into());
            joint.rotation = (turn * from[index]).normalize();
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
