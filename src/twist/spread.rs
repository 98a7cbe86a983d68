//! The twist systems: the rests taken when an [`IkTwist`] is inserted, and the split of
//! each frame, in these steps: the source's bone, the rests (taken again for joints
//! edited since), each joint's input, where each bone is (in line or beside the source),
//! the whole twist, and each joint's rotation, written.

use core::cmp::Reverse;

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use bevy_math::{Quat, Vec3};
use bevy_transform::components::Transform;
use smallvec::SmallVec;

use super::{IkTwist, IkTwistAxis, TwistState, twist_angle};
use crate::cache::{IkCache, IkDriven};

/// How far up from the source a twist bone in line may be.
const LINE_DEPTH: usize = 16;

/// The joints as the split reads and writes them: each one's local [`Transform`], its
/// parent and the IK that turns it, and that IK's [`IkCache`] (the input pose it stored,
/// and where the split tells it what a joint holds now).
#[derive(SystemParam)]
pub(crate) struct TwistJoints<'w, 's> {
    transforms: Query<
        'w,
        's,
        (
            &'static mut Transform,
            Option<&'static ChildOf>,
            Option<&'static IkDriven>,
        ),
    >,
    caches: Query<'w, 's, &'static mut IkCache>,
}

impl TwistJoints<'_, '_> {
    /// The parent of `entity`, if it has a transform and a parent.
    fn parent(&self, entity: Entity) -> Option<Entity> {
        self.transforms
            .get(entity)
            .ok()
            .and_then(|(_, parent, _)| parent.map(ChildOf::parent))
    }

    /// The unit direction of `entity`'s bone in its parent's frame (its translation):
    /// none if it sits on its parent or has no transform.
    fn bone_axis(&self, entity: Entity) -> Option<Vec3> {
        self.transforms
            .get(entity)
            .ok()
            .and_then(|(transform, _, _)| transform.translation.try_normalize())
    }

    /// The rotation `entity` holds, as it is (not normalized: it is compared with what
    /// the split wrote).
    fn held(&self, entity: Entity) -> Option<Quat> {
        let (transform, _, _) = self.transforms.get(entity).ok()?;
        Some(transform.rotation)
    }

    /// The input rotation of `entity`, normalized: the one its IK stored if the joint
    /// still holds what the IK wrote, else what it holds.
    fn input(&self, entity: Entity) -> Option<Quat> {
        let (transform, _, driven) = self.transforms.get(entity).ok()?;
        let input = driven
            .and_then(|driven| self.caches.get(driven.owner()).ok())
            .map_or(transform.rotation, |cache| {
                cache.input_rotation(entity, transform.rotation)
            });
        Some(input.normalize())
    }

    /// Turns `entity` to `rotation` (left unchanged, and not marked changed, if it holds
    /// that already), and tells the IK that wrote the joint, which reads it as its own
    /// next frame. False if `entity` has no transform.
    fn write(&mut self, entity: Entity, rotation: Quat) -> bool {
        let Ok((mut transform, _, driven)) = self.transforms.get_mut(entity) else {
            return false;
        };
        if transform.rotation == rotation {
            return true;
        }
        let held = transform.rotation;
        transform.rotation = rotation;
        if let Some(driven) = driven.copied()
            && let Ok(mut cache) = self.caches.get_mut(driven.owner())
        {
            cache
                .bypass_change_detection()
                .note_rewrite(entity, held, rotation);
        }
        true
    }
}

/// Spreads every [`IkTwist`]'s twist, and tells the IK that wrote the joints what they
/// hold now, so its input pose stays the one it stored.
pub(crate) fn distribute_twist(
    mut twists: Query<(&IkTwist, &mut TwistState)>,
    mut joints: TwistJoints,
) {
    for (twist, mut state) in &mut twists {
        spread(twist, state.bypass_change_detection(), &mut joints);
    }
}

/// When an [`IkTwist`] is inserted, its state starts over, and its joints' rests are the
/// pose they hold then (before IK wrote them, for joints an IK turns): add it with the
/// rig, before animation moves the joints.
pub(crate) fn capture_twist_rests(
    added: On<Insert, IkTwist>,
    mut twists: Query<(&IkTwist, &mut TwistState)>,
    transforms: Query<(&Transform, Option<&IkDriven>)>,
    caches: Query<&IkCache>,
) {
    let Ok((twist, mut state)) = twists.get_mut(added.entity) else {
        return;
    };
    let rests: Option<Vec<Quat>> = twist
        .joints()
        .map(|entity| {
            let (transform, driven) = transforms.get(entity).ok()?;
            let cache = driven.and_then(|driven| caches.get(driven.owner()).ok());
            Some(cache.map_or(transform.rotation.normalize(), |cache| {
                cache.input_rotation(entity, transform.rotation)
            }))
        })
        .collect();
    // An `IkTwist` inserted again (over one) is a new one: no rests, no warning kept.
    let state = state.bypass_change_detection();
    *state = TwistState::default();
    if let Some(rests) = rests {
        state.rest(twist, rests);
    }
}

