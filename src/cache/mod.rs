//! The per-solve state kept between frames ([`IkCache`]), in parts that each have one
//! writer: the resolved joints (`joints`), the stored pose (`pose`), this frame's write,
//! the claims, the last results. Kept inline, so the steady-state path does not allocate.

mod joints;
mod pose;

use bevy_ecs::prelude::*;
use bevy_math::{Quat, Vec3};
use jacobian_ik::{Goal, Skeleton};
use smallvec::SmallVec;

pub(crate) use joints::{Resolution, ResolvedJoints};
pub(crate) use pose::{StoredPose, Translations};

use crate::status::{IkState, IkStatus};

/// Per-joint data, inline for a limb of up to four joints: the frame reads the caches of
/// thousands of chains in order instead of chasing a dozen heap blocks for each.
pub(crate) type PerJoint<T> = SmallVec<[T; 4]>;
/// Per-effector data, inline for up to two effectors.
pub(crate) type PerEffector<T> = SmallVec<[T; 2]>;

/// Makes `list` hold `values`, in place when it already holds as many (the steady
/// state: a `SmallVec`'s clear and extend check where it lives at every push).
pub(crate) fn refill<A: smallvec::Array>(
    list: &mut SmallVec<A>,
    values: impl ExactSizeIterator<Item = A::Item>,
) {
    if list.len() == values.len() {
        for (slot, value) in list.iter_mut().zip(values) {
            *slot = value;
        }
    } else {
        list.clear();
        list.extend(values);
    }
}

/// What the last solve of an [`IkChain`] or [`IkTree`] gathered and found. The plugin
/// adds it next to each of them (it is not part of their definition); read it for the
/// joint entities of the solve, each effector's errors, or debug drawing.
///
/// [`IkChain`]: crate::IkChain
/// [`IkTree`]: crate::IkTree
///
/// Its state is in parts, each written by one job of the frame (see
/// `docs/ARCHITECTURE.md`): the resolved joints and the stored pose by the gather, this
/// frame's write by the solve, the claims by the claim system, the results by the solve.
/// The solver's skeleton and goals are gathered into per-thread scratch, not here (a
/// frame of thousands of chains then reads a few cache lines of each); with
/// [`IkKeepSkeletons`] on, a copy is kept for [`IkCache::skeleton`].
#[derive(Component, Clone, Default, Debug)]
pub struct IkCache {
    /// What resolving the entities gave.
    pub(crate) joints: ResolvedJoints,
    /// The input pose the blend, the grounding and the twist read, and what IK wrote.
    pub(crate) pose: StoredPose,
    /// This frame's write, and whether the solve waits for others.
    pub(crate) frame: ThisFrame,
    /// The joints marked [`IkDriven`] by this solve.
    pub(crate) claims: Claims,
    /// What the last solve found.
    pub(crate) last: LastSolve,
}

/// What this frame's solve leaves for the write-back and for the systems after it: set
/// by the solve (or the gather it runs), taken by the write.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct ThisFrame {
    pub write: Write,
    /// Whether the gather read a transform another chain or tree turns: then this one is
    /// solved after the parallel ones, from their result.
    pub dependent: bool,
    /// How many ancestors the first joint has (dependent solves go shallowest first).
    pub depth: usize,
}

/// What this frame writes to a solve's joints.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum Write {
    /// Nothing (no solve ran, or its result is what the joints hold).
    #[default]
    Nothing,
    /// The solved pose (the stored pose's `written`).
    Pose,
    /// A stretch's translations back: the solve was just disabled or went invalid, so
    /// its joints get their input translations (those that still hold what it wrote).
    GiveBack,
}

/// The joints a solve has marked [`IkDriven`] as its own.
#[derive(Clone, Debug, Default)]
pub(crate) struct Claims {
    pub claimed: PerJoint<Entity>,
    /// Whether the last frame's solve turns its joints (not disabled or invalid): only
    /// then does it keep them marked.
    pub active: bool,
}

/// What the last solve found, for the public accessors and the debug drawing.
#[derive(Clone, Debug, Default)]
pub(crate) struct LastSolve {
    /// A copy of the last solve's skeleton and goals, while [`IkKeepSkeletons`] is on.
    pub kept: Option<Box<KeptSkeleton>>,
    /// Each effector's target in the last solve, world space.
    pub targets: PerEffector<Vec3>,
    /// Each joint's parent in the skeleton of the last solve (`u32::MAX` for a root).
    pub links: PerJoint<u32>,
    /// Each effector's distance and angle to its goal after the last solve.
    pub errors: PerEffector<(f32, f32)>,
    /// Whether the settings passed their checks since they were last edited (they are
    /// checked again only after an edit; the solver checks its own part every solve).
    pub settings_checked: bool,
}

/// The copy of a solve's skeleton and goals that [`IkKeepSkeletons`] keeps.
#[derive(Clone, Debug, Default)]
pub(crate) struct KeptSkeleton {
    pub skeleton: Skeleton,
    pub goals: PerEffector<Goal>,
}

impl KeptSkeleton {
    /// Copies `skeleton` and `goals` in (no allocation once grown).
    pub(crate) fn copy_from(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        self.skeleton.clone_from(skeleton);
        self.goals.clear();
        self.goals.extend_from_slice(goals);
    }
}

