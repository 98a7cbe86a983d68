//! The analytic two-bone limb ([`Method::TwoBone`](crate::Method::TwoBone)): which joints
//! make each effector's limb, the law of cosines that bends the lower one, the turn of
//! the upper one into the bend plane (from a pole or the pose), soft reach and stretch.
//!
//! Everything is worked out in the upper joint's parent frame: there the upper joint's
//! rotation is a rotation whatever the frames above it are (scaled, non-uniformly
//! scaled, mirrored), targets and poles map to it by an affine map (which keeps planes
//! planes and sides sides), and a turn of the upper joint is its local rotation change.

use core::f32::consts::PI;

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};

use crate::IkError;
use crate::goal::{Goal, length};
use crate::jacobian::Layout;
use crate::skeleton::{JointModel, Skeleton};

/// What [`Method::TwoBone`](crate::Method::TwoBone) needs of each effector, for the
/// error it reports otherwise.
const REQUIREMENT: &str = "TwoBone: each effector's path has two joints that move it only, with bones of non-zero length, and a position goal (no rotation, no aim)";

/// A relative slack on the limb's reach for rounding: `f32` lengths of a few metres
/// differ by some units in the last place depending on how they were summed.
const REACH_SLACK: f32 = 1e-6;

/// One effector's limb: the joints the closed form turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Limb {
    /// The effector.
    pub effector: usize,
    /// The highest joint on the effector's path that moves this effector only.
    pub upper: usize,
    /// The next joint on the path below `upper` (the elbow, the knee).
    pub lower: usize,
}

/// Where the closed form put one effector.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Reach {
    /// The point aimed at, in the pose's coordinates: the target, or the point soft
    /// reach, the clamp to the limb's reach or the stretch limit hold the effector at.
    pub aimed: Vec3A,
    /// Whether the target is within the limb's reach (stretched as far as allowed).
    pub reachable: bool,
}

/// A translation as it was before a stretch, to put back if the solve fails.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Original {
    /// A joint's translation.
    Translation(usize, Vec3),
    /// An effector's offset.
    Offset(usize, Vec3),
}

impl Original {
    /// Puts the translation back.
    pub fn restore(self, skeleton: &mut Skeleton) {
        match self {
            Original::Translation(j, translation) => skeleton.joints[j].translation = translation,
            Original::Offset(k, offset) => skeleton.effectors[k].offset = offset,
        }
    }
}

/// Effector `k`'s limb: the highest joint on its path that moves it only, and the next
/// one down; `None` when fewer than two joints move it only.
pub(crate) fn limb(skeleton: &Skeleton, layout: &Layout, k: usize) -> Option<Limb> {
    let only_this = |j: usize| (0..skeleton.effectors.len()).all(|o| o == k || !layout.moves(o, j));
    let mut found = None;
    let mut below = None;
    let mut joint = Some(skeleton.effectors[k].joint);
    while let Some(j) = joint
        && only_this(j)
    {
        if let Some(lower) = below {
            found = Some(Limb {
                effector: k,
                upper: j,
                lower,
            });
        }
        below = Some(j);
        joint = skeleton.joints[j].parent;
    }
    found
}

/// Every effector's limb into `limbs`, checking that each goal is one the closed form
/// solves: a position, and a pole (if any) on the lower joint.
pub(crate) fn limbs(
    skeleton: &Skeleton,
    layout: &Layout,
    goals: &[Goal],
    limbs: &mut Vec<Limb>,
) -> Result<(), IkError> {
    let requirement = IkError::InvalidParameter {
        name: "method",
        requirement: REQUIREMENT,
    };
    limbs.clear();
    for (k, goal) in goals.iter().enumerate() {
        let limb = limb(skeleton, layout, k).ok_or(requirement)?;
        if goal.rotation.is_some() || goal.aim_from.is_some() {
            return Err(requirement);
        }
        if goal.pole.is_some_and(|pole| pole.joint != limb.lower) {
            return Err(IkError::InvalidParameter {
                name: "pole joint",
                requirement: "TwoBone: the limb's lower joint (the elbow or knee)",
            });
        }
        let geometry = Geometry::of(skeleton, limb);
        let (a, b) = (
            geometry.lower.distance(geometry.upper),
            geometry.effector.distance(geometry.lower),
        );
        if !(a > 1e-6 * b && b > 1e-6 * a) {
            return Err(requirement);
        }
        limbs.push(limb);
    }
    Ok(())
}

