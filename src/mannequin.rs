//! A humanoid mannequin as Bevy entities, its joints named as one of the common naming
//! schemes names them, with rest rotations far from the identity: for the tests,
//! examples and benchmarks of [`IkHumanoid`](crate::IkHumanoid).

use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_math::{Affine3A, EulerRot, Quat, Vec3};
use bevy_transform::components::Transform;

use crate::{HumanoidBone, IkHumanoidBoneName};

use HumanoidBone as B;

/// How the mannequin's joints are named.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// Mixamo's names, under an `Armature` scaled by 0.01 (centimetres), as Mixamo's
    /// glTF exports are.
    Mixamo,
    /// VRM's humanoid names; beside the skeleton, a mesh node named `Head`.
    Vrm,
    /// Blender's Rigify deform bones (`DEF-upper_arm.L` and its `.001` twist segment):
    /// the pelvis is `DEF-spine`, found as the joint both thighs hang from; the neck and
    /// the head are numbered on from the spine (`DEF-spine.004`, `DEF-spine.005`), found
    /// as the line of them above the chest.
    Rigify,
    /// Names no scheme knows (`bone_7`), given by the bone map.
    Custom,
}

/// Every scheme.
pub const SCHEMES: [Scheme; 4] = [Scheme::Mixamo, Scheme::Vrm, Scheme::Rigify, Scheme::Custom];

/// What a joint of the mannequin is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A bone of the humanoid.
    Bone(HumanoidBone),
    /// The leaf above the head.
    HeadEnd,
    /// The upper arm's second segment (Rigify's), left or right.
    Twist(bool),
    /// The index finger's first joint, left or right.
    Finger(bool),
}

/// One joint of the mannequin: what it is, its parent (an index into the table), and its
/// rest position in the character's frame, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joint {
    /// What it is.
    pub kind: Kind,
    /// Its parent's index in the table, or `None` for the hips.
    pub parent: Option<usize>,
    /// Its rest position in the character's frame.
    pub position: Vec3,
}

/// The mannequin's joints, parents first: facing +Z with its left at +X, hips at 1 m, the
/// arms out in a T with the elbows bent 10 degrees forward, the knees a little forward.
pub fn table(scheme: Scheme) -> Vec<Joint> {
    let mut joints = Vec::new();
    let mut add = |kind, parent, position: Vec3| {
        joints.push(Joint {
            kind,
            parent,
            position,
        });
        joints.len() - 1
    };
    let bone = Kind::Bone;
    let hips = add(bone(B::Hips), None, Vec3::new(0.0, 1.0, 0.0));
    let spine = add(bone(B::Spine), Some(hips), Vec3::new(0.0, 1.1, -0.01));
    let chest = add(bone(B::Chest), Some(spine), Vec3::new(0.0, 1.25, -0.02));
    let upper_chest = add(bone(B::UpperChest), Some(chest), Vec3::new(0.0, 1.4, -0.02));
    let neck = add(bone(B::Neck), Some(upper_chest), Vec3::new(0.0, 1.55, 0.0));
    let head = add(bone(B::Head), Some(neck), Vec3::new(0.0, 1.65, 0.02));
    add(Kind::HeadEnd, Some(head), Vec3::new(0.0, 1.85, 0.02));
    for left in [true, false] {
        let side = |l, r| if left { l } else { r };
        let x = |x: f32| if left { x } else { -x };
        let bent = 10f32.to_radians();
        let elbow = Vec3::new(x(0.45), 1.45, -0.02);
        let wrist = elbow + Vec3::new(x(0.26 * bent.cos()), 0.0, 0.26 * bent.sin());
        let shoulder = add(
            bone(side(B::LeftShoulder, B::RightShoulder)),
            Some(upper_chest),
            Vec3::new(x(0.05), 1.47, -0.02),
        );
        let upper_arm = add(
            bone(side(B::LeftUpperArm, B::RightUpperArm)),
            Some(shoulder),
            Vec3::new(x(0.17), 1.45, -0.02),
        );
        // Rigify splits the upper arm into two deform bones.
        let above_elbow = if scheme == Scheme::Rigify {
            add(
                Kind::Twist(left),
                Some(upper_arm),
                Vec3::new(x(0.31), 1.45, -0.02),
            )
        } else {
            upper_arm
        };
        let lower_arm = add(
            bone(side(B::LeftLowerArm, B::RightLowerArm)),
            Some(above_elbow),
            elbow,
        );
        let hand = add(
            bone(side(B::LeftHand, B::RightHand)),
            Some(lower_arm),
            wrist,
        );
        add(
            Kind::Finger(left),
            Some(hand),
            wrist + Vec3::new(x(0.08), 0.0, 0.01),
        );
        let upper_leg = add(
            bone(side(B::LeftUpperLeg, B::RightUpperLeg)),
            Some(hips),
            Vec3::new(x(0.1), 0.95, 0.0),
        );
        let lower_leg = add(
            bone(side(B::LeftLowerLeg, B::RightLowerLeg)),
            Some(upper_leg),
            Vec3::new(x(0.1), 0.52, 0.02),
        );
        let foot = add(
            bone(side(B::LeftFoot, B::RightFoot)),
            Some(lower_leg),
            Vec3::new(x(0.1), 0.08, 0.0),
        );
        add(
            bone(side(B::LeftToes, B::RightToes)),
            Some(foot),
            Vec3::new(x(0.1), 0.02, 0.14),
        );
    }
    joints
}