/// Spreads the twist of one [`IkTwist`]. One that cannot be spread is skipped with a
/// warning (once); one whose source, or a joint whose rest is to be taken, has no
/// transform yet is skipped for the frame without one.
fn spread(twist: &IkTwist, state: &mut TwistState, joints: &mut TwistJoints) {
    let Ok((source, parent, _)) = joints.transforms.get(twist.source) else {
        return;
    };
    // The bone's direction, and the joint the bones beside hang from.
    let (axis, parent, outgoing) = match twist.axis {
        IkTwistAxis::Incoming => (
            source.translation.try_normalize(),
            parent.map(ChildOf::parent),
            None,
        ),
        IkTwistAxis::Outgoing { child } => {
            if joints.parent(child) != Some(twist.source) {
                state.report(
                    twist,
                    "the outgoing bone's child is not a child of the source",
                );
                return;
            }
            (joints.bone_axis(child), Some(twist.source), Some(child))
        }
    };
    let Some(axis) = axis else {
        state.report(
            twist,
            "the source's bone has no direction (its joints coincide)",
        );
        return;
    };
    if !state.rests_are_for(twist) {
        // Joints edited since the component was added (see `capture_twist_rests`):
        // the rests from now, the pose before IK wrote it, and nothing kept of what
        // the split wrote to other joints.
        let rests: Option<Vec<Quat>> = twist.joints().map(|entity| joints.input(entity)).collect();
        let Some(rests) = rests else { return };
        state.rest(twist, rests);
    }
    let mut split = Split {
        twist,
        state,
        parent,
        axis,
        outgoing,
    };
    split.take_inputs(joints);
    let placement = match split.place(joints) {
        Ok(placement) => placement,
        Err(reason) => {
            split.state.report(twist, reason);
            return;
        }
    };
    let turns = split.turns(&placement);
    split.write(turns, joints);
}

/// One [`IkTwist`] being spread, with its state and its source's bone.
struct Split<'a> {
    twist: &'a IkTwist,
    state: &'a mut TwistState,
    /// The joint the bones beside hang from: the source's parent, or about the outgoing
    /// bone the source.
    parent: Option<Entity>,
    /// The direction of the source's bone, a unit vector in `parent`'s frame: from its
    /// parent to it, or about the outgoing bone from it to its child.
    axis: Vec3,
    /// About the outgoing bone, the child it runs to.
    outgoing: Option<Entity>,
}

/// Where the bones of an [`IkTwist`] are.
#[derive(Default)]
struct Placement {
    /// The bones in line, from the top down.
    in_line: SmallVec<[InLine; 4]>,
    /// The bones beside the source: their index in `bones`.
    beside: SmallVec<[usize; 4]>,
}

/// A twist bone in line: its index in `bones`, its bone axis (a unit vector to its child
/// on the line, in its own frame), its twist from rest about it (turned after its
/// rotation), in radians, and its incoming bone (a unit vector from its parent to it, in
/// the parent's frame; none if it sits on its parent).
#[derive(Clone, Copy)]
struct InLine {
    index: usize,
    axis: Vec3,
    angle: f32,
    incoming: Option<Vec3>,
}

/// The rotation the split gives a joint: its slot, its entity, the rotation.
type Turn = (usize, Entity, Quat);

