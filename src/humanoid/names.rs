//! Which humanoid bone a joint's name means in the common naming schemes.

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
pub(super) enum Side {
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
pub(super) fn side_and_base(name: &str) -> Option<(Side, String)> {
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
pub(super) fn words(name: &str) -> impl Iterator<Item = &str> {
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
