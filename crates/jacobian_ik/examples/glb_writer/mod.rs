//! What the glTF generators share: a binary chunk of accessors, flat-shaded boxes skinned
//! to joints, and the `.glb` container. The robot's generator (`export_kyle_gltf`) and
//! the humanoid's (the plugin's `export_humanoid_gltf`) include it as a module; every
//! output is deterministic, so the tests compare the committed assets byte for byte.

// Each generator uses a part of it.
#![allow(dead_code)]

use std::fmt::Write as _;
use std::path::Path;

use glam::{Quat, Vec3};

pub const FLOAT: u32 = 5126;
pub const UNSIGNED_SHORT: u32 = 5123;
pub const ARRAY_BUFFER: u32 = 34962;
pub const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const GLB_MAGIC: u32 = 0x4654_6C67;
const CHUNK_JSON: u32 = 0x4E4F_534A;
const CHUNK_BIN: u32 = 0x004E_4942;

/// A generator's `main`: writes `glb` to the path given on the command line, or to
/// `default_path`, making its folder.
pub fn write_out(default_path: &str, glb: &[u8]) -> std::io::Result<()> {
    let out = std::env::args()
        .nth(1)
        .unwrap_or_else(|| default_path.to_owned());
    if let Some(dir) = Path::new(&out)
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
    {
        std::fs::create_dir_all(dir)?;
    }
    std::fs::write(&out, glb)?;
    println!("wrote {out} ({} bytes)", glb.len());
    Ok(())
}

/// A skeleton joint as a glTF node: its parent (an index into the joints, `None` under
/// the Armature) and its local transform (`None`: the identity, left out).
pub struct JointNode<'a> {
    pub name: &'a str,
    pub parent: Option<usize>,
    pub translation: Vec3,
    pub rotation: Option<Quat>,
    pub scale: Option<Vec3>,
}

/// A skinned model's document: a root node `name` holding an `Armature` (a uniform
/// scale) with the joints below it, and a node `{name}_Mesh` with the one skinned mesh
/// (its skin `{name}_Skin` lists every joint, the first without a parent its skeleton).
pub struct SkinnedModel<'a> {
    pub generator: &'a str,
    pub name: &'a str,
    pub armature_scale: f32,
    pub joints: &'a [JointNode<'a>],
    pub inverse_bind_matrices: usize,
    pub primitive: MeshAccessors,
    /// The material's JSON object.
    pub material: &'a str,
    /// The animations' JSON objects (none: no `animations`).
    pub animations: &'a [String],
}

