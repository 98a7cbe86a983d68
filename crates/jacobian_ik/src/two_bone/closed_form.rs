//! The closed form that poses one limb: the goal and the lower joint measured from the
//! pose, soft reach and the stretch (see [`super::reach`]), the law of cosines' bend of
//! the lower joint, the swing of the upper joint onto the target line with the elbow to
//! the pole's or the pose's side, and where the effector is then.

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};

use super::geometry::{Geometry, Inverse, Shape, conformal, local_point, planar, reject};
use super::reach::{Unstretched, scale_limb};
use super::turns::{frame_rotation, half_angle, signed_angle, turn_about, turn_between};
use super::{Limb, Original, Reach};
use crate::goal::{Goal, Pole, length};
use crate::limits::JointLimits;
use crate::skeleton::{Joint, JointModel, Skeleton};

/// Poses `limb` (whose `geometry` is its current one) for its effector's `goal` (in the
/// pose's coordinates; `parent` is the upper joint's parent frame there): stretches it
/// if allowed and needed (noting the translations it changes in `originals`), bends the
/// lower joint to the distance, turns the upper joint onto the target with the elbow in
/// the bend plane. Returns the point aimed at and where the effector is.
///
/// Angles are unit complex numbers `(cos, sin)` throughout: a turn from one to another
/// is the one times the other's conjugate, and a rotation by it is built from its half
/// angle, so no trigonometric function is called (but to fade a pole in).
#[allow(clippy::too_many_arguments)]
pub(crate) fn pose(
    skeleton: &mut Skeleton,
    parent: &Affine3A,
    limb: Limb,
    geometry: &Geometry,
    goal: &Goal,
    soft: f32,
    stretch: f32,
    originals: &mut Vec<Original>,
) -> Reach {
    let mut measured = Measured::of(parent, goal, geometry, &skeleton.joints[limb.lower]);
    let extent = Unstretched {
        skeleton,
        limb,
        geometry,
        hinge: measured.lower.hinge,
        shape: &measured.shape,
    }
    .extent(measured.aim.distance, soft, stretch);
    // The limb's geometry and shape; stretched, the stretched limb's.
    let stretched;
    let mut geometry = geometry;
    if let Some((factor, at)) = extent.stretch {
        scale_limb(skeleton, limb, factor, originals);
        stretched = at.geometry;
        geometry = &stretched;
        measured.shape = at.shape;
    }

    let bent = turn_lower(&measured, extent.distance);
    skeleton.joints[limb.lower].rotation = bent.rotation;
    let elbow = Elbow {
        reaching: bent.reaching(&measured, geometry),
        sense: bent.sense,
        side: side(&measured, geometry),
    };
    // Where the effector is: where a ball joint turns it onto the target line, otherwise
    // through the posed joints' local transforms (as the pose's evaluation finds it, to
    // rounding).
    let effector = swing_upper(&mut skeleton.joints[limb.upper], &measured, elbow)
        .unwrap_or_else(|| through_joints(skeleton, limb, geometry.below));
    let Aim {
        from, direction, ..
    } = measured.aim;
    Reach {
        aimed: parent.transform_point3a(from + direction * extent.distance),
        reachable: extent.reachable,
        effector: parent.transform_point3a(effector),
    }
}

/// What the closed form measures from the pose before it moves anything: the goal seen
/// from the upper joint, the lower joint, the pose's bend plane, and the limb's bend
/// about the lower joint's axis.
struct Measured {
    aim: Aim,
    lower: Lower,
    /// The pose's bend plane's normal, such that the elbow lies on the side
    /// `normal x line` (kept when the limb is stretched).
    normal: Vec3A,
    /// The limb's bend about the lower joint's axis (the stretched limb's once
    /// stretched).
    shape: Shape,
}

