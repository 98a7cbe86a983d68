//! Writes the [`mannequin`] as a skinned, animated glTF binary: Mixamo's joint names
//! under an `Armature` scaled by 0.01, the rest rotations far from the identity, one box a
//! bone skinned to it, and two clips keyed here, `Idle` and `Walk`.
//!
//! `cargo run --example export_humanoid_gltf --features rigs -- [OUT_PATH]` (default
//! `assets/humanoid.glb`). The output is deterministic, so a test compares the committed
//! asset with [`humanoid_glb`] byte for byte.
//!
//! The clips are keyed as a character's clips are: in place, the root never moves. `Walk`
//! plants each foot on the floor for 60% of its cycle and slides it back there at
//! [`WALK_SPEED`]: a character controller moving the root forward at that speed keeps
//! the planted foot still on the ground. Each clip's last key repeats its first, so it
//! loops.

#[path = "../crates/jacobian_ik/examples/glb_writer/mod.rs"]
mod glb_writer;

use std::f32::consts::{PI, TAU};

use bevy_jacobian_ik::HumanoidBone as B;
use bevy_jacobian_ik::mannequin::{self, Joint, Kind, Scheme};
use glam::{Affine3A, Mat4, Quat, Vec3};
use glb_writer::{BinaryBuilder, FLOAT, JointNode, Mesh, SkinnedModel, floats};

const DEFAULT_OUT_PATH: &str = "assets/humanoid.glb";
const GENERATOR: &str = "bevy_jacobian_ik export_humanoid_gltf";
/// The scheme the asset's joints are named in.
pub const SCHEME: Scheme = Scheme::Mixamo;
/// The Armature's uniform scale: joint translations are in centimetres.
const ARMATURE_SCALE: f32 = 0.01;

/// The walk cycle's length, seconds.
pub const WALK_PERIOD: f32 = 1.1;
/// Half a stride: a planted foot goes from this far ahead of its hip to this far behind.
const HALF_STRIDE: f32 = 0.24;
/// The part of its cycle a foot is planted.
const STANCE: f32 = 0.6;
/// How fast a planted foot slides back in the walk, metres a second: the speed at which
/// a character walking with it moves forward.
pub const WALK_SPEED: f32 = 2.0 * HALF_STRIDE / (STANCE * WALK_PERIOD);
/// The idle's cycle, seconds.
const IDLE_PERIOD: f32 = 3.0;
/// Keys a second.
const KEY_RATE: f32 = 30.0;
/// How far the arms hang down from the rest pose's T, radians.
const ARMS_DOWN: f32 = 72.0 * PI / 180.0;
/// The height of the ankle above the floor at rest.
const ANKLE: f32 = 0.08;

/// The clips, in the file's order: `GltfAssetLabel::Animation(0)` is the idle.
pub const CLIPS: [&str; 2] = ["Idle", "Walk"];

// A test includes this file with `#[path]` to compare the asset with `humanoid_glb`.
#[cfg_attr(test, allow(dead_code))]
fn main() -> std::io::Result<()> {
    glb_writer::write_out(DEFAULT_OUT_PATH, &humanoid_glb())
}

/// A joint as its glTF node: its local rest translation and rotation, and its frame at
/// rest in the character's (the Armature's scale included).
struct RigJoint {
    name: String,
    joint: Joint,
    translation: Vec3,
    rotation: Quat,
    world: Affine3A,
}

/// The mannequin's joints in table order, placed as `spawn_mannequin` places them.
fn rig() -> Vec<RigJoint> {
    let table = mannequin::table(SCHEME);
    let mut rig: Vec<RigJoint> = Vec::with_capacity(table.len());
    for (index, joint) in table.into_iter().enumerate() {
        let parent_frame = joint.parent.map_or(
            Affine3A::from_scale(Vec3::splat(ARMATURE_SCALE)),
            |parent| rig[parent].world,
        );
        let translation = parent_frame.inverse().transform_point3(joint.position);
        let rotation = mannequin::rest_rotation(index);
        let world = parent_frame * Affine3A::from_rotation_translation(rotation, translation);
        rig.push(RigJoint {
            name: mannequin::name(SCHEME, index, joint.kind),
            joint,
            translation,
            rotation,
            world,
        });
    }
    rig
}

