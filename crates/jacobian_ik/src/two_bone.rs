//! The analytic two-bone limb ([`Method::TwoBone`](crate::Method::TwoBone)): which joints
//! make each effector's limb, the law of cosines that bends the lower one, the turn of
//! the upper one into the bend plane (from a pole or the pose), soft reach and stretch.
//!
//! Everything is worked out in the upper joint's parent frame: there the upper joint's
//! rotation is a rotation whatever the frames above it are (scaled, non-uniformly
//! scaled, mirrored), targets and poles map to it by an affine map (which keeps planes
//! planes and sides sides), and a turn of the upper joint is its local rotation change.

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};

use crate::IkError;
use crate::goal::{Goal, GoalKind, Pole, length};
use crate::jacobian::{Layout, Pose};
use crate::skeleton::{Joint, JointModel, Skeleton};

/// What [`Method::TwoBone`](crate::Method::TwoBone) needs of each effector, for the
/// error it reports otherwise.
const REQUIREMENT: &str = "TwoBone: each effector's path has two joints that move it only, with bones of non-zero length, and a position goal (no rotation, no aim)";

/// A relative slack on the limb's reach for rounding: `f32` lengths of a few metres
/// differ by some units in the last place depending on how they were summed.
const REACH_SLACK: f32 = 1e-6;

/// A limb bent by more than this (the sine of its bend) has its plane's normal from a
/// cross product to within about 1e-4 radians, so a ball joint's bones can be taken to
/// circle in that plane; less bent, the bend is worked out across its axis (the bones'
/// heights along it kept).
const PLANAR: f32 = 1e-3;

/// The secant steps that find the stretch for a reach (each one evaluates the limb):
/// the reach is affine in the factor but for a rigid hand's or foot's angle to its
/// bone, so two or three meet the slack.
const STRETCH_STEPS: usize = 6;

/// One effector's limb: the joints the closed form turns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Limb {
    /// The effector.
    pub effector: usize,
    /// The pole joint's parent, or without a pole the highest joint on the effector's
    /// path that moves this effector only.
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
    /// Where the effector is then, in the pose's coordinates.
    pub effector: Vec3A,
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

/// Effector `k`'s limb (see [`Skeleton::two_bone_limb`]), the pole's joint `pole` naming
/// its lower joint when there is one.
pub(crate) fn limb(
    skeleton: &Skeleton,
    layout: &Layout,
    k: usize,
    pole: Option<usize>,
) -> Option<Limb> {
    limb_where(skeleton, k, pole, |o, j| layout.moves(o, j))
}

impl Skeleton {
    /// The joints [`Method::TwoBone`](crate::Method::TwoBone) poses for effector `index`,
    /// as `(upper, lower)`, for a goal whose pole (if any) is on joint `pole`: with a
    /// pole, the pole's joint (the elbow, the knee) and the joint it hangs under (the
    /// shoulder, the hip); without one, the highest joint on the effector's path that
    /// moves this effector only, and the next one down. `None` when those joints are not
    /// on the path or move another effector too, for a skeleton whose parents or
    /// effector joints are out of order or range (see [`Skeleton::validate`]), and for an
    /// effector or joint it does not have.
    ///
    /// ```
    /// use jacobian_ik::rigs::seven_joint_arm;
    ///
    /// let arm = seven_joint_arm();
    /// assert_eq!(arm.two_bone_limb(0, None), Some((0, 1)));
    /// // A pole on joint 3 (the elbow) makes joints 2 and 3 the limb.
    /// assert_eq!(arm.two_bone_limb(0, Some(3)), Some((2, 3)));
    /// ```
    pub fn two_bone_limb(&self, index: usize, pole: Option<usize>) -> Option<(usize, usize)> {
        if index >= self.effectors.len()
            || pole.is_some_and(|joint| joint >= self.joints.len())
            || !self
                .joints
                .iter()
                .enumerate()
                .all(|(j, joint)| joint.parent.is_none_or(|p| p < j))
            || !self
                .effectors
                .iter()
                .all(|effector| effector.joint < self.joints.len())
        {
            return None;
        }
        let limb = limb_where(self, index, pole, |o, j| self.path(o).any(|p| p == j))?;
        Some((limb.upper, limb.lower))
    }
}

