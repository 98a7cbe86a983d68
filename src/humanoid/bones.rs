//! A humanoid's bones: which bone a name means in the common naming schemes, and the
//! bones found below a character's root.

use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_reflect::prelude::*;

/// A bone of a humanoid, by the VRM humanoid's names.
#[derive(Reflect, Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[reflect(Debug, PartialEq)]
pub enum HumanoidBone {
    /// The pelvis, above both legs and the spine.
    Hips,
    /// The first spine bone above the hips.
    Spine,
    /// The second spine bone (optional).
    Chest,
    /// The third spine bone (optional).
    UpperChest,
    /// The neck (optional).
    Neck,
    /// The head.
    Head,
    /// The left clavicle (optional).
    LeftShoulder,
    /// The left upper arm.
    LeftUpperArm,
    /// The left forearm.
    LeftLowerArm,
    /// The left hand (the wrist joint).
    LeftHand,
    /// The right clavicle (optional).
    RightShoulder,
    /// The right upper arm.
    RightUpperArm,
    /// The right forearm.
    RightLowerArm,
    /// The right hand (the wrist joint).
    RightHand,
    /// The left thigh.
    LeftUpperLeg,
    /// The left shin.
    LeftLowerLeg,
    /// The left foot (the ankle joint).
    LeftFoot,
    /// The left toes (optional).
    LeftToes,
    /// The right thigh.
    RightUpperLeg,
    /// The right shin.
    RightLowerLeg,
    /// The right foot (the ankle joint).
    RightFoot,
    /// The right toes (optional).
    RightToes,
}

impl HumanoidBone {
    /// Every bone, in this order (the hips first, the right toes last).
    pub const ALL: [HumanoidBone; 22] = [
        HumanoidBone::Hips,
        HumanoidBone::Spine,
        HumanoidBone::Chest,
        HumanoidBone::UpperChest,
        HumanoidBone::Neck,
        HumanoidBone::Head,
        HumanoidBone::LeftShoulder,
        HumanoidBone::LeftUpperArm,
        HumanoidBone::LeftLowerArm,
        HumanoidBone::LeftHand,
        HumanoidBone::RightShoulder,
        HumanoidBone::RightUpperArm,
        HumanoidBone::RightLowerArm,
        HumanoidBone::RightHand,
        HumanoidBone::LeftUpperLeg,
        HumanoidBone::LeftLowerLeg,
        HumanoidBone::LeftFoot,
        HumanoidBone::LeftToes,
        HumanoidBone::RightUpperLeg,
        HumanoidBone::RightLowerLeg,
        HumanoidBone::RightFoot,
        HumanoidBone::RightToes,
    ];

    /// Whether the full-body rig needs this bone (VRM 1.0's required bones); the others
    /// are used when present.
    pub const fn is_required(self) -> bool {
        !matches!(
            self,
            HumanoidBone::Chest
                | HumanoidBone::UpperChest
                | HumanoidBone::Neck
                | HumanoidBone::LeftShoulder
                | HumanoidBone::RightShoulder
                | HumanoidBone::LeftToes
                | HumanoidBone::RightToes
        )
    }

    /// The bone a joint's name stands for in the common naming schemes, or `None`:
    ///
    /// - Mixamo: `mixamorig:Hips`, `mixamorig:LeftArm` (the upper arm),
    ///   `mixamorig:LeftForeArm`, `mixamorig:LeftUpLeg`, `mixamorig:LeftLeg` (the shin),
    ///   `mixamorig:LeftToeBase`;
    /// - VRM and Unity: `hips`, `leftUpperArm`, `LeftLowerLeg`, `leftToes`, also VRoid's
    ///   `J_Bip_L_UpperArm`;
    /// - Blender and Unreal: the side as `.L`, `_L`, `-l`, ` L`, `L_` or `Left`
    ///   (`upper_arm.L`, `forearm.L`, `thigh_l`, `calf_l`, `clavicle_l`, `ball_l`).
    ///
    /// Case, separators, a namespace (`name:` or `name|`) and numbers (`neck_01`) do not
    /// matter. Names with `twist`, `roll`, `end`, `ik` and the like are not bones of the
    /// humanoid (twist bones, leaf markers, IK helpers). The spine bones are not named
    /// here: they are the joints between the hips and the neck (see [`IkHumanoid`]).
    ///
    /// ```
    /// use bevy_jacobian_ik::HumanoidBone;
    ///
    /// assert_eq!(HumanoidBone::from_name("mixamorig:LeftUpLeg"), Some(HumanoidBone::LeftUpperLeg));
    /// assert_eq!(HumanoidBone::from_name("rightLowerArm"), Some(HumanoidBone::RightLowerArm));
    /// assert_eq!(HumanoidBone::from_name("forearm.L"), Some(HumanoidBone::LeftLowerArm));
    /// assert_eq!(HumanoidBone::from_name("upperarm_twist_01_l"), None);
    /// ```
    ///
    /// [`IkHumanoid`]: crate::IkHumanoid
    pub fn from_name(name: &str) -> Option<HumanoidBone> {
        let (side, base) = side_and_base(name)?;
        let part = Part::from_base(&base)?;
        part.bone(side)
    }
}

