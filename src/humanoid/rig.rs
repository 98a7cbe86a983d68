//! The solves an [`IkHumanoid`] builds from its bones, the goals passed on to them each
//! frame, and the pelvis that follows its goal.

use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemState;
use bevy_log::warn;
use bevy_math::{Affine3A, Quat, Vec3, Vec3A};
use bevy_transform::components::Transform;

use super::body::RestPose;
use super::bones::{HumanoidBone as B, HumanoidBones, Rig};
use super::{IkHumanoid, IkHumanoidBoneName, IkHumanoidGoal, IkHumanoidPart, IkHumanoidState};
use crate::components::{
    IkChain, IkEffector, IkJoint, IkJointLimits, IkJointModel, IkJoints, IkOrientation, IkPole,
    IkSolverSettings, IkTarget, IkTree,
};
use crate::ground::{IkFoot, IkGrounding};
use crate::hierarchy::IkHierarchy;
use crate::named::NAME_WAIT_FRAMES;

/// The effectors of the upper body's tree, in this order.
const LEFT_HAND: usize = 0;
const RIGHT_HAND: usize = 1;
const HEAD: usize = 2;
const LOOK_AT: usize = 3;

/// How far an elbow or a knee bends from straight, at most: 150 degrees.
const MAX_BEND: f32 = 150.0 * core::f32::consts::PI / 180.0;

/// A rest pose bent less than this (about 6 degrees) counts as straight: the limb's
/// hinge then bends the way a humanoid's does.
const STRAIGHT: f32 = 0.1;

/// How much of a foot's tilt to the ground counts, metres a radian (the grounding's
/// orientation goal).
const GROUND_TILT_WEIGHT: f32 = 0.5;

/// A humanoid's rig, built.
#[derive(Clone, Debug)]
pub(crate) struct Built {
    pub bones: HumanoidBones,
    /// The tree for the hands, the head and the look-at.
    pub upper: Entity,
    pub legs: [Leg; 2],
    /// The head's forward in the rest pose, in its own frame.
    look_axis: Vec3,
    /// Each hand's elbow: its index in the hand's joint list.
    elbows: [u32; 2],
    /// The upper body's effectors' joints (the hands, the head, the head again).
    reaches: [Reach; 4],
    /// The joints given an [`IkJoint`] (and limits), which are taken off again.
    joints: Vec<Entity>,
    /// The rest pose, for the body's following.
    pub rest: RestPose,
    /// The character's forward in the rest pose, world space.
    pub forward: Vec3,
    /// The targets the planted feet's legs reach for, with stepping.
    pub plants: Option<[Entity; 2]>,
    /// What it was built from: it is built again when they change.
    bone_map: Vec<IkHumanoidBoneName>,
    grounding: bool,
    stepping: bool,
}

/// An effector's joints: from the first joint down to the `end` bone (a hand, a foot, the
/// head), which is the effector.
#[derive(Clone, Copy, Debug)]
struct Reach {
    end: Entity,
    /// The end's parent, the last joint of a goal of position only (the end bone cannot
    /// move its own origin).
    parent: Entity,
    /// How many joints above the end belong to the effector.
    ancestors: u32,
}

impl Reach {
    /// The joints for a goal that turns the end bone (`turned`) or only places it.
    fn joints(&self, turned: bool) -> IkJoints {
        if turned {
            IkJoints::TipAndAncestors {
                tip: self.end,
                ancestors: self.ancestors,
            }
        } else {
            IkJoints::TipAndAncestors {
                tip: self.parent,
                ancestors: self.ancestors.saturating_sub(1),
            }
        }
    }
}

/// One leg's chain.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Leg {
    pub chain: Entity,
    reach: Reach,
    /// The knee's index in the chain's joint list.
    knee: u32,
    /// The grounding's target for the foot, with `grounding`.
    grounded: Option<Entity>,
    /// The sole below the ankle, in the foot's frame: where the grounded foot stands.
    sole: Vec3,
}

