//! Full-body IK for a humanoid in one component: [`IkHumanoid`] on a character's root
//! finds the bones by name and builds the body's solves from the pieces the plugin has
//! (a tree over the spine for the hands and the head, a chain for each leg, the
//! grounding). Its rooms:
//!
//! - here: the components ([`IkHumanoid`], its [`IkHumanoidGoal`]s, the bone map, and the
//!   state it keeps in [`IkHumanoidState`]) and the systems' wiring;
//! - `names`: which bone a name means ([`HumanoidBone::from_name`]);
//! - `bones`: the bones found below a root, by name and by the structure;
//! - `build`: the rig built from the bones: the joints' models, the solves, the rest pose;
//! - `rig`: the rig, and the goals passed on to its solves each frame;
//! - `body`: the body that follows its goals: the pelvis, and the feet that stay planted
//!   and step.

mod body;
mod bones;
mod build;
mod names;
mod rig;

use bevy_app::prelude::*;
use bevy_ecs::entity::MapEntities;
use bevy_ecs::intern::Interned;
use bevy_ecs::prelude::*;
use bevy_ecs::schedule::ScheduleLabel;
use bevy_math::{Quat, Vec3};
use bevy_reflect::prelude::*;

pub use bones::{HumanoidBones, IkHumanoidError};
pub use names::HumanoidBone;

use crate::sets::KinematicsSystems;

/// One goal of an [`IkHumanoid`]: where a hand, a foot, the head or the pelvis should go.
#[derive(Reflect, MapEntities, Clone, Copy, Debug, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct IkHumanoidGoal {
    /// The entity whose world position (and rotation, with `rotation_weight`) is the goal.
    #[entities]
    pub target: Entity,
    /// How much of the goal is laid over the animated pose, in `[0, 1]`: 0 leaves the
    /// limb to the animation, as if the goal were not there. Goals that share joints (the
    /// hands and the head on the spine) are solved together, each counting in full, and
    /// each joint is blended by the largest weight of the goals that move it: an arm by
    /// its hand's, the spine by the largest of the hands' and the head's.
    pub weight: f32,
    /// Metres of position error one radian of rotation error is worth, >= 0: the bone's
    /// world rotation should match the target's. 0: position only.
    pub rotation_weight: f32,
    /// For a hand or a foot: the entity the elbow or the knee bends towards, or `None`
    /// for the way the rest pose bends it.
    #[entities]
    pub pole: Option<Entity>,
}

impl IkHumanoidGoal {
    /// A position goal at `target`, weight 1.
    pub fn new(target: Entity) -> Self {
        Self {
            target,
            weight: 1.0,
            rotation_weight: 0.0,
            pole: None,
        }
    }

    /// The same goal with the bone's rotation matched to the target's, `rotation_weight`
    /// metres a radian.
    pub fn with_rotation(mut self, rotation_weight: f32) -> Self {
        self.rotation_weight = rotation_weight;
        self
    }

    /// The same goal with another weight in `[0, 1]`.
    pub fn with_weight(mut self, weight: f32) -> Self {
        self.weight = weight;
        self
    }

    /// The same goal with the elbow or knee bending towards `pole`.
    pub fn with_pole(mut self, pole: Entity) -> Self {
        self.pole = Some(pole);
        self
    }
}

impl Default for IkHumanoidGoal {
    fn default() -> Self {
        Self::new(Entity::PLACEHOLDER)
    }
}

/// How an [`IkHumanoid`]'s feet step after the body (the VR case: a head and hands
/// tracked, the legs left to the IK). Each foot without a goal of its own stays planted
/// where it stands; when the body has left one further than `length` from where it would
/// stand under the hips (or turned it more than `turn`), that foot steps there, one foot
/// at a time, in `time` seconds along an arc `height` high. With a head goal that has a
/// rotation (a `rotation_weight` above 0), the body turns after the head about up once
/// the head has turned more than `body_turn` from it.
#[derive(Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Default, Debug, PartialEq)]
pub struct IkHumanoidStepping {
    /// How far a foot may be left behind before it steps, metres (measured along the
    /// ground).
    pub length: f32,
    /// How high the foot lifts at the middle of a step, metres.
    pub height: f32,
    /// How long a step takes, seconds.
    pub time: f32,
    /// How far the body may turn from a foot before it steps, radians.
    pub turn: f32,
    /// How far the head's goal may turn from the body about up before the body turns
    /// after it (it then stays this far behind), radians.
    pub body_turn: f32,
}

impl Default for IkHumanoidStepping {
    fn default() -> Self {
        Self {
            length: 0.25,
            height: 0.08,
            time: 0.3,
            turn: 0.6,
            body_turn: 0.4,
        }
    }
}