/// Left or right, or neither.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    Center,
    Left,
    Right,
}

/// A bone without its side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Part {
    Hips,
    Neck,
    Head,
    Shoulder,
    UpperArm,
    LowerArm,
    Hand,
    /// `hip` is the pelvis alone, the thigh with a side.
    Hip,
    UpperLeg,
    LowerLeg,
    Foot,
    Toes,
}

impl Part {
    fn from_base(base: &str) -> Option<Part> {
        Some(match base {
            "hips" | "pelvis" => Part::Hips,
            "hip" => Part::Hip,
            "neck" => Part::Neck,
            "head" => Part::Head,
            "shoulder" | "clavicle" | "collar" | "collarbone" => Part::Shoulder,
            "upperarm" | "arm" | "uparm" => Part::UpperArm,
            "lowerarm" | "forearm" | "lowarm" | "elbow" => Part::LowerArm,
            "hand" | "wrist" => Part::Hand,
            "upperleg" | "upleg" | "thigh" => Part::UpperLeg,
            "lowerleg" | "leg" | "lowleg" | "calf" | "shin" | "knee" => Part::LowerLeg,
            "foot" | "ankle" => Part::Foot,
            "toes" | "toe" | "toebase" | "ball" => Part::Toes,
            _ => return None,
        })
    }

    fn bone(self, side: Side) -> Option<HumanoidBone> {
        use HumanoidBone as B;
        let sided = |left, right| match side {
            Side::Left => Some(left),
            Side::Right => Some(right),
            Side::Center => None,
        };
        match self {
            Part::Hips | Part::Neck | Part::Head | Part::Hip if side != Side::Center => {
                if self == Part::Hip {
                    sided(B::LeftUpperLeg, B::RightUpperLeg)
                } else {
                    None
                }
            }
            Part::Hips | Part::Hip => Some(B::Hips),
            Part::Neck => Some(B::Neck),
            Part::Head => Some(B::Head),
            Part::Shoulder => sided(B::LeftShoulder, B::RightShoulder),
            Part::UpperArm => sided(B::LeftUpperArm, B::RightUpperArm),
            Part::LowerArm => sided(B::LeftLowerArm, B::RightLowerArm),
            Part::Hand => sided(B::LeftHand, B::RightHand),
            Part::UpperLeg => sided(B::LeftUpperLeg, B::RightUpperLeg),
            Part::LowerLeg => sided(B::LeftLowerLeg, B::RightLowerLeg),
            Part::Foot => sided(B::LeftFoot, B::RightFoot),
            Part::Toes => sided(B::LeftToes, B::RightToes),
        }
    }
}

/// Words that make a name something other than a humanoid's bone.
const NOT_A_BONE: [&str; 17] = [
    "twist", "roll", "end", "top", "tip", "nub", "ik", "fk", "ctrl", "control", "pole", "target",
    "mch", "org", "socket", "helper", "null",
];

/// Words that say nothing about the bone (rig prefixes).
const NOISE: [&str; 9] = [
    "def",
    "mixamorig",
    "bip",
    "j",
    "c",
    "armature",
    "bone",
    "jnt",
    "joint",
];

/// The side of a name and what is left of it, lower case and without separators or
/// numbers, or `None` for a name that cannot be a bone (or says both sides).
fn side_and_base(name: &str) -> Option<(Side, String)> {
    let name = name.rsplit([':', '|']).next().unwrap_or(name);
    let mut side = Side::Center;
    let mut base = String::new();
    for word in words(name) {
        let word = word.to_ascii_lowercase();
        let this = match word.as_str() {
            "l" | "left" => Side::Left,
            "r" | "right" => Side::Right,
            _ => Side::Center,
        };
        if this != Side::Center {
            if side != Side::Center && side != this {
                return None;
            }
            side = this;
            continue;
        }
        if NOT_A_BONE.contains(&word.as_str()) {
            return None;
        }
        if NOISE.contains(&word.as_str()) || word.bytes().all(|b| b.is_ascii_digit()) {
            continue;
        }
        base.push_str(&word);
    }
    Some((side, base))
}

