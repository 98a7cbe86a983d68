//! Ground heights under points another part of the plugin chooses (a humanoid's landing
//! steps and planted feet), cast with the grounding's caster each frame and read the
//! next.

use bevy_ecs::prelude::*;
use bevy_ecs::system::StaticSystemParam;
use bevy_math::Vec3;
use smallvec::SmallVec;

use super::{GroundCast, IkGrounding};
use crate::hierarchy::IkHierarchy;

/// On a character with an [`IkGrounding`]: points (world space) to find the ground
/// under, and what was found: the ground's height along the grounding's `up` in the
/// world (not from the character's plane, which may have moved by the time it is read),
/// or `None` where the ray, from `step_height` above the character's ground plane (the
/// plane through its origin) to `max_drop` below it, found nothing. Cast whatever
/// the grounding's `enabled` says (a humanoid that steps switches the grounding's own feet
/// off and casts here).
#[derive(Component, Clone, Debug, Default)]
pub(crate) struct GroundProbes {
    pub points: SmallVec<[Vec3; 4]>,
    pub heights: SmallVec<[Option<f32>; 4]>,
}

impl GroundProbes {
    /// The heights found in the last frame under the first `N` points (`None` where
    /// nothing was found, or cast).
    pub fn heights<const N: usize>(&self) -> [Option<f32>; N] {
        core::array::from_fn(|index| self.heights.get(index).copied().flatten())
    }

    /// The points to cast under next.
    pub fn set_points(&mut self, points: impl IntoIterator<Item = Vec3>) {
        self.points.clear();
        self.points.extend(points);
    }
}

/// Casts every [`GroundProbes`]' points.
pub(super) fn probe_ground<C: GroundCast>(
    mut characters: Query<(Entity, &IkGrounding, &mut GroundProbes)>,
    mut caster: StaticSystemParam<C>,
    hierarchy: IkHierarchy,
) {
    for (character, grounding, mut probes) in &mut characters {
        let probes = probes.bypass_change_detection();
        probes.heights.clear();
        let Some(origin) = hierarchy.world(character) else {
            continue;
        };
        let up = *grounding.up;
        let plane = Vec3::from(origin.translation).dot(up);
        let reach = grounding.step_height + grounding.max_drop;
        let GroundProbes { points, heights } = probes;
        for &point in points.iter() {
            let from = point + up * (plane + grounding.step_height - point.dot(up));
            let hit = C::cast(&mut caster, character, from, -grounding.up, reach);
            heights.push(
                hit.map(|hit| hit.point.dot(up))
                    .filter(|height| height.is_finite()),
            );
        }
    }
}
