//! Joint limits: a hinge angle range, or a ball joint's swing cone and twist range,
//! measured from a rest rotation.
//!
//! The solver clamps a joint that would leave its limits and removes it from the
//! Jacobian for the rest of that iteration, so the other joints take up the error
//! (Baerlocher & Boulic 2004, "An inverse kinematics architecture enforcing an arbitrary
//! number of strict priority levels", section 4: clamping loop).

use core::f32::consts::PI;

use glam::{Quat, Vec3};

#[cfg(feature = "bevy_reflect")]
use bevy_reflect::{Reflect, std_traits::ReflectDefault};

use crate::{IkError, JointModel};

/// Angle limits of one joint, relative to `rest` (the joint's local rotation at zero).
///
/// - Hinge joints: the angle about the hinge axis stays in `[min, max]`.
/// - Ball and adaptive joints: `twist_axis` (in the joint's frame, usually along the
///   bone to its child) swings at most `swing` away from its rest direction, and the
///   twist about it stays in `[min, max]`.
///
/// ```
/// use glam::{Quat, Vec3};
/// use jacobian_ik::{JointLimits, JointModel};
///
/// // An elbow that bends from straight to 150 degrees.
/// let elbow = JointLimits::hinge(0.0, 150f32.to_radians());
/// let hinge = JointModel::Hinge { axis: Vec3::X };
/// let (clamped, changed) = elbow.clamp(hinge, Quat::from_rotation_x(-0.5));
/// assert!(changed);
/// assert!(clamped.angle_between(Quat::IDENTITY) < 1e-6);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "bevy_reflect", derive(Reflect))]
#[cfg_attr(feature = "bevy_reflect", reflect(Default, Debug, PartialEq))]
pub struct JointLimits {
    /// The local rotation the angles are measured from.
    pub rest: Quat,
    /// Smallest hinge angle or twist, in radians, in `[-pi, max]`.
    pub min: f32,
    /// Largest hinge angle or twist, in radians, in `[min, pi]`.
    pub max: f32,
    /// Ball and adaptive joints: largest swing of `twist_axis`, in radians, in `[0, pi]`.
    pub swing: f32,
    /// Ball and adaptive joints: the twist axis in the joint's frame (normalised when
    /// used).
    pub twist_axis: Vec3,
}

/// Angles within this of a limit count as inside it (float noise after a clamp).
const SLACK: f32 = 1e-5;

impl Default for JointLimits {
    /// No limit at all: any swing, any twist.
    fn default() -> Self {
        Self::cone(Vec3::Y, PI, -PI, PI)
    }
}

impl JointLimits {
    /// Hinge limits `[min, max]` about the hinge axis, from the identity rotation.
    pub fn hinge(min: f32, max: f32) -> Self {
        Self {
            rest: Quat::IDENTITY,
            min,
            max,
            swing: PI,
            twist_axis: Vec3::Y,
        }
    }

    /// Ball joint limits: a swing cone of half-angle `swing` around the rest direction
    /// of `twist_axis`, and a twist in `[min, max]` about it, from the identity rotation.
    pub fn cone(twist_axis: Vec3, swing: f32, min: f32, max: f32) -> Self {
        Self {
            rest: Quat::IDENTITY,
            min,
            max,
            swing,
            twist_axis,
        }
    }

    /// The same limits measured from `rest`.
    pub fn with_rest(mut self, rest: Quat) -> Self {
        self.rest = rest;
        self
    }

    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), IkError> {
        let ok = self.rest.is_finite()
            && self.rest.length_squared() > 1e-12
            && self.min.is_finite()
            && self.max.is_finite()
            && -PI - SLACK <= self.min
            && self.min <= self.max
            && self.max <= PI + SLACK
            && (0.0..=PI + SLACK).contains(&self.swing)
            && self.twist_axis.is_finite()
            && self.twist_axis.length_squared() > 1e-12;
        if ok {
            Ok(())
        } else {
            Err(IkError::InvalidParameter {
                name: "limits",
                requirement: "-pi <= min <= max <= pi, 0 <= swing <= pi, a finite rest and a non-zero twist axis",
            })
        }
    }

    /// The rotation closest to `rotation` within the limits, and whether it differs
    /// (beyond float noise). A hinge keeps only its angle about `axis`.
    pub fn clamp(&self, model: JointModel, rotation: Quat) -> (Quat, bool) {
        let rest = self.rest.normalize();
        let relative = (rest.inverse() * rotation).normalize();
        match model {
            JointModel::Hinge { axis } => {
                let axis = axis.normalize();
                let angle = twist_angle(relative, axis);
                // sin(swing / 2): a hinge the solver turned has none.
                let swing = relative * Quat::from_axis_angle(axis, -angle);
                let swung = Vec3::new(swing.x, swing.y, swing.z).length();
                let clamped = clamp_on_circle(angle, self.min, self.max);
                if (angle - clamped).abs() <= SLACK && swung <= SLACK {
                    (rotation, false)
                } else {
                    (
                        (rest * Quat::from_axis_angle(axis, clamped)).normalize(),
                        true,
                    )
                }
            }
            JointModel::Ball | JointModel::Adaptive => {
                let axis = self.twist_axis.normalize();
                let twist = twist_angle(relative, axis);
                let swing = relative * Quat::from_axis_angle(axis, -twist);
                let (swing_axis, swing_angle) = swing.to_axis_angle();
                let swing_angle = wrap(swing_angle);
                let clamped_twist = clamp_on_circle(twist, self.min, self.max);
                let clamped_swing = swing_angle.clamp(-self.swing, self.swing);
                if (twist - clamped_twist).abs() <= SLACK
                    && (swing_angle - clamped_swing).abs() <= SLACK
                {
                    (rotation, false)
                } else {
                    let swing = Quat::from_axis_angle(swing_axis, clamped_swing);
                    let twist = Quat::from_axis_angle(axis, clamped_twist);
                    ((rest * swing * twist).normalize(), true)
                }
            }
        }
    }

    /// Whether `rotation` is within the limits (up to float noise).
    pub fn contains(&self, model: JointModel, rotation: Quat) -> bool {
        !self.clamp(model, rotation).1
    }
}

