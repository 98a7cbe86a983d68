//! An [`IkHumanoid`]'s rig built from its bones: the joints' models (the spine's
//! stiffness, the elbows' and knees' hinges), the upper body's tree, the legs' chains, the
//! grounding's and the stepping's targets, the rest pose the body follows from.

use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemState;
use bevy_log::warn;
use bevy_math::{Affine3A, Quat, Vec3, Vec3A};
use bevy_transform::components::Transform;

use super::body::RestPose;
use super::bones::{HumanoidBones, Rig, TWIST_LIMBS, TwistOf};
use super::names::HumanoidBone as B;
use super::rig::{Built, Leg, Reach, take_apart_rig};
use super::{IkHumanoid, IkHumanoidPart, IkHumanoidState};
use crate::components::{
    IkChain, IkEffector, IkJoint, IkJointLimits, IkJointModel, IkSolverSettings, IkTarget, IkTree,
};
use crate::ground::{GroundProbes, IkFoot, IkGrounding};
use crate::hierarchy::IkHierarchy;
use crate::named::NAME_WAIT_FRAMES;
use crate::twist::{IkTwist, IkTwistAxis, IkTwistBone};

/// How far an elbow or a knee bends from straight, at most: 150 degrees.
const MAX_BEND: f32 = 150.0 * core::f32::consts::PI / 180.0;

/// A rest pose bent less than this (about 6 degrees) counts as straight: the limb's
/// hinge then bends the way a humanoid's does.
const STRAIGHT: f32 = 0.1;

/// What [`build_humanoids`] reads and writes.
pub(crate) type BuildParams<'w, 's> = (
    Commands<'w, 's>,
    Query<'w, 's, (Entity, &'static IkHumanoid, &'static mut IkHumanoidState)>,
    Query<'w, 's, &'static Children>,
    Query<'w, 's, &'static Name>,
    Query<'w, 's, &'static ChildOf>,
    IkHierarchy<'w, 's>,
);

/// Whether an [`IkHumanoid`] waits for its rig (the run condition of
/// [`build_humanoids`]).
pub(crate) fn humanoid_to_build(humanoids: Query<(&IkHumanoid, &IkHumanoidState)>) -> bool {
    humanoids
        .iter()
        .any(|(humanoid, state)| state.rig.as_ref().is_none_or(|rig| !rig.is_for(humanoid)))
}

/// Finds the bones of every [`IkHumanoid`] not built yet (or whose bone map, grounding or
/// stepping changed) and builds its rig; a rig whose bones are not all there gets the
/// error and is tried again next frame (a scene still spawning), said once after
/// [`NAME_WAIT_FRAMES`].
///
/// Exclusive, so the solves it spawns are solved this frame without a sync point of
/// Bevy's.
pub(crate) fn build_humanoids(world: &mut World, state: &mut SystemState<BuildParams>) {
    let (mut commands, mut humanoids, children, names, parents, hierarchy) = state.get_mut(world);
    for (root, humanoid, mut humanoid_state) in &mut humanoids {
        if humanoid_state
            .rig
            .as_ref()
            .is_some_and(|rig| rig.is_for(humanoid))
        {
            continue;
        }
        if let Some(old) = humanoid_state.rig.take() {
            take_apart_rig(&mut commands, root, &old);
        }
        let rig = Rig {
            root,
            children: &children,
            names: &names,
            parents: &parents,
        };
        let map: Vec<_> = humanoid
            .bone_map
            .iter()
            .map(|named| (named.bone, named.name.clone()))
            .collect();
        match rig.find(&map) {
            Ok(bones) => {
                let built = Builder {
                    commands: &mut commands,
                    root,
                    humanoid,
                    bones: &bones,
                    hierarchy: &hierarchy,
                }
                .build();
                let state = &mut *humanoid_state;
                *state = IkHumanoidState {
                    rig: Some(Built { bones, ..built }),
                    pelvis: state.pelvis,
                    ..IkHumanoidState::default()
                };
            }
            Err(error) => {
                let state = humanoid_state.bypass_change_detection();
                state.frames_waited = state.frames_waited.saturating_add(1);
                if state.frames_waited == NAME_WAIT_FRAMES {
                    warn!("IkHumanoid on {root}: {error}; nothing moves until it is there");
                }
                if state.error.as_ref() != Some(&error) {
                    humanoid_state.error = Some(error);
                }
            }
        }
    }
    state.apply(world);
}

