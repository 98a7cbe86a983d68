//! The Kyle-like robot of Scene1, dressed in simple meshes on the plugin's skeleton.
//!
//! The skeleton is `bevy_jacobian_ik::kyle`'s; the capsules, boxes and spheres are
//! children of the joints, so they follow every rotation the IK and FK write.

use bevy::prelude::*;
use bevy_jacobian_ik::jacobian_ik::rigs::{FINGER_TIP_LENGTH, kyle_joint};
use bevy_jacobian_ik::kyle::{KyleSkeleton, spawn_kyle_skeleton};

/// A visible part of the robot; clicking it selects `joint` in the inspector.
#[derive(Component, Clone, Copy)]
pub struct BodyPart {
    pub joint: Entity,
}

struct Materials {
    shell: Handle<StandardMaterial>,
    frame: Handle<StandardMaterial>,
    accent: Handle<StandardMaterial>,
    visor: Handle<StandardMaterial>,
}

fn rest(name: &str) -> Vec3 {
    kyle_joint(name).expect("a Kyle joint").rest_position
}

/// Spawns the robot under a new entity at the origin and returns that entity and the
/// skeleton.
pub fn spawn_robot(
    commands: &mut Commands,
    meshes: &mut Assets<Mesh>,
    materials: &mut Assets<StandardMaterial>,
) -> (Entity, KyleSkeleton) {
    let robot = commands
        .spawn((
            Name::new("Robot"),
            Transform::default(),
            Visibility::default(),
        ))
        .id();
    let skeleton = spawn_kyle_skeleton(commands, robot);
    for (_, joint) in skeleton.joints() {
        commands.entity(joint).insert(Visibility::default());
    }
    let palette = Materials {
        shell: materials.add(StandardMaterial {
            base_color: Color::srgb(0.78, 0.80, 0.84),
            metallic: 0.55,
            perceptual_roughness: 0.35,
            ..default()
        }),
        frame: materials.add(StandardMaterial {
            base_color: Color::srgb(0.16, 0.17, 0.20),
            metallic: 0.7,
            perceptual_roughness: 0.45,
            ..default()
        }),
        accent: materials.add(StandardMaterial {
            base_color: Color::srgb(0.10, 0.45, 0.85),
            metallic: 0.3,
            perceptual_roughness: 0.4,
            ..default()
        }),
        visor: materials.add(StandardMaterial {
            base_color: Color::srgb(0.1, 0.9, 1.0),
            emissive: LinearRgba::rgb(0.4, 3.0, 4.0),
            ..default()
        }),
    };
    let mut dress = Dresser {
        commands,
        meshes,
        skeleton: &skeleton,
        palette,
    };
    dress.body();
    for side in ["Left", "Right"] {
        dress.arm(side);
        dress.leg(side);
        dress.hand(side);
    }
    (robot, skeleton)
}

struct Dresser<'a, 'w, 's> {
    commands: &'a mut Commands<'w, 's>,
    meshes: &'a mut Assets<Mesh>,
    skeleton: &'a KyleSkeleton,
    palette: Materials,
}