/// A bone named explicitly, overriding (or completing) what the names say.
#[derive(Reflect, Clone, Debug, PartialEq)]
#[reflect(Debug, PartialEq)]
pub struct IkHumanoidBoneName {
    /// The bone.
    pub bone: HumanoidBone,
    /// The `Name` of its joint, below the character's root.
    pub name: String,
}

impl IkHumanoidBoneName {
    /// `bone` is the joint named `name`.
    pub fn new(bone: HumanoidBone, name: impl Into<String>) -> Self {
        Self {
            bone,
            name: name.into(),
        }
    }
}

/// A humanoid character as one full-body IK rig. Put it on the character's root (the
/// entity a controller moves, whose origin stands on the ground; a glTF scene's root
/// works): it finds the humanoid's bones below it by their names (Mixamo, VRM and Unity,
/// Blender and Unreal styles: [`HumanoidBone::from_name`]; Rigify's neck and head
/// numbered on from the spine, `DEF-spine.004` to `.006`, by their line above the chest;
/// `bone_map` overrides or completes them), and builds the solves:
///
/// - one [`IkTree`](crate::IkTree) from the spine up, for the hands, the head and the
///   look-at: the spine's joints are shared, so the spine bends (as stiff as
///   `spine_stiffness` says) when a hand or the head reaches beyond the arms or the neck;
/// - an [`IkChain`](crate::IkChain) for each leg, from the thigh to the foot;
/// - with `grounding`, an [`IkGrounding`](crate::IkGrounding) on the root for the feet
///   without a goal of their own (it needs an
///   [`IkGroundingPlugin`](crate::IkGroundingPlugin));
/// - for each forearm and each lower leg with twist bones
///   ([`HumanoidBones::forearm_twists`], [`HumanoidBones::shin_twists`]), an
///   [`IkTwist`](crate::IkTwist) that spreads the hand's (the foot's) twist over them,
///   each by how far along the forearm (the shin) it stands; for each upper arm and thigh
///   with twist bones ([`HumanoidBones::upper_arm_twists`],
///   [`HumanoidBones::thigh_twists`]), one that spreads the upper arm's (the thigh's) own
///   twist from the shoulder (the hip) the same way, the least of it by the shoulder (the
///   twists are measured from the pose the rig is built in: build it in the rest pose).
///
/// The elbows and knees are hinges that bend the way the rest pose bends them (a
/// straight rest pose: elbows forward, knees backward, from the character's facing,
/// which is worked out from the legs and the head), from straight to 150 degrees; a goal's
/// `pole` turns the limb towards it. The pelvis follows its goal by translation (and
/// rotation) before the solves. Each goal is optional, each has a weight; the solves run
/// after animation and blend over the animated pose, so a weight of 0 leaves the
/// animation as it is.
///
/// The solves are entities of their own, children of nothing, marked
/// [`IkHumanoidPart`]; [`IkHumanoidState`] has them and the bones found, or the error
/// that stops the rig (a missing bone, named). Until the bones are found nothing moves.
///
/// ```
/// use bevy_ecs::prelude::*;
/// use bevy_jacobian_ik::{IkHumanoid, IkHumanoidGoal};
///
/// # let mut world = World::new();
/// # let [ball, head_target] = core::array::from_fn(|_| world.spawn_empty().id());
/// // The right hand reaches for the ball, its rotation free; the head looks at it.
/// let humanoid = IkHumanoid {
///     right_hand: Some(IkHumanoidGoal::new(ball)),
///     look_at: Some(IkHumanoidGoal::new(ball).with_weight(0.5)),
///     grounding: true,
///     ..Default::default()
/// };
/// # let _ = (humanoid, head_target);
/// ```
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug)]
#[require(IkHumanoidState)]
pub struct IkHumanoid {
    /// The head's position (and rotation) goal.
    #[entities]
    pub head: Option<IkHumanoidGoal>,
    /// A point the head faces (its forward in the rest pose turns towards it).
    #[entities]
    pub look_at: Option<IkHumanoidGoal>,
    /// The left hand's goal (the wrist joint's position).
    #[entities]
    pub left_hand: Option<IkHumanoidGoal>,
    /// The right hand's goal.
    #[entities]
    pub right_hand: Option<IkHumanoidGoal>,
    /// The left foot's goal (the ankle joint's position). Without one, and with
    /// `grounding`, the foot is grounded.
    #[entities]
    pub left_foot: Option<IkHumanoidGoal>,
    /// The right foot's goal.
    #[entities]
    pub right_foot: Option<IkHumanoidGoal>,
    /// The pelvis's goal: the hips move towards the target's position (and rotation,
    /// with its `rotation_weight` above 0) by its weight.
    #[entities]
    pub pelvis: Option<IkHumanoidGoal>,
    /// Feet without a goal of their own stand on the ground, and the pelvis drops for the
    /// lower one ([`IkGrounding`](crate::IkGrounding) with its defaults, laid over the
    /// animation by `weight`). Each foot stands by its middle, half way from the ankle to
    /// the toes' base, when the rig has toes (else by the point under the ankle).
    pub grounding: bool,
    /// Feet without a goal of their own stay planted and step after the body, and the
    /// pelvis (without a goal of its own) follows the head's goal: the VR case. With
    /// `grounding` too, the feet land and stand on the ground the grounding's caster
    /// finds under them, by their middle as the grounding stands them (the grounding's
    /// own feet and pelvis drop stay off).
    pub stepping: Option<IkHumanoidStepping>,
    /// How much each spine joint resists turning, in `[0, 1]` (see
    /// [`IkJoint::stiffness`](crate::IkJoint::stiffness)); the neck takes half of it.
    pub spine_stiffness: f32,
    /// All of the IK over the animated pose, in `[0, 1]`: each goal's weight is
    /// multiplied by it, and it is the grounding's weight (0: the animation alone, to
    /// the bit).
    pub weight: f32,
    /// Iterations per frame of each solve, >= 1.
    pub iterations: u32,
    /// Distance at which a goal counts as reached, metres.
    pub tolerance: f32,
    /// Bones named explicitly, overriding what the names say.
    pub bone_map: Vec<IkHumanoidBoneName>,
}