/// The words of a name: split at separators, between a lower-case letter and an upper-case
/// one (`LeftUpLeg`), before the last capital of a run of capitals followed by a lower-case
/// letter (`LUpperArm`), and between letters and digits (`Spine1`).
fn words(name: &str) -> impl Iterator<Item = &str> {
    let bytes = name.as_bytes();
    let mut start = 0;
    let mut cuts = Vec::new();
    for i in 0..bytes.len() {
        let c = bytes[i];
        if !c.is_ascii_alphanumeric() {
            cuts.push((start, i));
            start = i + 1;
            continue;
        }
        if i > start {
            let p = bytes[i - 1];
            let next_lower = bytes.get(i + 1).is_some_and(u8::is_ascii_lowercase);
            let boundary = (p.is_ascii_lowercase() && c.is_ascii_uppercase())
                || (p.is_ascii_uppercase() && c.is_ascii_uppercase() && next_lower)
                || (p.is_ascii_digit() != c.is_ascii_digit());
            if boundary {
                cuts.push((start, i));
                start = i;
            }
        }
    }
    cuts.push((start, bytes.len()));
    cuts.into_iter()
        .filter(|(from, to)| to > from)
        .map(move |(from, to)| &name[from..to])
}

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
}

impl HumanoidBones {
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
        for (side, (lower, hand)) in [
            (B::LeftLowerArm, B::LeftHand),
            (B::RightLowerArm, B::RightHand),
        ]
        .into_iter()
        .enumerate()
        {
            bones.forearm_twists[side] = self.forearm_twists(bones.bone(lower), bones.bone(hand));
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

    /// The twist bones of the forearm from `lower` to `hand` (see
    /// [`HumanoidBones::forearm_twists`]).
    fn forearm_twists(&self, lower: Entity, hand: Entity) -> Vec<Entity> {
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

#[cfg(test)]
mod tests {
    use super::HumanoidBone as B;
    use super::*;

    #[test]
    fn names_in_the_common_schemes() {
        let cases = [
            ("mixamorig:Hips", Some(B::Hips)),
            ("mixamorig:LeftArm", Some(B::LeftUpperArm)),
            ("mixamorig:RightForeArm", Some(B::RightLowerArm)),
            ("mixamorig:LeftUpLeg", Some(B::LeftUpperLeg)),
            ("mixamorig:LeftLeg", Some(B::LeftLowerLeg)),
            ("mixamorig:RightToeBase", Some(B::RightToes)),
            ("mixamorig:LeftHandIndex1", None),
            ("mixamorig:HeadTop_End", None),
            ("leftUpperArm", Some(B::LeftUpperArm)),
            ("rightLowerLeg", Some(B::RightLowerLeg)),
            ("upperChest", None),
            ("J_Bip_L_UpperArm", Some(B::LeftUpperArm)),
            ("J_Bip_C_Neck", Some(B::Neck)),
            ("upper_arm.L", Some(B::LeftUpperArm)),
            ("forearm.R", Some(B::RightLowerArm)),
            ("thigh_l", Some(B::LeftUpperLeg)),
            ("calf_r", Some(B::RightLowerLeg)),
            ("clavicle_l", Some(B::LeftShoulder)),
            ("neck_01", Some(B::Neck)),
            ("Bip01 L UpperArm", Some(B::LeftUpperArm)),
            ("LUpperArm", Some(B::LeftUpperArm)),
            ("Hand-L", Some(B::LeftHand)),
            ("Left Foot", Some(B::LeftFoot)),
            ("ik_hand_l", None),
            ("upperarm_twist_01_l", None),
            ("Hip.L", Some(B::LeftUpperLeg)),
            ("Hip", Some(B::Hips)),
            ("Left_Right_Hand", None),
        ];
        for (name, bone) in cases {
            assert_eq!(HumanoidBone::from_name(name), bone, "{name}");
        }
    }

    #[test]
    fn the_order_of_all_is_the_enums() {
        for (index, bone) in HumanoidBone::ALL.into_iter().enumerate() {
            assert_eq!(bone as usize, index);
        }
    }
}