/// The character's forward in its rest pose: its left (from the right thigh to the left)
/// crossed with its up (from the hips to the head).
fn forward(position: impl Fn(B) -> Vec3) -> Vec3 {
    let left = (position(B::LeftUpperLeg) - position(B::RightUpperLeg)).normalize_or(Vec3::X);
    let up = position(B::Head) - position(B::Hips);
    let up = (up - left * left.dot(up)).normalize_or(Vec3::Y);
    left.cross(up).normalize_or(Vec3::Z)
}

/// The hinge of the joint between `upper` and `end` (an elbow, a knee): about the axis of
/// the rest pose's bend, or for a straight rest pose the one that moves `end` towards
/// `bend`; from straight to [`MAX_BEND`], measured from the rest pose.
fn hinge(
    hierarchy: &IkHierarchy,
    [upper, lower, end]: [Entity; 3],
    bend: Vec3,
) -> (IkJoint, IkJointLimits) {
    let world = |entity| hierarchy.world(entity).unwrap_or(Affine3A::IDENTITY);
    let position = |entity| Vec3::from(world(entity).translation);
    let above = position(lower) - position(upper);
    let below = position(end) - position(lower);
    let angle = above.angle_between(below);
    let axis = if angle > STRAIGHT {
        above.cross(below)
    } else {
        below.cross(bend)
    }
    .try_normalize()
    .unwrap_or_else(|| below.any_orthonormal_vector());
    let local = (world(lower).matrix3.inverse() * Vec3A::from(axis))
        .try_normalize()
        .map_or(Vec3::X, Vec3::from);
    let rest = hierarchy
        .local(lower)
        .map_or(Quat::IDENTITY, |(transform, _)| {
            transform.rotation.normalize()
        });
    let bent = if angle > STRAIGHT { angle } else { 0.0 };
    (
        IkJoint::new(IkJointModel::Hinge { axis: local }),
        IkJointLimits::hinge(-bent, MAX_BEND - bent).with_rest(rest),
    )
}

/// What building one humanoid's rig needs.
struct Builder<'a, 'c, 'w, 's> {
    commands: &'a mut Commands<'w, 's>,
    root: Entity,
    humanoid: &'a IkHumanoid,
    bones: &'a HumanoidBones,
    hierarchy: &'a IkHierarchy<'c, 'c>,
}

impl Builder<'_, '_, '_, '_> {
    /// The rig (its `bones` left for the caller to move in).
    fn build(mut self) -> Built {
        let forward = forward(|bone| self.position(bone));
        let joints = self.joint_models(forward);
        let (upper, reaches, elbows, look_axis) = self.upper_body(forward);
        let legs = self.legs();
        let twists = self.twists();
        let plants = self.humanoid.stepping.map(|_| {
            ["left", "right"].map(|side| {
                self.part(
                    format!("IkHumanoid {side} foot planted"),
                    Transform::default(),
                )
            })
        });
        Built {
            bones: HumanoidBones::default(),
            upper,
            legs,
            look_axis,
            elbows,
            reaches,
            joints,
            rest: self.rest_pose(),
            forward,
            plants,
            twists,
            bone_map: self.humanoid.bone_map.clone(),
            grounding: self.humanoid.grounding,
            stepping: self.humanoid.stepping.is_some(),
        }
    }

    fn world(&self, entity: Entity) -> Affine3A {
        self.hierarchy.world(entity).unwrap_or(Affine3A::IDENTITY)
    }

    fn position(&self, bone: B) -> Vec3 {
        self.entity_position(self.bones.bone(bone))
    }

    fn entity_position(&self, entity: Entity) -> Vec3 {
        Vec3::from(self.world(entity).translation)
    }

    /// Spawns one of the rig's parts.
    fn part(&mut self, name: String, bundle: impl Bundle) -> Entity {
        self.commands
            .spawn((Name::new(name), IkHumanoidPart(self.root), bundle))
            .id()
    }

    /// How many parent steps lead from `bottom` up to `top` (0 when they are one).
    fn steps(&self, top: Entity, bottom: Entity) -> u32 {
        let mut count = 0;
        let mut joint = bottom;
        while joint != top {
            let Some((_, Some(parent))) = self.hierarchy.local(joint) else {
                break;
            };
            joint = parent;
            count += 1;
        }
        count
    }

    /// The joints from `top` down to the bone `end`.
    fn reach(&self, end: Entity, top: Entity) -> Reach {
        Reach {
            end,
            parent: self
                .hierarchy
                .local(end)
                .and_then(|(_, parent)| parent)
                .unwrap_or(end),
            ancestors: self.steps(top, end),
        }
    }