/// A target `d` from the upper joint of a limb reaching `reach`: the distance the limb
/// reaches for, `d` itself up to `ds = (1 - soft) reach`, then
/// `ds + s (1 - exp(-(d - ds) / s))` with `s = soft reach` (Andy Nicholas's soft IK,
/// 2009), which has the slope 1 at `ds` and tends to `reach`. Without soft reach,
/// `min(d, reach)`.
pub(crate) fn soft_reach(d: f32, reach: f32, soft: f32) -> f32 {
    let s = soft * reach;
    let ds = reach - s;
    if s > 0.0 && d > ds {
        // 1 - exp(-x) without cancellation for small x.
        ds - s * (-(d - ds) / s).exp_m1()
    } else {
        d.min(reach)
    }
}

/// The limb in the upper joint's parent frame.
struct Geometry {
    /// From the lower joint's parent frame to the upper joint's parent frame.
    to_upper: Affine3A,
    /// The effector in the lower joint's frame (the joints below it held).
    below: Vec3A,
    upper: Vec3A,
    lower: Vec3A,
    effector: Vec3A,
}

impl Geometry {
    /// The limb, from the joints' local transforms.
    fn of(skeleton: &Skeleton, limb: Limb) -> Self {
        let effector = &skeleton.effectors[limb.effector];
        let mut below = Vec3A::from(effector.offset);
        let mut j = effector.joint;
        while j != limb.lower {
            let joint = &skeleton.joints[j];
            below = joint
                .frame
                .transform_point3a(joint.local_matrix().transform_point3a(below));
            let Some(parent) = joint.parent else { break };
            j = parent;
        }
        let lower = &skeleton.joints[limb.lower];
        let to_upper = skeleton.joints[limb.upper].local_matrix() * lower.frame;
        Self {
            to_upper,
            below,
            upper: skeleton.joints[limb.upper].translation.into(),
            lower: to_upper.transform_point3a(lower.translation.into()),
            effector: (to_upper * lower.local_matrix()).transform_point3a(below),
        }
    }
}

/// `v` without its component along the unit `axis`.
fn reject(v: Vec3A, axis: Vec3A) -> Vec3A {
    v - axis * axis.dot(v)
}

/// The signed angle from `from` to `to` (both perpendicular to the unit `axis`) about
/// `axis`, in `(-pi, pi]`. Opposite directions (up to rounding) turn the positive way,
/// so which way does not hang on the rounding of a cross product.
fn signed_angle(from: Vec3A, to: Vec3A, axis: Vec3A) -> f32 {
    let (y, x) = (axis.dot(from.cross(to)), from.dot(to));
    if x < 0.0 && y.abs() <= 1e-4 * -x {
        PI
    } else {
        y.atan2(x)
    }
}

/// `angle` wrapped into `(-pi, pi]`.
fn wrap(angle: f32) -> f32 {
    let wrapped = (angle + PI).rem_euclid(2.0 * PI) - PI;
    if wrapped <= -PI {
        wrapped + 2.0 * PI
    } else {
        wrapped
    }
}

/// How the lower joint bends: about `axis` (the upper joint's parent frame, through
/// the lower joint), with the effector's component along it (`height`, relative to the
/// upper joint's) fixed and the rest circling at `radius` about the axis, `offset` from
/// the upper joint's foot on it.
#[derive(Clone, Copy)]
struct Bend {
    height: f32,
    radius: f32,
    offset: f32,
}

impl Bend {
    fn new(axis: Vec3A, geometry: &Geometry) -> Self {
        let to_upper = geometry.upper - geometry.lower;
        let to_effector = geometry.effector - geometry.lower;
        Self {
            height: axis.dot(to_effector - to_upper),
            radius: reject(to_effector, axis).length(),
            offset: reject(to_upper, axis).length(),
        }
    }

