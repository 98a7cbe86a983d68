//! Goals: what an end effector should reach, and how far a pose is from it.

use glam::{Affine3A, Quat, Vec3, Vec3A};

use crate::IkError;

/// What the end effector should reach: a position, and what else its [`GoalKind`] asks
/// (the effector frame's rotation, or an aim through the position instead of reaching
/// it), with weights and optionally a pole the chain's elbow turns towards.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Goal {
    /// Target position, world space, metres (for an aim goal, the point looked at).
    pub position: Vec3,
    /// What the goal asks of the effector at `position`.
    pub kind: GoalKind,
    /// Weight of the position rows (>= 0). Only the ratio to `rotation_weight` matters
    /// for one effector.
    pub position_weight: f32,
    /// Weight of the orientation rows in metres per radian (>= 0): how many metres of
    /// position error one radian of orientation error is worth.
    pub rotation_weight: f32,
    /// The joint that should bend towards a point (an elbow towards a pole).
    pub pole: Option<Pole>,
}

/// The kinds of goal: each one's error and Jacobian rows are worked out in one place
/// (`EffectorError::measure` and the rows it gives the Jacobian).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum GoalKind {
    /// Reach: the effector at the goal's position (three rows).
    #[default]
    Reach,
    /// Reach and orient: the effector at the goal's position, its frame at `rotation`
    /// (world): three position rows and three orientation rows, weighted by
    /// [`Goal::rotation_weight`].
    Orient {
        /// Target world rotation of the effector frame.
        rotation: Quat,
    },
    /// Aim instead of reach: the line from the eye `from` (in the tip joint's frame)
    /// through the effector should pass through the goal's position (a head looking at
    /// something: put the effector on the line of sight). Only the sideways error
    /// counts, so the eye may move freely; the error is the target's distance from the
    /// point on the line at the target's distance (metres at the target), and the angle
    /// of the line from the target is reported as the angle error. Three rows, the
    /// effector's motion across the line of sight.
    Aim {
        /// The eye, in the tip joint's frame.
        from: Vec3,
    },
}

impl GoalKind {
    /// The number of Jacobian rows this kind of goal has.
    pub const fn rows(&self) -> usize {
        match self {
            GoalKind::Orient { .. } => 6,
            GoalKind::Reach | GoalKind::Aim { .. } => 3,
        }
    }
}

/// A pole (hint) target: at the start of each solve the joint `joint` hangs under (the
/// shoulder above an elbow; when that one is locked or a hinge, which cannot turn about
/// that line, the nearest one above it that may and moves this effector only) turns
/// about the line from it to the effector, so
/// that `joint` lies on the pole's side; the iterations then restore whatever else the
/// goal asks for. With [`crate::Method::TwoBone`], the pole's joint and the one it hangs
/// under are the limb the closed form poses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pole {
    /// Pole position, world space.
    pub position: Vec3,
    /// Index in the skeleton of the joint that points at the pole (the elbow): on the
    /// effector's path, under a joint that moves this effector only.
    pub joint: usize,
}

/// Below this angle between the pole and the root-to-effector line the pole fades out.
const POLE_FADE: f32 = 0.25;

impl Pole {
    /// How strongly a pole bends the limb when it is off the line from the limb's root to
    /// the effector by an angle of this `sine`: fully once it is `POLE_FADE` radians off,
    /// fading quadratically towards the line, where its direction is undefined.
    pub(crate) fn strength(sine: f32) -> f32 {
        (sine / POLE_FADE.sin()).min(1.0).powi(2)
    }
}

impl Goal {
    /// A position goal.
    pub fn position(position: Vec3) -> Self {
        Self {
            position,
            kind: GoalKind::Reach,
            position_weight: 1.0,
            rotation_weight: DEFAULT_ROTATION_WEIGHT,
            pole: None,
        }
    }

    /// The goal with a target rotation for the effector frame ([`GoalKind::Orient`]),
    /// weighted by `weight` metres per radian.
    pub fn with_rotation(mut self, rotation: Quat, weight: f32) -> Self {
        self.kind = GoalKind::Orient { rotation };
        self.rotation_weight = weight;
        self
    }

    /// An aim goal ([`GoalKind::Aim`]): the line from `eye` (in the tip joint's frame)
    /// through the effector should pass through `target`.
    pub fn aim(target: Vec3, eye: Vec3) -> Self {
        Self {
            kind: GoalKind::Aim { from: eye },
            ..Self::position(target)
        }
    }

    /// The target rotation of an orientation goal.
    pub fn rotation(&self) -> Option<Quat> {
        match self.kind {
            GoalKind::Orient { rotation } => Some(rotation),
            _ => None,
        }
    }

