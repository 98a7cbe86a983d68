//! The grounding's system, each frame before the solve, and its parts in the order they
//! run: the pelvis's input, the character's stance in the input pose, the cast under
//! each foot, the smoothing of the pelvis drop and of the feet, and the writes of the
//! foot targets and the pelvis.

use bevy_ecs::prelude::*;
use bevy_ecs::system::StaticSystemParam;
use bevy_log::warn;
use bevy_math::{Affine3A, Dir3, Quat, Vec3};
use bevy_time::Time;
use bevy_transform::components::Transform;

use super::input_pose::{InputPose, Leg, input_leg};
use super::{FootState, GroundCast, GroundHit, IkFoot, IkGrounding, IkGroundingState};
use crate::cache::IkCache;
use crate::hierarchy::IkHierarchy;

/// The foot of a grounding this frame, before smoothing.
pub(super) struct Footing {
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
pub(super) fn ground_feet<C: GroundCast>(
    mut groundings: Query<(Entity, &IkGrounding, &mut IkGroundingState)>,
    mut caster: StaticSystemParam<C>,
    mut transforms: ParamSet<(IkHierarchy, Query<&mut Transform>)>,
    caches: Query<&IkCache>,
    time: Option<Res<Time>>,
    mut footings: Local<Vec<Footing>>,
) {
    let dt = time.map_or(0.0, |time| time.delta_secs());
    for (character, grounding, mut state) in &mut groundings {
        let state = state.bypass_change_detection();
        let hierarchy = transforms.p0();
        let Some(pelvis) = state.read_pelvis(&hierarchy, grounding.pelvis) else {
            state.report(character, "the pelvis has no Transform");
            continue;
        };
        if !grounding.enabled {
            state.release_pelvis(&pelvis, &mut transforms.p1());
            continue;
        }
        if !grounding.ranges_valid() {
            state.report(
                character,
                "step_height, max_drop, max_tilt and smoothing must be finite and at least 0, \
                 and the weight in [0, 1]",
            );
            continue;
        }
        let input = InputPose {
            hierarchy: &hierarchy,
            caches: &caches,
        };
        let Some(stance) = Stance::find(&input, character, grounding, &pelvis) else {
            state.report(character, "the character has no Transform");
            continue;
        };
        if let Err(reason) = stance.cast_feet::<C>(&mut caster, &input, &mut footings) {
            state.report(character, reason);
            continue;
        }
        state.smooth(grounding, &footings, stance.origin, dt);
        let pelvis_translation = stance.pelvis_translation(state);
        stance.place_targets(&hierarchy, state, &mut footings);
        // Only finite values, and only changes (so change detection and propagation see
        // a character standing still as still).
        let mut writes = transforms.p1();
        state.write_pelvis(&mut writes, pelvis.entity, pelvis_translation);
        write_targets(&mut writes, &footings);
    }
}

impl IkGrounding {
    /// Whether the ranges and the smoothing are finite and at least 0.
    fn ranges_valid(&self) -> bool {
        let ranges = [
            self.step_height,
            self.max_drop,
            self.max_tilt,
            self.smoothing,
        ];
        ranges
            .iter()
            .all(|value| value.is_finite() && *value >= 0.0)
            && (0.0..=1.0).contains(&self.weight)
    }
}

/// A grounding's pelvis joint this frame.
struct Pelvis {
    entity: Entity,
    /// Its local transform as it is, its parent, and the chain or tree that turns it.
    transform: Transform,
    parent: Option<Entity>,
    driver: Option<Entity>,
    /// Its translation as the animation left it (see [`IkGroundingState::read_pelvis`]).
    input: Vec3,
}

impl IkGroundingState {
    /// The pelvis joint `entity` as it is, with its input translation noted: what it
    /// holds, unless that is what the grounding wrote (then the input kept from before,
    /// since the animation has not moved it since). None without a Transform.
    fn read_pelvis(&mut self, hierarchy: &IkHierarchy, entity: Entity) -> Option<Pelvis> {
        let (transform, parent, driver) = hierarchy
            .local_driven(entity)
            .map(|(transform, parent, driver)| (*transform, parent, driver))?;
        if self.pelvis_written != Some(transform.translation) {
            self.pelvis_input = transform.translation;
        }
        Some(Pelvis {
            entity,
            transform,
            parent,
            driver,
            input: self.pelvis_input,
        })
    }