impl Built {
    /// Whether `humanoid` asks for another rig than this one.
    fn is_for(&self, humanoid: &IkHumanoid) -> bool {
        self.bone_map == humanoid.bone_map
            && self.grounding == humanoid.grounding
            && self.stepping == humanoid.stepping.is_some()
    }

    /// The upper body's tree with `humanoid`'s goals: blended by the largest of their
    /// weights, each effector weighted by its own in proportion.
    fn upper_tree(&self, humanoid: &IkHumanoid, mut tree: IkTree) -> IkTree {
        let mut goals = [None; 4];
        goals[LEFT_HAND] = humanoid.left_hand;
        goals[RIGHT_HAND] = humanoid.right_hand;
        goals[HEAD] = humanoid.head;
        goals[LOOK_AT] = humanoid.look_at;
        let weights = goals.map(|goal| goal.map_or(0.0, |goal| goal.weight * humanoid.weight));
        // A NaN or negative weight is passed on, for the solve to report.
        let largest = weights
            .into_iter()
            .fold(0.0f32, |a, w| if w.is_nan() || w > a { w } else { a });
        tree.settings.weight = largest;
        tree.settings.iterations = humanoid.iterations;
        tree.settings.tolerance = humanoid.tolerance;
        for (index, effector) in tree.effectors.iter_mut().enumerate() {
            let goal = goals[index];
            effector.weight = if largest > 0.0 {
                weights[index] / largest
            } else {
                weights[index]
            };
            effector.target = goal.map_or(IkTarget::Point(Vec3::ZERO), |goal| goal.target.into());
            effector.orientation = match index {
                LOOK_AT => IkOrientation::LookAt {
                    axis: self.look_axis,
                },
                _ => orientation(goal),
            };
            effector.joints =
                self.reaches[index].joints(effector.orientation != IkOrientation::Free);
            effector.pole = match index {
                LEFT_HAND | RIGHT_HAND => pole(goal, self.elbows[index]),
                _ => None,
            };
        }
        tree
    }

    /// Leg `side`'s chain with `humanoid`'s goal for its foot, or grounded, or left to
    /// the animation.
    fn leg_chain(&self, side: usize, humanoid: &IkHumanoid, mut chain: IkChain) -> IkChain {
        let goal = [humanoid.left_foot, humanoid.right_foot][side];
        let leg = self.legs[side];
        let effector = &mut chain.effector;
        chain.settings.iterations = humanoid.iterations;
        chain.settings.tolerance = humanoid.tolerance;
        let planted = self.plants.map(|plants| plants[side]);
        match (goal, planted.or(leg.grounded)) {
            (Some(goal), _) => {
                chain.settings.weight = goal.weight * humanoid.weight;
                effector.target = goal.target.into();
                effector.effector_offset = Vec3::ZERO;
                effector.orientation = orientation(Some(goal));
                effector.joints = leg
                    .reach
                    .joints(effector.orientation != IkOrientation::Free);
                effector.pole = pole(Some(goal), leg.knee);
            }
            (None, Some(target)) if planted.is_some() => {
                chain.settings.weight = humanoid.weight;
                effector.target = target.into();
                effector.effector_offset = Vec3::ZERO;
                effector.orientation = IkOrientation::MatchTarget {
                    weight: GROUND_TILT_WEIGHT,
                };
                effector.joints = leg.reach.joints(true);
                effector.pole = None;
            }
            (None, Some(target)) => {
                chain.settings.weight = humanoid.weight;
                effector.target = target.into();
                effector.effector_offset = leg.sole;
                effector.orientation = IkOrientation::MatchTarget {
                    weight: GROUND_TILT_WEIGHT,
                };
                effector.joints = leg.reach.joints(true);
                effector.pole = None;
            }
            (None, None) => {
                chain.settings.weight = 0.0;
                effector.target = IkTarget::Point(Vec3::ZERO);
                effector.orientation = IkOrientation::Free;
                effector.joints = leg.reach.joints(false);
                effector.pole = None;
            }
        }
        chain
    }
}