impl Dresser<'_, '_, '_> {
    fn joint(&self, name: &str) -> Entity {
        self.skeleton.joint(name).expect("a Kyle joint")
    }

    fn part(
        &mut self,
        joint: &str,
        mesh: Mesh,
        material: Handle<StandardMaterial>,
        transform: Transform,
    ) {
        let joint = self.joint(joint);
        let mesh = self.meshes.add(mesh);
        self.commands.spawn((
            Mesh3d(mesh),
            MeshMaterial3d(material),
            transform,
            BodyPart { joint },
            ChildOf(joint),
        ));
    }

    /// A capsule from `from`'s origin along `offset` (in `from`'s frame).
    fn limb(&mut self, from: &str, offset: Vec3, radius: f32, material: Handle<StandardMaterial>) {
        let length = offset.length();
        let transform = Transform::from_translation(offset * 0.5)
            .with_rotation(Quat::from_rotation_arc(Vec3::Y, offset / length));
        self.part(
            from,
            Capsule3d::new(radius, length).into(),
            material,
            transform,
        );
    }

    /// A capsule between two joints of the table, attached to the first.
    fn bone(&mut self, from: &str, to: &str, radius: f32, material: Handle<StandardMaterial>) {
        self.limb(from, rest(to) - rest(from), radius, material);
    }

    fn ball(&mut self, at: &str, radius: f32, material: Handle<StandardMaterial>) {
        self.part(
            at,
            Sphere::new(radius).mesh().uv(24, 16),
            material,
            Transform::IDENTITY,
        );
    }

    fn body(&mut self) {
        let (shell, frame, accent, visor) = (
            self.palette.shell.clone(),
            self.palette.frame.clone(),
            self.palette.accent.clone(),
            self.palette.visor.clone(),
        );
        // Pelvis, abdomen, chest with a blue plate, neck, head with a glowing visor.
        self.part(
            "Hip",
            Cuboid::new(0.27, 0.13, 0.17).into(),
            shell.clone(),
            Transform::from_xyz(0.0, -0.04, 0.0),
        );
        self.bone("Hip", "Ribs", 0.085, frame.clone());
        self.part(
            "Ribs",
            Cuboid::new(0.34, 0.30, 0.20).into(),
            shell.clone(),
            Transform::from_xyz(0.0, 0.19, -0.01),
        );
        self.part(
            "Ribs",
            Cuboid::new(0.20, 0.14, 0.02).into(),
            accent.clone(),
            Transform::from_xyz(0.0, 0.21, 0.095),
        );
        self.part(
            "Ribs",
            Cuboid::new(0.42, 0.07, 0.13).into(),
            frame.clone(),
            Transform::from_xyz(0.0, 0.25, -0.01),
        );
        self.bone("Neck", "Head", 0.035, frame.clone());
        self.part(
            "Head",
            Cuboid::new(0.20, 0.22, 0.22).into(),
            shell.clone(),
            Transform::from_xyz(0.0, 0.10, 0.01),
        );
        self.part(
            "Head",
            Cuboid::new(0.17, 0.05, 0.02).into(),
            visor,
            Transform::from_xyz(0.0, 0.12, 0.125),
        );
        self.part(
            "Head",
            Cylinder::new(0.012, 0.08).into(),
            frame,
            Transform::from_xyz(0.06, 0.25, -0.02),
        );
    }

    fn arm(&mut self, side: &str) {
        let (shell, frame, accent) = (
            self.palette.shell.clone(),
            self.palette.frame.clone(),
            self.palette.accent.clone(),
        );
        let name = |part: &str| format!("{side}_{part}_Joint_01");
        self.bone(&name("Shoulder"), &name("Upper_Arm"), 0.035, frame.clone());
        self.ball(&name("Upper_Arm"), 0.062, accent.clone());
        self.bone(&name("Upper_Arm"), &name("Forearm"), 0.047, shell.clone());
        self.ball(&name("Forearm"), 0.048, frame.clone());
        self.bone(&name("Forearm"), &name("Wrist"), 0.041, shell);
        self.ball(&name("Wrist"), 0.034, frame);
    }

    fn hand(&mut self, side: &str) {
        let (shell, frame) = (self.palette.shell.clone(), self.palette.frame.clone());
        let wrist = format!("{side}_Wrist_Joint_01");
        let knuckles = rest(&format!("{side}_Middle_Finger_Joint_01a"));
        let palm = knuckles - rest(&wrist);
        // A palm from the wrist to the knuckles, wide across the fingers (z).
        let transform = Transform::from_translation(palm * 0.5 + Vec3::new(0.0, 0.0, -0.01))
            .with_rotation(Quat::from_rotation_arc(Vec3::Y, palm.normalize()));
        self.part(
            &wrist,
            Cuboid::new(0.03, palm.length() + 0.02, 0.10).into(),
            shell.clone(),
            transform,
        );
        for finger in [
            "Index_Finger",
            "Middle_Finger",
            "Ring_Finger",
            "Pinky_Finger",
            "Thumb",
        ] {
            let segments: &[&str] = if finger == "Thumb" {
                &["a", "b"]
            } else {
                &["a", "b", "c"]
            };
            let joint = |s: &str| format!("{side}_{finger}_Joint_01{s}");
            for pair in segments.windows(2) {
                self.bone(&joint(pair[0]), &joint(pair[1]), 0.009, frame.clone());
                self.ball(&joint(pair[1]), 0.0105, shell.clone());
            }
            // The last segment, beyond the last joint, along the finger.
            let last = segments[segments.len() - 1];
            let before = segments[segments.len() - 2];
            let direction = (rest(&joint(last)) - rest(&joint(before))).normalize();
            self.limb(
                &joint(last),
                direction * FINGER_TIP_LENGTH,
                0.0085,
                shell.clone(),
            );
        }
    }

    fn leg(&mut self, side: &str) {
        let (shell, frame) = (self.palette.shell.clone(), self.palette.frame.clone());
        let name = |part: &str| format!("{side}_{part}_Joint_01");
        self.ball(&name("Thigh"), 0.065, frame.clone());
        self.bone(&name("Thigh"), &name("Knee"), 0.062, shell.clone());
        self.ball(&name("Knee"), 0.055, frame.clone());
        self.bone(&name("Knee"), &name("Ankle"), 0.05, shell.clone());
        self.ball(&name("Ankle"), 0.04, frame.clone());
        // A foot from the heel to the toe joint, resting on the floor.
        let ankle = rest(&name("Ankle"));
        let toe = rest(&name("Toe"));
        let center = Vec3::new(0.0, 0.035 - ankle.y, (toe.z + ankle.z) * 0.5 - ankle.z);
        self.part(
            &name("Ankle"),
            Cuboid::new(0.1, 0.07, 0.22).into(),
            shell,
            Transform::from_translation(center),
        );
        self.part(
            &name("Toe"),
            Cuboid::new(0.1, 0.05, 0.06).into(),
            frame,
            Transform::from_xyz(0.0, 0.025 - toe.y, 0.04),
        );
    }
}