    /// The grounding switched off: the pelvis goes back to its input translation if it
    /// still holds the one the grounding wrote (else something else has moved it since,
    /// and that stays), and the smoothing starts over once it is switched on again.
    fn release_pelvis(&mut self, pelvis: &Pelvis, writes: &mut Query<&mut Transform>) {
        if self.pelvis_written == Some(pelvis.transform.translation) {
            let input = self.pelvis_input;
            if let Ok(mut transform) = writes.get_mut(pelvis.entity) {
                transform.translation = input;
            }
        }
        self.pelvis_written = None;
        self.started = false;
    }

    /// Warns once about a grounding that cannot work.
    fn report(&mut self, character: Entity, reason: &str) {
        if !self.warned {
            warn!("IkGrounding on {character}: {reason}; it is skipped");
            self.warned = true;
        }
    }
}

/// A grounding's character this frame, in the input pose: where the legs hang from and
/// where its ground plane is.
struct Stance<'a> {
    character: Entity,
    grounding: &'a IkGrounding,
    /// The pelvis's world transform in the input pose, at its input translation.
    pelvis_world: Affine3A,
    /// The pelvis's parent's world transform as it is now (the pelvis drops in it: a
    /// solve that turns it goes on from there, so the frame is most likely rendered so).
    parent_now: Affine3A,
    /// The character's origin, on its ground plane, in world space.
    origin: Vec3,
}

impl<'a> Stance<'a> {
    /// The stance of `character`, grounded by `grounding` with its `pelvis` as read this
    /// frame, in the `input` pose; None if the character has no Transform.
    fn find(
        input: &InputPose,
        character: Entity,
        grounding: &'a IkGrounding,
        pelvis: &Pelvis,
    ) -> Option<Self> {
        // The pelvis and what is above it in the input pose too: a solve that turns
        // them (a hip sway, a tree from the pelvis up) does so after this, from there.
        // The parent's world transform in the input pose (to find the feet) and as it
        // is now (to drop the pelvis in).
        let (parent_world, parent_now) = pelvis
            .parent
            .and_then(|parent| input.worlds(parent))
            .unwrap_or((Affine3A::IDENTITY, Affine3A::IDENTITY));
        let (_, pelvis_rotation) =
            input.input_of(pelvis.entity, &pelvis.transform, pelvis.driver, None);
        let pelvis_world = parent_world
            * Affine3A::from_scale_rotation_translation(
                pelvis.transform.scale,
                pelvis_rotation,
                pelvis.input,
            );
        let origin = input
            .hierarchy
            .world(character)
            .map(|world| Vec3::from(world.translation))?;
        Some(Self {
            character,
            grounding,
            pelvis_world,
            parent_now,
            origin,
        })
    }