/// The humanoid as a glTF binary (`.glb`), identical from run to run.
pub fn humanoid_glb() -> Vec<u8> {
    let rig = rig();
    let mut bin = BinaryBuilder::default();
    let primitive = body_mesh(&rig).write(&mut bin);
    let inverse_binds = floats(
        rig.iter()
            .flat_map(|j| Mat4::from(j.world).inverse().to_cols_array()),
    );
    let view = bin.view(&inverse_binds, None);
    let inverse_bind_matrices = bin.accessor(view, FLOAT, rig.len(), "MAT4", None);
    let animations: Vec<String> = [idle as fn(&[RigJoint], f32) -> Pose, walk]
        .into_iter()
        .zip(CLIPS)
        .zip([IDLE_PERIOD, WALK_PERIOD])
        .map(|((pose, name), period)| clip(&rig, &mut bin, name, period, pose))
        .collect();
    let joints: Vec<JointNode> = rig
        .iter()
        .map(|joint| JointNode {
            name: &joint.name,
            parent: joint.joint.parent,
            translation: joint.translation,
            rotation: Some(joint.rotation),
            scale: None,
        })
        .collect();
    SkinnedModel {
        generator: GENERATOR,
        name: "Humanoid",
        armature_scale: ARMATURE_SCALE,
        joints: &joints,
        inverse_bind_matrices,
        primitive,
        material: r#"{"name":"Mannequin","pbrMetallicRoughness":{"baseColorFactor":[0.78,0.62,0.48,1],"metallicFactor":0.05,"roughnessFactor":0.6}}"#,
        animations: &animations,
    }
    .glb(bin)
}

/// The index of `bone` in the table.
fn bone(rig: &[RigJoint], bone: B) -> usize {
    rig.iter()
        .position(|j| j.joint.kind == Kind::Bone(bone))
        .unwrap_or_else(|| panic!("the mannequin has no {bone:?}"))
}

/// One box a bone, sized for its part of the body, each skinned to the joint it turns
/// with; a pelvis, feet and a head.
fn body_mesh(rig: &[RigJoint]) -> Mesh {
    let mut mesh = Mesh::default();
    let at = |index: usize| rig[index].joint.position;
    for (index, joint) in rig.iter().enumerate() {
        let Some(parent) = joint.joint.parent else {
            continue;
        };
        let Kind::Bone(from) = rig[parent].joint.kind else {
            continue;
        };
        let size = match from {
            B::Spine | B::Chest => [0.30, 0.18],
            B::UpperChest if matches!(joint.joint.kind, Kind::Bone(B::Neck)) => [0.34, 0.19],
            B::Neck => [0.08, 0.08],
            B::Head => [0.17, 0.20],
            B::LeftShoulder | B::RightShoulder => [0.08, 0.07],
            B::LeftUpperArm | B::RightUpperArm => [0.09, 0.09],
            B::LeftLowerArm | B::RightLowerArm => [0.075, 0.075],
            B::LeftHand | B::RightHand => [0.03, 0.085],
            B::LeftUpperLeg | B::RightUpperLeg => [0.13, 0.13],
            B::LeftLowerLeg | B::RightLowerLeg => [0.10, 0.10],
            // The hips, the feet and the toes are boxes of their own below.
            _ => continue,
        };
        // The hands lie flat (palms down), the rest faces forward.
        let facing = if matches!(from, B::LeftHand | B::RightHand) {
            Vec3::Y
        } else {
            Vec3::Z
        };
        mesh.push_bone([at(parent), at(index)], size, facing, parent);
    }
    let hips = bone(rig, B::Hips);
    mesh.push_box(
        at(hips) - Vec3::Y * 0.03,
        [Vec3::X * 0.16, Vec3::Y * 0.09, Vec3::Z * 0.1],
        hips,
    );
    for (foot, toes) in [(B::LeftFoot, B::LeftToes), (B::RightFoot, B::RightToes)] {
        let (foot, toes) = (bone(rig, foot), bone(rig, toes));
        let x = at(foot).x;
        // From the heel to the ball of the foot, then the toes.
        let [heel, ball, tip] = [-0.06, at(toes).z, at(toes).z + 0.07];
        mesh.push_box(
            Vec3::new(x, 0.05, (heel + ball) * 0.5),
            [
                Vec3::X * 0.05,
                Vec3::Y * 0.05,
                Vec3::Z * (ball - heel) * 0.5,
            ],
            foot,
        );
        mesh.push_box(
            Vec3::new(x, 0.02, (ball + tip) * 0.5),
            [Vec3::X * 0.05, Vec3::Y * 0.02, Vec3::Z * (tip - ball) * 0.5],
            toes,
        );
    }
    mesh
}

/// A pose of a clip: each joint's turn in the character's frame (about the joint, from
/// the rest pose), and how far the hips have moved from their rest.
struct Pose {
    turns: Vec<Option<Quat>>,
    hips: Vec3,
}