    /// Whether the goal has orientation rows.
    pub fn is_oriented(&self) -> bool {
        matches!(self.kind, GoalKind::Orient { .. })
    }

    /// The eye of an aim goal, in the tip joint's frame.
    pub fn eye(&self) -> Option<Vec3> {
        match self.kind {
            GoalKind::Aim { from } => Some(from),
            _ => None,
        }
    }

    /// The goal with a pole for joint `joint` (an index in the skeleton).
    pub fn with_pole(mut self, position: Vec3, joint: usize) -> Self {
        self.pole = Some(Pole { position, joint });
        self
    }

    /// Checks the goal's own values (the solver checks its pole against the skeleton).
    pub fn validate(&self) -> Result<(), IkError> {
        if !self.position.is_finite() {
            return Err(IkError::NonFiniteTarget);
        }
        if let GoalKind::Orient { rotation } = self.kind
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
        if self.is_oriented() && self.position_weight + self.rotation_weight <= 0.0 {
            return Err(IkError::InvalidParameter {
                name: "position_weight",
                requirement: "with rotation_weight, not both 0",
            });
        }
        if let GoalKind::Aim { from } = self.kind
            && !from.is_finite()
        {
            return Err(IkError::NonFiniteEffector);
        }
        if let Some(pole) = self.pole
            && !pole.position.is_finite()
        {
            return Err(IkError::NonFiniteTarget);
        }
        Ok(())
    }
}

/// Metres of position error one radian of orientation error is worth by default.
pub const DEFAULT_ROTATION_WEIGHT: f32 = 0.2;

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
        match self.eye() {
            Some(eye) => {
                let eye = tip.transform_point3a(eye.into());
                aim_error(eye, effector.into(), self.position.into()).1
            }
            None => effector.distance(self.position),
        }
    }
}

/// The length of `v`, also where its square overflows `f32` (a target 1e20 m away).
pub(crate) fn length(v: Vec3A) -> f32 {
    let length = v.length();
    if length.is_finite() {
        length
    } else {
        let largest = v.abs().max_element();
        largest * (v / largest).length()
    }
}

/// One effector's error against its goal.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct EffectorError {
    /// `target - effector`, world (for an aim goal the sideways error).
    pub position: Vec3A,
    /// Rotation vector from the effector frame to the target rotation, world (zero
    /// without an orientation goal).
    pub rotation: Vec3A,
    /// The reported distance (for an aim goal the chord at the target).
    pub distance: f32,
    pub angle: f32,
    /// For an aim goal, the line of sight's direction (the position rows are projected
    /// across it); zero otherwise.
    pub sight: Vec3A,
}

impl EffectorError {
    /// The error of an effector at `effector` on joint frame `joint` (world), whose
    /// frame is turned by `rotation` in the joint's frame.
    pub fn measure(goal: &Goal, joint: &Affine3A, effector: Vec3A, rotation: Quat) -> Self {
        let (rotation, angle) = match goal.kind {
            GoalKind::Reach => (Vec3A::ZERO, 0.0),
            GoalKind::Orient { rotation: target } => {
                let current = crate::skeleton::world_rotation(joint) * rotation;
                let mut difference = (target * current.inverse()).normalize();
                if difference.w < 0.0 {
                    difference = -difference;
                }
                let rotation = Vec3A::from(difference.to_scaled_axis());
                (rotation, rotation.length())
            }
            GoalKind::Aim { from } => {
                let eye = joint.transform_point3a(from.into());
                let (position, distance, angle, sight) =
                    aim_error(eye, effector, goal.position.into());
                return Self {
                    position,
                    rotation: Vec3A::ZERO,
                    distance,
                    angle,
                    sight,
                };
            }
        };
        let position = Vec3A::from(goal.position) - effector;
        Self {
            position,
            rotation,
            distance: length(position),
            angle,
            sight: Vec3A::ZERO,
        }
    }

    /// The squared weighted error the acceptance rule decreases.
    pub fn cost(&self, goal: &Goal) -> f32 {
        let position = (goal.position_weight * self.distance).powi(2);
        if goal.is_oriented() {
            position + (goal.rotation_weight * self.angle).powi(2)
        } else {
            position
        }
    }

    /// Whether the goal is met. A zero weight takes its error out of the goal.
    pub fn within(&self, goal: &Goal, tolerance: f32, angular_tolerance: f32) -> bool {
        let position = goal.position_weight == 0.0 || self.distance <= tolerance;
        let rotation =
            !goal.is_oriented() || goal.rotation_weight == 0.0 || self.angle <= angular_tolerance;
        position && rotation
    }
}