    /// Each foot's footing this frame into `footings`, in the order of the feet: its leg
    /// in the `input` pose and the ground `caster` finds under its sole. Stops at the
    /// first ankle that is not below the pelvis, with the reason.
    fn cast_feet<C: GroundCast>(
        &self,
        caster: &mut C::Item<'_, '_>,
        input: &InputPose,
        footings: &mut Vec<Footing>,
    ) -> Result<(), &'static str> {
        footings.clear();
        for foot in &self.grounding.feet {
            let leg = input_leg(
                input,
                foot.ankle,
                self.grounding.pelvis,
                self.pelvis_world,
                input.caches.get(foot.leg).ok(),
            )
            .ok_or("an ankle is not below the pelvis")?;
            footings.push(self.footing::<C>(caster, foot, &leg));
        }
        Ok(())
    }

    /// `foot`'s footing, its `leg` in the input pose: the ray goes down from above the
    /// highest step (`step_height` above the ground plane), at the sole, to `max_drop`
    /// below the plane.
    fn footing<C: GroundCast>(
        &self,
        caster: &mut C::Item<'_, '_>,
        foot: &IkFoot,
        leg: &Leg,
    ) -> Footing {
        let grounding = self.grounding;
        let up = grounding.up;
        let ankle = leg.ankle;
        let sole = ankle.transform_point3(foot.sole);
        let (_, ankle_rotation, _) = ankle.to_scale_rotation_translation();
        let height = (sole - self.origin).dot(*up);
        let from = sole + *up * (grounding.step_height - height);
        let reach = grounding.step_height + grounding.max_drop;
        let ground = C::cast(caster, self.character, from, -up, reach)
            .and_then(|hit| self.ground_at(hit, sole, leg));
        Footing {
            sole,
            ankle: ankle_rotation.normalize(),
            ground: ground.map(|(offset, tilt, _)| (offset, tilt)),
            needs: ground.map_or(0.0, |(_, _, needs)| needs),
            target: None,
        }
    }

    /// The ground `hit` under the `sole` of `leg`: its offset from the ground plane
    /// along up (metres), the foot's tilt to its normal, and the pelvis drop that brings
    /// the ankle over the grounded, tilted sole within the leg's reach (0 or less).
    /// None if the normal has no direction.
    fn ground_at(&self, hit: GroundHit, sole: Vec3, leg: &Leg) -> Option<(f32, Quat, f32)> {
        let up = self.grounding.up;
        let tilt = tilt_to(hit.normal, up, self.grounding.max_tilt)?;
        let offset = (hit.point - self.origin).dot(*up);
        let ankle_at = sole + *up * offset - tilt * (sole - Vec3::from(leg.ankle.translation));
        let needs = drop_to_reach(leg.hip, ankle_at, *up, leg.reach);
        Some((offset, tilt, needs))
    }

    /// The pelvis translation for the smoothed offset in `state` at the grounding's
    /// weight: its input translation, moved along up in its parent's frame as it is now
    /// (not moved at all without an offset).
    fn pelvis_translation(&self, state: &IkGroundingState) -> Vec3 {
        let offset = state.pelvis_offset * self.grounding.weight;
        if offset == 0.0 {
            return state.pelvis_input;
        }
        state.pelvis_input
            + self
                .parent_now
                .matrix3
                .inverse()
                .mul_vec3(*self.grounding.up * offset)
    }

    /// Each foot's target in `footings`: the sole at the smoothed offset in `state` (but
    /// never below the ground found under it this frame: rising ground is taken at once,
    /// so a swing foot does not sink into a step it lands on), the ankle's rotation
    /// turned by the smoothed tilt (both scaled by the grounding's weight), in the
    /// target's parent's frame.
    fn place_targets(
        &self,
        hierarchy: &IkHierarchy,
        state: &IkGroundingState,
        footings: &mut [Footing],
    ) {
        let up = self.grounding.up;
        let weight = self.grounding.weight;
        for ((foot, smoothed), footing) in self
            .grounding
            .feet
            .iter()
            .zip(&state.feet)
            .zip(footings.iter_mut())
        {
            let tilt = if weight == 1.0 {
                smoothed.tilt
            } else {
                Quat::IDENTITY.slerp(smoothed.tilt, weight)
            };
            let offset = match footing.ground {
                Some((ground, _)) => smoothed.offset.max(ground),
                None => smoothed.offset,
            };
            let world = Affine3A::from_rotation_translation(
                tilt * footing.ankle,
                footing.sole + *up * (offset * weight),
            );
            // The target in its parent's frame.
            let parent = hierarchy
                .local(foot.target)
                .and_then(|(_, parent)| parent)
                .and_then(|parent| hierarchy.world(parent))
                .unwrap_or(Affine3A::IDENTITY);
            footing.target = Some((foot.target, parent.inverse() * world));
        }
    }
}

