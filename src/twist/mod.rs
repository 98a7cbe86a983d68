//! Twist distribution: a joint's twist about its bone spread over twist bones, so a
//! skinned forearm turns along its length instead of collapsing at the wrist.
//!
//! The components are here, with what the split keeps from frame to frame
//! ([`TwistState`], the plugin's, not the user's); the systems that capture the rests
//! and spread the twist each frame are in `spread`.

mod spread;

pub(crate) use spread::{capture_twist_rests, distribute_twist};

use bevy_ecs::entity::MapEntities;
use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_math::{Quat, Vec3};
use bevy_reflect::prelude::*;

/// One twist bone of an [`IkTwist`]: the joint and the part of the source's twist it
/// carries, in `[0, 1]`.
#[derive(Reflect, MapEntities, Clone, Copy, Debug, PartialEq)]
#[reflect(Debug)]
pub struct IkTwistBone {
    /// The twist bone.
    #[entities]
    pub joint: Entity,
    /// The part of the source's twist it turns by (0: none, 1: all of it).
    pub fraction: f32,
}

/// The bone about which an [`IkTwist`] measures its source's twist, and so where its
/// twist bones are.
#[derive(Reflect, MapEntities, Clone, Copy, Debug, Default, PartialEq)]
#[reflect(Default, Debug)]
pub enum IkTwistAxis {
    /// The bone that ends at the source, from its parent to it (a wrist's twist about the
    /// forearm): the twist bones are in line or beside the source (see [`IkTwist`]).
    #[default]
    Incoming,
    /// The source's own bone, from it to its child `child` (an upper arm's twist about
    /// the upper arm, to the elbow). The twist bones are the source's other children,
    /// beside `child` (as an Unreal mannequin's `upperarm_twist_01_l`): each turns by its
    /// `fraction` of the source's twist in the world, taking the rest of it back, so that
    /// one by the shoulder with a small fraction keeps the skin there from twisting with
    /// the arm. Nothing else moves: the source and `child` keep what they hold.
    Outgoing {
        /// The source's child that its bone runs to (the elbow).
        #[entities]
        child: Entity,
    },
}

/// Spreads the twist of the `source` joint (a wrist) about its bone (from its parent to
/// it: the forearm; or, with [`IkTwistAxis::Outgoing`], from it to a child) over twist
/// bones, after the IK is written each frame. The twist is measured from the pose the
/// joints had when the component was added (their rest: add it with the rig, before
/// animation moves the joints).
///
/// About the incoming bone (the default), a twist bone may be
/// - **in line**: the source's parent (the forearm itself) or a parent of that, along the
///   same bone: it turns about the bone by its `fraction` of the twist (its children's
///   twists go down by as much), so the joints stay where they are and the source's world
///   rotation, and the hand, do not change: the IK's result stands;
/// - **beside the source** (under the same parent, as the twist bones of many game rigs
///   are): it turns by its `fraction` of the twist from its rest (in the world: less its
///   parent's share when the parent is in line too), and nothing else moves.
///
/// The split is recomputed from the whole twist each frame, so it does not build up
/// whatever wrote the joints (animation, IK, the split itself). Twist bones in line
/// should have a uniform scale.
#[derive(Component, Reflect, Clone, Debug, PartialEq)]
#[reflect(Component, Default, Debug)]
#[require(TwistState)]
pub struct IkTwist {
    /// The joint whose twist is spread.
    #[entities]
    pub source: Entity,
    /// The twist bones.
    #[entities]
    pub bones: Vec<IkTwistBone>,
    /// The bone the twist is measured about.
    #[entities]
    pub axis: IkTwistAxis,
}

impl Default for IkTwist {
    fn default() -> Self {
        Self::new(Entity::PLACEHOLDER, [])
    }
}

impl IkTwist {
    /// The source, then each bone's joint.
    fn joints(&self) -> impl Iterator<Item = Entity> + '_ {
        core::iter::once(self.source).chain(self.bones.iter().map(|bone| bone.joint))
    }

    /// The twist of `source` about its incoming bone spread over `bones`.
    pub fn new(source: Entity, bones: impl IntoIterator<Item = IkTwistBone>) -> Self {
        Self {
            source,
            bones: bones.into_iter().collect(),
            axis: IkTwistAxis::Incoming,
        }
    }

    /// The twist measured about `axis`.
    pub fn with_axis(self, axis: IkTwistAxis) -> Self {
        Self { axis, ..self }
    }
}

/// What the split of an [`IkTwist`] keeps from frame to frame, by slot (the source's is
/// slot 0, each bone's its index in `bones` plus one). A component of the plugin's on the
/// `IkTwist`'s entity, required by it; `capture_twist_rests` starts it over each time an
/// `IkTwist` is inserted, as a new component.
#[derive(Component, Default)]
pub(crate) struct TwistState {
    /// Each joint's rest rotation, its input and what the split wrote to it: the
    /// source's, then each bone's.
    rests: Vec<Quat>,
    inputs: Vec<Quat>,
    written: Vec<Quat>,
    /// The joints the rests are for (the source, then each bone).
    rested: Vec<Entity>,
    /// Whether the twist was reported as one that cannot be spread (once is enough).
    warned: bool,
}

impl TwistState {
    /// Whether the rests are for `twist`'s joints as they are now (not edited since the
    /// rests were taken).
    fn rests_are_for(&self, twist: &IkTwist) -> bool {
        self.rested.len() == twist.bones.len() + 1
            && self.rested[0] == twist.source
            && self
                .rested
                .iter()
                .skip(1)
                .zip(&twist.bones)
                .all(|(rested, bone)| *rested == bone.joint)
    }

    /// Takes `rests` as the rests of `twist`'s joints (the source's, then each bone's),
    /// with nothing kept of the inputs and of what the split wrote to other joints.
    fn rest(&mut self, twist: &IkTwist, rests: Vec<Quat>) {
        self.rests = rests;
        self.rested = twist.joints().collect();
        self.inputs.clear();
        self.written.clear();
    }

    /// Warns once about a twist that cannot be spread.
    fn report(&mut self, twist: &IkTwist, reason: &str) {
        if !self.warned {
            warn!("IkTwist of {}: {reason}; it is skipped", twist.source);
            self.warned = true;
        }
    }
}

/// The signed angle of `rotation`'s twist about the unit `axis`, in `(-pi, pi]`.
pub(crate) fn twist_angle(rotation: Quat, axis: Vec3) -> f32 {
    let rotation = if rotation.w < 0.0 {
        -rotation
    } else {
        rotation
    };
    2.0 * Vec3::new(rotation.x, rotation.y, rotation.z)
        .dot(axis)
        .atan2(rotation.w)
}
