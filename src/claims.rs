//! The claims: which chain or tree turns which joint ([`IkDriven`] on the joint). A solve
//! that turns its joints marks them; a disabled or invalid one lets them go; a removed
//! one takes its marks (and a stretch's bones) with it. The marks let the write-back
//! write each joint from its own task, and reject a joint two solves would turn.

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemState;
use bevy_transform::components::Transform;

use crate::cache::{IkCache, IkDriven};
use crate::solve::write::give_back_translations;
use crate::solve::{IkDefinition, IkFrame};
use crate::status::IkStatus;

/// What [`claim_ik_joints`] reads and writes.
type Claims<'w, 's> = (
    Commands<'w, 's>,
    ResMut<'w, IkFrame>,
    Query<'w, 's, &'static mut IkCache>,
    Query<'w, 's, &'static IkDriven>,
);

/// Marks the joints of solves that changed them with [`IkDriven`] (and unmarks the ones
/// they left). A joint another live solve already turns stays with it: the newcomer is
/// then reported as [`IkInvalid::SharedJoint`].
///
/// Exclusive, and run only in a frame with claims to change: its marks are in place for
/// the systems after it without a sync point of Bevy's, which would cost every frame.
pub(crate) fn claim_ik_joints(world: &mut World, state: &mut SystemState<Claims>) {
    let (mut commands, mut frame, mut caches, drivers) = state.get_mut(world);
    // The new marks, inserted in one batch after the removals (thousands of chains
    // spawned at once move their joints to the marked archetype together).
    let mut marks = Vec::new();
    for entity in frame.unclaimed.drain(..) {
        let Ok(cache) = caches.get(entity) else {
            continue;
        };
        // A disabled or invalid solve turns nothing: it keeps no joint.
        let wanted: &[Entity] = if cache.claims.active {
            &cache.joints.entities
        } else {
            &[]
        };
        for &old in &cache.claims.claimed {
            if !wanted.contains(&old) && drivers.get(old).is_ok_and(|driven| driven.owner == entity)
            {
                commands.entity(old).try_remove::<IkDriven>();
            }
        }
        for (index, &joint) in wanted.iter().enumerate() {
            let claim = IkDriven {
                owner: entity,
                index,
            };
            match drivers.get(joint) {
                Ok(driven) if *driven == claim => {}
                Ok(driven) if driven.owner != entity && caches.contains(driven.owner) => {}
                _ => marks.push((joint, claim)),
            }
        }
        if let Ok(mut cache) = caches.get_mut(entity) {
            let cache = cache.bypass_change_detection();
            // Given back by this frame's write.
            cache.pose.dropped.clear();
            cache.claims.claimed.clear();
            if cache.claims.active {
                let IkCache { claims, joints, .. } = cache;
                claims.claimed.extend_from_slice(&joints.entities);
            }
        }
    }
    state.apply(world);
    if !marks.is_empty() {
        // A joint despawned since the solve read it has nothing to mark.
        let _ = world.try_insert_batch(marks);
    }
}

/// When a chain or tree goes, so do its status, its cache and its marks on the joints;
/// the bones a stretch lengthened are given back (as when it is disabled).
pub(crate) fn forget_removed<C: Component>(
    removed: On<Remove, C>,
    caches: Query<&IkCache>,
    definitions: Query<IkDefinition>,
    drivers: Query<&IkDriven>,
    mut transforms: Query<&mut Transform>,
    mut commands: Commands,
) {
    let entity = removed.entity;
    // An entity with both keeps what the other needs (it is reported invalid anyway).
    if definitions
        .get(entity)
        .is_ok_and(|definition| definition.is_both())
    {
        return;
    }
    if let Ok(cache) = caches.get(entity) {
        if cache.pose.tracks_translations {
            give_back_translations(&cache.pose.translations, &mut transforms);
            give_back_translations(&cache.pose.dropped, &mut transforms);
        }
        for &joint in &cache.claims.claimed {
            if drivers
                .get(joint)
                .is_ok_and(|driven| driven.owner == entity)
            {
                commands.entity(joint).try_remove::<IkDriven>();
            }
        }
    }
    commands.entity(entity).try_remove::<(IkStatus, IkCache)>();
}

/// Whether a solve's joints are not the ones marked for it (see [`claim_ik_joints`]).
pub(crate) fn has_unclaimed(frame: Res<IkFrame>) -> bool {
    !frame.unclaimed.is_empty()
}