    /// The nearest and farthest the effector gets from the upper joint.
    fn range(&self) -> (f32, f32) {
        let h2 = self.height * self.height;
        (
            (h2 + (self.radius - self.offset).powi(2)).sqrt(),
            (h2 + (self.radius + self.offset).powi(2)).sqrt(),
        )
    }

    /// The angle between the effector's and the upper joint's directions from the
    /// axis for which the effector is `d` from the upper joint (law of cosines:
    /// `d^2 = h^2 + r^2 + q^2 - 2 r q cos phi`), `d` clamped to the range.
    fn angle(&self, d: f32) -> f32 {
        let (h, r, q) = (self.height, self.radius, self.offset);
        let cos = (h * h + r * r + q * q - d * d) / (2.0 * r * q);
        cos.clamp(-1.0, 1.0).acos()
    }
}

/// Poses `limb` for its effector's `goal` (in the pose's coordinates; `parent` is the
/// upper joint's parent frame there): stretches it if allowed and needed (noting the
/// translations it changes in `originals`), bends the lower joint to the distance,
/// turns the upper joint onto the target with the elbow in the bend plane. Returns the
/// point aimed at.
pub(crate) fn pose(
    skeleton: &mut Skeleton,
    parent: &Affine3A,
    limb: Limb,
    goal: &Goal,
    soft: f32,
    stretch: f32,
    originals: &mut Vec<Original>,
) -> Reach {
    let to_local = parent.inverse();
    let target = to_local.transform_point3a(goal.position.into());
    let pole = goal
        .pole
        .map(|pole| to_local.transform_point3a(pole.position.into()));
    let mut geometry = Geometry::of(skeleton, limb);
    let u = geometry.upper;
    let line = (geometry.effector - u)
        .try_normalize()
        .or_else(|| (geometry.lower - u).try_normalize())
        .unwrap_or(Vec3A::X);
    let offset = target - u;
    // Robust to a target 1e20 m away, whose squared distance overflows.
    let d = length(offset);
    let direction = match offset.abs().max_element() {
        largest if largest > 0.0 => (offset / largest).normalize(),
        _ => line,
    };

    // The lower joint's bend axis, and the pose's bend plane (its normal, such that the
    // elbow lies on the side `normal x line`).
    let lower = skeleton.joints[limb.lower];
    let to_lower_parent = geometry.to_upper.matrix3;
    let bent = (geometry.upper - geometry.lower).cross(geometry.effector - geometry.lower);
    let is_bent = |bent: Vec3A, geometry: &Geometry| {
        bent.length()
            > 1e-5
                * geometry.lower.distance(geometry.upper)
                * geometry.effector.distance(geometry.lower)
    };
    let straight_normal = || {
        // Towards the pole, or any way across the line.
        pole.and_then(|pole| line.cross(reject(pole - u, line)).try_normalize())
            .unwrap_or_else(|| line.any_orthonormal_vector())
    };
    let (mut axis, normal) = match lower.model {
        JointModel::Hinge { axis } => {
            let hinge = (to_lower_parent * Vec3A::from(lower.rotation * axis.normalize()))
                .try_normalize()
                .unwrap_or_else(|| line.any_orthonormal_vector());
            let normal = if is_bent(bent, &geometry) {
                bent.normalize()
            } else {
                reject(hinge, line)
                    .try_normalize()
                    .unwrap_or_else(straight_normal)
            };
            (hinge, normal)
        }
        JointModel::Ball | JointModel::Adaptive => {
            let normal = if is_bent(bent, &geometry) {
                bent.normalize()
            } else {
                straight_normal()
            };
            (normal, normal)
        }
    };
    let mut bend = Bend::new(axis, &geometry);
    let (low, high) = bend.range();

    // Soft reach, then the stretch that keeps the effector on the target.
    let reached = soft_reach(d, high, soft);
    let factor = if stretch > 0.0 && reached > 0.0 {
        (d / reached).clamp(1.0, 1.0 + stretch)
    } else {
        1.0
    };
    // A target at the reach is within it, whatever the rounding of the lengths.
    let reachable =
        d >= low * (1.0 - REACH_SLACK) && d <= high * (1.0 + stretch) * (1.0 + REACH_SLACK);
    if factor > 1.0 {
        scale_limb(skeleton, limb, factor, originals);
        geometry = Geometry::of(skeleton, limb);
        let bent = (geometry.upper - geometry.lower).cross(geometry.effector - geometry.lower);
        if !matches!(lower.model, JointModel::Hinge { .. }) && is_bent(bent, &geometry) {
            axis = bent.normalize();
        }
        bend = Bend::new(axis, &geometry);
    }
    let (low, high) = bend.range();
    let distance = (reached * factor).clamp(low, high);

    // The lower joint: from its current angle to the one for the distance, on the side
    // it bends to now (a straight hinge: whichever side its limits allow, the positive
    // one if both).
    let to_upper = geometry.upper - geometry.lower;
    let to_effector = geometry.effector - geometry.lower;
    let (across_upper, across_effector) = (reject(to_upper, axis), reject(to_effector, axis));
    let mut sense = 1.0;
    if matches!(lower.model, JointModel::Hinge { .. }) {
        let turned = axis.dot(across_upper.cross(across_effector));
        if turned.abs() > 1e-5 * bend.radius * bend.offset && turned < 0.0 {
            sense = -1.0;
        }
    }
    let current = across_upper
        .cross(across_effector)
        .dot(axis)
        .atan2(across_upper.dot(across_effector));
    let wanted = if bend.radius * bend.offset > 0.0 {
        bend.angle(distance)
    } else {
        current.abs()
    };
    // A mirrored frame turns the other way about the mapped axis.
    let handedness = if to_lower_parent.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let local_axis = (to_lower_parent.inverse() * axis)
        .try_normalize()
        .unwrap_or(Vec3A::X);
    let bent_to = |sense: f32| {
        let turn = wrap(sense * wanted - current) * handedness;
        match lower.model {
            JointModel::Hinge { axis } => {
                (lower.rotation * Quat::from_axis_angle(axis.normalize(), turn)).normalize()
            }
            _ => (Quat::from_axis_angle(local_axis.into(), turn) * lower.rotation).normalize(),
        }
    };
    let mut rotation = bent_to(sense);
    if let Some(limits) = lower.limits
        && !limits.contains(lower.model, rotation)
    {
        let other = bent_to(-sense);
        if limits.contains(lower.model, other) {
            sense = -sense;
            rotation = other;
        }
    }
    skeleton.joints[limb.lower].rotation = rotation;

    // The bend plane's side for the target: the pose's plane turned onto the target
    // line, turned towards the pole's side as far as the pole is off that line.
    let mut side = reject(normal, direction)
        .cross(direction)
        .try_normalize()
        .or_else(|| reject(geometry.lower - u, direction).try_normalize())
        .unwrap_or_else(|| direction.any_orthonormal_vector());
    if let Some(pole) = pole {
        let to_pole = pole - u;
        let across = reject(to_pole, direction);
        if let Some(towards) = across.try_normalize() {
            // Full strength once the pole is POLE_FADE radians off the line, fading
            // quadratically towards it (as the iterative methods' pole).
            let sine = across.length() / to_pole.length();
            let strength = (sine / crate::solver::POLE_FADE.sin()).min(1.0).powi(2);
            let angle = signed_angle(side, towards, direction) * strength;
            side = Quat::from_axis_angle(direction.into(), angle) * side;
        }
    }

    // The upper joint: the bent limb turned onto the target line, the elbow to `side`.
    let effector = (geometry.to_upper * skeleton.joints[limb.lower].local_matrix())
        .transform_point3a(geometry.below);
    let upper = skeleton.joints[limb.upper];
    if let Some(from) = (effector - u).try_normalize() {
        let rotation = match upper.model {
            JointModel::Ball | JointModel::Adaptive => {
                let elbow = (axis.cross(from) * sense)
                    .try_normalize()
                    .unwrap_or_else(|| from.any_orthonormal_vector());
                let source = Mat3A::from_cols(from, elbow, from.cross(elbow));
                let target = Mat3A::from_cols(direction, side, direction.cross(side));
                Quat::from_mat3a(&(target * source.transpose())) * upper.rotation
            }
            JointModel::Hinge { axis } => {
                // Only about its axis: as far towards the target line as it turns.
                let axis = axis.normalize();
                let hinge = Vec3A::from(upper.rotation * axis);
                let angle = signed_angle(
                    reject(from, hinge).normalize_or_zero(),
                    reject(direction, hinge).normalize_or_zero(),
                    hinge,
                );
                upper.rotation * Quat::from_axis_angle(axis, angle)
            }
        };
        skeleton.joints[limb.upper].rotation = rotation.normalize();
    }
    Reach {
        aimed: parent.transform_point3a(u + direction * distance),
        reachable,
    }
}

