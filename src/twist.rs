//! Twist distribution: a joint's twist about its bone spread over twist bones, so a
//! skinned forearm turns along its length instead of collapsing at the wrist.

use bevy_ecs::entity::{EntityMapper, MapEntities};
use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_math::{Quat, Vec3};
use bevy_reflect::prelude::*;
use bevy_transform::components::Transform;
use smallvec::SmallVec;

use crate::cache::{IkCache, IkDriven};

/// One twist bone of an [`IkTwist`]: the joint and the part of the source's twist it
/// carries, in `[0, 1]`.
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Debug)]
pub struct IkTwistBone {
    /// The twist bone.
    pub joint: Entity,
    /// The part of the source's twist it turns by (0: none, 1: all of it).
    pub fraction: f32,
}

impl MapEntities for IkTwistBone {
    fn map_entities<E: EntityMapper>(&mut self, mapper: &mut E) {
        self.joint.map_entities(mapper);
    }
}

/// Spreads the twist of the `source` joint (a wrist) about its bone (from its parent to
/// it: the forearm) over twist bones, after the IK is written each frame. The twist is
/// measured from the pose the joints had when the component was added (their rest: add
/// it with the rig, before animation moves the joints).
///
/// A twist bone may be
/// - **in line**: the source's parent (the forearm itself) or a parent of that, along the
///   same bone: it turns about the bone by its `fraction` of the twist (its children's
///   twists go down by as much), so the joints stay where they are and the source's world
///   rotation, and the hand, do not change: the IK's result stands;
/// - **beside the source** (under the same parent, as the twist bones of many game rigs
///   are): it turns by its `fraction` of the twist from its rest (in the world: less its
///   parent's share when the parent is in line too), and nothing else moves.
///
/// The split is recomputed from the whole twist each frame, so it does not build up
/// whatever wrote the joints (animation, IK, the split itself). Twist bones in line
/// should have a uniform scale.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug)]
pub struct IkTwist {
    /// The joint whose twist is spread.
    #[entities]
    pub source: Entity,
    /// The twist bones.
    #[entities]
    pub bones: Vec<IkTwistBone>,
    /// Each joint's rest rotation, its input and what the split wrote to it: the
    /// source's, then each bone's.
    #[reflect(ignore)]
    rests: Vec<Quat>,
    #[reflect(ignore)]
    inputs: Vec<Quat>,
    #[reflect(ignore)]
    written: Vec<Quat>,
    /// The joints the rests are for (the source, then each bone).
    #[reflect(ignore)]
    rested: Vec<Entity>,
    #[reflect(ignore)]
    warned: bool,
}

/// How far up from the source a twist bone in line may be.
const LINE_DEPTH: usize = 16;

impl Default for IkTwist {
    fn default() -> Self {
        Self::new(Entity::PLACEHOLDER, [])
    }
}

impl IkTwist {
    /// The source, then each bone's joint.
    fn joints(&self) -> impl Iterator<Item = Entity> + '_ {
        core::iter::once(self.source).chain(self.bones.iter().map(|bone| bone.joint))
    }

    /// The twist of `source` spread over `bones`.
    pub fn new(source: Entity, bones: impl IntoIterator<Item = IkTwistBone>) -> Self {
        Self {
            source,
            bones: bones.into_iter().collect(),
            rests: Vec::new(),
            inputs: Vec::new(),
            written: Vec::new(),
            rested: Vec::new(),
            warned: false,
        }
    }
}

/// The signed angle of `rotation`'s twist about the unit `axis`, in `(-pi, pi]`.
pub(crate) fn twist_angle(rotation: Quat, axis: Vec3) -> f32 {
    let rotation = if rotation.w < 0.0 {
        -rotation
    } else {
        rotation
    };
    2.0 * Vec3::new(rotation.x, rotation.y, rotation.z)
        .dot(axis)
        .atan2(rotation.w)
}