/// A goal's orientation: the target's rotation with its weight, or free.
fn orientation(goal: Option<IkHumanoidGoal>) -> IkOrientation {
    match goal {
        Some(goal) if goal.rotation_weight != 0.0 => IkOrientation::MatchTarget {
            weight: goal.rotation_weight,
        },
        _ => IkOrientation::Free,
    }
}

/// A goal's pole on the joint at `joint` (the elbow, the knee).
fn pole(goal: Option<IkHumanoidGoal>, joint: u32) -> Option<IkPole> {
    let entity = goal?.pole?;
    Some(IkPole { entity, joint })
}

/// The character's axes in its rest pose: its left (from the right thigh to the left),
/// up (from the hips to the head) and forward.
struct Facing {
    forward: Vec3,
}

impl Facing {
    fn of(position: impl Fn(B) -> Vec3) -> Facing {
        let left = (position(B::LeftUpperLeg) - position(B::RightUpperLeg)).normalize_or(Vec3::X);
        let up = position(B::Head) - position(B::Hips);
        let up = (up - left * left.dot(up)).normalize_or(Vec3::Y);
        Facing {
            forward: left.cross(up).normalize_or(Vec3::Z),
        }
    }
}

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

/// Finds the bones of every [`IkHumanoid`] not built yet (or whose bone map or grounding
/// changed) and builds its solves; a rig whose bones are not all there gets the error
/// and is tried again next frame (a scene still spawning), said once after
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
                let built = build(&mut commands, root, humanoid, bones, &hierarchy);
                let state = &mut *humanoid_state;
                *state = IkHumanoidState {
                    rig: Some(built),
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

/// The world transform of `entity`, or the identity.
fn world_of(hierarchy: &IkHierarchy, entity: Entity) -> Affine3A {
    hierarchy.world(entity).unwrap_or(Affine3A::IDENTITY)
}

/// How many parent steps lead from `bottom` up to `top` (0 when they are one).
fn steps(hierarchy: &IkHierarchy, top: Entity, bottom: Entity) -> u32 {
    let mut count = 0;
    let mut joint = bottom;
    while joint != top {
        let Some((_, Some(parent))) = hierarchy.local(joint) else {
            break;
        };
        joint = parent;
        count += 1;
    }
    count
}

/// The hinge of the joint between `upper` and `end` (an elbow, a knee): about the axis of
/// the rest pose's bend, or for a straight rest pose the one that moves `end` towards
/// `bend`; from straight to [`MAX_BEND`], measured from the rest pose.
fn hinge(
    hierarchy: &IkHierarchy,
    [upper, lower, end]: [Entity; 3],
    bend: Vec3,
) -> (IkJoint, IkJointLimits) {
    let joint = world_of(hierarchy, lower);
    let position = |entity| Vec3::from(world_of(hierarchy, entity).translation);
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
    let local = (joint.matrix3.inverse() * Vec3A::from(axis))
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

/// Spawns the solves of a humanoid whose `bones` are found, and gives its joints their
/// models: the spine's stiffness, the elbows' and knees' hinges.
fn build(
    commands: &mut Commands,
    root: Entity,
    humanoid: &IkHumanoid,
    bones: HumanoidBones,
    hierarchy: &IkHierarchy,
) -> Built {
    let position = |bone| Vec3::from(world_of(hierarchy, bones.bone(bone)).translation);
    let facing = Facing::of(position);
    let mut joints = Vec::new();
    let mut give =
        |commands: &mut Commands, joint: Entity, bundle: (IkJoint, Option<IkJointLimits>)| {
            let mut entity = commands.entity(joint);
            entity.insert(bundle.0);
            if let Some(limits) = bundle.1 {
                entity.insert(limits);
            }
            joints.push(joint);
        };
    let stiffness = humanoid.spine_stiffness;
    for &joint in &bones.spine {
        give(
            commands,
            joint,
            (IkJoint::default().with_stiffness(stiffness), None),
        );
    }
    if let Some(neck) = bones.get(B::Neck) {
        give(
            commands,
            neck,
            (IkJoint::default().with_stiffness(stiffness * 0.5), None),
        );
    }
    let limbs = [
        (
            [B::LeftUpperArm, B::LeftLowerArm, B::LeftHand],
            facing.forward,
        ),
        (
            [B::RightUpperArm, B::RightLowerArm, B::RightHand],
            facing.forward,
        ),
        (
            [B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot],
            -facing.forward,
        ),
        (
            [B::RightUpperLeg, B::RightLowerLeg, B::RightFoot],
            -facing.forward,
        ),
    ];
    for (limb, bend) in limbs {
        let (joint, limits) = hinge(hierarchy, limb.map(|bone| bones.bone(bone)), bend);
        give(commands, bones.bone(limb[1]), (joint, Some(limits)));
    }

    // The upper body: both hands and the head from the spine's first joint.
    let spine = bones.spine[0];
    let reach = |end: Entity, top: Entity| Reach {
        end,
        parent: hierarchy
            .local(end)
            .and_then(|(_, parent)| parent)
            .unwrap_or(end),
        ancestors: steps(hierarchy, top, end),
    };
    let effector = |reach: Reach| {
        IkEffector::new(reach.joints(false), reach.end, IkTarget::Point(Vec3::ZERO))
            .with_weight(0.0)
    };
    let (left_hand, right_hand, head) = (
        bones.bone(B::LeftHand),
        bones.bone(B::RightHand),
        bones.bone(B::Head),
    );
    let elbow = |lower, hand| steps(hierarchy, spine, hand) - steps(hierarchy, lower, hand);
    let elbows = [
        elbow(bones.bone(B::LeftLowerArm), left_hand),
        elbow(bones.bone(B::RightLowerArm), right_hand),
    ];
    let head_frame = world_of(hierarchy, head);
    let look_axis = (head_frame.matrix3.inverse() * Vec3A::from(facing.forward))
        .try_normalize()
        .map_or(Vec3::Z, Vec3::from);
    let reaches = [
        reach(left_hand, spine),
        reach(right_hand, spine),
        reach(head, spine),
        reach(head, spine),
    ];
    let tree = IkTree::new(reaches.map(effector)).with_joint_model(IkJointModel::Ball);
    let upper = commands
        .spawn((
            Name::new("IkHumanoid upper body"),
            IkHumanoidPart(root),
            tree,
        ))
        .id();

    // The legs, each from its thigh to its foot.
    let ground = Vec3::from(world_of(hierarchy, root).translation);
    let mut feet = Vec::new();
    let legs = [
        (B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot, "left"),
        (B::RightUpperLeg, B::RightLowerLeg, B::RightFoot, "right"),
    ]
    .map(|(thigh, shin, foot, side)| {
        let (thigh, shin, foot) = (bones.bone(thigh), bones.bone(shin), bones.bone(foot));
        let ankle = world_of(hierarchy, foot);
        let at = Vec3::from(ankle.translation);
        let sole = ankle
            .inverse()
            .transform_point3(at - Vec3::Y * (at.y - ground.y));
        let leg_reach = reach(foot, thigh);
        let chain = IkChain::new(leg_reach.joints(false), foot, IkTarget::Point(Vec3::ZERO))
            .with_joint_model(IkJointModel::Ball)
            .with_weight(0.0);
        let chain = commands
            .spawn((
                Name::new(format!("IkHumanoid {side} leg")),
                IkHumanoidPart(root),
                chain,
            ))
            .id();
        let grounded = humanoid.grounding.then(|| {
            let target = commands
                .spawn((
                    Name::new(format!("IkHumanoid {side} foot on the ground")),
                    IkHumanoidPart(root),
                    Transform::from_translation(at),
                ))
                .id();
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
            reach: leg_reach,
            knee: steps(hierarchy, thigh, shin),
            grounded,
            sole,
        }
    });
    if humanoid.grounding {
        commands
            .entity(root)
            .insert(IkGrounding::new(bones.bone(B::Hips), feet));
    }
    let root_frame = world_of(hierarchy, root);
    let in_root = |bone| {
        let (_, rotation, translation) = (root_frame.inverse()
            * world_of(hierarchy, bones.bone(bone)))
        .to_scale_rotation_translation();
        (translation, rotation.normalize())
    };
    let (hips, hips_rotation) = in_root(B::Hips);
    let [(left, left_rotation), (right, right_rotation)] = [B::LeftFoot, B::RightFoot].map(in_root);
    let thigh = |bone| in_root(bone).0;
    let leg = |[upper, lower, end]: [B; 3]| {
        thigh(upper).distance(thigh(lower)) + thigh(lower).distance(thigh(end))
    };
    let rest = RestPose {
        hips,
        hips_rotation,
        head: in_root(B::Head).0,
        feet: [left, right],
        feet_rotation: [left_rotation, right_rotation],
        thighs: [thigh(B::LeftUpperLeg), thigh(B::RightUpperLeg)],
        legs: [
            leg([B::LeftUpperLeg, B::LeftLowerLeg, B::LeftFoot]),
            leg([B::RightUpperLeg, B::RightLowerLeg, B::RightFoot]),
        ],
    };
    let plants = humanoid.stepping.map(|_| {
        ["left", "right"].map(|side| {
            commands
                .spawn((
                    Name::new(format!("IkHumanoid {side} foot planted")),
                    IkHumanoidPart(root),
                    Transform::default(),
                ))
                .id()
        })
    });
    Built {
        bones,
        upper,
        legs,
        look_axis,
        elbows,
        reaches,
        joints,
        rest,
        forward: facing.forward,
        plants,
        bone_map: humanoid.bone_map.clone(),
        grounding: humanoid.grounding,
        stepping: humanoid.stepping.is_some(),
    }
}

/// Despawns a rig's solves and targets and takes its joints' models off.
fn take_apart_rig(commands: &mut Commands, root: Entity, rig: &Built) {
    let targets = rig
        .legs
        .iter()
        .filter_map(|leg| leg.grounded)
        .chain(rig.plants.into_iter().flatten());
    for part in [rig.upper]
        .into_iter()
        .chain(rig.legs.iter().map(|leg| leg.chain))
        .chain(targets)
    {
        if let Ok(mut entity) = commands.get_entity(part) {
            entity.despawn();
        }
    }
    for &joint in &rig.joints {
        if let Ok(mut entity) = commands.get_entity(joint) {
            entity.remove::<(IkJoint, IkJointLimits)>();
        }
    }
    if rig.grounding
        && let Ok(mut entity) = commands.get_entity(root)
    {
        entity.remove::<IkGrounding>();
    }
}

/// An [`IkHumanoid`] removed takes its rig apart (its joints keep the pose they hold).
pub(crate) fn take_apart(
    removed: On<Remove, IkHumanoid>,
    mut states: Query<&mut IkHumanoidState>,
    mut commands: Commands,
) {
    if let Ok(mut state) = states.get_mut(removed.entity) {
        if let Some(rig) = state.rig.take() {
            take_apart_rig(&mut commands, removed.entity, &rig);
        }
        *state = IkHumanoidState::default();
    }
}

/// Passes each changed [`IkHumanoid`]'s goals on to its solves (a solve is written only
/// when something in it changes, so an unchanged humanoid costs its solves nothing).
pub(crate) fn pass_goals(
    humanoids: Query<(Ref<IkHumanoid>, Ref<IkHumanoidState>)>,
    mut trees: Query<&mut IkTree, With<IkHumanoidPart>>,
    mut chains: Query<&mut IkChain, With<IkHumanoidPart>>,
) {
    for (humanoid, state) in &humanoids {
        if !humanoid.is_changed() && !state.is_changed() {
            continue;
        }
        let Some(rig) = &state.rig else {
            continue;
        };
        if let Ok(mut tree) = trees.get_mut(rig.upper) {
            let passed = rig.upper_tree(&humanoid, tree.clone());
            tree.set_if_neq(passed);
        }
        for (side, leg) in rig.legs.iter().enumerate() {
            if let Ok(mut chain) = chains.get_mut(leg.chain) {
                let passed = rig.leg_chain(side, &humanoid, chain.clone());
                chain.set_if_neq(passed);
            }
        }
    }
}
