//! A humanoid's bones found below a character's root (by their names, see `names`, and
//! by the structure), or why they are not.

use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_reflect::prelude::*;

use super::names::{HumanoidBone, Side, side_and_base, words};

/// The bones of one humanoid, found below its root: an entity for each bone found, and
/// the spine's joints from the hips' child to the neck's parent.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HumanoidBones {
    found: [Option<Entity>; HumanoidBone::ALL.len()],
    /// The spine's joints, lowest first (the first is [`HumanoidBone::Spine`]).
    pub spine: Vec<Entity>,
    /// Each forearm's twist bones, left then right: the joints between the lower arm and
    /// the hand (in line, as Rigify's `DEF-forearm.L.001`), then the children of the
    /// lower arm or of those joints, off the way to the hand, whose names say a twist or
    /// a roll (beside the hand, as `lowerarm_twist_01_l` or `LeftForeArmTwist`).
    pub forearm_twists: [Vec<Entity>; 2],
    /// Each lower leg's twist bones, left then right, found as the forearms' are: in line
    /// between the lower leg and the foot, or beside the foot named for a twist or a
    /// roll (as `calf_twist_01_l` or `LeftLegTwist`).
    pub shin_twists: [Vec<Entity>; 2],
    /// Each upper arm's twist bones, left then right, found as the forearms' are: in line
    /// between the upper arm and the lower arm (as Rigify's `DEF-upper_arm.L.001`), or
    /// beside the lower arm named for a twist or a roll (as `upperarm_twist_01_l`).
    pub upper_arm_twists: [Vec<Entity>; 2],
    /// Each thigh's twist bones, left then right: in line between the thigh and the
    /// lower leg (as `DEF-thigh.L.001`), or beside the lower leg named for a twist or a
    /// roll (as `thigh_twist_01_l`).
    pub thigh_twists: [Vec<Entity>; 2],
}

/// Whose twist a limb's twist bones share.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum TwistOf {
    /// The limb's end's twist about the limb (the hand's about the forearm): the bones
    /// near the end carry the most of it.
    End,
    /// The limb's top joint's own twist (the upper arm's from the shoulder): the bones
    /// near the top carry the least of it.
    Top,
}

/// The limbs whose twist bones are found and wired, each from its top joint to its end
/// (the forearms to the hands, the shins to the feet, the upper arms to the lower arms,
/// the thighs to the lower legs), with whose twist they share and its name: the index of
/// each in [`HumanoidBones::twists`].
pub(super) const TWIST_LIMBS: [(HumanoidBone, HumanoidBone, TwistOf, &str); 8] = {
    use HumanoidBone as B;
    [
        (B::LeftLowerArm, B::LeftHand, TwistOf::End, "left forearm"),
        (
            B::RightLowerArm,
            B::RightHand,
            TwistOf::End,
            "right forearm",
        ),
        (B::LeftLowerLeg, B::LeftFoot, TwistOf::End, "left shin"),
        (B::RightLowerLeg, B::RightFoot, TwistOf::End, "right shin"),
        (
            B::LeftUpperArm,
            B::LeftLowerArm,
            TwistOf::Top,
            "left upper arm",
        ),
        (
            B::RightUpperArm,
            B::RightLowerArm,
            TwistOf::Top,
            "right upper arm",
        ),
        (B::LeftUpperLeg, B::LeftLowerLeg, TwistOf::Top, "left thigh"),
        (
            B::RightUpperLeg,
            B::RightLowerLeg,
            TwistOf::Top,
            "right thigh",
        ),
    ]
};

impl HumanoidBones {
    /// The twist bones of limb `limb` of [`TWIST_LIMBS`].
    pub(super) fn twists(&self, limb: usize) -> &[Entity] {
        let pairs = [
            &self.forearm_twists,
            &self.shin_twists,
            &self.upper_arm_twists,
            &self.thigh_twists,
        ];
        &pairs[limb / 2][limb % 2]
    }