    /// Gives the spine and the neck their stiffness, the elbows and the knees their
    /// hinges; the joints given something.
    fn joint_models(&mut self, forward: Vec3) -> Vec<Entity> {
        let bones = self.bones;
        let stiffness = self.humanoid.spine_stiffness;
        let mut joints = Vec::new();
        for &joint in &bones.spine {
            self.commands
                .entity(joint)
                .insert(IkJoint::default().with_stiffness(stiffness));
            joints.push(joint);
        }
        if let Some(neck) = bones.get(B::Neck) {
            self.commands
                .entity(neck)
                .insert(IkJoint::default().with_stiffness(stiffness * 0.5));
            joints.push(neck);
        }
        let limbs = [
            ([B::LeftUpperArm, B::LeftLowerArm, B::LeftHand], forward),
            ([B::RightUpperArm, B::RightLowerArm, B::RightHand], forward),
            ([B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot], -forward),
            ([B::RightUpperLeg, B::RightLowerLeg, B::RightFoot], -forward),
        ];
        for (limb, bend) in limbs {
            let joint = bones.bone(limb[1]);
            let model = hinge(self.hierarchy, limb.map(|bone| bones.bone(bone)), bend);
            self.commands.entity(joint).insert(model);
            joints.push(joint);
        }
        joints
    }

    /// The upper body's tree (both hands and the head, twice: a goal and a look-at, from
    /// the spine's first joint), its effectors' joints, the elbows' places in the hands'
    /// lists, and the head's forward in its own frame.
    fn upper_body(&mut self, forward: Vec3) -> (Entity, [Reach; 4], [u32; 2], Vec3) {
        let bones = self.bones;
        let spine = bones.spine[0];
        let [left_hand, right_hand, head] =
            [B::LeftHand, B::RightHand, B::Head].map(|bone| bones.bone(bone));
        let elbow = |lower, hand| self.steps(spine, hand) - self.steps(bones.bone(lower), hand);
        let elbows = [
            elbow(B::LeftLowerArm, left_hand),
            elbow(B::RightLowerArm, right_hand),
        ];
        let look_axis = (self.world(head).matrix3.inverse() * Vec3A::from(forward))
            .try_normalize()
            .map_or(Vec3::Z, Vec3::from);
        let reaches = [left_hand, right_hand, head, head].map(|end| self.reach(end, spine));
        let effector = |reach: Reach| {
            IkEffector::new(reach.joints(false), reach.end, IkTarget::Point(Vec3::ZERO))
                .with_weight(0.0)
        };
        let tree = IkTree::new(reaches.map(effector)).with_joint_model(IkJointModel::Ball);
        let upper = self.part("IkHumanoid upper body".into(), tree);
        (upper, reaches, elbows, look_axis)
    }

    /// An [`IkTwist`] for each limb of [`TWIST_LIMBS`] that has twist bones, each bone
    /// sharing by how far along the limb it stands in the rest pose (from its top joint,
    /// 0, to its end, 1):
    /// - a forearm's (a shin's): the hand's (the foot's) twist about the limb, the most of
    ///   it by the wrist;
    /// - an upper arm's (a thigh's): its own twist from the shoulder (the hip), the least
    ///   of it by the shoulder. Bones beside the lower arm take back what they do not
    ///   carry ([`IkTwistAxis::Outgoing`]); joints in line between the two (Rigify's) and
    ///   the upper arm itself carry their part, the lower arm the rest of it.
    fn twists(&mut self) -> Vec<Entity> {
        let mut parts = Vec::new();
        let bones = self.bones;
        for (limb, &(top, end, of, name)) in TWIST_LIMBS.iter().enumerate() {
            let joints = bones.twists(limb);
            if joints.is_empty() {
                continue;
            }
            let (top, end) = (bones.bone(top), bones.bone(end));
            let (from, along) = {
                let from = self.entity_position(top);
                (from, self.entity_position(end) - from)
            };
            let bone = |joint: Entity| {
                let at = self.entity_position(joint);
                let fraction = (at - from).dot(along) / along.length_squared();
                IkTwistBone {
                    joint,
                    fraction: if fraction.is_finite() {
                        fraction.clamp(0.0, 1.0)
                    } else {
                        0.5
                    },
                }
            };
            let twist = match of {
                TwistOf::End => IkTwist::new(end, joints.iter().map(|&joint| bone(joint))),
                // Joints in line: the lower arm hangs from one of them.
                TwistOf::Top
                    if self.hierarchy.local(end).and_then(|(_, parent)| parent) != Some(top) =>
                {
                    IkTwist::new(
                        end,
                        core::iter::once(top)
                            .chain(joints.iter().copied())
                            .map(bone),
                    )
                }
                TwistOf::Top => IkTwist::new(top, joints.iter().map(|&joint| bone(joint)))
                    .with_axis(IkTwistAxis::Outgoing { child: end }),
            };
            parts.push(self.part(format!("IkHumanoid {name} twist"), twist));
        }
        parts
    }