impl SkinnedModel<'_> {
    /// The model and the binary chunk `bin` (its accessors) as a `.glb`.
    pub fn glb(&self, mut bin: BinaryBuilder) -> Vec<u8> {
        bin.pad();
        let name = self.name;
        // Nodes: 0 the root, 1 `Armature`, then the joints in order, then the mesh node.
        const FIRST_JOINT_NODE: usize = 2;
        let mesh_node = FIRST_JOINT_NODE + self.joints.len();
        let joint_node = |index: usize| FIRST_JOINT_NODE + index;
        let children_of = |parent: Option<usize>| -> Vec<usize> {
            (0..self.joints.len())
                .filter(|&i| self.joints[i].parent == parent)
                .map(joint_node)
                .collect()
        };
        let mut nodes = vec![
            format!(r#"{{"name":"{name}","children":[1,{mesh_node}]}}"#),
            format!(
                r#"{{"name":"Armature","scale":{},"children":{}}}"#,
                vec3(Vec3::splat(self.armature_scale)),
                list(children_of(None))
            ),
        ];
        for (index, joint) in self.joints.iter().enumerate() {
            let mut node = format!(
                r#"{{"name":"{}","translation":{}"#,
                json_name(joint.name),
                vec3(joint.translation)
            );
            if let Some(rotation) = joint.rotation {
                write!(node, r#","rotation":{}"#, quat(rotation)).unwrap();
            }
            if let Some(scale) = joint.scale {
                write!(node, r#","scale":{}"#, vec3(scale)).unwrap();
            }
            let children = children_of(Some(index));
            if !children.is_empty() {
                write!(node, r#","children":{}"#, list(children)).unwrap();
            }
            node.push('}');
            nodes.push(node);
        }
        nodes.push(format!(r#"{{"name":"{name}_Mesh","mesh":0,"skin":0}}"#));
        let root = self
            .joints
            .iter()
            .position(|j| j.parent.is_none())
            .expect("the skeleton has a root");

        let mut json = String::new();
        write!(
            json,
            r#"{{"asset":{{"version":"2.0","generator":"{}"}},"scene":0,"scenes":[{{"name":"Scene","nodes":[0]}}],"#,
            self.generator
        )
        .unwrap();
        write!(json, r#""nodes":[{}],"#, nodes.join(",")).unwrap();
        write!(
            json,
            r#""skins":[{{"name":"{name}_Skin","inverseBindMatrices":{},"skeleton":{},"joints":{}}}],"#,
            self.inverse_bind_matrices,
            joint_node(root),
            list((0..self.joints.len()).map(joint_node).collect()),
        )
        .unwrap();
        let MeshAccessors {
            position,
            normal,
            joints,
            weights,
            indices,
        } = self.primitive;
        write!(
            json,
            r#""meshes":[{{"name":"{name}_Mesh","primitives":[{{"attributes":{{"POSITION":{position},"NORMAL":{normal},"JOINTS_0":{joints},"WEIGHTS_0":{weights}}},"indices":{indices},"material":0}}]}}],"#
        )
        .unwrap();
        write!(json, r#""materials":[{}],"#, self.material).unwrap();
        if !self.animations.is_empty() {
            write!(json, r#""animations":[{}],"#, self.animations.join(",")).unwrap();
        }
        write!(
            json,
            r#""buffers":[{{"byteLength":{}}}],"bufferViews":[{}],"accessors":[{}]}}"#,
            bin.data.len(),
            bin.views.join(","),
            bin.accessors.join(",")
        )
        .unwrap();
        glb(json, bin.data)
    }
}

/// Flat-shaded boxes, each skinned to one joint (an index into the skin's joints).
#[derive(Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    pub normals: Vec<Vec3>,
    pub joints: Vec<u16>,
    pub indices: Vec<u16>,
}

/// The accessors of a skinned [`Mesh`]'s primitive.
#[derive(Clone, Copy)]
pub struct MeshAccessors {
    pub position: usize,
    pub normal: usize,
    pub joints: usize,
    pub weights: usize,
    pub indices: usize,
}

impl Mesh {
    /// A box of 24 vertices (4 a face, outward normals, counter-clockwise from outside).
    /// `half_axes` are half-extent vectors, orthogonal and right-handed.
    pub fn push_box(&mut self, centre: Vec3, half_axes: [Vec3; 3], joint: usize) {
        let joint = u16::try_from(joint).expect("joint index fits u16");
        let [x, y, z] = half_axes;
        // Each face: its normal axis `n` and two axes `a`, `b` with a × b = n.
        for (n, a, b) in [
            (x, y, z),
            (-x, z, y),
            (y, z, x),
            (-y, x, z),
            (z, x, y),
            (-z, y, x),
        ] {
            let first = u16::try_from(self.positions.len()).expect("vertex count fits u16");
            for (sa, sb) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                self.positions.push(centre + n + a * sa + b * sb);
                self.normals.push(n.normalize());
                self.joints.push(joint);
            }
            self.indices
                .extend([0, 1, 2, 0, 2, 3].map(|corner| first + corner));
        }
    }

    /// A box from `start` to `end`, `width` by `depth` across (`depth` along the side of
    /// the bone nearest to `facing`), skinned to `joint`.
    pub fn push_bone(
        &mut self,
        [start, end]: [Vec3; 2],
        [width, depth]: [f32; 2],
        facing: Vec3,
        joint: usize,
    ) {
        let along = end - start;
        let direction = along.normalize();
        let helper = if direction.dot(facing).abs() < 0.9 {
            facing
        } else {
            Vec3::Y
        };
        let side = direction.cross(helper).normalize();
        // Right-handed, as `push_box` needs: side × front = direction.
        let front = direction.cross(side);
        self.push_box(
            (start + end) * 0.5,
            [
                side * width * 0.5,
                front * depth * 0.5,
                direction * along.length() * 0.5,
            ],
            joint,
        );
    }

    /// The mesh's vertex and index data in `bin`, each vertex weighted wholly to its
    /// joint.
    pub fn write(&self, bin: &mut BinaryBuilder) -> MeshAccessors {
        let (min, max) = bounds(&self.positions);
        let view = bin.view(
            &floats(self.positions.iter().flat_map(|p| p.to_array())),
            Some(ARRAY_BUFFER),
        );
        let position = bin.accessor(view, FLOAT, self.positions.len(), "VEC3", Some((min, max)));
        let view = bin.view(
            &floats(self.normals.iter().flat_map(|n| n.to_array())),
            Some(ARRAY_BUFFER),
        );
        let normal = bin.accessor(view, FLOAT, self.normals.len(), "VEC3", None);
        let joint_bytes: Vec<u8> = self
            .joints
            .iter()
            .flat_map(|&j| [j, 0, 0, 0])
            .flat_map(u16::to_le_bytes)
            .collect();
        let view = bin.view(&joint_bytes, Some(ARRAY_BUFFER));
        let joints = bin.accessor(view, UNSIGNED_SHORT, self.joints.len(), "VEC4", None);
        let view = bin.view(
            &floats(self.joints.iter().flat_map(|_| [1.0, 0.0, 0.0, 0.0])),
            Some(ARRAY_BUFFER),
        );
        let weights = bin.accessor(view, FLOAT, self.joints.len(), "VEC4", None);
        let index_bytes: Vec<u8> = self.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = bin.view(&index_bytes, Some(ELEMENT_ARRAY_BUFFER));
        let indices = bin.accessor(view, UNSIGNED_SHORT, self.indices.len(), "SCALAR", None);
        MeshAccessors {
            position,
            normal,
            joints,
            weights,
            indices,
        }
    }
}

/// The BIN chunk under construction, with the JSON of its bufferViews and accessors.
#[derive(Default)]
pub struct BinaryBuilder {
    pub data: Vec<u8>,
    pub views: Vec<String>,
    pub accessors: Vec<String>,
}

impl BinaryBuilder {
    pub fn pad(&mut self) {
        self.data.resize(self.data.len().next_multiple_of(4), 0);
    }

    /// Appends a 4-byte aligned bufferView and returns its index.
    pub fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        self.pad();
        let mut view = format!(
            r#"{{"buffer":0,"byteOffset":{},"byteLength":{}"#,
            self.data.len(),
            bytes.len()
        );
        if let Some(target) = target {
            write!(view, r#","target":{target}"#).unwrap();
        }
        view.push('}');
        self.data.extend_from_slice(bytes);
        self.views.push(view);
        self.views.len() - 1
    }

    /// Appends an accessor reading a whole bufferView and returns its index.
    pub fn accessor(
        &mut self,
        view: usize,
        component_type: u32,
        count: usize,
        kind: &str,
        min_max: Option<(Vec3, Vec3)>,
    ) -> usize {
        let mut accessor = format!(
            r#"{{"bufferView":{view},"componentType":{component_type},"count":{count},"type":"{kind}""#
        );
        if let Some((min, max)) = min_max {
            write!(accessor, r#","min":{},"max":{}"#, vec3(min), vec3(max)).unwrap();
        }
        accessor.push('}');
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// An animation sampler's input: key times in seconds, rising (glTF asks for their
    /// bounds).
    pub fn times(&mut self, times: &[f32]) -> usize {
        let view = self.view(&floats(times.iter().copied()), None);
        let (first, last) = (times[0], times[times.len() - 1]);
        self.accessors.push(format!(
            r#"{{"bufferView":{view},"componentType":{FLOAT},"count":{},"type":"SCALAR","min":[{first}],"max":[{last}]}}"#,
            times.len()
        ));
        self.accessors.len() - 1
    }

    /// An animation sampler's output of rotations.
    pub fn rotations(&mut self, rotations: &[Quat]) -> usize {
        let view = self.view(&floats(rotations.iter().flat_map(|q| q.to_array())), None);
        self.accessor(view, FLOAT, rotations.len(), "VEC4", None)
    }

    /// An animation sampler's output of translations.
    pub fn translations(&mut self, translations: &[Vec3]) -> usize {
        let view = self.view(
            &floats(translations.iter().flat_map(|t| t.to_array())),
            None,
        );
        self.accessor(view, FLOAT, translations.len(), "VEC3", None)
    }
}

/// The 12-byte header, the JSON chunk padded with spaces, the BIN chunk padded with zeros.
pub fn glb(mut json: String, mut bin: Vec<u8>) -> Vec<u8> {
    while !json.len().is_multiple_of(4) {
        json.push(' ');
    }
    bin.resize(bin.len().next_multiple_of(4), 0);
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let word = |n: usize| u32::try_from(n).expect("glb fits 4 GiB").to_le_bytes();
    let mut out = Vec::with_capacity(total);
    out.extend(GLB_MAGIC.to_le_bytes());
    out.extend(2u32.to_le_bytes());
    out.extend(word(total));
    out.extend(word(json.len()));
    out.extend(CHUNK_JSON.to_le_bytes());
    out.extend(json.as_bytes());
    out.extend(word(bin.len()));
    out.extend(CHUNK_BIN.to_le_bytes());
    out.extend(bin);
    out
}

pub fn floats(values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    values.into_iter().flat_map(f32::to_le_bytes).collect()
}

pub fn bounds(points: &[Vec3]) -> (Vec3, Vec3) {
    points.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(min, max), &p| (min.min(p), max.max(p)),
    )
}

/// A JSON array of three numbers; `f32`'s `Display` is the shortest round-trip decimal.
pub fn vec3(v: Vec3) -> String {
    format!("[{},{},{}]", v.x, v.y, v.z)
}

/// A JSON array of four numbers.
pub fn quat(q: Quat) -> String {
    format!("[{},{},{},{}]", q.x, q.y, q.z, q.w)
}

pub fn list(items: Vec<usize>) -> String {
    let items: Vec<String> = items.iter().map(usize::to_string).collect();
    format!("[{}]", items.join(","))
}

/// Names go into the JSON unescaped, so they must need no escaping.
pub fn json_name(name: &str) -> &str {
    assert!(
        name.chars()
            .all(|c| c.is_ascii_alphanumeric() || "_:.-".contains(c)),
        "name {name:?} needs JSON escaping"
    );
    name
}
