//! The solves that read a joint another one turns (an arm on a spine chain, a target
//! held by another hand): after the parallel ones, one after the other, shallowest
//! first, each from the poses written before it this frame.

use bevy_ecs::prelude::*;
use bevy_transform::components::Transform;

use super::status::next_status;
use super::write::write_cache;
use super::{IkFrame, IkSolveItem, Solves, Workspace, keep_skeleton, update_status};
use crate::cache::{IkKeepSkeletons, Write};
use crate::hierarchy::IkHierarchy;

/// Solves the chains and trees that read a joint another one turns (an arm chain on a
/// spine chain), one after the other, shallowest first, each from the poses written
/// before it this frame, and writes each at once: every status is true of the pose
/// rendered.
pub(crate) fn solve_dependent_ik(
    mut solves: Solves,
    mut transforms: ParamSet<(IkHierarchy, Query<&mut Transform>)>,
    mut frame: ResMut<IkFrame>,
    mut work: Local<Workspace>,
    keep: Res<IkKeepSkeletons>,
) {
    let frame = &mut *frame;
    frame.dependents.sort_unstable();
    for &(_, entity) in &frame.dependents {
        let Ok(IkSolveItem {
            definition,
            mut status,
            mut cache,
            ..
        }) = solves.get_mut(entity)
        else {
            continue;
        };
        let cache = cache.bypass_change_detection();
        {
            let hierarchy = transforms.p0();
            let hierarchy = hierarchy.frame();
            let next = next_status(
                entity,
                &definition,
                *status,
                cache,
                &hierarchy,
                &mut work,
                true,
            );
            keep_skeleton(cache, &work.gathered, keep.0);
            if let Some((before, now)) = update_status(&mut status, next) {
                frame.changes.push((entity, before, now));
            }
            if cache.claims_change(next) {
                frame.unclaimed.push(entity);
            }
        }
        write_cache(cache, &mut transforms.p1());
        cache.frame.write = Write::Nothing;
        cache.pose.dropped.clear();
    }
}

/// Whether a solve read a joint another one turns this frame (see [`solve_dependent_ik`]).
pub(crate) fn has_dependents(frame: Res<IkFrame>) -> bool {
    !frame.dependents.is_empty()
}
