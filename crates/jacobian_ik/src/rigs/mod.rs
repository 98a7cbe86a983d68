//! Ready-made rigs: the Kyle-like humanoid of the CAV coursework's Scene1, and helpers to
//! draw reproducible random reachable targets for tests and benchmarks.
//!
//! Coordinates are Bevy's: +Y up, metres, feet at `y = 0`, the robot facing +Z, so its
//! right hand is at -X.

use glam::{Affine3A, Quat, Vec3};

use crate::{Chain, Joint, JointModel, Skeleton};

/// One joint of the Kyle-like skeleton: its name, its parent's name (`None` for the
/// root, which hangs under the robot entity) and its world position in the rest pose
/// (an A-pose with identity rotations).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SkeletonJoint {
    /// The joint's name, as in Unity's Robot Kyle.
    pub name: &'static str,
    /// The parent joint's name.
    pub parent: Option<&'static str>,
    /// Rest world position in metres.
    pub rest_position: Vec3,
}

const fn joint(name: &'static str, parent: &'static str, x: f32, y: f32, z: f32) -> SkeletonJoint {
    SkeletonJoint {
        name,
        parent: Some(parent),
        rest_position: Vec3::new(x, y, z),
    }
}

/// The Kyle-like skeleton, parents before children. The left side mirrors the right
/// (x negated).
pub const KYLE_SKELETON: &[SkeletonJoint] = &[
    SkeletonJoint {
        name: "Root",
        parent: None,
        rest_position: Vec3::new(0.00, 1.06, 0.04),
    },
    joint("Hip", "Root", 0.00, 1.03, 0.04),
    joint("Left_Thigh_Joint_01", "Hip", 0.07, 0.91, 0.05),
    joint(
        "Left_Knee_Joint_01",
        "Left_Thigh_Joint_01",
        0.14,
        0.54,
        -0.01,
    ),
    joint(
        "Left_Ankle_Joint_01",
        "Left_Knee_Joint_01",
        0.14,
        0.11,
        -0.06,
    ),
    joint("Left_Toe_Joint_01", "Left_Ankle_Joint_01", 0.14, 0.03, 0.05),
    joint("Right_Thigh_Joint_01", "Hip", -0.07, 0.91, 0.05),
    joint(
        "Right_Knee_Joint_01",
        "Right_Thigh_Joint_01",
        -0.14,
        0.54,
        -0.01,
    ),
    joint(
        "Right_Ankle_Joint_01",
        "Right_Knee_Joint_01",
        -0.14,
        0.11,
        -0.06,
    ),
    joint(
        "Right_Toe_Joint_01",
        "Right_Ankle_Joint_01",
        -0.14,
        0.03,
        0.05,
    ),
    joint("Ribs", "Root", 0.00, 1.14, 0.03),
    joint("Neck", "Ribs", 0.00, 1.54, -0.01),
    joint("Head", "Neck", 0.00, 1.61, 0.01),
    joint("Left_Shoulder_Joint_01", "Ribs", 0.13, 1.39, -0.01),
    joint(
        "Left_Upper_Arm_Joint_01",
        "Left_Shoulder_Joint_01",
        0.19,
        1.39,
        -0.03,
    ),
    joint(
        "Left_Forearm_Joint_01",
        "Left_Upper_Arm_Joint_01",
        0.36,
        1.22,
        -0.09,
    ),
    joint(
        "Left_Wrist_Joint_01",
        "Left_Forearm_Joint_01",
        0.53,
        0.97,
        -0.05,
    ),
    joint(
        "Left_Index_Finger_Joint_01a",
        "Left_Wrist_Joint_01",
        0.58,
        0.92,
        -0.02,
    ),
    joint(
        "Left_Index_Finger_Joint_01b",
        "Left_Index_Finger_Joint_01a",
        0.61,
        0.89,
        -0.02,
    ),
    joint(
        "Left_Index_Finger_Joint_01c",
        "Left_Index_Finger_Joint_01b",
        0.62,
        0.87,
        -0.02,
    ),
    joint(
        "Left_Middle_Finger_Joint_01a",
        "Left_Wrist_Joint_01",
        0.59,
        0.92,
        -0.04,
    ),
    joint(
        "Left_Middle_Finger_Joint_01b",
        "Left_Middle_Finger_Joint_01a",
        0.61,
        0.89,
        -0.04,
    ),
    joint(
        "Left_Middle_Finger_Joint_01c",
        "Left_Middle_Finger_Joint_01b",
        0.62,
        0.87,
        -0.04,
    ),
    joint(
        "Left_Ring_Finger_Joint_01a",
        "Left_Wrist_Joint_01",
        0.59,
        0.92,
        -0.06,
    ),
    joint(
        "Left_Ring_Finger_Joint_01b",
        "Left_Ring_Finger_Joint_01a",
        0.61,
        0.89,
        -0.06,
    ),
    joint(
        "Left_Ring_Finger_Joint_01c",
        "Left_Ring_Finger_Joint_01b",
        0.62,
        0.87,
        -0.06,
    ),
    joint(
        "Left_Pinky_Finger_Joint_01a",
        "Left_Wrist_Joint_01",
        0.59,
        0.92,
        -0.08,
    ),
    joint(
        "Left_Pinky_Finger_Joint_01b",
        "Left_Pinky_Finger_Joint_01a",
        0.60,
        0.90,
        -0.08,
    ),
    joint(
        "Left_Pinky_Finger_Joint_01c",
        "Left_Pinky_Finger_Joint_01b",
        0.61,
        0.88,
        -0.08,
    ),
    joint(
        "Left_Thumb_Joint_01a",
        "Left_Wrist_Joint_01",
        0.56,
        0.93,
        0.00,
    ),
    joint(
        "Left_Thumb_Joint_01b",
        "Left_Thumb_Joint_01a",
        0.57,
        0.91,
        0.02,
    ),
    joint("Right_Shoulder_Joint_01", "Ribs", -0.13, 1.39, -0.01),
    joint(
        "Right_Upper_Arm_Joint_01",
        "Right_Shoulder_Joint_01",
        -0.19,
        1.39,
        -0.03,
    ),
    joint(
        "Right_Forearm_Joint_01",
        "Right_Upper_Arm_Joint_01",
        -0.36,
        1.22,
        -0.09,
    ),
    joint(
        "Right_Wrist_Joint_01",
        "Right_Forearm_Joint_01",
        -0.53,
        0.97,
        -0.05,
    ),
    joint(
        "Right_Index_Finger_Joint_01a",
        "Right_Wrist_Joint_01",
        -0.58,
        0.92,
        -0.02,
    ),
    joint(
        "Right_Index_Finger_Joint_01b",
        "Right_Index_Finger_Joint_01a",
        -0.61,
        0.89,
        -0.02,
    ),
    joint(
        "Right_Index_Finger_Joint_01c",
        "Right_Index_Finger_Joint_01b",
        -0.62,
        0.87,
        -0.02,
    ),
    joint(
        "Right_Middle_Finger_Joint_01a",
        "Right_Wrist_Joint_01",
        -0.59,
        0.92,
        -0.04,
    ),
    joint(
        "Right_Middle_Finger_Joint_01b",
        "Right_Middle_Finger_Joint_01a",
        -0.61,
        0.89,
        -0.04,
    ),
    joint(
        "Right_Middle_Finger_Joint_01c",
        "Right_Middle_Finger_Joint_01b",
        -0.62,
        0.87,
        -0.04,
    ),
    joint(
        "Right_Ring_Finger_Joint_01a",
        "Right_Wrist_Joint_01",
        -0.59,
        0.92,
        -0.06,
    ),
    joint(
        "Right_Ring_Finger_Joint_01b",
        "Right_Ring_Finger_Joint_01a",
        -0.61,
        0.89,
        -0.06,
    ),
    joint(
        "Right_Ring_Finger_Joint_01c",
        "Right_Ring_Finger_Joint_01b",
        -0.62,
        0.87,
        -0.06,
    ),
    joint(
        "Right_Pinky_Finger_Joint_01a",
        "Right_Wrist_Joint_01",
        -0.59,
        0.92,
        -0.08,
    ),
    joint(
        "Right_Pinky_Finger_Joint_01b",
        "Right_Pinky_Finger_Joint_01a",
        -0.60,
        0.90,
        -0.08,
    ),
    joint(
        "Right_Pinky_Finger_Joint_01c",
        "Right_Pinky_Finger_Joint_01b",
        -0.61,
        0.88,
        -0.08,
    ),
    joint(
        "Right_Thumb_Joint_01a",
        "Right_Wrist_Joint_01",
        -0.56,
        0.93,
        0.00,
    ),
    joint(
        "Right_Thumb_Joint_01b",
        "Right_Thumb_Joint_01a",
        -0.57,
        0.91,
        0.02,
    ),
];

