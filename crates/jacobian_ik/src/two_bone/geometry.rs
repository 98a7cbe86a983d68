//! A limb measured in its upper joint's parent frame: the joints, the effector and the
//! bones ([`Geometry`]), how the lower joint bends it ([`Bend`], [`Shape`]), and the maps
//! and vector helpers that measuring needs.

use glam::{Affine3A, Mat3A, Vec3, Vec3A};

use super::Limb;
use super::turns::unit;
use crate::skeleton::{Joint, Skeleton};

/// A limb bent by more than this (the sine of its bend) has its plane's normal from a
/// cross product to within about 1e-4 radians, so a ball joint's bones can be taken to
/// circle in that plane; less bent, the bend is worked out across its axis (the bones'
/// heights along it kept).
const PLANAR: f32 = 1e-3;

/// `point` (in `joint`'s frame) in the joint's parent frame: `T R S point`, as its
/// local matrix maps it.
pub(super) fn local_point(joint: &Joint, point: Vec3A) -> Vec3A {
    Vec3A::from(joint.translation) + joint.rotation * (Vec3A::from(joint.scale) * point)
}

/// The limb in the upper joint's parent frame.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geometry {
    /// From the lower joint's parent frame to the upper joint's parent frame.
    pub(super) to_upper: Affine3A,
    /// The effector in the lower joint's frame (the joints below it held).
    pub(super) below: Vec3A,
    pub(super) upper: Vec3A,
    pub(super) lower: Vec3A,
    pub(super) effector: Vec3A,
    /// The bones' lengths: upper to lower joint, lower joint to effector.
    pub(super) upper_bone: f32,
    pub(super) lower_bone: f32,
}

impl Geometry {
    /// The limb, from the joints' local transforms (`to_upper` the map from the lower
    /// joint's parent frame to the upper joint's).
    pub(super) fn of(skeleton: &Skeleton, limb: Limb, to_upper: Affine3A) -> Self {
        Self::stretched(skeleton, limb, to_upper, 1.0)
    }

    /// The limb with its bones' translations (see
    /// [`scale_limb`](super::reach::scale_limb)) scaled by `factor`.
    pub(super) fn stretched(
        skeleton: &Skeleton,
        limb: Limb,
        to_upper: Affine3A,
        factor: f32,
    ) -> Self {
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
    pub(super) fn line(&self) -> Vec3A {
        let u = self.upper;
        (self.effector - u)
            .try_normalize()
            .or_else(|| (self.lower - u).try_normalize())
            .unwrap_or(Vec3A::X)
    }

    /// The normal of the plane through the joints and the effector, such that the
    /// lower joint lies on the side `normal x line`, and the sine of the bend; `None`
    /// for a straight limb.
    pub(super) fn bend_normal(&self) -> Option<(Vec3A, f32)> {
        let bent = (self.upper - self.lower).cross(self.effector - self.lower);
        let length = bent.length();
        let bones = self.upper_bone * self.lower_bone;
        (length > 1e-5 * bones).then(|| (bent / length, length / bones))
    }
}

/// The inverse of an affine map, as the adjugate of its linear part and the reciprocal
/// of its determinant: mapping a point does not wait for the reciprocal.
pub(super) struct Inverse {
    /// The adjugate's rows: the columns' cross products.
    rows: [Vec3A; 3],
    rcp_determinant: f32,
    translation: Vec3A,
}

impl Inverse {
    pub(super) fn of(map: &Affine3A) -> Self {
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
    pub(super) fn point(&self, point: Vec3A) -> Vec3A {
        let v = point - self.translation;
        let [x, y, z] = self.rows.map(|row| row.dot(v));
        Vec3A::new(x, y, z) * self.rcp_determinant
    }
}

/// Whether `m` keeps angles (a rotation, mirrored or not, times a uniform scale) to
/// within rounding: then a turn about an axis in its source frame is a turn about the
/// mapped axis in its image.
pub(super) fn conformal(m: &Mat3A) -> bool {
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
pub(super) fn reject(v: Vec3A, axis: Vec3A) -> Vec3A {
    v - axis * axis.dot(v)
}

/// How the lower joint bends: about `axis` (the upper joint's parent frame, through
/// the lower joint), with the effector's component along it (`height`, relative to the
/// upper joint's) fixed and the rest circling at `radius` about the axis, `offset` from
/// the upper joint's foot on it; `current` is the angle between the effector's and the
/// upper joint's directions from the axis now, as `(cos, sin)`.
#[derive(Clone, Copy)]
pub(super) struct Bend {
    pub(super) height: f32,
    pub(super) radius: f32,
    pub(super) offset: f32,
    pub(super) current: (f32, f32),
}

impl Bend {
    /// About `axis`: in the limb's plane ([`Bend::in_plane`]) or across it.
    pub(super) fn of(axis: Vec3A, geometry: &Geometry, planar: bool) -> Self {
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
    pub(super) fn range(&self) -> (f32, f32) {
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
    pub(super) fn cosine(&self, d: f32) -> f32 {
        let (h, r, q) = (self.height, self.radius, self.offset);
        let cos = (h * h + r * r + q * q - d * d) / (2.0 * r * q);
        cos.clamp(-1.0, 1.0)
    }

    /// [`Bend::cosine`] as an angle.
    #[cfg(test)]
    pub(super) fn angle(&self, d: f32) -> f32 {
        self.cosine(d).acos()
    }
}

/// Whether a lower joint with the unit hinge axis `hinge` (`None` for a ball or adaptive
/// joint) bends a limb whose bend plane is `plane` (see [`Geometry::bend_normal`]) in that
/// plane ([`Bend::in_plane`]): a ball or adaptive joint, the limb bent by more than
/// [`PLANAR`].
#[inline]
pub(super) fn planar(hinge: Option<Vec3>, plane: Option<(Vec3A, f32)>) -> bool {
    hinge.is_none() && plane.is_some_and(|(_, sine)| sine > PLANAR)
}

/// A limb's bend about the lower joint's unit `axis` (in the upper joint's parent frame,
/// through the lower joint), and the nearest (`low`) and farthest (`high`)
/// its effector gets from the upper joint.
#[derive(Clone, Copy)]
pub(super) struct Shape {
    pub(super) axis: Vec3A,
    pub(super) bend: Bend,
    pub(super) low: f32,
    pub(super) high: f32,
}

impl Shape {
    /// The limb `geometry` about `axis`, in its plane or across it (see [`Bend::of`]).
    #[inline]
    pub(super) fn of(axis: Vec3A, geometry: &Geometry, planar: bool) -> Self {
        let bend = Bend::of(axis, geometry, planar);
        let (low, high) = bend.range();
        Self {
            axis,
            bend,
            low,
            high,
        }
    }
}