/// The turn from `up` to the ground's `normal` (normalised, and flipped if it faces
/// down), at most `max_tilt` radians; None if the normal has no direction.
fn tilt_to(normal: Vec3, up: Dir3, max_tilt: f32) -> Option<Quat> {
    let mut normal = normal.try_normalize()?;
    if normal.dot(*up) < 0.0 {
        normal = -normal;
    }
    let arc = Quat::from_rotation_arc(*up, normal);
    let angle = arc.angle_between(Quat::IDENTITY);
    Some(if angle > max_tilt {
        Quat::IDENTITY.slerp(arc, max_tilt / angle)
    } else {
        arc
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

/// The pelvis drop `footings` ask for, along up (0 or less, at most `max_drop`): with
/// the lowest ground under a foot (the legs keep the animation's bend), and further if a
/// foot needs it to reach.
fn pelvis_drop(footings: &[Footing], max_drop: f32) -> f32 {
    footings
        .iter()
        .filter_map(|footing| footing.ground.map(|(offset, _)| offset.min(footing.needs)))
        .fold(0.0f32, f32::min)
        .max(-max_drop)
}

impl IkGroundingState {
    /// Smooths the pelvis offset and each foot's offset and tilt towards this frame's
    /// `footings`, over the grounding's `smoothing` time constant for a frame of `dt`
    /// seconds; the first frame after a start takes them at once. A foot in the air
    /// goes with the body (the pelvis drop, untilted).
    ///
    /// The smoothing is of heights in the world: when the character's `origin` moves up
    /// or down (a controller stepping onto a step, at once), the offsets are measured from
    /// the new ground plane first, so a planted foot and the pelvis stay where they were
    /// and only then ease to where the new plane asks. A move beyond the grounding's range
    /// (`step_height` + `max_drop`: a teleport) starts the smoothing over instead.
    fn smooth(&mut self, grounding: &IkGrounding, footings: &[Footing], origin: Vec3, dt: f32) {
        let drop = pelvis_drop(footings, grounding.max_drop);
        let blend = if !self.started || grounding.smoothing <= 0.0 {
            1.0
        } else {
            1.0 - (-dt / grounding.smoothing).exp()
        };
        self.feet.resize(grounding.feet.len(), FootState::default());
        let height = origin.dot(*grounding.up);
        let risen = self.started.then_some(height - self.origin_height);
        self.origin_height = height;
        match risen {
            Some(risen) if risen.abs() <= grounding.step_height + grounding.max_drop => {
                self.pelvis_offset -= risen;
                for foot in &mut self.feet {
                    foot.offset -= risen;
                }
            }
            _ => self.start(footings, drop),
        }
        self.started = true;
        self.pelvis_offset += (drop - self.pelvis_offset) * blend;
        for (foot, footing) in self.feet.iter_mut().zip(footings) {
            let (offset, tilt) = footing.ground.unwrap_or((drop, Quat::IDENTITY));
            foot.offset += (offset - foot.offset) * blend;
            foot.tilt = foot.tilt.slerp(tilt, blend).normalize();
            foot.grounded = footing.ground.is_some();
        }
    }

    /// The smoothing's start: the pelvis at `drop`, and each foot where its footing is.
    fn start(&mut self, footings: &[Footing], drop: f32) {
        for (foot, footing) in self.feet.iter_mut().zip(footings) {
            *foot = FootState {
                offset: footing.ground.map_or(drop, |(offset, _)| offset),
                tilt: footing.ground.map_or(Quat::IDENTITY, |(_, tilt)| tilt),
                grounded: footing.ground.is_some(),
            };
        }
        self.pelvis_offset = drop;
    }

    /// Writes `translation` to the `pelvis` and notes it as written, if it is finite
    /// (the Transform only if it changes).
    fn write_pelvis(
        &mut self,
        writes: &mut Query<&mut Transform>,
        pelvis: Entity,
        translation: Vec3,
    ) {
        if translation.is_finite()
            && let Ok(mut transform) = writes.get_mut(pelvis)
        {
            if transform.translation != translation {
                transform.translation = translation;
            }
            self.pelvis_written = Some(translation);
        }
    }
}

/// Writes each footing's target, if it is finite and changes.
fn write_targets(writes: &mut Query<&mut Transform>, footings: &[Footing]) {
    for footing in footings {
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