/// [`limb`], with `moves(o, j)` saying whether joint `j` moves effector `o`.
fn limb_where(
    skeleton: &Skeleton,
    k: usize,
    pole: Option<usize>,
    moves: impl Fn(usize, usize) -> bool,
) -> Option<Limb> {
    let only_this =
        |j: usize| moves(k, j) && (0..skeleton.effectors.len()).all(|o| o == k || !moves(o, j));
    if let Some(lower) = pole {
        let upper = skeleton.joints[lower].parent?;
        return (only_this(lower) && only_this(upper)).then_some(Limb {
            effector: k,
            upper,
            lower,
        });
    }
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

/// Every effector's limb into `limbs` and its geometry (in `pose`, evaluated for the
/// skeleton) into `geometries`, checking that each goal is one the closed form solves: a
/// position, a pole (if any) on a joint that makes a limb, and bones of non-zero length. With
/// `known`, `limbs` holds the limbs of this skeleton's shape already (found by an
/// earlier call) and only the checks that depend on the goals and the joints' values are
/// made, in the same order.
pub(crate) fn limbs(
    skeleton: &Skeleton,
    layout: &Layout,
    pose: &Pose,
    goals: &[Goal],
    known: bool,
    limbs: &mut Vec<Limb>,
    geometries: &mut Vec<Geometry>,
) -> Result<(), IkError> {
    let requirement = IkError::InvalidParameter {
        name: "method",
        requirement: REQUIREMENT,
    };
    if !known {
        limbs.clear();
    }
    geometries.clear();
    for (k, goal) in goals.iter().enumerate() {
        let pole = goal.pole.map(|pole| pole.joint);
        let limb = match known {
            true => limbs[k],
            false if pole.is_some() => limb(skeleton, layout, k, pole).ok_or(IkError::InvalidParameter {
                name: "pole joint",
                requirement: "TwoBone: a joint on the effector's path (the elbow or knee) whose parent moves this effector only too",
            })?,
            false => limb(skeleton, layout, k, None).ok_or(requirement)?,
        };
        if goal.kind != GoalKind::Reach {
            return Err(requirement);
        }
        // The upper joint's local transform (as the pose has it), then the bones to the
        // lower joint's parent frame.
        let mut to_upper = pose.local[limb.upper];
        if pose.framed[limb.lower] {
            to_upper *= skeleton.joints[limb.lower].frame;
        }
        let geometry = Geometry::of(skeleton, limb, to_upper);
        let (a, b) = (geometry.upper_bone, geometry.lower_bone);
        if !(a > 1e-6 * b && b > 1e-6 * a) {
            return Err(requirement);
        }
        if !known {
            limbs.push(limb);
        }
        geometries.push(geometry);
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

/// `point` (in `joint`'s frame) in the joint's parent frame: `T R S point`, as its
/// local matrix maps it.
fn local_point(joint: &Joint, point: Vec3A) -> Vec3A {
    Vec3A::from(joint.translation) + joint.rotation * (Vec3A::from(joint.scale) * point)
}

/// The limb in the upper joint's parent frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geometry {
    /// From the lower joint's parent frame to the upper joint's parent frame.
    to_upper: Affine3A,
    /// The effector in the lower joint's frame (the joints below it held).
    below: Vec3A,
    upper: Vec3A,
    lower: Vec3A,
    effector: Vec3A,
    /// The bones' lengths: upper to lower joint, lower joint to effector.
    upper_bone: f32,
    lower_bone: f32,
}

impl Geometry {
    /// The limb, from the joints' local transforms (`to_upper` the map from the lower
    /// joint's parent frame to the upper joint's).
    fn of(skeleton: &Skeleton, limb: Limb, to_upper: Affine3A) -> Self {
        Self::stretched(skeleton, limb, to_upper, 1.0)
    }

    /// The limb with its bones' translations (see [`scale_limb`]) scaled by `factor`.
    fn stretched(skeleton: &Skeleton, limb: Limb, to_upper: Affine3A, factor: f32) -> Self {
        let effector = &skeleton.effectors[limb.effector];
        let mut below = Vec3A::from(effector.offset);
        if effector.joint == limb.lower {
            below *= factor;
        }
        let mut j = effector.joint;
        while j != limb.lower {
            let joint = &skeleton.joints[j];
            let Some(parent) = joint.parent else { break };
            let mut translation = Vec3A::from(joint.translation);
            if parent == limb.lower {
                translation *= factor;
            }
            let local = translation + joint.rotation * (Vec3A::from(joint.scale) * below);
            below = joint.frame.transform_point3a(local);
            j = parent;
        }
        let lower_joint = &skeleton.joints[limb.lower];
        let upper = Vec3A::from(skeleton.joints[limb.upper].translation);
        let lower_translation = Vec3A::from(lower_joint.translation) * factor;
        let lower = to_upper.transform_point3a(lower_translation);
        let effector = to_upper.transform_point3a(
            lower_translation + lower_joint.rotation * (Vec3A::from(lower_joint.scale) * below),
        );
        Self {
            to_upper,
            below,
            upper,
            lower,
            effector,
            upper_bone: lower.distance(upper),
            lower_bone: effector.distance(lower),
        }
    }

    /// The line from the upper joint to the effector (to the lower joint if they
    /// coincide).
    fn line(&self) -> Vec3A {
        let u = self.upper;
        (self.effector - u)
            .try_normalize()
            .or_else(|| (self.lower - u).try_normalize())
            .unwrap_or(Vec3A::X)
    }

    /// The normal of the plane through the joints and the effector, such that the
    /// lower joint lies on the side `normal x line`, and the sine of the bend; `None`
    /// for a straight limb.
    fn bend_normal(&self) -> Option<(Vec3A, f32)> {
        let bent = (self.upper - self.lower).cross(self.effector - self.lower);
        let length = bent.length();
        let bones = self.upper_bone * self.lower_bone;
        (length > 1e-5 * bones).then(|| (bent / length, length / bones))
    }
}

/// The inverse of an affine map, as the adjugate of its linear part and the reciprocal
/// of its determinant: mapping a point does not wait for the reciprocal.
struct Inverse {
    /// The adjugate's rows: the columns' cross products.
    rows: [Vec3A; 3],
    rcp_determinant: f32,
    translation: Vec3A,
}

impl Inverse {
    fn of(map: &Affine3A) -> Self {
        let Mat3A {
            x_axis,
            y_axis,
            z_axis,
        } = map.matrix3;
        let rows = [
            y_axis.cross(z_axis),
            z_axis.cross(x_axis),
            x_axis.cross(y_axis),
        ];
        Self {
            rcp_determinant: z_axis.dot(rows[2]).recip(),
            rows,
            translation: map.translation,
        }
    }

    /// `point` mapped back.
    fn point(&self, point: Vec3A) -> Vec3A {
        let v = point - self.translation;
        let [x, y, z] = self.rows.map(|row| row.dot(v));
        Vec3A::new(x, y, z) * self.rcp_determinant
    }
}

/// Whether `m` keeps angles (a rotation, mirrored or not, times a uniform scale) to
/// within rounding: then a turn about an axis in its source frame is a turn about the
/// mapped axis in its image.
fn conformal(m: &Mat3A) -> bool {
    let (x, y, z) = (m.x_axis, m.y_axis, m.z_axis);
    let xx = x.length_squared();
    let tolerance = 1e-6 * xx;
    (y.length_squared() - xx).abs() <= tolerance
        && (z.length_squared() - xx).abs() <= tolerance
        && x.dot(y).abs() <= tolerance
        && x.dot(z).abs() <= tolerance
        && y.dot(z).abs() <= tolerance
}

/// `v` without its component along the unit `axis`.
fn reject(v: Vec3A, axis: Vec3A) -> Vec3A {
    v - axis * axis.dot(v)
}

/// The turn from `from` to `to` (both perpendicular to the unit `axis`) about `axis`,
/// as a unit complex number `(cos, sin)` of an angle in `(-pi, pi]`. Opposite
/// directions (up to rounding) turn the positive way, so which way does not hang on the
/// rounding of a cross product.
fn turn_between(from: Vec3A, to: Vec3A, axis: Vec3A) -> (f32, f32) {
    let (y, x) = (axis.dot(from.cross(to)), from.dot(to));
    if x < 0.0 && y.abs() <= 1e-4 * -x {
        (-1.0, 0.0)
    } else {
        unit(x, y)
    }
}

/// [`turn_between`] as an angle.
fn signed_angle(from: Vec3A, to: Vec3A, axis: Vec3A) -> f32 {
    let (cos, sin) = turn_between(from, to, axis);
    sin.atan2(cos)
}

/// The angle `atan2(y, x)` as a unit complex number `(cos, sin)`; `(1, 0)` for the
/// zero vector.
fn unit(x: f32, y: f32) -> (f32, f32) {
    let squared = x * x + y * y;
    if squared.is_normal() && squared.is_finite() {
        let rcp = squared.sqrt().recip();
        return (x * rcp, y * rcp);
    }
    // Below or beyond the squares' range: scaled first.
    let largest = x.abs().max(y.abs());
    if !(largest > 0.0 && largest.is_finite()) {
        return (1.0, 0.0);
    }
    let (x, y) = (x / largest, y / largest);
    let length = (x * x + y * y).sqrt();
    (x / length, y / length)
}

/// Half the angle `a` in `(-pi, pi]` of the unit complex number `(cos a, sin a)`, as
/// `(cos a/2, sin a/2)` (the tangent half-angle formulas, `sin a / (1 + cos a)` and
/// `(1 - cos a) / sin a`, each where it does not cancel): a rotation by `a` without
/// trigonometry. Half of pi is taken the positive way.
fn half_angle(cos: f32, sin: f32) -> (f32, f32) {
    let (c, s) = if cos >= 0.0 {
        (1.0 + cos, sin)
    } else if sin < 0.0 {
        (-sin, cos - 1.0)
    } else {
        (sin, 1.0 - cos)
    };
    // At least 1 long: no underflow.
    let rcp = (c * c + s * s).sqrt().recip();
    (c * rcp, s * rcp)
}

/// The rotation about the unit `axis` by the angle whose half is `(cos, sin)`.
fn turn_about(axis: Vec3A, (cos, sin): (f32, f32)) -> Quat {
    let v = axis * sin;
    Quat::from_xyzw(v.x, v.y, v.z, cos)
}

/// The rotation taking the orthonormal pair `from` (and its cross product) onto the
/// orthonormal pair `to` (and its), unnormalised. Up to a turn of 120 degrees it is
/// `(sum of from_i x to_i, 1 + trace)`, which is `4 cos(angle / 2)` (at least 2) times
/// the unit quaternion (the axial vector of `R - R^T` is `2 sin(angle) axis`); beyond,
/// where that factor vanishes, it is read from the matrix.
fn frame_rotation(from: [Vec3A; 2], to: [Vec3A; 2]) -> Quat {
    let (a, b, c) = (from[0], from[1], from[0].cross(from[1]));
    let (p, q, r) = (to[0], to[1], to[0].cross(to[1]));
    let trace = a.dot(p) + b.dot(q) + c.dot(r);
    if trace >= 0.0 {
        let axis = a.cross(p) + b.cross(q) + c.cross(r);
        Quat::from_xyzw(axis.x, axis.y, axis.z, 1.0 + trace)
    } else {
        Quat::from_mat3a(&(Mat3A::from_cols(p, q, r) * Mat3A::from_cols(a, b, c).transpose()))
    }
}

/// A limb with its bones scaled by some factor: its geometry, the lower joint's bend
/// axis and bend, and the nearest and farthest its effector gets from the upper joint.
struct Stretched {
    geometry: Geometry,
    axis: Vec3A,
    bend: Bend,
    low: f32,
    high: f32,
}

/// How the lower joint bends: about `axis` (the upper joint's parent frame, through
/// the lower joint), with the effector's component along it (`height`, relative to the
/// upper joint's) fixed and the rest circling at `radius` about the axis, `offset` from
/// the upper joint's foot on it; `current` is the angle between the effector's and the
/// upper joint's directions from the axis now, as `(cos, sin)`.
#[derive(Clone, Copy)]
struct Bend {
    height: f32,
    radius: f32,
    offset: f32,
    current: (f32, f32),
}

impl Bend {
    /// About `axis`: in the limb's plane ([`Bend::in_plane`]) or across it.
    fn of(axis: Vec3A, geometry: &Geometry, planar: bool) -> Self {
        if planar {
            Self::in_plane(axis, geometry)
        } else {
            Self::across(axis, geometry)
        }
    }

    /// About any `axis` (a hinge's, at any angle to the limb's plane).
    fn across(axis: Vec3A, geometry: &Geometry) -> Self {
        let to_upper = geometry.upper - geometry.lower;
        let to_effector = geometry.effector - geometry.lower;
        let (across_upper, across_effector) = (reject(to_upper, axis), reject(to_effector, axis));
        Self {
            height: axis.dot(to_effector - to_upper),
            radius: across_effector.length(),
            offset: across_upper.length(),
            current: unit(
                across_upper.dot(across_effector),
                axis.dot(across_upper.cross(across_effector)),
            ),
        }
    }

    /// About the normal `axis` of the limb's plane (a ball or adaptive joint's, the limb
    /// bent by more than [`PLANAR`]): the bones themselves circle about it.
    fn in_plane(axis: Vec3A, geometry: &Geometry) -> Self {
        let to_upper = geometry.upper - geometry.lower;
        let to_effector = geometry.effector - geometry.lower;
        Self {
            height: 0.0,
            radius: geometry.lower_bone,
            offset: geometry.upper_bone,
            current: unit(
                to_upper.dot(to_effector),
                axis.dot(to_upper.cross(to_effector)),
            ),
        }
    }

    /// The nearest and farthest the effector gets from the upper joint.
    fn range(&self) -> (f32, f32) {
        let (r, q) = (self.radius, self.offset);
        if self.height == 0.0 {
            return ((r - q).abs(), r + q);
        }
        let h2 = self.height * self.height;
        ((h2 + (r - q).powi(2)).sqrt(), (h2 + (r + q).powi(2)).sqrt())
    }

    /// The cosine of the angle between the effector's and the upper joint's directions
    /// from the axis for which the effector is `d` from the upper joint (law of
    /// cosines: `d^2 = h^2 + r^2 + q^2 - 2 r q cos phi`), `d` clamped to the range.
    fn cosine(&self, d: f32) -> f32 {
        let (h, r, q) = (self.height, self.radius, self.offset);
        let cos = (h * h + r * r + q * q - d * d) / (2.0 * r * q);
        cos.clamp(-1.0, 1.0)
    }

    /// [`Bend::cosine`] as an angle.
    #[cfg(test)]
    fn angle(&self, d: f32) -> f32 {
        self.cosine(d).acos()
    }
}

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
    let to_local = Inverse::of(parent);
    let target = to_local.point(goal.position.into());
    let pole = goal.pole.map(|pole| to_local.point(pole.position.into()));
    // The limb's geometry; stretched, the stretched limb's.
    let stretched;
    let mut geometry = geometry;
    let u = geometry.upper;
    let offset = target - u;
    // Robust to a target 1e20 m away, whose squared distance overflows.
    let d = length(offset);
    let direction = match offset.abs().max_element() {
        largest if largest > 0.0 => (offset / largest).normalize(),
        _ => geometry.line(),
    };

    // The lower joint as it is (only its rotation is set below).
    let Joint {
        rotation: lower_rotation,
        scale: lower_scale,
        model: lower_model,
        limits: lower_limits,
        ..
    } = skeleton.joints[limb.lower];
    let to_lower_parent = geometry.to_upper.matrix3;

    // The lower joint's bend axis, and the pose's bend plane (its normal, such that the
    // elbow lies on the side `normal x line`).
    let straight_normal = |geometry: &Geometry| {
        // Towards the pole, or any way across the line.
        let line = geometry.line();
        pole.and_then(|pole| line.cross(reject(pole - u, line)).try_normalize())
            .unwrap_or_else(|| line.any_orthonormal_vector())
    };
    let hinge = match lower_model {
        JointModel::Hinge { axis } => Some(axis.normalize()),
        JointModel::Ball | JointModel::Adaptive => None,
    };
    let plane = geometry.bend_normal();
    let (mut axis, normal) = match hinge {
        Some(hinge) => {
            let axis = (to_lower_parent * Vec3A::from(lower_rotation * hinge))
                .try_normalize()
                .unwrap_or_else(|| geometry.line().any_orthonormal_vector());
            let normal = plane.map(|(normal, _)| normal).unwrap_or_else(|| {
                reject(axis, geometry.line())
                    .try_normalize()
                    .unwrap_or_else(|| straight_normal(geometry))
            });
            (axis, normal)
        }
        None => {
            let normal = plane
                .map(|(normal, _)| normal)
                .unwrap_or_else(|| straight_normal(geometry));
            (normal, normal)
        }
    };
    let planar = |plane: Option<(Vec3A, f32)>| {
        hinge.is_none() && plane.is_some_and(|(_, sine)| sine > PLANAR)
    };
    let mut bend = Bend::of(axis, geometry, planar(plane));
    let (mut low, mut high) = bend.range();

    // Soft reach, then the stretch that keeps the effector on the target: the bones
    // lengthen until the limb reaches as far as `d / reached` times its reach (the
    // effector then at the target), at most by `1 + stretch`.
    let reached = soft_reach(d, high, soft);
    let mut distance = reached.clamp(low, high);
    let mut reachable = d >= low * (1.0 - REACH_SLACK) && d <= high * (1.0 + REACH_SLACK);
    if stretch > 0.0 && reached > 0.0 && d > reached && high > 0.0 {
        // The limb, its bend and its reach with the bones scaled by `factor`.
        let stretch_by = |factor: f32| {
            let geometry = Geometry::stretched(skeleton, limb, geometry.to_upper, factor);
            let plane = geometry.bend_normal();
            let axis = match (hinge, plane) {
                (None, Some((normal, _))) => normal,
                _ => axis,
            };
            let bend = Bend::of(axis, &geometry, planar(plane));
            let (low, high) = bend.range();
            Stretched {
                geometry,
                axis,
                bend,
                low,
                high,
            }
        };
        let wanted = high * (d / reached);
        let longest = 1.0 + stretch;
        let mut at = stretch_by(longest);
        let mut factor = longest;
        if at.high > wanted {
            // The reach is affine in the translations scaled, and nearly so in the
            // factor (a rigid hand or foot bends its bone's line): the secant finds it.
            let (mut a, mut reach_a) = (1.0f32, high);
            let (mut b, mut reach_b) = (longest, at.high);
            for _ in 0..STRETCH_STEPS {
                let slope = (reach_b - reach_a) / (b - a);
                // A reach that does not grow with the bones (or NaN): the longest stays.
                if slope.is_nan() || slope <= 0.0 {
                    break;
                }
                let next = (b + (wanted - reach_b) / slope).clamp(1.0, longest);
                let trial = stretch_by(next);
                (a, reach_a) = (b, reach_b);
                (b, reach_b) = (next, trial.high);
                at = trial;
                factor = next;
                if (reach_b - wanted).abs() <= REACH_SLACK * wanted {
                    break;
                }
            }
        }
        reachable = d >= low * (1.0 - REACH_SLACK) && d <= at.high * (1.0 + REACH_SLACK);
        if factor > 1.0 {
            scale_limb(skeleton, limb, factor, originals);
            let unstretched = high;
            stretched = at.geometry;
            geometry = &stretched;
            (axis, bend, low, high) = (at.axis, at.bend, at.low, at.high);
            // Soft reach scaled with the reach: the target itself where the stretch
            // sufficed.
            distance = (reached * (high / unstretched)).min(d).clamp(low, high);
        }
    }

    // The lower joint: from its current angle to the one for the distance, on the side
    // it bends to now (a straight hinge: whichever side its limits allow, the positive
    // one if both).
    let mut sense = 1.0;
    if hinge.is_some() && bend.current.1 < -1e-5 {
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
    let handedness = if to_lower_parent.determinant() < 0.0 {
        -1.0
    } else {
        1.0
    };
    // A frame that keeps angles is its transpose's inverse, up to a scale.
    let keeps_angles = conformal(&to_lower_parent);
    let local_axis = match hinge {
        Some(hinge) => hinge.into(),
        None => match keeps_angles {
            true => to_lower_parent.transpose() * axis,
            false => to_lower_parent.inverse() * axis,
        }
        .try_normalize()
        .unwrap_or(Vec3A::X),
    };
    // The turn of the lower joint in its own frame for a sense, and its rotation then.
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
    let turned = |turn: Quat| match hinge {
        Some(_) => (lower_rotation * turn).normalize(),
        None => (turn * lower_rotation).normalize(),
    };
    let mut turn = turn_to(sense);
    let mut rotation = turned(turn);
    if let Some(limits) = lower_limits
        && !limits.contains(lower_model, rotation)
    {
        let other = turn_to(-sense);
        let other_rotation = turned(other);
        if limits.contains(lower_model, other_rotation) {
            sense = -sense;
            turn = other;
            rotation = other_rotation;
        }
    }
    skeleton.joints[limb.lower].rotation = rotation;
    // The bent limb from the upper joint. Where the lower joint's parent frame keeps
    // angles, the turn is one about the axis there too: the effector keeps its height
    // along the axis and circles at the wanted angle from the upper joint's direction
    // (the law of cosines' triangle). Otherwise it is where the turn takes it (a ball
    // joint's turn comes after its rotation, a hinge's before).
    let reaching = if bends && keeps_angles {
        let to_upper = geometry.upper - geometry.lower;
        let across = reject(to_upper, axis);
        let height = axis.dot(geometry.effector - geometry.lower);
        // sin = sqrt(1 - cos^2), factored to keep its precision near straight and folded.
        let sin = sense * ((1.0 - cos) * (1.0 + cos)).sqrt();
        let circled = (across * cos + axis.cross(across) * sin) * (bend.radius / bend.offset);
        axis * height + circled - to_upper
    } else {
        let scaled = Vec3A::from(lower_scale) * geometry.below;
        let from_lower = match hinge {
            Some(_) => lower_rotation * (turn * scaled),
            None => turn * (lower_rotation * scaled),
        };
        geometry.lower + to_lower_parent * from_lower - u
    };

    // The bend plane's side for the target: towards the pole where it is well off the
    // target line; otherwise the pose's plane turned onto the line, turned towards the
    // pole's side as far as the pole is off the line.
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
    let side = side.unwrap_or_else(pose_side);

    // The upper joint: the bent limb turned onto the target line, the elbow to `side`.
    let (upper_model, upper_rotation) = {
        let upper = &skeleton.joints[limb.upper];
        (upper.model, upper.rotation)
    };
    let length = reaching.length();
    let rcp = length.recip();
    // Where the effector is then: a ball joint turns it onto the target line.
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
        skeleton.joints[limb.upper].rotation = rotation.normalize();
    }
    // Otherwise through the posed joints' local transforms (as the pose's evaluation
    // finds it, to rounding).
    let effector = effector.unwrap_or_else(|| {
        let lower = &skeleton.joints[limb.lower];
        let effector = lower
            .frame
            .transform_point3a(local_point(lower, geometry.below));
        local_point(&skeleton.joints[limb.upper], effector)
    });
    Reach {
        aimed: parent.transform_point3a(u + direction * distance),
        reachable,
        effector: parent.transform_point3a(effector),
    }
}

/// Lengthens `limb`'s bones by `factor`: the lower joint's translation (the upper
/// bone) and the translation of the next joint on the effector's path (the lower bone),
/// or the effector's offset when the effector hangs on the lower joint, each noted in
/// `originals` first. What hangs below the lower bone (a hand, a foot) keeps its size.
fn scale_limb(skeleton: &mut Skeleton, limb: Limb, factor: f32, originals: &mut Vec<Original>) {
    let k = limb.effector;
    let mut scale_translation = |skeleton: &mut Skeleton, j: usize| {
        let translation = &mut skeleton.joints[j].translation;
        originals.push(Original::Translation(j, *translation));
        *translation *= factor;
    };
    scale_translation(skeleton, limb.lower);
    let mut joint = skeleton.effectors[k].joint;
    if joint == limb.lower {
        let effector = &mut skeleton.effectors[k];
        originals.push(Original::Offset(k, effector.offset));
        effector.offset *= factor;
        return;
    }
    while let Some(parent) = skeleton.joints[joint].parent {
        if parent == limb.lower {
            scale_translation(skeleton, joint);
            return;
        }
        joint = parent;
    }
}

#[cfg(test)]
mod tests {
    use core::f32::consts::PI;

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
    fn half_angles_without_trigonometry() {
        for i in -999..=999 {
            let angle = i as f32 * PI / 1000.0;
            let (cos, sin) = unit(angle.cos(), angle.sin());
            let (c, s) = half_angle(cos, sin);
            let half = angle / 2.0;
            assert!(
                (c - half.cos()).abs() < 2e-7 && (s - half.sin()).abs() < 2e-7,
                "{angle}: {c} {s}"
            );
            assert!(c >= 0.0 && (c * c + s * s - 1.0).abs() < 3e-7);
        }
        // Half a turn is taken the positive way.
        assert_eq!(half_angle(-1.0, 0.0), (0.0, 1.0));
        assert_eq!(half_angle(-1.0, -0.0), (0.0, 1.0));
        // Small angles keep their precision.
        assert_eq!(half_angle(1.0, 1e-20), (1.0, 5e-21));
        // Scaled, tiny and huge vectors give the same unit direction; zero gives (1, 0).
        for scale in [1e-30, 1.0, 3e25] {
            let (cos, sin) = unit(3.0 * scale, -4.0 * scale);
            assert!(
                (cos - 0.6).abs() < 1e-7 && (sin + 0.8).abs() < 1e-7,
                "{scale}"
            );
        }
        assert_eq!(unit(0.0, 0.0), (1.0, 0.0));
    }

    #[test]
    fn points_map_back_through_the_inverse() {
        let map = Affine3A::from_scale_rotation_translation(
            Vec3::new(0.5, -1.7, 1.1),
            Quat::from_rotation_y(0.7),
            Vec3::new(1.0, -2.0, 3.0),
        );
        let point = Vec3A::new(0.3, 0.4, -2.0);
        let back = Inverse::of(&map).point(map.transform_point3a(point));
        assert!(back.distance(point) < 1e-6, "{back}");
        assert!(
            back.distance(
                map.inverse()
                    .transform_point3a(map.transform_point3a(point))
            ) < 1e-6
        );
    }

    #[test]
    fn frames_turn_onto_frames_near_and_beyond_a_third_of_a_turn() {
        let from = [Vec3A::new(0.6, 0.8, 0.0), Vec3A::new(-0.8, 0.6, 0.0)];
        for angle in [0.0, 0.3, 2.0, 2.1, 3.0, PI] {
            for axis in [Vec3::X, Vec3::new(1.0, -2.0, 0.5).normalize()] {
                let rotation = Quat::from_axis_angle(axis, angle);
                let to = from.map(|v| rotation * v);
                let found = frame_rotation(from, to).normalize();
                assert!(
                    found.dot(rotation).abs() > 1.0 - 1e-6,
                    "{angle} about {axis}: {found} for {rotation}"
                );
            }
        }
    }

    #[test]
    fn the_law_of_cosines_for_a_bend_across_the_bones() {
        // Bones of 3 and 2 across the axis: the textbook triangle.
        let bend = Bend {
            height: 0.0,
            radius: 2.0,
            offset: 3.0,
            current: (0.0, 1.0),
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