/// On a joint entity that an [`IkChain`] or [`IkTree`] turns: which one. The plugin keeps
/// it up to date. A chain or tree that reads a transform another one turns (an arm on a
/// spine chain, a target held by another hand) is solved after it, from this frame's
/// result; one that lists a joint another one already turns is reported as
/// [`IkInvalid::SharedJoint`](crate::IkInvalid::SharedJoint).
///
/// [`IkChain`]: crate::IkChain
/// [`IkTree`]: crate::IkTree
#[derive(Component, Clone, Copy, Debug, PartialEq, Eq)]
pub struct IkDriven {
    pub(crate) owner: Entity,
    /// The joint's index in the owner's skeleton.
    pub(crate) index: usize,
}

impl IkDriven {
    /// The chain or tree that turns this joint.
    pub fn owner(&self) -> Entity {
        self.owner
    }
}

impl IkCache {
    /// The input rotation of `joint` (see [`IkSettings::weight`]) when it holds `held`:
    /// the one stored for it if it still holds what the last solve wrote, else `held`.
    ///
    /// [`IkSettings::weight`]: crate::IkSettings::weight
    pub(crate) fn input_rotation(&self, joint: Entity, held: Quat) -> Quat {
        self.pose
            .input_rotation_at(self.joints.index_of(joint), held)
    }

    /// The input rotation and translation of `joint` when it holds `rotation` and
    /// `translation` (see [`IkCache::input_rotation`]; the translation is the one stored
    /// for it if a stretch wrote it and it still holds what was written, else
    /// `translation`), from one search of the joint list.
    pub(crate) fn input_pose(
        &self,
        joint: Entity,
        rotation: Quat,
        translation: Vec3,
    ) -> (Quat, Vec3) {
        let index = self.joints.index_of(joint);
        (
            self.pose.input_rotation_at(index, rotation),
            self.pose.input_translation_at(index, joint, translation),
        )
    }

    /// Notes that `joint`, which held `held`, now holds `rotation` (set by another
    /// system after the write, as the twist distribution does): if `held` is what this
    /// solve wrote, the new value counts as written, so the input pose stays the stored
    /// one.
    pub(crate) fn note_rewrite(&mut self, joint: Entity, held: Quat, rotation: Quat) {
        let index = self.joints.index_of(joint);
        self.pose.note_rewrite_at(index, held, rotation);
    }

    /// Whether the joints this solve should mark as its own differ from the ones it has
    /// marked (see `claims.rs`), after a frame that ended in `next`: a solve that turns its joints claims them;
    /// a disabled or invalid one lets them go, so that another chain or tree may take them
    /// (and one that just stopped gives a stretch's translations back, see
    /// [`Write::GiveBack`]).
    pub(crate) fn claims_change(&mut self, next: Option<IkStatus>) -> bool {
        let active =
            next.is_some_and(|next| !matches!(next.state, IkState::Invalid(_) | IkState::Disabled));
        // A solve that stops turning its joints gives back the bones a stretch lengthened:
        // animation seldom keys translations, so nothing else would.
        // (Only a solve that did not run this frame stops: it has nothing else to write.)
        if self.claims.active
            && !active
            && self.pose.tracks_translations
            && self.pose.translations.iter().any(|t| t.written != t.input)
        {
            self.frame.write = Write::GiveBack;
        }
        self.claims.active = active;
        if self.claims.active {
            self.claims.claimed != self.joints.entities
        } else {
            !self.claims.claimed.is_empty()
        }
    }

    /// The joint entities of the last solve, every parent before its children (root
    /// first for a chain).
    pub fn joints(&self) -> &[Entity] {
        &self.joints.entities
    }

    /// Each effector's distance to its target (metres) and angle to its target rotation
    /// (radians, 0 without an orientation goal) after the last solve, in the order of
    /// the effectors.
    pub fn effector_errors(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        self.last.errors.iter().copied()
    }

    /// The bones of the last solve: each joint with the joint it hangs under, as
    /// `(parent, child)`.
    pub fn bones(&self) -> impl Iterator<Item = (Entity, Entity)> + '_ {
        let entities = &self.joints.entities;
        self.last
            .links
            .iter()
            .zip(entities)
            .filter_map(|(&parent, entity)| Some((*entities.get(parent as usize)?, *entity)))
    }

    /// The rotations the last solve gave its joints (after the blend), in the order of
    /// [`IkCache::joints`]: what it wrote, or would have written.
    pub fn rotations(&self) -> &[Quat] {
        &self.pose.written
    }

    /// Each effector's last joint, in the order of the effectors.
    pub fn tips(&self) -> &[Entity] {
        &self.joints.tips
    }

    /// Each effector's world-space target in the last solve.
    pub fn targets(&self) -> impl Iterator<Item = Vec3> + '_ {
        self.last.targets.iter().copied()
    }

    /// The solver's skeleton and goals of the last solve (after it: the solved pose),
    /// while [`IkKeepSkeletons`] is on (the debug plugin turns it on to draw the axes);
    /// `None` otherwise.
    pub fn skeleton(&self) -> Option<(&Skeleton, &[Goal])> {
        self.last
            .kept
            .as_deref()
            .map(|kept| (&kept.skeleton, &kept.goals[..]))
    }
}

/// Whether each solve keeps a copy of its skeleton and goals in its [`IkCache`], for
/// [`IkCache::skeleton`] (inspection, debug drawing). Off by default: the solves gather
/// into per-thread scratch, and a copy of every chain's skeleton each frame would cost
/// memory traffic. [`KinematicsDebugPlugin`](crate::KinematicsDebugPlugin) turns it on
/// while it draws the joints' axes.
#[derive(Resource, Clone, Copy, Default, Debug, PartialEq, Eq)]
pub struct IkKeepSkeletons(pub bool);