impl Measured {
    /// The limb whose geometry is `geometry` and whose lower joint is `lower`, for `goal`
    /// (see [`pose`] for `parent`).
    #[inline]
    fn of(parent: &Affine3A, goal: &Goal, geometry: &Geometry, lower: &Joint) -> Self {
        let aim = Aim::of(parent, goal, geometry);
        let lower = Lower::of(lower, geometry);
        // The lower joint's bend axis, and the pose's bend plane (its normal, such that
        // the elbow lies on the side `normal x line`).
        let plane = geometry.bend_normal();
        let (axis, normal) = match lower.hinge {
            Some(hinge) => {
                let axis = (lower.to_parent * Vec3A::from(lower.rotation * hinge))
                    .try_normalize()
                    .unwrap_or_else(|| geometry.line().any_orthonormal_vector());
                let normal = plane.map(|(normal, _)| normal).unwrap_or_else(|| {
                    reject(axis, geometry.line())
                        .try_normalize()
                        .unwrap_or_else(|| aim.straight_normal(geometry))
                });
                (axis, normal)
            }
            None => {
                let normal = plane
                    .map(|(normal, _)| normal)
                    .unwrap_or_else(|| aim.straight_normal(geometry));
                (normal, normal)
            }
        };
        let shape = Shape::of(axis, geometry, planar(lower.hinge, plane));
        Self {
            aim,
            lower,
            normal,
            shape,
        }
    }
}

/// The goal in the upper joint's parent frame, seen from the upper joint.
#[derive(Clone, Copy)]
struct Aim {
    /// The upper joint's position (a stretch does not move it).
    from: Vec3A,
    /// The unit direction to the target; the limb's line for a target at the upper
    /// joint.
    direction: Vec3A,
    /// The target's distance from the upper joint, in the frame's units.
    distance: f32,
    /// The pole, if the goal has one.
    pole: Option<Vec3A>,
}

impl Aim {
    /// `goal` from the upper joint of the limb whose geometry is `geometry`, `parent`
    /// being the upper joint's parent frame in the pose's coordinates.
    #[inline]
    fn of(parent: &Affine3A, goal: &Goal, geometry: &Geometry) -> Self {
        let to_local = Inverse::of(parent);
        let target = to_local.point(goal.position.into());
        let pole = goal.pole.map(|pole| to_local.point(pole.position.into()));
        let from = geometry.upper;
        let offset = target - from;
        // Robust to a target 1e20 m away, whose squared distance overflows.
        let distance = length(offset);
        let direction = match offset.abs().max_element() {
            largest if largest > 0.0 => (offset / largest).normalize(),
            _ => geometry.line(),
        };
        Self {
            from,
            direction,
            distance,
            pole,
        }
    }

    /// The bend plane's normal for the straight limb `geometry`: towards the pole, or any
    /// way across the line.
    fn straight_normal(&self, geometry: &Geometry) -> Vec3A {
        let line = geometry.line();
        self.pole
            .and_then(|pole| line.cross(reject(pole - self.from, line)).try_normalize())
            .unwrap_or_else(|| line.any_orthonormal_vector())
    }
}

/// The lower joint as the pose has it (the closed form sets only its rotation).
#[derive(Clone, Copy)]
struct Lower {
    rotation: Quat,
    scale: Vec3,
    model: JointModel,
    limits: Option<JointLimits>,
    /// A hinge's unit axis, in the joint's frame; `None` for a ball or adaptive joint.
    hinge: Option<Vec3>,
    /// The linear part of the map from the joint's parent frame to the upper joint's
    /// parent frame.
    to_parent: Mat3A,
}

impl Lower {
    /// `joint`, the lower joint of the limb whose geometry is `geometry`.
    #[inline]
    fn of(joint: &Joint, geometry: &Geometry) -> Self {
        let Joint {
            rotation,
            scale,
            model,
            limits,
            ..
        } = *joint;
        let hinge = match model {
            JointModel::Hinge { axis } => Some(axis.normalize()),
            JointModel::Ball | JointModel::Adaptive => None,
        };
        Self {
            rotation,
            scale,
            model,
            limits,
            hinge,
            to_parent: geometry.to_upper.matrix3,
        }
    }

    /// The bend axis `axis` (in the upper joint's parent frame) in the joint's own frame:
    /// a hinge's axis, or `axis` mapped back by the parent frame (`keeps_angles`: see
    /// [`conformal`]).
    #[inline]
    fn local_axis(&self, axis: Vec3A, keeps_angles: bool) -> Vec3A {
        match self.hinge {
            Some(hinge) => hinge.into(),
            None => match keeps_angles {
                true => self.to_parent.transpose() * axis,
                false => self.to_parent.inverse() * axis,
            }
            .try_normalize()
            .unwrap_or(Vec3A::X),
        }
    }

