//! Soft reach and stretch: how far the limb reaches for a target, and how far its bones
//! lengthen to reach one beyond it.

use glam::Vec3;

use super::geometry::{Geometry, Shape, planar};
use super::{Limb, Original};
use crate::skeleton::Skeleton;

/// A relative slack on the limb's reach for rounding: `f32` lengths of a few metres
/// differ by some units in the last place depending on how they were summed.
const REACH_SLACK: f32 = 1e-6;

/// The secant steps that find the stretch for a reach (each one evaluates the limb):
/// the reach is affine in the factor but for a rigid hand's or foot's angle to its
/// bone, so two or three meet the slack.
const STRETCH_STEPS: usize = 6;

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

/// A limb as the pose has it, before a stretch: what a stretch measures the stretched
/// limb from.
pub(super) struct Unstretched<'a> {
    /// The skeleton, its bones not yet lengthened.
    pub(super) skeleton: &'a Skeleton,
    pub(super) limb: Limb,
    /// The limb's geometry (its map to the upper joint's parent frame stays).
    pub(super) geometry: &'a Geometry,
    /// The lower joint's unit hinge axis in its frame; `None` for a ball or adaptive
    /// joint.
    pub(super) hinge: Option<Vec3>,
    /// The limb's bend about the lower joint's axis: a hinge's, or for a straight limb
    /// the one the stretched limb keeps.
    pub(super) shape: &'a Shape,
}

/// How far the closed form reaches: the distance from the upper joint the lower joint
/// bends the limb to, whether the target is within reach, and the stretch that gets it
/// there.
pub(super) struct Extent {
    pub(super) distance: f32,
    /// Whether the target is within the limb's reach (stretched as far as allowed).
    pub(super) reachable: bool,
    /// The factor the bones lengthen by (more than 1) and the limb stretched by it;
    /// `None` for no stretch.
    pub(super) stretch: Option<(f32, Stretched)>,
}

/// A limb with its bones scaled by some factor: its geometry, and its shape about the
/// lower joint's bend axis.
pub(super) struct Stretched {
    pub(super) geometry: Geometry,
    pub(super) shape: Shape,
}

impl Unstretched<'_> {
    /// Soft reach, then the stretch that keeps the effector on the target `d` from the
    /// upper joint: the bones lengthen until the limb reaches as far as `d / reached`
    /// times its reach (the effector then at the target), at most by `1 + stretch`.
    /// `soft` is soft reach's share of the reach (see [`soft_reach`]).
    #[inline]
    pub(super) fn extent(&self, d: f32, soft: f32, stretch: f32) -> Extent {
        let Shape { low, high, .. } = *self.shape;
        let reached = soft_reach(d, high, soft);
        let distance = reached.clamp(low, high);
        let reachable = d >= low * (1.0 - REACH_SLACK) && d <= high * (1.0 + REACH_SLACK);
        if !(stretch > 0.0 && reached > 0.0 && d > reached && high > 0.0) {
            return Extent {
                distance,
                reachable,
                stretch: None,
            };
        }
        let wanted = high * (d / reached);
        let (factor, at) = self.stretch_to(wanted, 1.0 + stretch);
        let reachable = d >= low * (1.0 - REACH_SLACK) && d <= at.shape.high * (1.0 + REACH_SLACK);
        if factor <= 1.0 {
            return Extent {
                distance,
                reachable,
                stretch: None,
            };
        }
        let unstretched = high;
        let Shape { low, high, .. } = at.shape;
        // Soft reach scaled with the reach: the target itself where the stretch
        // sufficed.
        let distance = (reached * (high / unstretched)).min(d).clamp(low, high);
        Extent {
            distance,
            reachable,
            stretch: Some((factor, at)),
        }
    }

    /// The factor in `[1, longest]` that stretches the limb to reach `wanted`, and the
    /// limb stretched by it: `longest` if that reaches no farther.
    #[inline]
    fn stretch_to(&self, wanted: f32, longest: f32) -> (f32, Stretched) {
        let mut at = self.stretched(longest);
        let mut factor = longest;
        if at.shape.high > wanted {
            // The reach is affine in the translations scaled, and nearly so in the
            // factor (a rigid hand or foot bends its bone's line): the secant finds it.
            let (mut a, mut reach_a) = (1.0f32, self.shape.high);
            let (mut b, mut reach_b) = (longest, at.shape.high);
            for _ in 0..STRETCH_STEPS {
                let slope = (reach_b - reach_a) / (b - a);
                // A reach that does not grow with the bones (or NaN): the longest stays.
                if slope.is_nan() || slope <= 0.0 {
                    break;
                }
                let next = (b + (wanted - reach_b) / slope).clamp(1.0, longest);
                let trial = self.stretched(next);
                (a, reach_a) = (b, reach_b);
                (b, reach_b) = (next, trial.shape.high);
                at = trial;
                factor = next;
                if (reach_b - wanted).abs() <= REACH_SLACK * wanted {
                    break;
                }
            }
        }
        (factor, at)
    }

    /// The limb, its bend and its reach with the bones scaled by `factor`: a ball or
    /// adaptive joint bends it about its plane's normal (the axis it has now if it is
    /// straight), a hinge about its axis.
    #[inline]
    fn stretched(&self, factor: f32) -> Stretched {
        let geometry =
            Geometry::stretched(self.skeleton, self.limb, self.geometry.to_upper, factor);
        let plane = geometry.bend_normal();
        let axis = match (self.hinge, plane) {
            (None, Some((normal, _))) => normal,
            _ => self.shape.axis,
        };
        let shape = Shape::of(axis, &geometry, planar(self.hinge, plane));
        Stretched { geometry, shape }
    }
}

/// Lengthens `limb`'s bones by `factor`: the lower joint's translation (the upper
/// bone) and the translation of the next joint on the effector's path (the lower bone),
/// or the effector's offset when the effector hangs on the lower joint, each noted in
/// `originals` first. What hangs below the lower bone (a hand, a foot) keeps its size.
pub(super) fn scale_limb(
    skeleton: &mut Skeleton,
    limb: Limb,
    factor: f32,
    originals: &mut Vec<Original>,
) {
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