/// Spreads every [`IkTwist`]'s twist, and tells the IK that wrote the joints what they
/// hold now, so its input pose stays the one it stored.
pub(crate) fn distribute_twist(
    mut twists: Query<&mut IkTwist>,
    mut transforms: Query<(&mut Transform, Option<&ChildOf>, Option<&IkDriven>)>,
    mut caches: Query<&mut IkCache>,
) {
    for mut twist in &mut twists {
        let twist = twist.bypass_change_detection();
        let Ok((source, parent, _)) = transforms.get(twist.source) else {
            continue;
        };
        let (source_local, parent) = (*source, parent.map(ChildOf::parent));
        let Some(axis) = source_local.translation.try_normalize() else {
            report(
                twist,
                "the source sits on its parent: its bone has no direction",
            );
            continue;
        };
        let current =
            |transforms: &Query<(&mut Transform, Option<&ChildOf>, Option<&IkDriven>)>,
             caches: &Query<&mut IkCache>,
             entity: Entity| {
                let (transform, _, driven) = transforms.get(entity).ok()?;
                let input = driven
                    .and_then(|driven| caches.get(driven.owner()).ok())
                    .map_or(transform.rotation, |cache| {
                        cache.input_rotation(entity, transform.rotation)
                    });
                Some(input.normalize())
            };
        let same_joints = twist.rested.len() == twist.bones.len() + 1
            && twist.rested[0] == twist.source
            && twist
                .rested
                .iter()
                .skip(1)
                .zip(&twist.bones)
                .all(|(rested, bone)| *rested == bone.joint);
        if !same_joints {
            // Joints edited since the component was added (see `capture_twist_rests`):
            // the rests from now, the pose before IK wrote it, and nothing kept of what
            // the split wrote to other joints.
            let rests: Option<Vec<Quat>> = twist
                .joints()
                .map(|entity| current(&transforms, &caches, entity))
                .collect();
            let Some(rests) = rests else { continue };
            twist.rests = rests;
            twist.rested = twist.joints().collect();
            twist.inputs.clear();
            twist.written.clear();
        }

        // Each joint's input: what it holds, or, if that is what this split wrote, what
        // it held before (a joint that nothing else wrote since, which an animation
        // that turns the wrist only leaves the forearm).
        let slots = twist.bones.len() + 1;
        twist.inputs.resize(slots, Quat::NAN);
        twist.written.resize(slots, Quat::NAN);
        for slot in 0..slots {
            let entity = if slot == 0 {
                twist.source
            } else {
                twist.bones[slot - 1].joint
            };
            if let Ok((transform, _, _)) = transforms.get(entity)
                && twist.written[slot] != transform.rotation
            {
                twist.inputs[slot] = transform.rotation.normalize();
            }
        }
        let source_input = twist.inputs[0];

        // The bones in line, from the source's parent up: their index in `bones`, their
        // bone axis (to their child on the line, in their own frame) and their twist
        // from rest about it (turned after their rotation).
        let mut in_line: SmallVec<[(usize, Vec3, f32); 4]> = SmallVec::new();
        let mut beside: SmallVec<[usize; 4]> = SmallVec::new();
        let mut bad = None;
        let mut child = twist.source;
        let mut joint = parent;
        let mut line: SmallVec<[(Entity, Entity); 4]> = SmallVec::new();
        while let Some(j) = joint
            && line.len() < LINE_DEPTH
        {
            line.push((j, child));
            child = j;
            joint = transforms
                .get(j)
                .ok()
                .and_then(|(_, p, _)| p.map(ChildOf::parent));
        }
        for (index, bone) in twist.bones.iter().enumerate() {
            if !(0.0..=1.0).contains(&bone.fraction) {
                bad = Some("a fraction is outside 0 to 1");
                break;
            }
            if let Some(&(_, child)) = line.iter().find(|(j, _)| *j == bone.joint) {
                let Some(bone_axis) = transforms
                    .get(child)
                    .ok()
                    .and_then(|(t, _, _)| t.translation.try_normalize())
                else {
                    bad = Some("a twist bone's child sits on it");
                    break;
                };
                let delta = twist.rests[index + 1].inverse() * twist.inputs[index + 1];
                in_line.push((index, bone_axis, twist_angle(delta, bone_axis)));
            } else if transforms
                .get(bone.joint)
                .ok()
                .and_then(|(_, p, _)| p.map(ChildOf::parent))
                == parent
            {
                beside.push(index);
            } else {
                bad = Some("a twist bone is neither on the source's line nor beside it");
                break;
            }
        }
        if let Some(reason) = bad {
            report(twist, reason);
            continue;
        }
        // In line from the top down: each in-line bone's parent comes later in `line`.
        in_line.sort_by_key(|(index, _, _)| {
            core::cmp::Reverse(
                line.iter()
                    .position(|(j, _)| *j == twist.bones[*index].joint)
                    .unwrap_or(0),
            )
        });
        // The whole twist: the source's from rest (turned before its rotation, about its
        // bone in its parent's frame) and each in-line bone's.
        let source_twist = twist_angle(source_input * twist.rests[0].inverse(), axis);
        let total = source_twist + in_line.iter().map(|(_, _, angle)| angle).sum::<f32>();

        // Each joint's rotation, by slot.
        let mut writes: SmallVec<[(usize, Entity, Quat); 6]> = SmallVec::new();
        let mut above = 0.0;
        for &(index, bone_axis, angle) in &in_line {
            let bone = twist.bones[index];
            // The bone turns by its part of the twist in the world, its parent already
            // by `above`.
            let wanted = bone.fraction * total - above;
            above = bone.fraction * total;
            let rotation =
                twist.inputs[index + 1] * Quat::from_axis_angle(bone_axis, wanted - angle);
            writes.push((index + 1, bone.joint, rotation.normalize()));
        }
        let source_rotation =
            Quat::from_axis_angle(axis, (total - above) - source_twist) * source_input;
        writes.push((0, twist.source, source_rotation.normalize()));
        // A bone beside the source hangs under its parent, which turns by its own
        // share when it is in line: the bone turns by the rest of its fraction.
        let parent_share = in_line
            .iter()
            .find(|(index, _, _)| Some(twist.bones[*index].joint) == parent)
            .map_or(0.0, |(index, _, _)| twist.bones[*index].fraction * total);
        for &index in &beside {
            let bone = twist.bones[index];
            let rotation = Quat::from_axis_angle(axis, bone.fraction * total - parent_share)
                * twist.rests[index + 1];
            writes.push((index + 1, bone.joint, rotation.normalize()));
        }
        for (slot, entity, rotation) in writes {
            if !rotation.is_finite() {
                continue;
            }
            let Ok((mut transform, _, driven)) = transforms.get_mut(entity) else {
                continue;
            };
            twist.written[slot] = rotation;
            if transform.rotation == rotation {
                continue;
            }
            let held = transform.rotation;
            transform.rotation = rotation;
            // The IK that wrote this joint reads it as its own next frame.
            if let Some(driven) = driven.copied()
                && let Ok(mut cache) = caches.get_mut(driven.owner())
            {
                cache
                    .bypass_change_detection()
                    .note_rewrite(entity, held, rotation);
            }
        }
    }
}

/// When an [`IkTwist`] is added, its joints' rests are the pose they hold then (before
/// IK wrote them, for joints an IK turns): add it with the rig, before animation moves
/// the joints.
pub(crate) fn capture_twist_rests(
    added: On<Insert, IkTwist>,
    mut twists: Query<&mut IkTwist>,
    transforms: Query<(&Transform, Option<&IkDriven>)>,
    caches: Query<&IkCache>,
) {
    let Ok(mut twist) = twists.get_mut(added.entity) else {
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
    if let Some(rests) = rests {
        let twist = twist.bypass_change_detection();
        twist.rests = rests;
        twist.rested = twist.joints().collect();
        twist.inputs.clear();
        twist.written.clear();
    }
}

/// Warns once about a twist that cannot be spread.
fn report(twist: &mut IkTwist, reason: &str) {
    if !twist.warned {
        warn!("IkTwist of {}: {reason}; it is skipped", twist.source);
        twist.warned = true;
    }
}