    /// The joint's rotation turned by `turn` in its own frame: a ball joint's turn comes
    /// after its rotation, a hinge's before.
    #[inline]
    fn turned(&self, turn: Quat) -> Quat {
        match self.hinge {
            Some(_) => (self.rotation * turn).normalize(),
            None => (turn * self.rotation).normalize(),
        }
    }
}

/// The lower joint's turn to the angle for a distance.
struct LowerTurn {
    /// The cosine of the angle the turn bends the limb to (see
    /// [`Bend::cosine`](super::geometry::Bend::cosine)).
    cos: f32,
    /// Whether the limb bends about the axis at all (neither bone along it).
    bends: bool,
    /// Whether the lower joint's parent frame keeps angles (see [`conformal`]).
    keeps_angles: bool,
    /// The side it bends to about the axis: 1 or -1.
    sense: f32,
    /// The turn, in the joint's own frame.
    turn: Quat,
    /// The joint's rotation then.
    rotation: Quat,
}

/// The lower joint: from its current angle to the one for `distance`, on the side it
/// bends to now (a straight hinge: whichever side its limits allow, the positive one if
/// both).
#[inline]
fn turn_lower(measured: &Measured, distance: f32) -> LowerTurn {
    let Measured { lower, shape, .. } = measured;
    let bend = &shape.bend;
    let mut sense = 1.0;
    if lower.hinge.is_some() && bend.current.1 < -1e-5 {
        sense = -1.0;
    }
    // Half angles from here: the turn's is the wanted angle's less the current one's.
    let current = half_angle(bend.current.0, bend.current.1);
    let bends = bend.radius * bend.offset > 0.0;
    let cos = bend.cosine(distance);
    let wanted = if bends {
        // An angle in [0, pi] from its cosine: both halves' are non-negative.
        (((1.0 + cos) * 0.5).sqrt(), ((1.0 - cos) * 0.5).sqrt())
    } else {
        (current.0, current.1.abs())
    };
    // A mirrored frame turns the other way about the mapped axis.
    let handedness = if lower.to_parent.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    // A frame that keeps angles is its transpose's inverse, up to a scale.
    let keeps_angles = conformal(&lower.to_parent);
    let local_axis = lower.local_axis(shape.axis, keeps_angles);
    // The turn of the lower joint in its own frame for a sense.
    let turn_to = |sense: f32| {
        let (cos, sin) = (wanted.0, sense * wanted.1);
        let half = (
            cos * current.0 + sin * current.1,
            (sin * current.0 - cos * current.1) * handedness,
        );
        // A half angle beyond a quarter turn is the same rotation as its opposite: the
        // turn is kept within half a turn.
        let half = if half.0 < 0.0 {
            (-half.0, -half.1)
        } else {
            half
        };
        turn_about(local_axis, half)
    };
    let mut turn = turn_to(sense);
    let mut rotation = lower.turned(turn);
    if let Some(limits) = lower.limits
        && !limits.contains(lower.model, rotation)
    {
        let other = turn_to(-sense);
        let other_rotation = lower.turned(other);
        if limits.contains(lower.model, other_rotation) {
            sense = -sense;
            turn = other;
            rotation = other_rotation;
        }
    }
    LowerTurn {
        cos,
        bends,
        keeps_angles,
        sense,
        turn,
        rotation,
    }
}

impl LowerTurn {
    /// The bent limb from the upper joint (the effector's offset from it), `geometry`
    /// being the limb (stretched, if it is) before the turn. Where the lower joint's
    /// parent frame keeps angles, the turn is one about the axis there too: the effector
    /// keeps its height along the axis and circles at the wanted angle from the upper
    /// joint's direction (the law of cosines' triangle). Otherwise it is where the turn
    /// takes it (a ball joint's turn comes after its rotation, a hinge's before).
    #[inline]
    fn reaching(&self, measured: &Measured, geometry: &Geometry) -> Vec3A {
        let Measured {
            aim, lower, shape, ..
        } = measured;
        let (axis, bend) = (shape.axis, &shape.bend);
        if self.bends && self.keeps_angles {
            let (cos, sense) = (self.cos, self.sense);
            let to_upper = geometry.upper - geometry.lower;
            let across = reject(to_upper, axis);
            let height = axis.dot(geometry.effector - geometry.lower);
            // sin = sqrt(1 - cos^2), factored to keep its precision near straight and
            // folded.
            let sin = sense * ((1.0 - cos) * (1.0 + cos)).sqrt();
            let circled = (across * cos + axis.cross(across) * sin) * (bend.radius / bend.offset);
            axis * height + circled - to_upper
        } else {
            let scaled = Vec3A::from(lower.scale) * geometry.below;
            let from_lower = match lower.hinge {
                Some(_) => lower.rotation * (self.turn * scaled),
                None => self.turn * (lower.rotation * scaled),
            };
            geometry.lower + lower.to_parent * from_lower - aim.from
        }
    }
}

