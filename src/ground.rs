//! Feet on uneven ground: for each foot a ray cast down finds the ground, the foot's
//! target goes onto it, turned to the ground's normal, and the pelvis drops so the lower
//! foot reaches; the leg's own chain (or tree) does the IK.

use core::marker::PhantomData;

use bevy_app::prelude::*;
use bevy_ecs::entity::{EntityMapper, MapEntities};
use bevy_ecs::intern::Interned;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use bevy_ecs::system::{StaticSystemParam, SystemParam};
use bevy_log::{error, warn};
use bevy_math::{Affine3A, Dir3, Quat, Vec3};
use bevy_reflect::prelude::*;
use bevy_time::Time;
use bevy_transform::components::Transform;
use smallvec::SmallVec;

use crate::cache::IkCache;
use crate::hierarchy::{IkHierarchy, MAX_DEPTH};
use crate::plugin::KinematicsSystems;

/// Where a ray met the ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundHit {
    /// The point hit, in world space.
    pub point: Vec3,
    /// The ground's normal there, in world space (need not be normalised).
    pub normal: Vec3,
}

/// How [`IkGrounding`] finds the ground: a ray cast, as a `SystemParam`. Implement it
/// for your physics engine's ray cast (its spatial query parameter); with the
/// `mesh-ground` feature, [`MeshGround`] casts against Bevy meshes.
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

/// One foot of an [`IkGrounding`].
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Debug)]
pub struct IkFoot {
    /// The entity with the leg's [`IkChain`](crate::IkChain) or
    /// [`IkTree`](crate::IkTree): its joints' input pose (the animation's) places the
    /// foot before grounding.
    pub leg: Entity,
    /// The ankle joint (the leg's end effector).
    pub ankle: Entity,
    /// The leg's target entity, which the grounding moves: the leg's effector should be
    /// the `sole` point of the ankle, with an orientation goal
    /// ([`IkOrientation::MatchTarget`](crate::IkOrientation::MatchTarget)) for the tilt.
    pub target: Entity,
    /// The sole under the ankle, in the ankle's frame (the leg's effector offset).
    pub sole: Vec3,
}

impl MapEntities for IkFoot {
    fn map_entities<E: EntityMapper>(&mut self, mapper: &mut E) {
        self.leg.map_entities(mapper);
        self.ankle.map_entities(mapper);
        self.target.map_entities(mapper);
    }
}

/// Feet on uneven ground, on a character entity (the one a controller moves, whose
/// origin is where the animation's flat ground is). Each frame, before the solve: a ray
/// cast down under each foot's sole (from `step_height` above the character's ground
/// plane to `max_drop` below it) finds the ground; the foot's target goes as far up or
/// down as the ground is from that plane (a foot the animation lifts stays lifted) and
/// turns to the ground's normal (at most `max_tilt`); the `pelvis` joint drops as far as
/// the lowest foot needs (at most `max_drop`), so both legs reach. A foot whose ray finds
/// nothing (the character jumps, or stands at a cliff) follows the animation. Changes
/// are smoothed over `smoothing` seconds, so steps and slopes do not jitter.
///
/// The pelvis is moved by translating it, from its input position (this frame's
/// animation, or the position it had before the grounding moved it). The feet are found
/// in the input pose too: a joint of the legs, the pelvis or above that a chain or tree
/// turns (a hip sway, a tree from the pelvis up) counts at the rotation it had before
/// that solve wrote it, so the feet stay where the animation puts them.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug)]
pub struct IkGrounding {
    /// The joint whose translation drops (above both legs: `Root` or `Hips`).
    #[entities]
    pub pelvis: Entity,
    /// The feet.
    #[entities]
    pub feet: Vec<IkFoot>,
    /// The world's up direction.
    pub up: Dir3,
    /// How far above the character's ground plane the ground may rise under a foot,
    /// metres (the highest step).
    pub step_height: f32,
    /// How far below it the ground may fall under a foot, and the pelvis drop, metres.
    pub max_drop: f32,
    /// The largest tilt of a foot towards the ground's normal, radians.
    pub max_tilt: f32,
    /// The time constant of the smoothing, seconds (0: none).
    pub smoothing: f32,
    /// When false, the pelvis goes back to its input position and the targets are left.
    pub enabled: bool,
    #[reflect(ignore)]
    state: GroundingState,
}

