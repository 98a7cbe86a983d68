//! Straight limbs and poles: the bend out of a singular (straight) pose where no step
//! helps, and the pole's swivel of the joint above the elbow.

use glam::{Quat, Vec3A};

use super::{SolveSettings, Solver, clamp_all};
use crate::IkError;
use crate::goal::{Goal, Pole};
use crate::skeleton::{Joint, JointModel, Skeleton};

/// How far a straight limb is bent (radians) to leave a singular pose when no step
/// helps and the target is within reach: its first joint one way, the next twice back.
const KICK: f32 = 0.1;
/// How close to its error's line (as a sine) every joint of a crawling limb must be for
/// the pose to count as singular.
const SINGULAR: f32 = 0.05;
/// Largest turn towards the pole in one solve, in radians: when the target crosses the
/// line through the joint above the elbow and the pole, the elbow swings over to the pole's
/// new side in about 20 frames instead of flipping in one.
const POLE_MAX_TURN: f32 = 0.15;

impl Solver {
    /// Swivels each limb with a pole towards it (see [`Solver::swivel`]): the swivel
    /// keeps the effector in place, and the iterations then take up what it changes (the
    /// effector's rotation, a clamped limit).
    /// Each swivel turns at most `max_turn` radians (the settings' `max_joint_step`).
    pub(super) fn swivel_poles(
        &mut self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        max_turn: f32,
        limited: bool,
    ) -> Result<(), IkError> {
        for (k, goal) in goals.iter().enumerate() {
            let Some(pole) = goal.pole else {
                continue;
            };
            let Some(limb) = self.limb_root(skeleton, k, pole.joint, true) else {
                return Err(IkError::InvalidParameter {
                    name: "pole joint",
                    requirement: "a joint on the effector's path whose parent moves this effector only",
                });
            };
            if self.swivel(skeleton, k, limb, pole, max_turn) {
                if limited {
                    clamp_all(skeleton);
                }
                self.pose.evaluate(skeleton);
            }
        }
        Ok(())
    }

    /// Bends the limb of every effector that is short of a target within its reach out
    /// of a straight (singular) pose, where no step helps: with a pole, the joint above
    /// the pole's joint (see [`Solver::limb_root`]: a locked one skipped; a hinge bends
    /// about its own axis, so unlike the swivel it is not) turns by `KICK` and the
    /// pole's joint by twice that back, in the pole's plane; without, the first joint
    /// that moves that effector only and the next one. With `singular_only`, only a limb
    /// whose joints all lie (nearly) on the line of its error is bent. Returns whether a
    /// joint moved.
    pub(super) fn kick(
        &self,
        skeleton: &mut Skeleton,
        goals: &[Goal],
        settings: &SolveSettings,
        singular_only: bool,
    ) -> bool {
        let layout = &self.layout;
        let world = &self.pose.world;
        let mut moved = false;
        for (k, goal) in goals.iter().enumerate() {
            let error = &self.errors[k];
            if !layout.active[k]
                || goal.eye().is_some()
                || goal.position_weight == 0.0
                || error.distance <= settings.tolerance
            {
                continue;
            }
            let root = world[self.root[k]].translation;
            if Vec3A::from(goal.position).distance(root) >= self.reach[k] {
                continue;
            }
            if singular_only && !self.on_error_line(skeleton, k) {
                continue;
            }
            // The limb: with a pole, its joint and the one above it; otherwise the
            // highest joints on the path that move this effector only (the whole path
            // when every joint is shared).
            let only_this =
                |j: usize| (0..skeleton.effectors.len()).all(|o| o == k || !layout.moves(o, j));
            let pole_limb = goal.pole.and_then(|pole| {
                let upper = self.limb_root(skeleton, k, pole.joint, false)?;
                Some([Some(upper), Some(pole.joint)])
            });
            let mut path = [None; 2];
            let mut joint = Some(skeleton.effectors[k].joint).filter(|_| pole_limb.is_none());
            while let Some(j) = joint {
                if !(only_this(j) || path[0].is_none()) {
                    break;
                }
                path = [Some(j), path[0]];
                joint = skeleton.joints[j].parent;
            }
            let path = pole_limb.unwrap_or(path);
            let Some(first) = path[0] else { continue };
            let start = world[first].translation;
            let line = self.pose.effector[k] - start;
            let across = goal
                .pole
                .map(|pole| {
                    let to_pole = Vec3A::from(pole.position) - start;
                    to_pole - line * (line.dot(to_pole) / line.length_squared().max(1e-30))
                })
                .and_then(Vec3A::try_normalize)
                .unwrap_or_else(|| line.any_orthonormal_vector());
            let Some(axis) = line.cross(across).try_normalize() else {
                continue;
            };
            for (j, angle) in path.iter().zip([KICK, -2.0 * KICK]) {
                let Some(j) = *j else { continue };
                moved |= bend(skeleton, j, &self.pose.parent_world[j].matrix3, axis, angle);
            }
        }
        moved
    }

    /// Whether every joint on effector `k`'s path lies within `SINGULAR` (as a sine) of
    /// the line through the effector along its error: a limb stretched along the
    /// direction it must move, whose columns cannot serve that direction.
    fn on_error_line(&self, skeleton: &Skeleton, k: usize) -> bool {
        let Some(direction) = self.errors[k].position.try_normalize() else {
            return false;
        };
        let effector = self.pose.effector[k];
        let mut joint = Some(skeleton.effectors[k].joint);
        while let Some(j) = joint {
            let arm = effector - self.pose.world[j].translation;
            if arm.cross(direction).length() > SINGULAR * arm.length() {
                return false;
            }
            joint = skeleton.joints[j].parent;
        }
        true
    }

