//! Writes the Kyle-like robot of [`KYLE_SKELETON`] as a rigged, skinned glTF binary.
//!
//! `cargo run -p jacobian_ik --example export_kyle_gltf -- [OUT_PATH]` (default
//! `assets/kyle_robot.glb`).
//!
//! The node tree is Mixamo-like, so loaders' scale handling is exercised: `Kyle` →
//! `Armature` (uniform scale 0.01, joint translations in centimetres) → the skeleton, with
//! a non-uniform scale on `Ribs`. Local translations are chosen so each joint's world rest
//! position is the table's. The mesh is one box a bone, in bind-pose world coordinates
//! (metres), each skinned rigidly to the bone's parent joint. The output is deterministic,
//! so a test can compare the committed asset with [`kyle_glb`] byte for byte.

mod glb_writer;

use glam::{DMat4, DQuat, DVec3, Vec3};
use glb_writer::{BinaryBuilder, FLOAT, JointNode, Mesh, SkinnedModel, floats};
use jacobian_ik::rigs::KYLE_SKELETON;

const DEFAULT_OUT_PATH: &str = "assets/kyle_robot.glb";
const GENERATOR: &str = "bevy_jacobian_ik export_kyle_gltf";

/// The Armature's uniform scale: joint translations are in centimetres.
const ARMATURE_SCALE: f64 = 0.01;
/// The one joint with a (non-uniform) scale, and its scale.
const SCALED_JOINT: &str = "Ribs";
const SCALED_JOINT_SCALE: DVec3 = DVec3::new(1.0, 1.25, 0.8);

/// Cross-section side of a bone's box, in metres.
const BONE_THICKNESS: f32 = 0.05;
/// Cross-section side of a finger or thumb bone's box.
const FINGER_THICKNESS: f32 = 0.015;
/// Half extents of the torso box (x, z); its height spans `Hip` to `Neck`.
const TORSO_HALF_WIDTH: f32 = 0.12;
const TORSO_HALF_DEPTH: f32 = 0.09;
/// The head box: centre relative to `Head`, and half extents.
const HEAD_CENTRE_OFFSET: Vec3 = Vec3::new(0.0, 0.095, 0.01);
const HEAD_HALF_EXTENTS: Vec3 = Vec3::new(0.1, 0.105, 0.1);

// A test includes this file with `#[path]` to compare the asset with `kyle_glb`.
#[cfg_attr(test, allow(dead_code))]
fn main() -> std::io::Result<()> {
    glb_writer::write_out(DEFAULT_OUT_PATH, &kyle_glb())
}

/// The robot as a glTF binary (`.glb`), identical from run to run.
pub fn kyle_glb() -> Vec<u8> {
    let rig = rig();
    let mesh = robot_mesh(&rig);

    // Binary data: one bufferView an accessor, each aligned to 4 bytes.
    let mut bin = BinaryBuilder::default();
    let primitive = mesh.write(&mut bin);
    let inverse_binds = floats(
        rig.iter()
            .flat_map(|j| j.world.inverse().to_cols_array())
            .map(|x| x as f32),
    );
    let view = bin.view(&inverse_binds, None);
    let inverse_bind_matrices = bin.accessor(view, FLOAT, rig.len(), "MAT4", None);
    let joints: Vec<JointNode> = rig
        .iter()
        .map(|joint| JointNode {
            name: joint.name,
            parent: joint.parent,
            translation: joint.translation,
            rotation: None,
            scale: joint.scale,
        })
        .collect();
    SkinnedModel {
        generator: GENERATOR,
        name: "Kyle",
        armature_scale: ARMATURE_SCALE as f32,
        joints: &joints,
        inverse_bind_matrices,
        primitive,
        material: r#"{"name":"Robot_Grey","pbrMetallicRoughness":{"baseColorFactor":[0.55,0.56,0.58,1],"metallicFactor":0.6,"roughnessFactor":0.45}}"#,
        animations: &[],
    }
    .glb(bin)
}

/// A skeleton joint as a glTF node, with its world matrix at rest.
struct RigJoint {
    name: &'static str,
    parent: Option<usize>,
    translation: Vec3,
    scale: Option<Vec3>,
    world: DMat4,
}