impl Pose {
    fn new(rig_len: usize) -> Self {
        Self {
            turns: vec![None; rig_len],
            hips: Vec3::ZERO,
        }
    }
}

/// One clip's JSON, its keys in `bin`: a rotation channel for each joint the clip turns,
/// and the hips' translation. A joint the pose does not turn takes its parent's turn.
fn clip(
    rig: &[RigJoint],
    bin: &mut BinaryBuilder,
    name: &str,
    period: f32,
    pose: fn(&[RigJoint], f32) -> Pose,
) -> String {
    let keys = (period * KEY_RATE).round() as usize;
    // The last key is the first's pose again, so the clip loops.
    let times: Vec<f32> = (0..=keys)
        .map(|k| period * k as f32 / keys as f32)
        .collect();
    let poses: Vec<Pose> = (0..=keys)
        .map(|k| pose(rig, (k % keys) as f32 / keys as f32))
        .collect();
    let input = bin.times(&times);
    let rest_world = |index: usize| {
        let (_, rotation, _) = rig[index].world.to_scale_rotation_translation();
        rotation
    };
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let mut sampler = |output: usize, node: usize, path: &str| {
        samplers.push(format!(
            r#"{{"input":{input},"output":{output},"interpolation":"LINEAR"}}"#
        ));
        channels.push(format!(
            r#"{{"sampler":{},"target":{{"node":{},"path":"{path}"}}}}"#,
            samplers.len() - 1,
            node + 2
        ));
    };
    for (index, joint) in rig.iter().enumerate() {
        if !matches!(joint.joint.kind, Kind::Bone(_)) {
            continue;
        }
        let mut previous = Quat::IDENTITY;
        let rotations: Vec<Quat> = poses
            .iter()
            .map(|pose| {
                let turn = |i: usize| world_turn(rig, &pose.turns, i);
                // The local rotation whose joint turns by `turn(index)` in the
                // character's frame, below a parent turned by `turn(parent)`.
                let parent = joint.joint.parent;
                let local_turn = parent.map_or(turn(index), |p| turn(p).inverse() * turn(index));
                let parent_rest = parent.map_or(Quat::IDENTITY, rest_world);
                let mut local =
                    (parent_rest.inverse() * local_turn * rest_world(index)).normalize();
                // Each key on the side of the one before, so the slerp takes the short way.
                if local.dot(previous) < 0.0 {
                    local = -local;
                }
                previous = local;
                local
            })
            .collect();
        let output = bin.rotations(&rotations);
        sampler(output, index, "rotation");
    }
    let hips = bone(rig, B::Hips);
    let translations: Vec<Vec3> = poses
        .iter()
        .map(|pose| rig[hips].translation + pose.hips / ARMATURE_SCALE)
        .collect();
    let output = bin.translations(&translations);
    sampler(output, hips, "translation");
    format!(
        r#"{{"name":"{name}","channels":[{}],"samplers":[{}]}}"#,
        channels.join(","),
        samplers.join(",")
    )
}

/// Joint `index`'s turn in the character's frame: its own, or its parent's.
fn world_turn(rig: &[RigJoint], turns: &[Option<Quat>], index: usize) -> Quat {
    turns[index].unwrap_or_else(|| {
        rig[index]
            .joint
            .parent
            .map_or(Quat::IDENTITY, |parent| world_turn(rig, turns, parent))
    })
}

/// The idle at `phase` in `[0, 1)`: breathing, the arms hanging and swaying a little,
/// the head looking about, the knees unlocked.
fn idle(rig: &[RigJoint], phase: f32) -> Pose {
    let mut pose = Pose::new(rig.len());
    let wave = (TAU * phase).sin();
    pose.hips = Vec3::new(0.0, -0.015 - 0.004 * (1.0 - (TAU * phase).cos()) * 0.5, 0.0);
    pose.turns[bone(rig, B::Chest)] = Some(Quat::from_rotation_x(-1.5f32.to_radians() * wave));
    pose.turns[bone(rig, B::Neck)] = Some(Quat::from_rotation_y(8f32.to_radians() * wave));
    for left in [true, false] {
        let swing = 3f32.to_radians() * (TAU * phase + if left { 0.0 } else { 1.0 }).sin();
        arm(rig, &mut pose, left, swing, 12f32.to_radians());
        let ankle = rig[bone(rig, side(left, B::LeftFoot, B::RightFoot))]
            .joint
            .position;
        leg(rig, &mut pose, left, ankle);
    }
    pose
}

