//! The analytic two-bone limb ([`Method::TwoBone`](crate::Method::TwoBone)): which joints
//! make each effector's limb, the law of cosines that bends the lower one, the turn of
//! the upper one into the bend plane (from a pole or the pose), soft reach and stretch.
//!
//! Everything is worked out in the upper joint's parent frame: there the upper joint's
//! rotation is a rotation whatever the frames above it are (scaled, non-uniformly
//! scaled, mirrored), targets and poles map to it by an affine map (which keeps planes
//! planes and sides sides), and a turn of the upper joint is its local rotation change.
//!
//! This file finds the limbs and checks the goals; [`geometry`] measures a limb in that
//! frame, [`turns`] builds rotations from angles without trigonometry, [`reach`] has
//! soft reach and the stretch, and [`closed_form`] poses a limb with them.

mod closed_form;
mod geometry;
mod reach;
#[cfg(test)]
mod tests;
mod turns;

use glam::{Vec3, Vec3A};

use crate::IkError;
use crate::goal::{Goal, GoalKind};
use crate::jacobian::{Layout, Pose};
use crate::skeleton::Skeleton;

pub(crate) use closed_form::pose;
pub(crate) use geometry::Geometry;

/// What [`Method::TwoBone`](crate::Method::TwoBone) needs of each effector, for the
/// error it reports otherwise.
const REQUIREMENT: &str = "TwoBone: each effector's path has two joints that move it only, with bones of non-zero length, and a position goal (no rotation, no aim)";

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
