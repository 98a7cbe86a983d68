//! Angles as unit complex numbers `(cos, sin)`, and rotations built from their half
//! angles: a turn from one angle to another is the one times the other's conjugate, so
//! the closed form calls no trigonometric function (but to fade a pole in).

use glam::{Mat3A, Quat, Vec3A};

/// The turn from `from` to `to` (both perpendicular to the unit `axis`) about `axis`,
/// as a unit complex number `(cos, sin)` of an angle in `(-pi, pi]`. Opposite
/// directions (up to rounding) turn the positive way, so which way does not hang on the
/// rounding of a cross product.
pub(super) fn turn_between(from: Vec3A, to: Vec3A, axis: Vec3A) -> (f32, f32) {
    let (y, x) = (axis.dot(from.cross(to)), from.dot(to));
    if x < 0.0 && y.abs() <= 1e-4 * -x {
        (-1.0, 0.0)
    } else {
        unit(x, y)
    }
}

/// [`turn_between`] as an angle.
pub(super) fn signed_angle(from: Vec3A, to: Vec3A, axis: Vec3A) -> f32 {
    let (cos, sin) = turn_between(from, to, axis);
    sin.atan2(cos)
}

/// The angle `atan2(y, x)` as a unit complex number `(cos, sin)`; `(1, 0)` for the
/// zero vector.
pub(super) fn unit(x: f32, y: f32) -> (f32, f32) {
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
pub(super) fn half_angle(cos: f32, sin: f32) -> (f32, f32) {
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
pub(super) fn turn_about(axis: Vec3A, (cos, sin): (f32, f32)) -> Quat {
    let v = axis * sin;
    Quat::from_xyzw(v.x, v.y, v.z, cos)
}

/// The rotation taking the orthonormal pair `from` (and its cross product) onto the
/// orthonormal pair `to` (and its), unnormalised. Up to a turn of 120 degrees it is
/// `(sum of from_i x to_i, 1 + trace)`, which is `4 cos(angle / 2)` (at least 2) times
/// the unit quaternion (the axial vector of `R - R^T` is `2 sin(angle) axis`); beyond,
/// where that factor vanishes, it is read from the matrix.
pub(super) fn frame_rotation(from: [Vec3A; 2], to: [Vec3A; 2]) -> Quat {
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
