//! The pose a solve keeps between frames: each joint's input pose (what it held before IK
//! wrote it, or this frame's animation), the last IK result and what was written. The
//! gather writes it, the solve reads it for the blend and writes the result, and the
//! grounding and the twist read the input pose through [`IkCache`](super::IkCache).

use bevy_ecs::entity::Entity;
use bevy_math::{Quat, Vec3};

use super::PerJoint;

/// The rotations (and a stretch's translations) a solve keeps for its joints, in the
/// order of its joint list. A joint that still holds what was written was written by
/// nothing else since: its input is the one stored. Empty while nothing is stored for
/// the joint list (a new one, or none yet).
#[derive(Clone, Debug, Default)]
pub(crate) struct StoredPose {
    /// Each joint's input rotation.
    pub input: PerJoint<Quat>,
    /// The last solve's IK rotation (before the blend): where IK goes on from.
    pub solved: PerJoint<Quat>,
    /// The rotation written (after the blend).
    pub written: PerJoint<Quat>,
    /// With a stretching two-bone method (the only solve that changes translations),
    /// each joint's translations, kept as the rotations are; empty otherwise (and on the
    /// heap: the chains that never stretch carry one empty `Vec`).
    pub translations: Vec<Translations>,
    /// The translations of joints a stretch lengthened that the joint list no longer
    /// has (the component was edited): given back at this frame's write, as a stopped
    /// solve's are.
    pub dropped: Vec<Translations>,
    /// Whether `translations` are kept (a flag beside the rotations the hot loops read,
    /// so the chains that never stretch do not load the `Vec`).
    pub tracks_translations: bool,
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

impl StoredPose {
    /// Forgets the rotations stored (the joint list changed: they are another list's).
    pub fn forget(&mut self) {
        self.input.clear();
        self.solved.clear();
        self.written.clear();
    }

    /// Makes room for `joints` joints' rotations, unknown (`NaN`) until gathered, unless
    /// they are stored already.
    pub fn fit(&mut self, joints: usize) {
        if self.written.len() != joints {
            for rotations in [&mut self.input, &mut self.solved, &mut self.written] {
                rotations.clear();
                rotations.resize(joints, Quat::NAN);
            }
        }
    }

    /// The input rotation of the joint at `index` in the joint list when it holds
    /// `held`: the one stored for it if it still holds what the last solve wrote, else
    /// `held`.
    pub fn input_rotation_at(&self, index: Option<usize>, held: Quat) -> Quat {
        match index {
            Some(index) if self.written.get(index) == Some(&held) => self.input[index],
            _ => held.normalize(),
        }
    }

    /// The input translation of `joint`, at `index` in the joint list, when it holds
    /// `translation`: the one stored for it if a stretch wrote it and it still holds
    /// what was written, else `translation`.
    pub fn input_translation_at(
        &self,
        index: Option<usize>,
        joint: Entity,
        translation: Vec3,
    ) -> Vec3 {
        index
            .and_then(|index| self.translations.get(index))
            .filter(|kept| kept.joint == joint && kept.written == translation)
            .map_or(translation, |kept| kept.input)
    }

    /// Notes that the joint at `index`, which held `held`, now holds `rotation` (set by
    /// another system after the write): if `held` is what this solve wrote, the new
    /// value counts as written, so the input pose stays the stored one.
    pub fn note_rewrite_at(&mut self, index: Option<usize>, held: Quat, rotation: Quat) {
        if let Some(index) = index
            && self.written.get(index) == Some(&held)
        {
            self.written[index] = rotation;
        }
    }
}