    fn twists_mut(&mut self, limb: usize) -> &mut Vec<Entity> {
        let pairs = [
            &mut self.forearm_twists,
            &mut self.shin_twists,
            &mut self.upper_arm_twists,
            &mut self.thigh_twists,
        ];
        &mut pairs.into_iter().nth(limb / 2).unwrap()[limb % 2]
    }

    /// The entity of `bone`, if the rig has it.
    pub fn get(&self, bone: HumanoidBone) -> Option<Entity> {
        self.found[bone as usize]
    }

    fn set(&mut self, bone: HumanoidBone, entity: Entity) {
        self.found[bone as usize] = Some(entity);
    }

    /// The entity of a required bone (found before the rig is built).
    pub(crate) fn bone(&self, bone: HumanoidBone) -> Entity {
        self.get(bone).unwrap_or(Entity::PLACEHOLDER)
    }
}

/// Why a humanoid's bones could not be found.
#[derive(Reflect, Clone, Debug, PartialEq)]
pub enum IkHumanoidError {
    /// No joint below the character's root has a name that stands for this bone (see
    /// [`HumanoidBone::from_name`]), nor does the bone map name one.
    MissingBone(HumanoidBone),
    /// The bone map names a joint that is not below the character's root.
    NoSuchJoint {
        /// The bone.
        bone: HumanoidBone,
        /// The name given for it.
        name: String,
    },
    /// A bone is not below the bone it hangs from (a hand not below its forearm, an arm
    /// not below the spine).
    NotBelow {
        /// The bone.
        bone: HumanoidBone,
        /// The bone it should hang from.
        parent: HumanoidBone,
    },
}

impl core::fmt::Display for IkHumanoidError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            IkHumanoidError::MissingBone(bone) => write!(f, "no {bone:?} bone"),
            IkHumanoidError::NoSuchJoint { bone, name } => {
                write!(
                    f,
                    "the bone map's {bone:?} joint `{name}` is not in the rig"
                )
            }
            IkHumanoidError::NotBelow { bone, parent } => {
                write!(f, "the {bone:?} bone is not below the {parent:?} bone")
            }
        }
    }
}

/// The joints below one root, each with its depth below it.
pub(crate) struct Rig<'a, 'w, 's> {
    pub root: Entity,
    pub children: &'a Query<'w, 's, &'static Children>,
    pub names: &'a Query<'w, 's, &'static Name>,
    pub parents: &'a Query<'w, 's, &'static ChildOf>,
}