/// Lengthens `limb` by `factor`: the lower joint's translation, those of the joints
/// below it on the effector's path, and the effector's offset, each noted in
/// `originals` first.
fn scale_limb(skeleton: &mut Skeleton, limb: Limb, factor: f32, originals: &mut Vec<Original>) {
    let k = limb.effector;
    let effector = &mut skeleton.effectors[k];
    originals.push(Original::Offset(k, effector.offset));
    effector.offset *= factor;
    let mut joint = Some(skeleton.effectors[k].joint);
    while let Some(j) = joint {
        let translation = &mut skeleton.joints[j].translation;
        originals.push(Original::Translation(j, *translation));
        *translation *= factor;
        if j == limb.lower {
            break;
        }
        joint = skeleton.joints[j].parent;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn soft_reach_is_smooth_monotone_and_short_of_the_reach() {
        let (reach, soft) = (2.0, 0.1);
        let ds = (1.0 - soft) * reach;
        assert_eq!(soft_reach(1.0, reach, soft), 1.0);
        assert_eq!(soft_reach(3.0, reach, 0.0), reach);
        // The slope on either side of ds is 1.
        let h = 1e-3;
        let left = (soft_reach(ds, reach, soft) - soft_reach(ds - h, reach, soft)) / h;
        let right = (soft_reach(ds + h, reach, soft) - soft_reach(ds, reach, soft)) / h;
        assert!(
            (left - 1.0).abs() < 1e-3 && (right - 1.0).abs() < 0.01,
            "{left} {right}"
        );
        let mut previous = 0.0;
        for i in 0..=4000 {
            let reached = soft_reach(i as f32 * 1e-3, reach, soft);
            assert!(reached >= previous && reached < reach, "{i}: {reached}");
            previous = reached;
        }
        assert!(reach - soft_reach(1e20, reach, soft) < 1e-6);
    }

    #[test]
    fn opposite_directions_turn_the_positive_way() {
        let (x, z) = (Vec3A::X, Vec3A::Z);
        assert_eq!(signed_angle(x, -x, z), PI);
        assert_eq!(signed_angle(x, Vec3A::new(-1.0, -1e-7, 0.0), z), PI);
        assert!((signed_angle(x, Vec3A::Y, z) - PI / 2.0).abs() < 1e-6);
        assert!((signed_angle(x, -Vec3A::Y, z) + PI / 2.0).abs() < 1e-6);
    }

    #[test]
    fn the_law_of_cosines_for_a_bend_across_the_bones() {
        // Bones of 3 and 2 across the axis: the textbook triangle.
        let bend = Bend {
            height: 0.0,
            radius: 2.0,
            offset: 3.0,
        };
        assert_eq!(bend.range(), (1.0, 5.0));
        // d^2 = 13 = 3^2 + 2^2: a right angle between the bones; 19 = 13 + 3 * 2 for
        // 120 degrees.
        assert!((bend.angle(13f32.sqrt()) - PI / 2.0).abs() < 1e-5);
        assert!((bend.angle(19f32.sqrt()) - 2.0 * PI / 3.0).abs() < 1e-5);
        // Clamped to the range: straight and folded.
        assert!((bend.angle(6.0) - PI).abs() < 1e-6);
        assert_eq!(bend.angle(0.5), 0.0);
    }
}