/// The IK chain of Scene1: the right wrist and its two ancestors.
pub const KYLE_RIGHT_ARM: [&str; 3] = [
    "Right_Upper_Arm_Joint_01",
    "Right_Forearm_Joint_01",
    "Right_Wrist_Joint_01",
];
/// The FK chain of Scene1: shoulder, elbow and wrist of the left arm.
pub const KYLE_LEFT_ARM: [&str; 3] = [
    "Left_Upper_Arm_Joint_01",
    "Left_Forearm_Joint_01",
    "Left_Wrist_Joint_01",
];
/// The right arm's end effector: the middle finger's last segment.
pub const KYLE_RIGHT_EFFECTOR: &str = "Right_Middle_Finger_Joint_01c";
/// The left arm's end effector (for the second target): the middle finger's last
/// segment.
pub const KYLE_LEFT_EFFECTOR: &str = "Left_Middle_Finger_Joint_01c";
/// Length of the middle finger's last segment beyond its joint, in metres.
pub const FINGER_TIP_LENGTH: f32 = 0.02;

/// Looks a joint of [`KYLE_SKELETON`] up by name.
pub fn kyle_joint(name: &str) -> Option<&'static SkeletonJoint> {
    KYLE_SKELETON.iter().find(|j| j.name == name)
}