    /// The joint that a pole on `elbow` swivels for effector `k`: the joint `elbow`
    /// hangs under (the shoulder, the hip), as
    /// [`Method::TwoBone`](crate::Method::TwoBone) takes it for the limb's upper joint,
    /// if it moves effector `k` only. When that one cannot swivel,
    /// the nearest joint above it that can and moves effector `k` only. A joint can
    /// swivel when it may turn (its stiffness is below 1: not a twist bone held still)
    /// and, with `free`, turns about any axis (not a hinge, which turns about its own
    /// only, while a swivel turns about the line to the effector). When none can, the
    /// joint `elbow` hangs under (which then holds, and the pole with it).
    pub(super) fn limb_root(
        &self,
        skeleton: &Skeleton,
        k: usize,
        elbow: usize,
        free: bool,
    ) -> Option<usize> {
        let layout = &self.layout;
        if elbow >= skeleton.joints.len() || !layout.moves(k, elbow) {
            return None;
        }
        let only_this =
            |j: usize| (0..skeleton.effectors.len()).all(|o| o == k || !layout.moves(o, j));
        let parent = skeleton.joints[elbow].parent.filter(|&j| only_this(j))?;
        let mut joint = parent;
        while !swivels(&skeleton.joints[joint], free) {
            match skeleton.joints[joint].parent {
                Some(above) if only_this(above) => joint = above,
                _ => return Some(parent),
            }
        }
        Some(joint)
    }

    /// Turns joint `limb` about the line from it to effector `k` (which keeps the
    /// effector in place) so that `pole.joint` points towards `pole.position`. The turn
    /// fades out as the pole nears that line, where its direction is undefined, and is
    /// at most `POLE_MAX_TURN` (and `max_turn`), so the elbow never flips in one frame.
    /// Returns whether the limb moved.
    pub(super) fn swivel(
        &self,
        skeleton: &mut Skeleton,
        k: usize,
        limb: usize,
        pole: Pole,
        max_turn: f32,
    ) -> bool {
        let world = &self.pose.world;
        let root = world[limb].translation;
        let effector = self.pose.effector[k];
        let Some(axis) = (effector - root).try_normalize() else {
            return false;
        };
        let reject = |v: Vec3A| v - axis * axis.dot(v);
        let elbow = reject(world[pole.joint].translation - root);
        let to_pole = Vec3A::from(pole.position) - root;
        let towards = reject(to_pole);
        let (elbow_length, towards_length) = (elbow.length(), towards.length());
        // The elbow on the line (a straight limb) has no direction to turn.
        if elbow_length <= 1e-4 * effector.distance(root) || towards_length <= 0.0 {
            return false;
        }
        let strength = Pole::strength(towards_length / to_pole.length());
        let angle = axis.dot(elbow.cross(towards)).atan2(elbow.dot(towards));
        let max_turn = max_turn.min(POLE_MAX_TURN);
        let turn = (angle * strength).clamp(-max_turn, max_turn);
        if turn.abs() < 1e-6 {
            return false;
        }
        // The world axis in the limb joint's parent frame.
        let linear = self.pose.parent_world[limb].matrix3;
        let local_axis = (linear.inverse() * axis).normalize_or_zero();
        if local_axis == Vec3A::ZERO {
            return false;
        }
        let joint = &mut skeleton.joints[limb];
        if !swivels(joint, true) {
            return false;
        }
        joint.rotation =
            (Quat::from_axis_angle(local_axis.into(), turn) * joint.rotation).normalize();
        true
    }
}

/// Whether `joint` may turn (see [`Solver::limb_root`]) and, with `free`, about any axis.
fn swivels(joint: &Joint, free: bool) -> bool {
    joint.mobility() > 0.0 && !(free && matches!(joint.model, JointModel::Hinge { .. }))
}

/// Turns joint `j` by `angle` about the world `axis` (a hinge about its own axis, in
/// the sense closest to it), given its parent frame's `linear` part; a turn its limits
/// forbid is tried the other way. Returns whether the joint moved.
fn bend(skeleton: &mut Skeleton, j: usize, linear: &glam::Mat3A, axis: Vec3A, angle: f32) -> bool {
    let joint = &skeleton.joints[j];
    if joint.mobility() <= 0.0 {
        return false;
    }
    let (local, angle) = match joint.model {
        crate::JointModel::Hinge { axis: hinge } => {
            let hinge = Vec3A::from(joint.rotation * hinge.normalize());
            let sense = if (*linear * hinge).dot(axis) < 0.0 {
                -1.0
            } else {
                1.0
            };
            (hinge, angle * sense)
        }
        _ => {
            // A mirrored parent turns the world the other way about the mapped axis.
            let handedness = if linear.determinant() < 0.0 {
                -1.0
            } else {
                1.0
            };
            let Some(local) = (linear.inverse() * axis).try_normalize() else {
                return false;
            };
            (local, angle * handedness)
        }
    };
    let turned =
        |angle: f32| (Quat::from_axis_angle(local.into(), angle) * joint.rotation).normalize();
    let mut rotation = turned(angle);
    if let Some(limits) = joint.limits
        && !limits.contains(joint.model, rotation)
    {
        rotation = turned(-angle);
    }
    let moved = rotation != joint.rotation;
    skeleton.joints[j].rotation = rotation;
    moved
}