/// The name of joint `index` (of `kind`) in `scheme`.
pub fn name(scheme: Scheme, index: usize, kind: Kind) -> String {
    let bone_name = |bone: HumanoidBone| -> [&str; 3] {
        match bone {
            B::Hips => ["Hips", "hips", "DEF-spine"],
            B::Spine => ["Spine", "spine", "DEF-spine.001"],
            B::Chest => ["Spine1", "chest", "DEF-spine.002"],
            B::UpperChest => ["Spine2", "upperChest", "DEF-spine.003"],
            B::Neck => ["Neck", "neck", "DEF-spine.004"],
            B::Head => ["Head", "head", "DEF-spine.005"],
            B::LeftShoulder => ["LeftShoulder", "leftShoulder", "DEF-shoulder.L"],
            B::LeftUpperArm => ["LeftArm", "leftUpperArm", "DEF-upper_arm.L"],
            B::LeftLowerArm => ["LeftForeArm", "leftLowerArm", "DEF-forearm.L"],
            B::LeftHand => ["LeftHand", "leftHand", "DEF-hand.L"],
            B::RightShoulder => ["RightShoulder", "rightShoulder", "DEF-shoulder.R"],
            B::RightUpperArm => ["RightArm", "rightUpperArm", "DEF-upper_arm.R"],
            B::RightLowerArm => ["RightForeArm", "rightLowerArm", "DEF-forearm.R"],
            B::RightHand => ["RightHand", "rightHand", "DEF-hand.R"],
            B::LeftUpperLeg => ["LeftUpLeg", "leftUpperLeg", "DEF-thigh.L"],
            B::LeftLowerLeg => ["LeftLeg", "leftLowerLeg", "DEF-shin.L"],
            B::LeftFoot => ["LeftFoot", "leftFoot", "DEF-foot.L"],
            B::LeftToes => ["LeftToeBase", "leftToes", "DEF-toe.L"],
            B::RightUpperLeg => ["RightUpLeg", "rightUpperLeg", "DEF-thigh.R"],
            B::RightLowerLeg => ["RightLeg", "rightLowerLeg", "DEF-shin.R"],
            B::RightFoot => ["RightFoot", "rightFoot", "DEF-foot.R"],
            B::RightToes => ["RightToeBase", "rightToes", "DEF-toe.R"],
        }
    };
    let names: [String; 3] = match kind {
        Kind::Bone(bone) => bone_name(bone).map(str::to_owned),
        Kind::HeadEnd => ["HeadTop_End", "head_end", "DEF-spine.005.end"].map(str::to_owned),
        Kind::Twist(left) => {
            let side = if left { "L" } else { "R" };
            ["-".into(), "-".into(), format!("DEF-upper_arm.{side}.001")]
        }
        Kind::Finger(left) => {
            let (side, s) = if left { ("Left", "L") } else { ("Right", "R") };
            [
                format!("{side}HandIndex1"),
                format!("{}IndexProximal", side.to_lowercase()),
                format!("DEF-f_index.01.{s}"),
            ]
        }
    };
    match scheme {
        Scheme::Mixamo => format!("mixamorig:{}", names[0]),
        Scheme::Vrm => names[1].clone(),
        Scheme::Rigify => names[2].clone(),
        Scheme::Custom => format!("bone_{index}"),
    }
}