/// Rest position of a named joint (panics on a name not in the table: for the constants
/// above).
fn rest(name: &str) -> Vec3 {
    kyle_joint(name)
        .unwrap_or_else(|| panic!("{name} is not a Kyle joint"))
        .rest_position
}

/// The fingertip offset in the frame of `Right_Middle_Finger_Joint_01c` (rest rotations
/// are identity, so it is the world direction of the last finger segment).
pub fn kyle_right_finger_tip_offset() -> Vec3 {
    let b = rest("Right_Middle_Finger_Joint_01b");
    let c = rest(KYLE_RIGHT_EFFECTOR);
    (c - b).normalize() * FINGER_TIP_LENGTH
}

/// Scene1's IK chain in the rest pose: upper arm, forearm and wrist of the right arm,
/// with the effector at the middle fingertip, all joints of the given model.
pub fn kyle_right_arm(model: JointModel) -> Skeleton {
    let shoulder = rest("Right_Shoulder_Joint_01");
    let wrist = rest(KYLE_RIGHT_ARM[2]);
    let effector = rest(KYLE_RIGHT_EFFECTOR) - wrist + kyle_right_finger_tip_offset();
    let mut chain = Chain::new(Affine3A::from_translation(shoulder), effector);
    let mut previous = shoulder;
    for name in KYLE_RIGHT_ARM {
        let position = rest(name);
        chain = chain.with_joint(Joint::new(position - previous, model));
        previous = position;
    }
    chain.build()
}

/// Both arms of the Kyle-like robot as one [`Skeleton`]: upper arm, forearm and wrist of
/// each side, with effector 0 at the right middle fingertip and effector 1 at the left.
/// With `spine`, both arms hang under a ball joint at `Ribs` (joint 0), which both
/// effectors share; the shoulder bones between it and the arms do not move. Without,
/// each arm is a root on its shoulder and the arms share no joint.
pub fn kyle_arms_tree(model: JointModel, spine: bool) -> Skeleton {
    let mut tree = Skeleton::default();
    let ribs = rest("Ribs");
    let spine_joint = spine.then(|| {
        tree.add_root(
            Affine3A::from_translation(rest("Root")),
            Joint::new(ribs - rest("Root"), JointModel::Ball),
        )
    });
    for (names, effector, finger) in [
        (
            KYLE_RIGHT_ARM,
            KYLE_RIGHT_EFFECTOR,
            "Right_Middle_Finger_Joint_01b",
        ),
        (
            KYLE_LEFT_ARM,
            KYLE_LEFT_EFFECTOR,
            "Left_Middle_Finger_Joint_01b",
        ),
    ] {
        let shoulder = rest(
            kyle_joint(names[0])
                .and_then(|j| j.parent)
                .unwrap_or("Ribs"),
        );
        let mut previous = shoulder;
        let mut parent = None;
        for name in names {
            let position = rest(name);
            let joint = Joint::new(position - previous, model);
            parent = Some(match (parent, spine_joint) {
                (Some(parent), _) => tree.add_joint(parent, joint),
                (None, Some(spine)) => {
                    tree.add_joint_in(spine, Affine3A::from_translation(shoulder - ribs), joint)
                }
                (None, None) => tree.add_root(Affine3A::from_translation(shoulder), joint),
            });
            previous = position;
        }
        let tip = (rest(effector) - rest(finger)).normalize() * FINGER_TIP_LENGTH;
        let offset = rest(effector) - previous + tip;
        tree.add_effector(parent.unwrap_or_default(), offset);
    }
    tree
}