    /// The legs' chains, each from its thigh to its foot, and with grounding, the feet's
    /// targets and the [`IkGrounding`] on the root.
    fn legs(&mut self) -> [Leg; 2] {
        let bones = self.bones;
        let ground = Vec3::from(self.world(self.root).translation);
        let mut feet = Vec::new();
        let legs = [
            (
                [B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot],
                B::LeftToes,
                "left",
            ),
            (
                [B::RightUpperLeg, B::RightLowerLeg, B::RightFoot],
                B::RightToes,
                "right",
            ),
        ]
        .map(|(leg, toes, side)| {
            let [thigh, shin, foot] = leg.map(|bone| bones.bone(bone));
            let ankle = self.world(foot);
            let at = Vec3::from(ankle.translation);
            // The sole, on the root's ground: below the middle of the foot, half way from
            // the ankle to the toes' base when the rig has toes (the ray finds the ground
            // under the foot, not under the heel, and a tilt to the ground turns the foot
            // about its middle, the heel and the ball alike), else below the ankle.
            let over = bones.get(toes).map_or(at, |toes| {
                (at + Vec3::from(self.world(toes).translation)) * 0.5
            });
            let sole = ankle
                .inverse()
                .transform_point3(Vec3::new(over.x, ground.y, over.z));
            let reach = self.reach(foot, thigh);
            let chain = IkChain::new(reach.joints(false), foot, IkTarget::Point(Vec3::ZERO))
                .with_joint_model(IkJointModel::Ball)
                .with_weight(0.0);
            let chain = self.part(format!("IkHumanoid {side} leg"), chain);
            let grounded = self.humanoid.grounding.then(|| {
                let target = self.part(
                    format!("IkHumanoid {side} foot on the ground"),
                    Transform::from_translation(at),
                );
                feet.push(IkFoot {
                    leg: chain,
                    ankle: foot,
                    target,
                    sole,
                });
                target
            });
            Leg {
                chain,
                reach,
                knee: self.steps(thigh, shin),
                grounded,
                sole,
            }
        });
        if self.humanoid.grounding {
            let mut grounding =
                IkGrounding::new(bones.bone(B::Hips), feet).with_weight(self.humanoid.weight);
            let mut root = self.commands.entity(self.root);
            if self.humanoid.stepping.is_some() {
                // The steps plant the feet: the grounding finds the ground under them
                // (`GroundProbes`), its own feet and pelvis drop are off.
                grounding.enabled = false;
                root.insert(GroundProbes::default());
            }
            root.insert(grounding);
        }
        legs
    }

    /// The rest pose in the root's frame.
    fn rest_pose(&self) -> RestPose {
        let root = self.world(self.root).inverse();
        let in_root = |bone| {
            let (_, rotation, translation) =
                (root * self.world(self.bones.bone(bone))).to_scale_rotation_translation();
            (translation, rotation.normalize())
        };
        let at = |bone| in_root(bone).0;
        let leg = |[upper, lower, end]: [B; 3]| {
            at(upper).distance(at(lower)) + at(lower).distance(at(end))
        };
        let (hips, hips_rotation) = in_root(B::Hips);
        let (head, head_rotation) = in_root(B::Head);
        let [(left, left_rotation), (right, right_rotation)] =
            [B::LeftFoot, B::RightFoot].map(in_root);
        // Half way from the ankle to the toes' base, along the ground (as the grounding's
        // sole, see `legs`).
        let sole = |foot, toes| match self.bones.get(toes) {
            Some(_) => ((at(toes) - at(foot)) * 0.5).with_y(0.0),
            None => Vec3::ZERO,
        };
        RestPose {
            hips,
            hips_rotation,
            head,
            head_rotation,
            feet: [left, right],
            feet_rotation: [left_rotation, right_rotation],
            soles: [
                sole(B::LeftFoot, B::LeftToes),
                sole(B::RightFoot, B::RightToes),
            ],
            thighs: [at(B::LeftUpperLeg), at(B::RightUpperLeg)],
            legs: [
                leg([B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot]),
                leg([B::RightUpperLeg, B::RightLowerLeg, B::RightFoot]),
            ],
        }
    }
}
