//! The legs' input pose: the pose before this frame's IK, in which the grounding finds
//! the feet (the animation's, even where a solve turned a joint last frame), and each
//! leg in it, from the pelvis down to the ankle.

use bevy_ecs::prelude::*;
use bevy_math::{Affine3A, Quat, Vec3};
use bevy_transform::components::Transform;
use smallvec::SmallVec;

use crate::cache::IkCache;
use crate::hierarchy::{IkHierarchy, MAX_DEPTH};

/// A leg in the input pose, in world space.
pub(super) struct Leg {
    /// The ankle's transform.
    pub ankle: Affine3A,
    /// Where the leg's highest joint of its solve is (the hip), and how far from there
    /// the grounding puts the ankle at most.
    pub hip: Vec3,
    pub reach: f32,
}

/// The pose before this frame's IK: each joint a chain or tree turns at its input
/// rotation (and a stretched bone at its input translation), what it held before that
/// solve wrote it, as long as it still holds what was written; every other transform
/// as it is.
pub(super) struct InputPose<'a, 'w, 's, 'q> {
    pub hierarchy: &'a IkHierarchy<'w, 's>,
    pub caches: &'a Query<'w, 's, &'q IkCache>,
}

impl InputPose<'_, '_, '_, '_> {
    /// `entity`'s local transform in the input pose and its parent, with the input stored
    /// in `fallback` for a joint no solve turns now (its solve switched off, say, after
    /// writing it).
    fn local_or(
        &self,
        entity: Entity,
        fallback: Option<&IkCache>,
    ) -> Option<(Affine3A, Option<Entity>)> {
        let (transform, parent, owner) = self.hierarchy.local_driven(entity)?;
        let (local, _) = self.input_of(entity, transform, owner, fallback);
        Some((local, parent))
    }

    /// The input local transform (and rotation) of `entity`, which holds `transform` and
    /// is turned by `owner`'s solve, if any (else `fallback`'s stored input counts).
    pub(super) fn input_of(
        &self,
        entity: Entity,
        transform: &Transform,
        owner: Option<Entity>,
        fallback: Option<&IkCache>,
    ) -> (Affine3A, Quat) {
        let cache = owner.and_then(|owner| self.caches.get(owner).ok());
        let (rotation, translation) = match cache.or(fallback) {
            Some(cache) => cache.input_pose(entity, transform.rotation, transform.translation),
            None => (transform.rotation, transform.translation),
        };
        let local =
            Affine3A::from_scale_rotation_translation(transform.scale, rotation, translation);
        (local, rotation)
    }

    /// `entity`'s world transform in the input pose and as it is now (see
    /// [`IkHierarchy::world`]), in one walk.
    pub(super) fn worlds(&self, entity: Entity) -> Option<(Affine3A, Affine3A)> {
        let mut worlds = (Affine3A::IDENTITY, Affine3A::IDENTITY);
        let mut current = Some(entity);
        for depth in 0..MAX_DEPTH {
            let Some(at) = current else {
                return Some(worlds);
            };
            let Some((transform, parent, owner)) = self.hierarchy.local_driven(at) else {
                // Without a Transform: none (the entity), or Bevy's propagation stops
                // there too (a parent).
                return (depth > 0).then_some(worlds);
            };
            let (input, _) = self.input_of(at, transform, owner, None);
            worlds = (input * worlds.0, transform.compute_affine() * worlds.1);
            current = parent;
        }
        None
    }
}

/// `ankle`'s leg below `pelvis` (whose world transform is `pelvis_world`) in the
/// `input` pose, with the joints of the leg's solve (`leg`) noted to find its hip.
pub(super) fn input_leg(
    input: &InputPose,
    ankle: Entity,
    pelvis: Entity,
    pelvis_world: Affine3A,
    leg: Option<&IkCache>,
) -> Option<Leg> {
    // Up from the ankle to the pelvis: each joint's local transform, and whether the
    // leg's solve turns it.
    let mut locals: SmallVec<[(Affine3A, bool); 8]> = SmallVec::new();
    let mut current = ankle;
    while current != pelvis {
        if locals.len() > MAX_DEPTH {
            return None;
        }
        let (local, parent) = input.local_or(current, leg)?;
        let solved = leg.is_some_and(|cache| cache.joints().contains(&current));
        locals.push((local, solved));
        current = parent?;
    }
    // Down again from the pelvis, noting the joints' positions from the hip on.
    let mut world = pelvis_world;
    let mut hip = None;
    let mut reach = 0.0;
    let mut last = Vec3::ZERO;
    for (local, solved) in locals.iter().rev() {
        world *= *local;
        let at = Vec3::from(world.translation);
        if hip.is_some() {
            reach += at.distance(last);
        } else if *solved {
            hip = Some(at);
        }
        last = at;
    }
    let hip = hip.unwrap_or(last);
    // As far as the input pose reaches, or a little short of the bones' length (a
    // straight leg is singular, and a hinge knee off the leg's plane never gets there).
    let reach = (REACH_MARGIN * reach).max(hip.distance(Vec3::from(world.translation)));
    Some(Leg {
        ankle: world,
        hip,
        reach,
    })
}

/// The part of a leg's bone length the grounding stretches it to, unless the input pose
/// reaches further.
const REACH_MARGIN: f32 = 0.98;
