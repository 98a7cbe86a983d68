//! Feet on uneven ground: for each foot a ray cast down finds the ground, the foot's
//! target goes onto it, turned to the ground's normal, and the pelvis drops so the lower
//! foot reaches; the leg's own chain (or tree) does the IK. The grounding goes through
//! these rooms:
//!
//! - here: the components ([`IkGrounding`] and its [`IkFoot`]s, and the runtime state
//!   the grounding keeps in [`IkGroundingState`]) and the plugin;
//! - `cast`: how the ground is found ([`GroundCast`], [`GroundHit`], and `MeshGround`
//!   with the `mesh-ground` feature);
//! - `input_pose`: the legs as the animation poses them, before this frame's IK;
//! - `feet`: the system that grounds the feet each frame, and its parts.

mod cast;
mod feet;
mod input_pose;
mod probes;

use core::marker::PhantomData;

use bevy_app::prelude::*;
use bevy_ecs::entity::MapEntities;
use bevy_ecs::intern::Interned;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use bevy_log::error;
use bevy_math::{Dir3, Quat, Vec3};
use bevy_reflect::prelude::*;

#[cfg(feature = "mesh-ground")]
pub use cast::MeshGround;
pub use cast::{GroundCast, GroundHit};

use crate::sets::KinematicsSystems;
use feet::ground_feet;
pub(crate) use probes::GroundProbes;
use probes::probe_ground;

/// One foot of an [`IkGrounding`].
#[derive(Reflect, MapEntities, Clone, Copy, Debug, PartialEq)]
#[reflect(Debug)]
pub struct IkFoot {
    /// The entity with the leg's [`IkChain`](crate::IkChain) or
    /// [`IkTree`](crate::IkTree): its joints' input pose (the animation's) places the
    /// foot before grounding.
    #[entities]
    pub leg: Entity,
    /// The ankle joint (the leg's end effector).
    #[entities]
    pub ankle: Entity,
    /// The leg's target entity, which the grounding moves: the leg's effector should be
    /// the `sole` point of the ankle, with an orientation goal
    /// ([`IkOrientation::MatchTarget`](crate::IkOrientation::MatchTarget)) for the tilt.
    #[entities]
    pub target: Entity,
    /// The point of the foot that stands on the ground, in the ankle's frame (the leg's
    /// effector offset): under the ankle, or under the middle of the foot (as
    /// [`IkHumanoid`](crate::IkHumanoid) puts it for a rig with toes); the ray is cast
    /// under it.
    pub sole: Vec3,
}

/// Feet on uneven ground, on a character entity (the one a controller moves, whose
/// origin is where the animation's flat ground is). Each frame, before the solve: a ray
/// cast down under each foot's sole (from `step_height` above the character's ground
/// plane to `max_drop` below it) finds the ground; the foot's target goes as far up or
/// down as the ground is from that plane (a foot the animation lifts stays lifted) and
/// turns to the ground's normal (at most `max_tilt`); the `pelvis` joint drops as far as
/// the lowest foot needs (at most `max_drop`), so both legs reach. A foot whose ray finds
/// nothing (the character jumps, or stands at a cliff) follows the animation. Changes
/// are smoothed over `smoothing` seconds, so steps and slopes do not jitter, except that
/// a foot never goes below the ground found under it: ground that rises under a foot (a
/// swing foot landing on a step) is taken at once, ground that falls away is eased. The
/// smoothing is of heights in the world, so when a controller moves the character up or
/// down a step at once, the planted feet and the pelvis do not move with it but ease to
/// their new place.
///
/// The pelvis is moved by translating it, from its input position (this frame's
/// animation, or the position it had before the grounding moved it). The feet are found
/// in the input pose too: a joint of the legs, the pelvis or above that a chain or tree
/// turns (a hip sway, a tree from the pelvis up) counts at the rotation it had before
/// that solve wrote it, so the feet stay where the animation puts them.
///
/// An [`IkGroundingState`] is added next to it: what the grounding keeps between frames,
/// and where the last frame's pelvis offset and grounded feet can be read.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug)]
#[require(IkGroundingState)]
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
    /// How much of the grounding is laid over the animation, in `[0, 1]`: the pelvis
    /// drop and each foot's offset and tilt from where the animation puts it are scaled
    /// by it. At 0 the pelvis keeps its input translation and each target stands at its
    /// animated sole (blend the legs' solves out too, for the animation as it is). The
    /// smoothing goes on underneath, so a weight faded out and in again does not start
    /// it over.
    pub weight: f32,
}

impl Default for IkGrounding {
    fn default() -> Self {
        Self::new(Entity::PLACEHOLDER, [])
    }
}

impl IkGrounding {
    /// Grounding of `feet` under `pelvis`, with steps of up to 0.3 m, drops of up to
    /// 0.4 m, feet tilted by up to 0.6 rad, smoothed over 0.08 s, at full weight.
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
            weight: 1.0,
        }
    }

    /// The same grounding laid over the animation by `weight`, in `[0, 1]`.
    pub fn with_weight(mut self, weight: f32) -> Self {
        self.weight = weight;
        self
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
}

/// What an [`IkGrounding`] keeps between frames, added next to it: the pelvis's input
/// and written translations, the smoothed pelvis offset and each foot's smoothed offset
/// and tilt. The grounding writes it (without marking it changed); read the last frame's
/// outcome with [`pelvis_offset`](Self::pelvis_offset) and
/// [`grounded`](Self::grounded).
#[derive(Component, Clone, Debug, Default, PartialEq)]
pub struct IkGroundingState {
    started: bool,
    /// The pelvis translation before the grounding moved it, and the one it wrote.
    pelvis_input: Vec3,
    pelvis_written: Option<Vec3>,
    /// The smoothed pelvis offset along up.
    pelvis_offset: f32,
    feet: Vec<FootState>,
    /// The character's origin along up in the last frame: the smoothing keeps heights in
    /// the world when it moves.
    origin_height: f32,
    /// Whether a bad setup was reported.
    warned: bool,
}

impl IkGroundingState {
    /// The pelvis offset along `up` applied in the last frame, metres: 0 or below once
    /// settled (above 0 for a moment after the character's origin stepped down, as the
    /// pelvis eases down from where it was).
    pub fn pelvis_offset(&self) -> f32 {
        self.pelvis_offset
    }

    /// Whether foot `index` found the ground in the last frame.
    pub fn grounded(&self, index: usize) -> bool {
        self.feet.get(index).is_some_and(|foot| foot.grounded)
    }

    /// The pelvis translation the grounding wrote last, while it holds it.
    pub(crate) fn written_pelvis(&self) -> Option<Vec3> {
        self.pelvis_written
    }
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

/// A grounding inserted (again) starts over: the pelvis it finds is its input, and the
/// feet's smoothing starts from the ground.
fn start_over(inserted: On<Insert, IkGrounding>, mut states: Query<&mut IkGroundingState>) {
    if let Ok(mut state) = states.get_mut(inserted.entity) {
        *state.bypass_change_detection() = IkGroundingState::default();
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
            .add_observer(start_over)
            .add_systems(
                self.schedule,
                (ground_feet::<C>, probe_ground::<C>)
                    .chain()
                    .in_set(KinematicsSystems::Ground),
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