impl Split<'_> {
    /// Each joint's input: what it holds, or, if that is what this split wrote, what it
    /// held before (a joint that nothing else wrote since, which an animation that turns
    /// the wrist only leaves the forearm).
    fn take_inputs(&mut self, joints: &TwistJoints) {
        let slots = self.twist.bones.len() + 1;
        let state = &mut *self.state;
        state.inputs.resize(slots, Quat::NAN);
        state.written.resize(slots, Quat::NAN);
        for (slot, entity) in self.twist.joints().enumerate() {
            if let Some(held) = joints.held(entity)
                && state.written[slot] != held
            {
                state.inputs[slot] = held.normalize();
            }
        }
    }

    /// The joints up from the source, its parent first, each with its child on the line
    /// (the source's parent with the source), at most `LINE_DEPTH` of them, inline (a
    /// line of a rig's depth does not allocate every frame).
    fn line(&self, joints: &TwistJoints) -> SmallVec<[(Entity, Entity); LINE_DEPTH]> {
        let mut line = SmallVec::new();
        let mut child = self.twist.source;
        let mut joint = self.parent;
        while let Some(j) = joint
            && line.len() < LINE_DEPTH
        {
            line.push((j, child));
            child = j;
            joint = joints.parent(j);
        }
        line
    }

    /// Where each bone is, or why the twist cannot be spread: a fraction outside
    /// `[0, 1]`, a bone in line whose child sits on it (its bone has no direction), or a
    /// bone neither in line nor beside the source (about the outgoing bone: one that is
    /// not a child of the source beside its child).
    fn place(&self, joints: &TwistJoints) -> Result<Placement, &'static str> {
        let mut placement = Placement::default();
        let bones = &self.twist.bones;
        if bones
            .iter()
            .any(|bone| !(0.0..=1.0).contains(&bone.fraction))
        {
            return Err("a fraction is outside 0 to 1");
        }
        if let Some(child) = self.outgoing {
            // About the outgoing bone every bone is beside the child.
            for (index, bone) in bones.iter().enumerate() {
                if bone.joint == child || joints.parent(bone.joint) != self.parent {
                    return Err("a twist bone is not a child of the source beside its child");
                }
                placement.beside.push(index);
            }
            return Ok(placement);
        }
        let line = self.line(joints);
        for (index, bone) in bones.iter().enumerate() {
            if let Some(&(_, child)) = line.iter().find(|(j, _)| *j == bone.joint) {
                let Some(axis) = joints.bone_axis(child) else {
                    return Err("a twist bone's child sits on it");
                };
                let delta = self.state.rests[index + 1].inverse() * self.state.inputs[index + 1];
                let angle = twist_angle(delta, axis);
                placement.in_line.push(InLine {
                    index,
                    axis,
                    angle,
                    incoming: joints.bone_axis(bone.joint),
                });
            } else if joints.parent(bone.joint) == self.parent {
                placement.beside.push(index);
            } else {
                return Err("a twist bone is neither on the source's line nor beside it");
            }
        }
        // In line from the top down: each in-line bone's parent comes later in `line`.
        placement.in_line.sort_by_key(|bone| {
            Reverse(
                line.iter()
                    .position(|(j, _)| *j == self.twist.bones[bone.index].joint)
                    .unwrap_or(0),
            )
        });
        Ok(placement)
    }

    /// Each joint's rotation: the in-line bones', from the top down, then the source's,
    /// then the bones' beside it (about the outgoing bone, only theirs).
    fn turns(&self, placement: &Placement) -> SmallVec<[Turn; 6]> {
        let (twist, state, axis) = (self.twist, &*self.state, self.axis);
        if self.outgoing.is_some() {
            // The source's twist from rest about its own bone (turned after its rotation,
            // in its frame); each bone beside the child turns with the source, less the
            // part of the twist it does not carry.
            let total = twist_angle(state.rests[0].inverse() * state.inputs[0], axis);
            return placement
                .beside
                .iter()
                .map(|&index| {
                    let bone = twist.bones[index];
                    let rotation = Quat::from_axis_angle(axis, (bone.fraction - 1.0) * total)
                        * state.rests[index + 1];
                    (index + 1, bone.joint, rotation.normalize())
                })
                .collect();
        }
        // The whole twist: the source's from rest (turned before its rotation, about its
        // bone in its parent's frame) and each in-line bone's.
        let source_input = state.inputs[0];
        let source_twist = twist_angle(source_input * state.rests[0].inverse(), axis);
        let total = source_twist + placement.in_line.iter().map(|bone| bone.angle).sum::<f32>();

        let mut turns = SmallVec::new();
        // The twist of the in-line bones so far, and the turn of the one above.
        let (mut twisted, mut turned_above) = (0.0, 0.0);
        for in_line in &placement.in_line {
            let bone = twist.bones[in_line.index];
            // The bone turns about its own bone in the world, from its twist to its part
            // of the whole. It takes back the turn of the bone above about its incoming
            // bone (the one that turned about it), so that nothing moves however the line
            // bends; a bone on its parent, without an incoming bone, takes it back about
            // its own (the same on a straight line).
            twisted += in_line.angle;
            let turn = bone.fraction * total - twisted;
            let input = state.inputs[in_line.index + 1];
            let rotation = match in_line.incoming {
                Some(incoming) => {
                    Quat::from_axis_angle(incoming, -turned_above)
                        * input
                        * Quat::from_axis_angle(in_line.axis, turn)
                }
                None => input * Quat::from_axis_angle(in_line.axis, turn - turned_above),
            };
            turned_above = turn;
            turns.push((in_line.index + 1, bone.joint, rotation.normalize()));
        }
        // The source takes back the last one's turn: its world rotation stays.
        let source_rotation = Quat::from_axis_angle(axis, -turned_above) * source_input;
        turns.push((0, twist.source, source_rotation.normalize()));
        // A bone beside the source hangs under its parent, which turns by its own
        // share when it is in line: the bone turns by the rest of its fraction.
        let parent_share = placement
            .in_line
            .iter()
            .find(|bone| Some(twist.bones[bone.index].joint) == self.parent)
            .map_or(0.0, |bone| twist.bones[bone.index].fraction * total);
        for &index in &placement.beside {
            let bone = twist.bones[index];
            let rotation = Quat::from_axis_angle(axis, bone.fraction * total - parent_share)
                * state.rests[index + 1];
            turns.push((index + 1, bone.joint, rotation.normalize()));
        }
        turns
    }

    /// Writes each joint's rotation, and keeps it as what the split wrote to the joint;
    /// a rotation that is not finite, or for a joint without a transform, is left out.
    fn write(&mut self, turns: SmallVec<[Turn; 6]>, joints: &mut TwistJoints) {
        for (slot, entity, rotation) in turns {
            if rotation.is_finite() && joints.write(entity, rotation) {
                self.state.written[slot] = rotation;
            }
        }
    }
}
