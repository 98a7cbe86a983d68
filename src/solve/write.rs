//! The write-back: each solve's rotations (and a stretch's translations) into its
//! joints' `Transform`s. Two routes, for one reason: the joints marked [`IkDriven`] are
//! written in parallel, each by its own task (a joint is written once), from its
//! solve's cache; a solve whose joints are not marked yet (its first frame, or an edit
//! of its joints) is written on its own, one after the other, until the claims mark
//! them.

use bevy_ecs::prelude::*;
use bevy_tasks::ComputeTaskPool;
use bevy_transform::components::Transform;

use super::{IkFrame, PARALLEL_JOINTS, Transforms};
use crate::cache::{IkCache, IkDriven, Translations, Write};

/// Writes the rotations of this frame's parallel solves: each joint marked [`IkDriven`]
/// takes its rotation from its solve, in parallel (a joint is written once, by its own
/// task); joints not marked yet (a solve that just started or changed its joints) are
/// written after, one solve after the other.
pub(super) fn write_solved<'c>(
    caches: &'c Query<&IkCache>,
    transforms: &mut Transforms,
    frame: &IkFrame,
) {
    // A solve's joints mostly sit side by side (spawned together): the last joint's
    // solve is looked up once for all of them.
    let write =
        |last: &mut Option<(Entity, &'c IkCache)>,
         (entity, mut transform, driven): (Entity, Mut<Transform>, &IkDriven)| {
            let cache = match *last {
                Some((owner, cache)) if owner == driven.owner => cache,
                _ => {
                    let Ok(cache) = caches.get(driven.owner) else {
                        return;
                    };
                    *last = Some((driven.owner, cache));
                    cache
                }
            };
            if cache.frame.write != Write::Pose
                || cache.joints.entities.get(driven.index) != Some(&entity)
            {
                return;
            }
            write_joint(cache, driven.index, &mut transform);
        };
    let mut driven = transforms.p1();
    if ComputeTaskPool::try_get().is_some() && driven.iter().len() >= PARALLEL_JOINTS {
        driven.par_iter_mut().for_each_init(|| None, write);
    } else {
        let mut last = None;
        driven.iter_mut().for_each(|item| write(&mut last, item));
    }
    let mut transforms = transforms.p2();
    for &entity in &frame.unclaimed {
        if let Ok(cache) = caches.get(entity) {
            write_cache(cache, &mut transforms);
        }
    }
}

/// Writes `cache`'s solved rotations to its joints, after giving a stretch's
/// translations back if the solve just stopped (see [`Write::GiveBack`]) and to the
/// joints it no longer lists (see `IkCache::dropped`).
pub(super) fn write_cache(cache: &IkCache, transforms: &mut Query<&mut Transform>) {
    give_back_translations(&cache.pose.dropped, transforms);
    match cache.frame.write {
        Write::Nothing => return,
        Write::GiveBack => {
            give_back_translations(&cache.pose.translations, transforms);
            return;
        }
        Write::Pose => {}
    }
    for (index, entity) in cache.joints.entities.iter().enumerate() {
        if let Ok(mut transform) = transforms.get_mut(*entity) {
            write_joint(cache, index, &mut transform);
        }
    }
}

/// Gives each joint of `kept` whose translation a stretch wrote, and which still holds
/// it, its input translation back.
pub(crate) fn give_back_translations(
    kept: &[Translations],
    transforms: &mut Query<&mut Transform>,
) {
    for translations in kept {
        if let Ok(mut transform) = transforms.get_mut(translations.joint)
            && transform.translation == translations.written
        {
            transform.translation = translations.input;
        }
    }
}

/// Writes joint `index` of `cache`'s solved pose to its `transform`: the rotation, and
/// the translation where a stretch keeps them. Only what differs is written.
fn write_joint(cache: &IkCache, index: usize, transform: &mut Mut<Transform>) {
    let rotation = cache.pose.written[index];
    // The solver never produces a non-finite pose; this is the last guard.
    if rotation.is_finite() && transform.rotation != rotation {
        transform.rotation = rotation;
    }
    if cache.pose.tracks_translations
        && let Some(translations) = cache.pose.translations.get(index)
        && translations.written.is_finite()
        && transform.translation != translations.written
    {
        transform.translation = translations.written;
    }
}