/// The walk at `phase` in `[0, 1)`: each foot planted for [`STANCE`] of the cycle and
/// sliding back at [`WALK_SPEED`], then lifted forward; the hips down and bobbing, the
/// arms swinging against the legs, the chest turning with the arms.
fn walk(rig: &[RigJoint], phase: f32) -> Pose {
    let mut pose = Pose::new(rig.len());
    // Highest when a leg passes under the hips, mid-stance.
    let bob = 0.012 * (2.0 * TAU * (phase - STANCE * 0.5)).cos();
    pose.hips = Vec3::new(0.0, -0.06 + bob, 0.0);
    let mut left_ahead = 0.0;
    for left in [true, false] {
        let phase = (phase + if left { 0.0 } else { 0.5 }).fract();
        let (ahead, lift) = if phase < STANCE {
            (1.0 - 2.0 * phase / STANCE, 0.0)
        } else {
            let u = (phase - STANCE) / (1.0 - STANCE);
            (-1.0 + 2.0 * u * u * (3.0 - 2.0 * u), 0.09 * (PI * u).sin())
        };
        if left {
            left_ahead = ahead;
        }
        let rest = rig[bone(rig, side(left, B::LeftFoot, B::RightFoot))]
            .joint
            .position;
        leg(
            rig,
            &mut pose,
            left,
            Vec3::new(rest.x, ANKLE + lift, ahead * HALF_STRIDE),
        );
        // Each arm swings forward while its leg is behind.
        arm(
            rig,
            &mut pose,
            left,
            -18f32.to_radians() * ahead,
            20f32.to_radians(),
        );
    }
    pose.turns[bone(rig, B::Spine)] = Some(Quat::from_rotation_y(5f32.to_radians() * left_ahead));
    // The head keeps facing where the body goes.
    pose.turns[bone(rig, B::Neck)] = Some(Quat::IDENTITY);
    pose
}

fn side(left: bool, l: B, r: B) -> B {
    if left { l } else { r }
}

/// An arm hanging [`ARMS_DOWN`] from the T, swung forward by `swing` radians and its
/// elbow bent forward by `bend` more than at rest.
fn arm(rig: &[RigJoint], pose: &mut Pose, left: bool, swing: f32, bend: f32) {
    let down = Quat::from_rotation_z(if left { -ARMS_DOWN } else { ARMS_DOWN });
    let upper = bone(rig, side(left, B::LeftUpperArm, B::RightUpperArm));
    let lower = bone(rig, side(left, B::LeftLowerArm, B::RightLowerArm));
    pose.turns[upper] = Some(Quat::from_rotation_x(-swing) * down);
    pose.turns[lower] = Some(Quat::from_rotation_x(-swing - bend) * down);
}

/// The thigh's and the shin's turns (about X, knee forward) that put the ankle at
/// `ankle`, the hips moved by `pose.hips`; the foot stays level.
fn leg(rig: &[RigJoint], pose: &mut Pose, left: bool, ankle: Vec3) {
    let [thigh, shin, foot] = [
        side(left, B::LeftUpperLeg, B::RightUpperLeg),
        side(left, B::LeftLowerLeg, B::RightLowerLeg),
        side(left, B::LeftFoot, B::RightFoot),
    ]
    .map(|b| bone(rig, b));
    let [hip_rest, knee_rest, ankle_rest] = [thigh, shin, foot].map(|i| rig[i].joint.position);
    // Angles in the side view, from straight down towards +Z.
    let angle = |v: Vec3| v.z.atan2(-v.y);
    let (thigh_length, shin_length) =
        (hip_rest.distance(knee_rest), knee_rest.distance(ankle_rest));
    let hip = hip_rest + pose.hips;
    let reach = Vec3::new(0.0, ankle.y - hip.y, ankle.z - hip.z);
    let distance = reach.length().min(thigh_length + shin_length - 1e-4);
    let open = ((thigh_length * thigh_length + distance * distance - shin_length * shin_length)
        / (2.0 * thigh_length * distance))
        .clamp(-1.0, 1.0)
        .acos();
    let thigh_angle = angle(reach) + open;
    let knee = Vec3::new(0.0, -thigh_angle.cos(), thigh_angle.sin()) * thigh_length;
    let shin_angle = angle(reach.normalize() * distance - knee);
    // A turn about X by `a` takes a side-view angle `b` to `b - a`.
    pose.turns[thigh] = Some(Quat::from_rotation_x(
        angle(knee_rest - hip_rest) - thigh_angle,
    ));
    pose.turns[shin] = Some(Quat::from_rotation_x(
        angle(ankle_rest - knee_rest) - shin_angle,
    ));
    pose.turns[foot] = Some(Quat::IDENTITY);
}