impl Default for IkHumanoid {
    fn default() -> Self {
        Self {
            head: None,
            look_at: None,
            left_hand: None,
            right_hand: None,
            left_foot: None,
            right_foot: None,
            pelvis: None,
            grounding: false,
            stepping: None,
            spine_stiffness: 0.6,
            weight: 1.0,
            iterations: 20,
            tolerance: 1e-4,
            bone_map: Vec::new(),
        }
    }
}

/// On each solve an [`IkHumanoid`] builds: the humanoid's root.
#[derive(Component, Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Component, Debug)]
pub struct IkHumanoidPart(pub Entity);

/// What an [`IkHumanoid`] keeps, added next to it: the bones found and the solves built
/// from them, or why they are not (yet) built.
#[derive(Component, Clone, Debug, Default)]
pub struct IkHumanoidState {
    rig: Option<rig::Built>,
    error: Option<IkHumanoidError>,
    frames_waited: u32,
    pelvis: Pelvis,
    feet: body::Feet,
}

/// The pelvis's local pose before the humanoid moved it, and the one it wrote.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Pelvis {
    input: (Vec3, Quat),
    written: Option<(Vec3, Quat)>,
}

impl IkHumanoidState {
    /// The bones found, once the rig is built.
    pub fn bones(&self) -> Option<&HumanoidBones> {
        self.rig.as_ref().map(|rig| &rig.bones)
    }

    /// Why the rig is not built: the first bone missing, or a bone that hangs in the
    /// wrong place. `None` once it is built (and before the first try).
    pub fn error(&self) -> Option<&IkHumanoidError> {
        self.error.as_ref()
    }

    /// The entity of the tree for the hands and the head, once built.
    pub fn upper_body(&self) -> Option<Entity> {
        self.rig.as_ref().map(|rig| rig.upper)
    }

    /// The foot taking a step now ([`HumanoidBone::LeftFoot`] or
    /// [`HumanoidBone::RightFoot`]), with stepping.
    pub fn stepping(&self) -> Option<HumanoidBone> {
        self.feet.stepping()
    }

    /// The entities of the left and right legs' chains, once built.
    pub fn legs(&self) -> Option<[Entity; 2]> {
        self.rig.as_ref().map(|rig| rig.legs.map(|leg| leg.chain))
    }
}

/// Adds [`IkHumanoid`]'s systems to the [`KinematicsPlugin`](crate::KinematicsPlugin)'s
/// schedule, in [`KinematicsSystems::Humanoid`].
pub(crate) fn add_systems(app: &mut App, schedule: Interned<dyn ScheduleLabel>) {
    app.register_type::<IkHumanoid>()
        .register_type::<IkHumanoidGoal>()
        .register_type::<IkHumanoidBoneName>()
        .register_type::<IkHumanoidStepping>()
        .register_type::<IkHumanoidPart>()
        .register_type::<HumanoidBone>()
        .register_type::<IkHumanoidError>()
        .add_observer(rig::take_apart)
        .add_systems(
            schedule,
            (
                build::build_humanoids.run_if(build::humanoid_to_build),
                rig::pass_goals,
                body::follow_pelvis,
                body::plant_feet,
            )
                .chain()
                .run_if(any_with_component::<IkHumanoid>)
                .in_set(KinematicsSystems::Humanoid),
        );
}