impl Rig<'_, '_, '_> {
    /// The humanoid's bones: `map`'s names first; then the hips, by name or else the
    /// joint both thighs hang from; then each other bone by name, the shallowest joint
    /// below the hips of that name (a mesh named `Head` beside the skeleton is not the
    /// head); the spine, the joints between the hips and the neck (or the head).
    pub fn find(&self, map: &[(HumanoidBone, String)]) -> Result<HumanoidBones, IkHumanoidError> {
        use HumanoidBone as B;
        let mut bones = HumanoidBones::default();
        for (bone, wanted) in map {
            let entity = self
                .children
                .iter_descendants(self.root)
                .find(|entity| {
                    self.names
                        .get(*entity)
                        .is_ok_and(|name| name.as_str() == wanted)
                })
                .ok_or_else(|| IkHumanoidError::NoSuchJoint {
                    bone: *bone,
                    name: wanted.clone(),
                })?;
            bones.set(*bone, entity);
        }
        let candidates: Vec<(HumanoidBone, usize, Entity)> = self
            .children
            .iter_descendants(self.root)
            .filter_map(|entity| {
                let bone = HumanoidBone::from_name(self.names.get(entity).ok()?)?;
                Some((bone, self.depth(entity), entity))
            })
            .collect();
        let pick = |bone: HumanoidBone, under: Option<Entity>| {
            candidates
                .iter()
                .filter(|(b, _, entity)| {
                    *b == bone && under.is_none_or(|under| self.is_below(*entity, under))
                })
                .min_by_key(|(_, depth, _)| *depth)
                .map(|(_, _, entity)| *entity)
        };
        let hips = match bones.get(B::Hips).or_else(|| pick(B::Hips, None)) {
            Some(hips) => hips,
            None => {
                let thigh = |bone| {
                    bones
                        .get(bone)
                        .or_else(|| pick(bone, None))
                        .ok_or(IkHumanoidError::MissingBone(bone))
                };
                let (left, right) = (thigh(B::LeftUpperLeg)?, thigh(B::RightUpperLeg)?);
                self.common_ancestor(left, right)
                    .ok_or(IkHumanoidError::MissingBone(B::Hips))?
            }
        };
        bones.set(B::Hips, hips);
        for bone in HumanoidBone::ALL {
            if bones.get(bone).is_none()
                && let Some(entity) = pick(bone, Some(hips))
            {
                bones.set(bone, entity);
            }
        }
        if bones.get(B::Head).is_none() {
            self.numbered_neck(&mut bones);
        }
        self.complete(&mut bones)?;
        for (limb, &(top, end, _, _)) in TWIST_LIMBS.iter().enumerate() {
            *bones.twists_mut(limb) = self.limb_twists(bones.bone(top), bones.bone(end));
        }
        Ok(bones)
    }

    /// A neck and a head numbered on from the spine, as Rigify's (`DEF-spine.004` to
    /// `DEF-spine.006`), when no name says the head: the line of joints named like the
    /// spine up from the one both upper arms hang from. The last is the head, the first
    /// the neck (unless a name says it).
    fn numbered_neck(&self, bones: &mut HumanoidBones) {
        use HumanoidBone as B;
        let (Some(left), Some(right)) = (bones.get(B::LeftUpperArm), bones.get(B::RightUpperArm))
        else {
            return;
        };
        let Some(chest) = self.common_ancestor(left, right) else {
            return;
        };
        let spine_named = |entity: Entity| {
            self.names.get(entity).is_ok_and(|name| {
                side_and_base(name)
                    .is_some_and(|(side, base)| side == Side::Center && base == "spine")
            })
        };
        let mut line = Vec::new();
        let mut joint = chest;
        loop {
            let mut next = self
                .children
                .get(joint)
                .into_iter()
                .flatten()
                .copied()
                .filter(|child| spine_named(*child));
            match (next.next(), next.next()) {
                (Some(one), None) => {
                    line.push(one);
                    joint = one;
                }
                _ => break,
            }
        }
        if let Some(&head) = line.last() {
            bones.set(B::Head, head);
            if line.len() > 1 && bones.get(B::Neck).is_none() {
                bones.set(B::Neck, line[0]);
            }
        }
    }

    /// The twist bones of the limb from `lower` to `hand` (the forearm to the hand, the
    /// upper arm to the lower arm; see [`HumanoidBones::forearm_twists`]): the joints in
    /// line, from the top down, then the bones beside.
    fn limb_twists(&self, lower: Entity, hand: Entity) -> Vec<Entity> {
        let mut line = Vec::new();
        let mut joint = self.parent(hand);
        while let Some(entity) = joint
            && entity != lower
            && entity != self.root
        {
            line.push(entity);
            joint = self.parent(entity);
        }
        line.reverse();
        let beside: Vec<Entity> = core::iter::once(&lower)
            .chain(&line)
            .flat_map(|above| self.children.get(*above).into_iter().flatten())
            .copied()
            .filter(|child| {
                *child != hand
                    && !line.contains(child)
                    && self.names.get(*child).is_ok_and(|name| {
                        words(name).any(|word| {
                            word.eq_ignore_ascii_case("twist") || word.eq_ignore_ascii_case("roll")
                        })
                    })
            })
            .collect();
        line.extend(beside);
        line
    }

    /// The spine from the structure, then the checks of what is there and hangs where.
    fn complete(&self, bones: &mut HumanoidBones) -> Result<(), IkHumanoidError> {
        use HumanoidBone as B;
        let need =
            |bones: &HumanoidBones, bone| bones.get(bone).ok_or(IkHumanoidError::MissingBone(bone));
        let hips = need(bones, B::Hips)?;
        let head = need(bones, B::Head)?;
        let top = bones.get(B::Neck).unwrap_or(head);
        let bottom = bones.get(B::Spine);
        // The joints from the neck's (or the head's) parent down to the hips' child, or to
        // the bone map's spine.
        let not_below = IkHumanoidError::NotBelow {
            bone: if bones.get(B::Neck).is_some() {
                B::Neck
            } else {
                B::Head
            },
            parent: B::Hips,
        };
        let mut spine = Vec::new();
        let mut joint = self.parent(top);
        loop {
            match joint {
                Some(entity) if entity == hips => break,
                Some(entity) if entity != self.root => {
                    spine.push(entity);
                    if Some(entity) == bottom {
                        if !self.is_below(entity, hips) {
                            return Err(not_below);
                        }
                        break;
                    }
                    joint = self.parent(entity);
                }
                _ => return Err(not_below),
            }
        }
        spine.reverse();
        if spine.is_empty() {
            return Err(IkHumanoidError::MissingBone(B::Spine));
        }
        for (bone, entity) in [B::Spine, B::Chest, B::UpperChest].into_iter().zip(&spine) {
            if bones.get(bone).is_none() {
                bones.set(bone, *entity);
            }
        }
        bones.spine = spine;
        self.check(bones)
    }

    /// Every required bone is there and hangs where it should.
    fn check(&self, bones: &HumanoidBones) -> Result<(), IkHumanoidError> {
        use HumanoidBone as B;
        for bone in HumanoidBone::ALL {
            if bone.is_required() && bones.get(bone).is_none() {
                return Err(IkHumanoidError::MissingBone(bone));
            }
        }
        let last_spine = *bones.spine.last().unwrap_or(&Entity::PLACEHOLDER);
        let below = |bone: HumanoidBone, parent: HumanoidBone, above: Entity| {
            let entity = bones.bone(bone);
            if self.is_below(entity, above) {
                Ok(())
            } else {
                Err(IkHumanoidError::NotBelow { bone, parent })
            }
        };
        let spine_bone = B::Spine;
        for (upper, lower, end, shoulder) in [
            (
                B::LeftUpperArm,
                B::LeftLowerArm,
                B::LeftHand,
                B::LeftShoulder,
            ),
            (
                B::RightUpperArm,
                B::RightLowerArm,
                B::RightHand,
                B::RightShoulder,
            ),
        ] {
            below(upper, spine_bone, bones.spine[0])?;
            below(lower, upper, bones.bone(upper))?;
            below(end, lower, bones.bone(lower))?;
            if let Some(clavicle) = bones.get(shoulder)
                && !self.is_below(bones.bone(upper), clavicle)
            {
                return Err(IkHumanoidError::NotBelow {
                    bone: upper,
                    parent: shoulder,
                });
            }
        }
        for (upper, lower, end, toes) in [
            (B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot, B::LeftToes),
            (
                B::RightUpperLeg,
                B::RightLowerLeg,
                B::RightFoot,
                B::RightToes,
            ),
        ] {
            below(upper, B::Hips, bones.bone(B::Hips))?;
            below(lower, upper, bones.bone(upper))?;
            below(end, lower, bones.bone(lower))?;
            if bones.get(toes).is_some() {
                below(toes, end, bones.bone(end))?;
            }
        }
        below(B::Head, B::Spine, last_spine)
    }

    fn parent(&self, entity: Entity) -> Option<Entity> {
        self.parents.get(entity).ok().map(ChildOf::parent)
    }

    /// The number of joints from the root down to `entity`.
    fn depth(&self, entity: Entity) -> usize {
        self.parents
            .iter_ancestors(entity)
            .take_while(|a| *a != self.root)
            .count()
    }

    /// Whether `entity` is a descendant of `above`.
    fn is_below(&self, entity: Entity, above: Entity) -> bool {
        self.parents.iter_ancestors(entity).any(|a| a == above)
    }

    /// The nearest joint both `a` and `b` hang from, below the root.
    fn common_ancestor(&self, a: Entity, b: Entity) -> Option<Entity> {
        self.parents
            .iter_ancestors(a)
            .take_while(|entity| *entity != self.root)
            .find(|entity| self.is_below(b, *entity))
    }
}