/// The joints of [`KYLE_SKELETON`] in table order, each local translation chosen so the
/// world position (under the Armature's and ancestors' scales; rest rotations are
/// identity) is the table's. The world matrices are rebuilt from the f32 values written to
/// the file, in f64.
fn rig() -> Vec<RigJoint> {
    let armature_scale = DVec3::splat(ARMATURE_SCALE);
    let mut rig: Vec<RigJoint> = Vec::with_capacity(KYLE_SKELETON.len());
    // Each joint's accumulated scale (its own included): its frame's axes in world units.
    let mut world_scales: Vec<DVec3> = Vec::with_capacity(KYLE_SKELETON.len());
    for joint in KYLE_SKELETON {
        let parent = joint.parent.map(|name| {
            rig.iter()
                .position(|j| j.name == name)
                .unwrap_or_else(|| panic!("{name} is not listed before its child {}", joint.name))
        });
        let (parent_position, parent_scale) = parent.map_or((DVec3::ZERO, armature_scale), |p| {
            (decimal(KYLE_SKELETON[p].rest_position), world_scales[p])
        });
        let translation =
            ((decimal(joint.rest_position) - parent_position) / parent_scale).as_vec3();
        let own_scale = if joint.name == SCALED_JOINT {
            SCALED_JOINT_SCALE
        } else {
            DVec3::ONE
        };
        let scale = (own_scale != DVec3::ONE).then(|| own_scale.as_vec3());
        let local = DMat4::from_scale_rotation_translation(
            scale.unwrap_or(Vec3::ONE).as_dvec3(),
            DQuat::IDENTITY,
            translation.as_dvec3(),
        );
        let parent_world = parent.map_or_else(
            || DMat4::from_scale(Vec3::splat(ARMATURE_SCALE as f32).as_dvec3()),
            |p| rig[p].world,
        );
        world_scales.push(parent_scale * own_scale);
        rig.push(RigJoint {
            name: joint.name,
            parent,
            translation,
            scale,
            world: parent_world * local,
        });
    }
    rig
}

/// The table's f32 positions stand for centimetre-rounded decimals: read back as their
/// shortest round-trip decimal, the written translations stay clean (`-3`, not
/// `-3.0000005`).
fn decimal(v: Vec3) -> DVec3 {
    DVec3::from_array(v.to_array().map(|x| {
        x.to_string()
            .parse()
            .expect("an f32's Display parses as f64")
    }))
}

/// One box a bone (parent joint to child joint), a torso and a head, in bind-pose world
/// coordinates.
fn robot_mesh(rig: &[RigJoint]) -> Mesh {
    let rest = |index: usize| KYLE_SKELETON[index].rest_position;
    let named = |name: &str| {
        rig.iter()
            .position(|j| j.name == name)
            .unwrap_or_else(|| panic!("{name} is not a Kyle joint"))
    };
    let mut mesh = Mesh::default();
    for (index, joint) in rig.iter().enumerate() {
        let Some(parent) = joint.parent else {
            continue;
        };
        let thickness = if joint.name.contains("Finger") || joint.name.contains("Thumb") {
            FINGER_THICKNESS
        } else {
            BONE_THICKNESS
        };
        let (start, end) = (rest(parent), rest(index));
        let along = end - start;
        let direction = along.normalize();
        let helper = if direction.y.abs() < 0.9 {
            Vec3::Y
        } else {
            Vec3::Z
        };
        let side = direction.cross(helper).normalize();
        let up = direction.cross(side);
        mesh.push_box(
            (start + end) * 0.5,
            [side * thickness * 0.5, up * thickness * 0.5, along * 0.5],
            parent,
        );
    }

    let (hip, neck, head) = (named("Hip"), named("Neck"), named("Head"));
    let (bottom, top) = (rest(hip), rest(neck));
    mesh.push_box(
        (bottom + top) * 0.5,
        [
            Vec3::X * TORSO_HALF_WIDTH,
            Vec3::Y * (top.y - bottom.y) * 0.5,
            Vec3::Z * TORSO_HALF_DEPTH,
        ],
        rig[neck].parent.expect("Neck has a parent"),
    );
    mesh.push_box(
        rest(head) + HEAD_CENTRE_OFFSET,
        [
            Vec3::X * HEAD_HALF_EXTENTS.x,
            Vec3::Y * HEAD_HALF_EXTENTS.y,
            Vec3::Z * HEAD_HALF_EXTENTS.z,
        ],
        head,
    );
    mesh
}
