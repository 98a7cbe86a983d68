//! How the grounding finds the ground: the [`GroundCast`] a physics engine's ray cast
//! implements, the [`GroundHit`] it returns, and `MeshGround` (feature `mesh-ground`),
//! the cast against Bevy meshes.

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use bevy_math::{Dir3, Vec3};

#[cfg(feature = "mesh-ground")]
pub use mesh::MeshGround;

/// Where a ray met the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundHit {
    /// The point hit, in world space.
    pub point: Vec3,
    /// The ground's normal there, in world space (need not be normalised).
    pub normal: Vec3,
}

/// How [`IkGrounding`](crate::IkGrounding) finds the ground: a ray cast, as a
/// `SystemParam`. Implement it for your physics engine's ray cast (its spatial query
/// parameter); with the `mesh-ground` feature, [`MeshGround`] casts against Bevy meshes.
///
/// ```
/// use bevy_ecs::prelude::*;
/// use bevy_ecs::system::SystemParam;
/// use bevy_jacobian_ik::{GroundCast, GroundHit};
/// use bevy_math::{Dir3, Vec3};
///
/// /// Flat ground at y = 0 (a stand-in for a physics engine's ray cast).
/// #[derive(SystemParam)]
/// struct Floor;
///
/// impl GroundCast for Floor {
///     fn cast(_: &mut Floor, _character: Entity, origin: Vec3, direction: Dir3, max_distance: f32) -> Option<GroundHit> {
///         let distance = -origin.y / direction.y;
///         (distance >= 0.0 && distance <= max_distance).then(|| GroundHit {
///             point: origin + direction * distance,
///             normal: Vec3::Y,
///         })
///     }
/// }
/// ```
pub trait GroundCast: SystemParam + 'static {
    /// The nearest ground along the ray from `origin` in `direction` within
    /// `max_distance`, ignoring the `character` (and whatever hangs below it).
    fn cast(
        caster: &mut Self::Item<'_, '_>,
        character: Entity,
        origin: Vec3,
        direction: Dir3,
        max_distance: f32,
    ) -> Option<GroundHit>;
}

#[cfg(feature = "mesh-ground")]
mod mesh {
    use bevy_ecs::prelude::*;
    use bevy_ecs::system::SystemParam;
    use bevy_math::{Dir3, Ray3d, Vec3};
    use bevy_picking::mesh_picking::ray_cast::{
        MeshRayCast, MeshRayCastSettings, RayCastVisibility,
    };

    use super::{GroundCast, GroundHit};

    /// [`GroundCast`] against Bevy meshes ([`MeshRayCast`] from `bevy_picking`), hidden
    /// ones included, the character's own meshes left out.
    #[cfg_attr(docsrs, doc(cfg(feature = "mesh-ground")))]
    #[derive(SystemParam)]
    pub struct MeshGround<'w, 's> {
        ray_cast: MeshRayCast<'w, 's>,
        parents: Query<'w, 's, &'static ChildOf>,
    }

    impl GroundCast for MeshGround<'static, 'static> {
        fn cast(
            caster: &mut MeshGround<'_, '_>,
            character: Entity,
            origin: Vec3,
            direction: Dir3,
            max_distance: f32,
        ) -> Option<GroundHit> {
            let parents = &caster.parents;
            let ground = |entity: Entity| {
                entity != character && !parents.iter_ancestors(entity).any(|a| a == character)
            };
            let settings = MeshRayCastSettings::default()
                .with_filter(&ground)
                .with_visibility(RayCastVisibility::Any)
                .always_early_exit();
            let hits = caster
                .ray_cast
                .cast_ray(Ray3d::new(origin, direction), &settings);
            hits.first()
                .filter(|(_, hit)| hit.distance <= max_distance)
                .map(|(_, hit)| GroundHit {
                    point: hit.point,
                    normal: hit.normal,
                })
        }
    }
}