impl Default for IkGrounding {
    fn default() -> Self {
        Self::new(Entity::PLACEHOLDER, [])
    }
}

impl IkGrounding {
    /// Grounding of `feet` under `pelvis`, with steps of up to 0.3 m, drops of up to
    /// 0.4 m, feet tilted by up to 0.6 rad, smoothed over 0.08 s.
    pub fn new(pelvis: Entity, feet: impl IntoIterator<Item = IkFoot>) -> Self {
        Self {
            pelvis,
            feet: feet.into_iter().collect(),
            up: Dir3::Y,
            step_height: 0.3,
            max_drop: 0.4,
            max_tilt: 0.6,
            smoothing: 0.08,
            enabled: true,
            state: GroundingState::default(),
        }
    }

    /// The same grounding smoothed over `smoothing` seconds (0: none).
    pub fn with_smoothing(mut self, smoothing: f32) -> Self {
        self.smoothing = smoothing;
        self
    }

    /// The same grounding with steps of up to `step_height` and drops of up to
    /// `max_drop`, metres.
    pub fn with_range(mut self, step_height: f32, max_drop: f32) -> Self {
        self.step_height = step_height;
        self.max_drop = max_drop;
        self
    }

    /// The pelvis offset along `up` applied in the last frame, metres (0 or below).
    pub fn pelvis_offset(&self) -> f32 {
        self.state.pelvis_offset
    }

    /// Whether foot `index` found the ground in the last frame.
    pub fn grounded(&self, index: usize) -> bool {
        self.state.feet.get(index).is_some_and(|foot| foot.grounded)
    }
}

/// What the grounding keeps between frames.
#[derive(Clone, Debug, Default, PartialEq)]
struct GroundingState {
    started: bool,
    /// The pelvis translation before the grounding moved it, and the one it wrote.
    pelvis_input: Vec3,
    pelvis_written: Option<Vec3>,
    /// The smoothed pelvis offset along up.
    pelvis_offset: f32,
    feet: Vec<FootState>,
    /// Whether a bad setup was reported.
    warned: bool,
}

/// One foot's smoothed offset along up and tilt.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct FootState {
    offset: f32,
    tilt: Quat,
    grounded: bool,
}

/// Adds [`IkGrounding`] with the ground found by `C`: in the [`KinematicsPlugin`]'s
/// schedule, in [`KinematicsSystems::Prepare`], so the leg targets it moves are solved
/// the same frame.
///
/// One caster grounds every [`IkGrounding`]: a second `IkGroundingPlugin` (with another
/// `C`) would ground each character twice, so it logs an error and adds nothing.
///
/// [`KinematicsPlugin`]: crate::KinematicsPlugin
pub struct IkGroundingPlugin<C: GroundCast> {
    /// The schedule (the [`KinematicsPlugin`](crate::KinematicsPlugin)'s).
    pub schedule: Interned<dyn ScheduleLabel>,
    caster: PhantomData<fn() -> C>,
}

impl<C: GroundCast> Default for IkGroundingPlugin<C> {
    fn default() -> Self {
        Self::in_schedule(PostUpdate)
    }
}

impl<C: GroundCast> IkGroundingPlugin<C> {
    /// The grounding in `schedule` (where the [`KinematicsPlugin`](crate::KinematicsPlugin) runs).
    pub fn in_schedule(schedule: impl ScheduleLabel) -> Self {
        Self {
            schedule: schedule.intern(),
            caster: PhantomData,
        }
    }
}