/// The bend plane's side for the target: towards the pole where it is well off the
/// target line; otherwise the pose's plane turned onto the line, turned towards the
/// pole's side as far as the pole is off the line.
#[inline]
fn side(measured: &Measured, geometry: &Geometry) -> Vec3A {
    let Aim {
        from: u,
        direction,
        pole,
        ..
    } = measured.aim;
    let normal = measured.normal;
    let pose_side = || {
        reject(normal, direction)
            .cross(direction)
            .try_normalize()
            .or_else(|| reject(geometry.lower - u, direction).try_normalize())
            .unwrap_or_else(|| direction.any_orthonormal_vector())
    };
    let mut side = None;
    if let Some(pole) = pole {
        let to_pole = pole - u;
        let across = reject(to_pole, direction);
        let length = across.length();
        let rcp = length.recip();
        if rcp.is_finite() && rcp > 0.0 {
            let towards = across * rcp;
            // The iterative methods' fade towards the line.
            let strength = Pole::strength(length / to_pole.length());
            side = Some(if strength >= 1.0 {
                towards
            } else {
                let side = pose_side();
                let angle = signed_angle(side, towards, direction) * strength;
                Quat::from_axis_angle(direction.into(), angle) * side
            });
        }
    }
    side.unwrap_or_else(pose_side)
}

/// The bent limb as the upper joint swings it onto the target line.
struct Elbow {
    /// The effector from the upper joint (see [`LowerTurn::reaching`]).
    reaching: Vec3A,
    /// The side the lower joint bends to about its axis: 1 or -1.
    sense: f32,
    /// The unit direction from the target line the elbow goes to (see [`side`]).
    side: Vec3A,
}

/// The upper joint: the bent limb turned onto the target line, the elbow to its side.
/// Sets the joint's rotation unless the bent limb's effector is at the upper joint (no
/// direction to turn), and returns where the effector is then when a ball joint turns
/// it onto the target line.
#[inline]
fn swing_upper(upper: &mut Joint, measured: &Measured, elbow: Elbow) -> Option<Vec3A> {
    let Aim {
        from: u, direction, ..
    } = measured.aim;
    let Elbow {
        reaching,
        sense,
        side,
    } = elbow;
    let axis = measured.shape.axis;
    let (upper_model, upper_rotation) = (upper.model, upper.rotation);
    let length = reaching.length();
    let rcp = length.recip();
    let mut effector = None;
    if rcp.is_finite() && rcp > 0.0 {
        let from = reaching * rcp;
        let rotation = match upper_model {
            JointModel::Ball | JointModel::Adaptive => {
                let elbow = (axis.cross(reaching) * sense)
                    .try_normalize()
                    .unwrap_or_else(|| from.any_orthonormal_vector());
                effector = Some(u + direction * length);
                frame_rotation([from, elbow], [direction, side]) * upper_rotation
            }
            JointModel::Hinge { axis } => {
                // Only about its axis: as far towards the target line as it turns.
                let axis = axis.normalize();
                let hinge = Vec3A::from(upper_rotation * axis);
                let (cos, sin) = turn_between(
                    reject(from, hinge).normalize_or_zero(),
                    reject(direction, hinge).normalize_or_zero(),
                    hinge,
                );
                upper_rotation * turn_about(axis.into(), half_angle(cos, sin))
            }
        };
        upper.rotation = rotation.normalize();
    }
    effector
}

/// The effector through the posed joints' local transforms, `below` being it in the
/// lower joint's frame.
#[inline]
fn through_joints(skeleton: &Skeleton, limb: Limb, below: Vec3A) -> Vec3A {
    let lower = &skeleton.joints[limb.lower];
    let effector = lower.frame.transform_point3a(local_point(lower, below));
    local_point(&skeleton.joints[limb.upper], effector)
}