/// A 7-joint hinge arm shaped like a common 7-DOF manipulator (base yaw; shoulder
/// pitch; upper-arm roll; elbow; forearm roll; wrist pitch; flange roll), links of 0.34,
/// 0.40, 0.40 and 0.126 m, standing on the origin. Its home pose bends the shoulder,
/// elbow and wrist (a straight arm is singular), as robots' ready poses do.
pub fn seven_joint_arm() -> Skeleton {
    let hinge = |axis: Vec3| JointModel::Hinge { axis };
    let bent = |angle: f32| Quat::from_rotation_z(angle);
    Chain::new(Affine3A::IDENTITY, Vec3::new(0.0, 0.126, 0.0))
        .with_joint(Joint::new(Vec3::ZERO, hinge(Vec3::Y)))
        .with_joint(Joint::new(Vec3::new(0.0, 0.34, 0.0), hinge(Vec3::Z)).with_rotation(bent(0.4)))
        .with_joint(Joint::new(Vec3::ZERO, hinge(Vec3::Y)))
        .with_joint(Joint::new(Vec3::new(0.0, 0.40, 0.0), hinge(Vec3::Z)).with_rotation(bent(-1.2)))
        .with_joint(Joint::new(Vec3::ZERO, hinge(Vec3::Y)))
        .with_joint(Joint::new(Vec3::new(0.0, 0.40, 0.0), hinge(Vec3::Z)).with_rotation(bent(0.8)))
        .with_joint(Joint::new(Vec3::ZERO, hinge(Vec3::Y)))
        .build()
}

/// A small deterministic random generator (SplitMix64), so tests, benchmarks and peers
/// draw the same targets on every machine.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform float in [0, 1).
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// A uniform float in [low, high).
    pub fn range(&mut self, low: f32, high: f32) -> f32 {
        low + (high - low) * self.next_f32()
    }

    /// A uniformly distributed random rotation (Shoemake's method).
    pub fn rotation(&mut self) -> Quat {
        let (u1, u2, u3) = (self.next_f32(), self.next_f32(), self.next_f32());
        let tau = core::f32::consts::TAU;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        Quat::from_xyzw(
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
            b * (tau * u3).cos(),
        )
        .normalize()
    }
}

/// `count` targets effector 0 of `chain` can reach, each its position in a random pose:
/// uniformly random rotations for adaptive and ball joints, a uniform angle in
/// (-pi, pi) about the axis for hinges. The chain itself is not changed.
pub fn reachable_targets(chain: &Skeleton, count: usize, seed: u64) -> Vec<Vec3> {
    let mut random = SplitMix64::new(seed);
    let mut posed = chain.clone();
    (0..count)
        .map(|_| {
            for (joint, rest) in posed.joints.iter_mut().zip(&chain.joints) {
                joint.rotation = match joint.model {
                    JointModel::Adaptive | JointModel::Ball => random.rotation(),
                    JointModel::Hinge { axis } => {
                        let angle = random.range(-core::f32::consts::PI, core::f32::consts::PI);
                        rest.rotation * Quat::from_axis_angle(axis.normalize(), angle)
                    }
                };
            }
            posed.effector_position(0)
        })
        .collect()
}

/// `count` sets of targets that `tree`'s effectors reach together, one per effector:
/// their positions in a random pose with every root joint turned by a random rotation of
/// at most `root_turn` radians and every other joint by at most `turn` (a spine that
/// leans a little, arms that swing freely). The tree itself is not changed.
pub fn reachable_tree_targets(
    tree: &Skeleton,
    count: usize,
    seed: u64,
    root_turn: f32,
    turn: f32,
) -> Vec<Vec<Vec3>> {
    let mut random = SplitMix64::new(seed);
    let mut posed = tree.clone();
    (0..count)
        .map(|_| {
            for (joint, rest) in posed.joints.iter_mut().zip(&tree.joints) {
                let range = if rest.parent.is_none() {
                    root_turn
                } else {
                    turn
                };
                let axis = Vec3::new(
                    random.range(-1.0, 1.0),
                    random.range(-1.0, 1.0),
                    random.range(-1.0, 1.0),
                )
                .normalize_or(Vec3::X);
                let turn = Quat::from_axis_angle(axis, random.range(0.0, range));
                joint.rotation = turn * rest.rotation;
            }
            (0..tree.effectors.len())
                .map(|k| posed.effector_position(k))
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests;