/// The caster of the [`IkGroundingPlugin`] added first (its type's name).
#[derive(Resource)]
struct GroundCaster(&'static str);

impl<C: GroundCast> Plugin for IkGroundingPlugin<C> {
    fn build(&self, app: &mut App) {
        let caster = core::any::type_name::<C>();
        if app.world().contains_resource::<GroundCaster>() {
            // Said in `finish`: a plugin added before Bevy's `LogPlugin` would log to
            // no one here.
            return;
        }
        app.insert_resource(GroundCaster(caster))
            .register_type::<IkGrounding>()
            .register_type::<IkFoot>()
            .add_systems(
                self.schedule,
                ground_feet::<C>
                    .in_set(KinematicsSystems::Prepare)
                    .after(crate::named::resolve_by_name),
            );
    }

    fn finish(&self, app: &mut App) {
        let caster = core::any::type_name::<C>();
        if let Some(GroundCaster(first)) = app.world().get_resource::<GroundCaster>()
            && *first != caster
        {
            error!(
                "IkGroundingPlugin::<{caster}> is not added: IkGroundingPlugin::<{first}> \
                 grounds every IkGrounding already (one caster for all of them)"
            );
        }
    }
}

/// The foot of a grounding this frame, before smoothing.
pub(crate) struct Footing {
    /// The sole and the ankle's rotation in the input pose, in world space.
    sole: Vec3,
    ankle: Quat,
    /// The ground's offset from the character's ground plane, and the tilt to its
    /// normal, when the ray found it.
    ground: Option<(f32, Quat)>,
    /// The pelvis drop this foot needs to reach its grounded target (0 or less).
    needs: f32,
    /// The target entity and its new local transform.
    target: Option<(Entity, Affine3A)>,
}

/// Moves every [`IkGrounding`]'s pelvis and foot targets for this frame's solve.
pub(crate) fn ground_feet<C: GroundCast>(
    mut groundings: Query<(Entity, &mut IkGrounding)>,
    mut caster: StaticSystemParam<C>,
    mut transforms: ParamSet<(IkHierarchy, Query<&mut Transform>)>,
    caches: Query<&IkCache>,
    time: Option<Res<Time>>,
    mut footings: Local<Vec<Footing>>,
) {
    let dt = time.map_or(0.0, |time| time.delta_secs());
    for (character, mut grounding) in &mut groundings {
        let grounding = grounding.bypass_change_detection();
        let hierarchy = transforms.p0();
        let Some((pelvis, parent, pelvis_driver)) = hierarchy
            .local_driven(grounding.pelvis)
            .map(|(transform, parent, driver)| (*transform, parent, driver))
        else {
            report(grounding, character, "the pelvis has no Transform");
            continue;
        };
        // The pelvis as the animation left it: what it holds, unless that is what the
        // grounding wrote (then the input kept from before).
        if grounding.state.pelvis_written != Some(pelvis.translation) {
            grounding.state.pelvis_input = pelvis.translation;
        }
        if !grounding.enabled {
            if grounding.state.pelvis_written == Some(pelvis.translation) {
                let input = grounding.state.pelvis_input;
                if let Ok(mut transform) = transforms.p1().get_mut(grounding.pelvis) {
                    transform.translation = input;
                }
            }
            grounding.state.pelvis_written = None;
            grounding.state.started = false;
            continue;
        }
        let ranges = [
            grounding.step_height,
            grounding.max_drop,
            grounding.max_tilt,
            grounding.smoothing,
        ];
        if !ranges
            .iter()
            .all(|value| value.is_finite() && *value >= 0.0)
        {
            report(
                grounding,
                character,
                "step_height, max_drop, max_tilt and smoothing must be finite and at least 0",
            );
            continue;
        }
        // The pelvis and what is above it in the input pose too: a solve that turns
        // them (a hip sway, a tree from the pelvis up) does so after this, from there.
        let input = InputPose {
            hierarchy: &hierarchy,
            caches: &caches,
        };
        // The parent's world transform in the input pose (to find the feet) and as it
        // is now (to drop the pelvis in: a solve that turns it goes on from there, so the
        // frame is most likely rendered so).
        let (parent_world, parent_now) = parent
            .and_then(|parent| input.worlds(parent))
            .unwrap_or((Affine3A::IDENTITY, Affine3A::IDENTITY));
        let (_, pelvis_rotation) = input.input_of(grounding.pelvis, &pelvis, pelvis_driver, None);
        let pelvis_world = parent_world
            * Affine3A::from_scale_rotation_translation(
                pelvis.scale,
                pelvis_rotation,
                grounding.state.pelvis_input,
            );
        let Some(origin) = hierarchy
            .world(character)
            .map(|world| Vec3::from(world.translation))
        else {
            report(grounding, character, "the character has no Transform");
            continue;
        };
        let up = grounding.up;
        footings.clear();
        let mut bad = None;
        for foot in &grounding.feet {
            let Some(leg) = input_leg(
                &input,
                foot.ankle,
                grounding.pelvis,
                pelvis_world,
                caches.get(foot.leg).ok(),
            ) else {
                bad = Some("an ankle is not below the pelvis");
                break;
            };
            let ankle = leg.ankle;
            let sole = ankle.transform_point3(foot.sole);
            let (_, ankle_rotation, _) = ankle.to_scale_rotation_translation();
            // Down from above the highest step, at the sole.
            let height = (sole - origin).dot(*up);
            let from = sole + *up * (grounding.step_height - height);
            let reach = grounding.step_height + grounding.max_drop;
            let ground = C::cast(&mut caster, character, from, -up, reach).and_then(|hit| {
                let mut normal = hit.normal.try_normalize()?;
                if normal.dot(*up) < 0.0 {
                    normal = -normal;
                }
                let arc = Quat::from_rotation_arc(*up, normal);
                let angle = arc.angle_between(Quat::IDENTITY);
                let tilt = if angle > grounding.max_tilt {
                    Quat::IDENTITY.slerp(arc, grounding.max_tilt / angle)
                } else {
                    arc
                };
                let offset = (hit.point - origin).dot(*up);
                // The ankle over the grounded, tilted sole, and the pelvis drop that
                // brings it within the leg's reach.
                let ankle_at = sole + *up * offset - tilt * (sole - Vec3::from(ankle.translation));
                let needs = drop_to_reach(leg.hip, ankle_at, *up, leg.reach);
                Some((offset, tilt, needs))
            });
            footings.push(Footing {
                sole,
                ankle: ankle_rotation.normalize(),
                ground: ground.map(|(offset, tilt, _)| (offset, tilt)),
                needs: ground.map_or(0.0, |(_, _, needs)| needs),
                target: None,
            });
        }
        if let Some(reason) = bad {
            report(grounding, character, reason);
            continue;
        }

        // The pelvis drops with the lowest ground under a foot (the legs keep the
        // animation's bend), and further if a foot needs it to reach.
        let drop = footings
            .iter()
            .filter_map(|footing| footing.ground.map(|(offset, _)| offset.min(footing.needs)))
            .fold(0.0f32, f32::min)
            .max(-grounding.max_drop);
        let state = &mut grounding.state;
        let blend = if !state.started || grounding.smoothing <= 0.0 {
            1.0
        } else {
            1.0 - (-dt / grounding.smoothing).exp()
        };
        state
            .feet
            .resize(grounding.feet.len(), FootState::default());
        if !state.started {
            for (foot, footing) in state.feet.iter_mut().zip(footings.iter()) {
                *foot = FootState {
                    offset: footing.ground.map_or(drop, |(offset, _)| offset),
                    tilt: footing.ground.map_or(Quat::IDENTITY, |(_, tilt)| tilt),
                    grounded: footing.ground.is_some(),
                };
            }
            state.pelvis_offset = drop;
        }
        state.started = true;
        state.pelvis_offset += (drop - state.pelvis_offset) * blend;
        // A foot in the air goes with the body.
        for (foot, footing) in state.feet.iter_mut().zip(footings.iter()) {
            let (offset, tilt) = footing.ground.unwrap_or((drop, Quat::IDENTITY));
            foot.offset += (offset - foot.offset) * blend;
            foot.tilt = foot.tilt.slerp(tilt, blend).normalize();
            foot.grounded = footing.ground.is_some();
        }

        let pelvis_translation = state.pelvis_input
            + parent_now
                .matrix3
                .inverse()
                .mul_vec3(*up * state.pelvis_offset);
        for ((foot, smoothed), footing) in grounding
            .feet
            .iter()
            .zip(&state.feet)
            .zip(footings.iter_mut())
        {
            let world = Affine3A::from_rotation_translation(
                smoothed.tilt * footing.ankle,
                footing.sole + *up * smoothed.offset,
            );
            // The target in its parent's frame.
            let parent = hierarchy
                .local(foot.target)
                .and_then(|(_, parent)| parent)
                .and_then(|parent| hierarchy.world(parent))
                .unwrap_or(Affine3A::IDENTITY);
            footing.target = Some((foot.target, parent.inverse() * world));
        }
        let mut writes = transforms.p1();
        // Only finite values, and only changes (so change detection and propagation see
        // a character standing still as still).
        if pelvis_translation.is_finite()
            && let Ok(mut transform) = writes.get_mut(grounding.pelvis)
        {
            if transform.translation != pelvis_translation {
                transform.translation = pelvis_translation;
            }
            state.pelvis_written = Some(pelvis_translation);
        }
        for footing in footings.iter() {
            let Some((target, local)) = footing.target else {
                continue;
            };
            let (_, rotation, translation) = local.to_scale_rotation_translation();
            let rotation = rotation.normalize();
            if rotation.is_finite()
                && translation.is_finite()
                && let Ok(mut transform) = writes.get_mut(target)
                && (transform.translation != translation || transform.rotation != rotation)
            {
                transform.translation = translation;
                transform.rotation = rotation;
            }
        }
    }
}

/// Warns once about a grounding that cannot work.
fn report(grounding: &mut IkGrounding, character: Entity, reason: &str) {
    if !grounding.state.warned {
        warn!("IkGrounding on {character}: {reason}; it is skipped");
        grounding.state.warned = true;
    }
}

/// A leg in the input pose, in world space.
struct Leg {
    /// The ankle's transform.
    ankle: Affine3A,
    /// Where the leg's highest joint of its solve is (the hip), and how far from there
    /// the grounding puts the ankle at most.
    hip: Vec3,
    reach: f32,
}

/// The pose before this frame's IK: each joint a chain or tree turns at its input
/// rotation (and a stretched bone at its input translation), what it held before that
/// solve wrote it, as long as it still holds what was written; every other transform
/// as it is.
struct InputPose<'a, 'w, 's, 'q> {
    hierarchy: &'a IkHierarchy<'w, 's>,
    caches: &'a Query<'w, 's, &'q IkCache>,
}

impl InputPose<'_, '_, '_, '_> {
    /// `entity`'s local transform in the input pose, its rotation there and its parent,
    /// with the input stored in `fallback` for a joint no solve turns now (its solve
    /// switched off, say, after writing it).
    fn local_or(
        &self,
        entity: Entity,
        fallback: Option<&IkCache>,
    ) -> Option<(Affine3A, Quat, Option<Entity>)> {
        let (transform, parent, owner) = self.hierarchy.local_driven(entity)?;
        let (local, rotation) = self.input_of(entity, transform, owner, fallback);
        Some((local, rotation, parent))
    }

    /// The input local transform (and rotation) of `entity`, which holds `transform` and
    /// is turned by `owner`'s solve, if any (else `fallback`'s stored input counts).
    fn input_of(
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
    fn worlds(&self, entity: Entity) -> Option<(Affine3A, Affine3A)> {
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
fn input_leg(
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
        let (local, _, parent) = input.local_or(current, leg)?;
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

/// How far along `up` the hip at `hip` must move (0 or less) to bring the ankle at
/// `ankle` within `reach`: the larger root of `|ankle - hip - up d| = reach`, or the
/// nearest approach when no drop is enough.
fn drop_to_reach(hip: Vec3, ankle: Vec3, up: Vec3, reach: f32) -> f32 {
    let v = ankle - hip;
    let along = v.dot(up);
    let disc = along * along - (v.length_squared() - reach * reach);
    if disc < 0.0 {
        return along.min(0.0);
    }
    (along + disc.sqrt()).min(0.0)
}

/// The part of a leg's bone length the grounding stretches it to, unless the input pose
/// reaches further.
const REACH_MARGIN: f32 = 0.98;

#[cfg(feature = "mesh-ground")]
pub use mesh::MeshGround;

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
