//! The per-entity state of a solve, kept between frames so the steady-state path does
//! not allocate: the gathered skeleton and goals, the joint entities, the result.

use bevy_ecs::prelude::*;
use bevy_math::{Quat, Vec3};
use jacobian_ik::{Goal, Skeleton};
use smallvec::SmallVec;

/// Per-joint data, inline for a limb of up to four joints: the frame reads the caches of
/// thousands of chains in order instead of chasing a dozen heap blocks for each.
pub(crate) type PerJoint<T> = SmallVec<[T; 4]>;
/// Per-effector data, inline for up to two effectors.
pub(crate) type PerEffector<T> = SmallVec<[T; 2]>;

/// What the last solve of an [`IkChain`] or [`IkTree`] gathered and found. The plugin
/// adds it next to each of them (it is not part of their definition); read it for the
/// joint entities of the solve, each effector's errors, or debug drawing.
///
/// [`IkChain`]: crate::IkChain
/// [`IkTree`]: crate::IkTree
///
/// The solver's skeleton and goals are gathered into per-thread scratch, not here (a
/// frame of thousands of chains then reads a few cache lines of each); with
/// [`IkKeepSkeletons`] on, a copy is kept for [`IkCache::skeleton`].
#[derive(Component, Clone, Default, Debug)]
pub struct IkCache {
    /// A copy of the last solve's skeleton and goals, while [`IkKeepSkeletons`] is on.
    pub(crate) kept: Option<Box<KeptSkeleton>>,
    /// Each effector's target in the last solve, world space.
    pub(crate) targets: PerEffector<Vec3>,
    /// Each joint's parent in the skeleton of the last solve (`u32::MAX` for a root).
    pub(crate) links: PerJoint<u32>,
    /// The joint entities in the skeleton's order (parents first).
    pub(crate) entities: PerJoint<Entity>,
    /// Each effector's last joint.
    pub(crate) tips: PerEffector<Entity>,
    /// Each effector's distance and angle to its goal after the last solve.
    pub(crate) errors: PerEffector<(f32, f32)>,
    /// Whether `entities`, `parents`, `tips` and `poles` hold the resolved joint lists.
    pub(crate) resolved: bool,
    /// Each joint's parent entity when the joints were resolved.
    pub(crate) parents: PerJoint<Option<Entity>>,
    /// Each effector's pole joint, as an index in the skeleton.
    pub(crate) poles: PerEffector<Option<usize>>,
    /// Scratch: one effector's joints; the joints by depth.
    pub(crate) listed: Vec<Entity>,
    pub(crate) by_depth: Vec<(usize, Entity)>,
    /// Each joint's input pose (what it held before IK wrote it, or this frame's
    /// animation), the last solve's IK rotation (before the blend), and the rotation
    /// written, while `stored`. A joint that still holds what was written was written by
    /// nothing else since: its input is the one stored.
    pub(crate) input: PerJoint<Quat>,
    pub(crate) solved: PerJoint<Quat>,
    pub(crate) written: PerJoint<Quat>,
    /// Whether `input`, `solved` and `written` hold a solve's rotations for `entities`.
    pub(crate) stored: bool,
    /// With a stretching two-bone method (the only solve that changes translations),
    /// each joint's translations, kept as the rotations are; empty otherwise (and on the
    /// heap: the chains that never stretch carry one empty `Vec`).
    pub(crate) translations: Vec<Translations>,
    /// The translations of joints a stretch lengthened that the joint list no longer
    /// has (the component was edited): given back at this frame's write, as a stopped
    /// solve's are.
    pub(crate) dropped: Vec<Translations>,
    /// Whether `translations` are kept (a flag beside the others the hot loops read, so
    /// the chains that never stretch do not load the `Vec`).
    pub(crate) tracks_translations: bool,
    /// Whether this frame's solve has rotations to write.
    pub(crate) pending_write: bool,
    /// Whether this frame gives a stretch's translations back: the solve was just
    /// disabled or went invalid, so its joints get their input translations (those that
    /// still hold what it wrote), and nothing else.
    pub(crate) give_back: bool,
    /// Whether the gather read a transform another chain or tree turns: then this one is
    /// solved after the parallel ones, from their result.
    pub(crate) dependent: bool,
    /// How many ancestors the first joint has (dependent solves go shallowest first).
    pub(crate) depth: usize,
    /// The joints marked [`IkDriven`] by this solve.
    pub(crate) claimed: PerJoint<Entity>,
    /// Whether the last frame's solve turns its joints (not disabled or invalid): only
    /// then does it keep them marked.
    pub(crate) active: bool,
    /// A joint whose parent changed so that the component now names other joints: the
    /// solve waits for the component to be edited.
    pub(crate) moved_joint: Option<Entity>,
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

/// One joint's translations while a stretch may change them: its input (what it held
/// before IK wrote it), the one written, and the one it held when gathered. Each is
/// kept with its joint entity, so a change of the joint list keeps the stretched
/// joints' inputs (their stretched lengths never become the input).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Translations {
    pub joint: Entity,
    pub input: Vec3,
    pub written: Vec3,
    pub held: Vec3,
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
        self.input_rotation_at(self.index_of(joint), held)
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
        let index = self.index_of(joint);
        let translation = index
            .and_then(|index| self.translations.get(index))
            .filter(|kept| kept.joint == joint && kept.written == translation)
            .map_or(translation, |kept| kept.input);
        (self.input_rotation_at(index, rotation), translation)
    }

    /// Where `joint` is in the joint list.
    fn index_of(&self, joint: Entity) -> Option<usize> {
        self.entities.iter().position(|entity| *entity == joint)
    }

    /// [`IkCache::input_rotation`] for the joint at `index` in the joint list.
    fn input_rotation_at(&self, index: Option<usize>, held: Quat) -> Quat {
        match index {
            Some(index) if self.stored && self.written.get(index) == Some(&held) => {
                self.input[index]
            }
            _ => held.normalize(),
        }
    }

    /// Notes that `joint`, which held `held`, now holds `rotation` (set by another
    /// system after the write, as the twist distribution does): if `held` is what this
    /// solve wrote, the new value counts as written, so the input pose stays the stored
    /// one.
    pub(crate) fn note_rewrite(&mut self, joint: Entity, held: Quat, rotation: Quat) {
        if let Some(index) = self.index_of(joint)
            && self.stored
            && self.written.get(index) == Some(&held)
        {
            self.written[index] = rotation;
        }
    }

    /// The joint entities of the last solve, every parent before its children (root
    /// first for a chain).
    pub fn joints(&self) -> &[Entity] {
        &self.entities
    }

    /// Each effector's distance to its target (metres) and angle to its target rotation
    /// (radians, 0 without an orientation goal) after the last solve, in the order of
    /// the effectors.
    pub fn effector_errors(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        self.errors.iter().copied()
    }

    /// The bones of the last solve: each joint with the joint it hangs under, as
    /// `(parent, child)`.
    pub fn bones(&self) -> impl Iterator<Item = (Entity, Entity)> + '_ {
        self.links
            .iter()
            .zip(&self.entities)
            .filter_map(|(&parent, entity)| Some((*self.entities.get(parent as usize)?, *entity)))
    }

    /// The rotations the last solve gave its joints (after the blend), in the order of
    /// [`IkCache::joints`]: what it wrote, or would have written.
    pub fn rotations(&self) -> &[Quat] {
        &self.written
    }

    /// Each effector's last joint, in the order of the effectors.
    pub fn tips(&self) -> &[Entity] {
        &self.tips
    }

    /// Each effector's world-space target in the last solve.
    pub fn targets(&self) -> impl Iterator<Item = Vec3> + '_ {
        self.targets.iter().copied()
    }

    /// The solver's skeleton and goals of the last solve (after it: the solved pose),
    /// while [`IkKeepSkeletons`] is on (the debug plugin turns it on to draw the axes);
    /// `None` otherwise.
    pub fn skeleton(&self) -> Option<(&Skeleton, &[Goal])> {
        self.kept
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