/// A rest rotation for joint `index`, different for each joint and far from the
/// identity (as a rig exported from Blender or Maya has).
pub fn rest_rotation(index: usize) -> Quat {
    let i = index as f32;
    Quat::from_euler(
        EulerRot::XYZ,
        (i * 1.3).sin(),
        (i * 0.7).cos(),
        (i * 2.1).sin() * 0.5,
    )
}

/// A spawned mannequin: its joints as the [`table`] lists them.
#[derive(Clone, Debug)]
pub struct Mannequin {
    /// How its joints are named.
    pub scheme: Scheme,
    /// The joints' entities, in the table's order.
    pub joints: Vec<Entity>,
    /// The table it was spawned from.
    pub table: Vec<Joint>,
}

impl Mannequin {
    /// The index in the table of `bone`.
    fn index(&self, bone: HumanoidBone) -> usize {
        self.table
            .iter()
            .position(|joint| joint.kind == Kind::Bone(bone))
            .unwrap_or(0)
    }

    /// The entity of `bone`.
    pub fn bone(&self, bone: HumanoidBone) -> Entity {
        self.joints[self.index(bone)]
    }

    /// The rest position of `bone`, in the character's frame.
    pub fn rest(&self, bone: HumanoidBone) -> Vec3 {
        self.table[self.index(bone)].position
    }

    /// The bone map this mannequin needs: every bone, for [`Scheme::Custom`]; none
    /// otherwise.
    pub fn bone_map(&self) -> Vec<IkHumanoidBoneName> {
        if self.scheme != Scheme::Custom {
            return Vec::new();
        }
        self.table
            .iter()
            .enumerate()
            .filter_map(|(index, joint)| match joint.kind {
                Kind::Bone(bone) => Some(IkHumanoidBoneName::new(
                    bone,
                    name(self.scheme, index, joint.kind),
                )),
                _ => None,
            })
            .collect()
    }
}

/// Spawns the mannequin below `character` (its root, standing at the origin of its
/// frame). Mixamo's skeleton is in centimetres under an `Armature` scaled by 0.01, as
/// Mixamo's glTF exports are; VRM's has a mesh node named `Head` beside it.
pub fn spawn_mannequin(commands: &mut Commands, character: Entity, scheme: Scheme) -> Mannequin {
    let table = table(scheme);
    let (armature, scale) = if scheme == Scheme::Mixamo {
        let armature = commands
            .spawn((
                Name::new("Armature"),
                Transform::from_scale(Vec3::splat(0.01)),
                ChildOf(character),
            ))
            .id();
        (armature, 0.01)
    } else {
        (character, 1.0)
    };
    if scheme == Scheme::Vrm {
        commands.spawn((
            Name::new("Head"),
            Transform::from_xyz(0.0, 1.7, 0.0),
            ChildOf(character),
        ));
    }
    let mut joints = Vec::new();
    let mut frames: Vec<Affine3A> = Vec::new();
    for (index, joint) in table.iter().enumerate() {
        let (parent, parent_frame) = match joint.parent {
            Some(parent) => (joints[parent], frames[parent]),
            None => (armature, Affine3A::from_scale(Vec3::splat(scale))),
        };
        let translation = parent_frame.inverse().transform_point3(joint.position);
        let local = Transform::from_translation(translation).with_rotation(rest_rotation(index));
        frames.push(parent_frame * local.compute_affine());
        let entity = commands
            .spawn((
                Name::new(name(scheme, index, joint.kind)),
                local,
                ChildOf(parent),
            ))
            .id();
        joints.push(entity);
    }
    Mannequin {
        scheme,
        joints,
        table,
    }
}