/// The signed twist angle of `q` about the unit `axis`, in `(-pi, pi]` (swing-twist
/// decomposition: the twist is `q`'s projection onto rotations about `axis`).
pub(crate) fn twist_angle(q: Quat, axis: Vec3) -> f32 {
    let along = Vec3::new(q.x, q.y, q.z).dot(axis);
    wrap(2.0 * along.atan2(q.w))
}

/// `angle` (in `(-pi, pi]`) moved into `[min, max]`: to whichever end is nearer on the
/// circle, so an angle just past `max` near `pi` goes back to `max`, not round to `min`.
fn clamp_on_circle(angle: f32, min: f32, max: f32) -> f32 {
    if (min..=max).contains(&angle) {
        return angle;
    }
    let to_min = wrap(angle - min).abs();
    let to_max = wrap(angle - max).abs();
    if to_min < to_max { min } else { max }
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

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    const HINGE: JointModel = JointModel::Hinge { axis: Vec3::Z };

    #[test]
    fn hinge_angles_are_clamped_to_the_range() {
        let limits = JointLimits::hinge(-0.5, 1.0).with_rest(Quat::from_rotation_y(0.3));
        for (angle, expected) in [(0.2, 0.2), (1.4, 1.0), (-2.0, -0.5), (3.0, 1.0)] {
            let rotation = limits.rest * Quat::from_rotation_z(angle);
            let (clamped, changed) = limits.clamp(HINGE, rotation);
            assert_eq!(changed, angle != expected, "{angle}");
            let got = twist_angle(limits.rest.inverse() * clamped, Vec3::Z);
            assert_relative_eq!(got, expected, epsilon = 1e-5);
        }
    }

    #[test]
    fn ball_swing_stays_in_the_cone_and_twist_in_its_range() {
        let limits = JointLimits::cone(Vec3::NEG_Y, 0.6, -0.3, 0.3);
        let mut random = crate::rigs::SplitMix64::new(3);
        for _ in 0..500 {
            let axis = Vec3::new(
                random.range(-1.0, 1.0),
                random.range(-1.0, 1.0),
                random.range(-1.0, 1.0),
            )
            .normalize();
            let rotation = Quat::from_axis_angle(axis, random.range(-3.0, 3.0));
            let (clamped, _) = limits.clamp(JointModel::Ball, rotation);
            let swung = (clamped * Vec3::NEG_Y).angle_between(Vec3::NEG_Y);
            assert!(swung <= 0.6 + 1e-4, "swing {swung}");
            let twist = twist_angle(clamped, Vec3::NEG_Y);
            assert!((-0.3 - 1e-4..=0.3 + 1e-4).contains(&twist), "twist {twist}");
            assert!(limits.contains(JointModel::Ball, clamped));
        }
    }

    #[test]
    fn rotations_inside_the_limits_are_untouched() {
        let limits = JointLimits::cone(Vec3::X, 1.0, -0.5, 0.5);
        let inside = Quat::from_rotation_y(0.4) * Quat::from_rotation_x(0.2);
        assert_eq!(limits.clamp(JointModel::Ball, inside), (inside, false));
    }

    #[test]
    fn angles_past_a_limit_near_pi_go_back_to_it() {
        // A range reaching close to pi: 3.2 rad wraps to -3.08, which is nearer to the
        // upper limit (0.2 away) than to the lower one.
        let limits = JointLimits::hinge(0.0, 3.0);
        let (clamped, changed) = limits.clamp(HINGE, Quat::from_rotation_z(3.2));
        assert!(changed);
        assert_relative_eq!(twist_angle(clamped, Vec3::Z), 3.0, epsilon = 1e-5);
        let (clamped, _) = limits.clamp(HINGE, Quat::from_rotation_z(-0.2));
        assert_relative_eq!(twist_angle(clamped, Vec3::Z), 0.0, epsilon = 1e-5);
        // The same for a twist.
        let cone = JointLimits::cone(Vec3::Y, 1.0, -3.0, 0.5);
        let (clamped, _) = cone.clamp(JointModel::Ball, Quat::from_rotation_y(-3.2));
        assert_relative_eq!(twist_angle(clamped, Vec3::Y), -3.0, epsilon = 1e-5);
    }

    #[test]
    fn a_non_unit_rest_still_gives_unit_rotations() {
        let limits = JointLimits::hinge(-0.5, 0.5).with_rest(Quat::from_rotation_x(0.3) * 2.0);
        let (clamped, changed) = limits.clamp(HINGE, Quat::from_rotation_z(1.0));
        assert!(changed);
        assert_relative_eq!(clamped.length(), 1.0, epsilon = 1e-6);
    }

    #[test]
    fn bad_ranges_are_rejected() {
        assert!(JointLimits::hinge(1.0, -1.0).validate().is_err());
        assert!(JointLimits::hinge(-4.0, 0.0).validate().is_err());
        assert!(JointLimits::hinge(f32::NAN, 0.0).validate().is_err());
        assert!(
            JointLimits::cone(Vec3::ZERO, 0.5, 0.0, 0.0)
                .validate()
                .is_err()
        );
        assert!(
            JointLimits::cone(Vec3::Y, -0.1, 0.0, 0.0)
                .validate()
                .is_err()
        );
        assert!(JointLimits::hinge(-PI, PI).validate().is_ok());
    }
}
