//! An [`IkHumanoid`]'s rig, built: its parts, and the goals passed on to its solves each
//! frame.

use bevy_ecs::prelude::*;
use bevy_math::Vec3;

use super::body::RestPose;
use super::bones::HumanoidBones;
use super::{IkHumanoid, IkHumanoidBoneName, IkHumanoidGoal, IkHumanoidPart, IkHumanoidState};
use crate::components::{
    IkBlend, IkChain, IkEffector, IkJoint, IkJointLimits, IkJoints, IkOrientation, IkPole,
    IkTarget, IkTree,
};
use crate::ground::{GroundProbes, IkGrounding};

/// The effectors of the upper body's tree, in this order.
const LEFT_HAND: usize = 0;
const RIGHT_HAND: usize = 1;
const HEAD: usize = 2;
const LOOK_AT: usize = 3;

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
    pub(super) look_axis: Vec3,
    /// Each hand's elbow: its index in the hand's joint list.
    pub(super) elbows: [u32; 2],
    /// The upper body's effectors' joints (the hands, the head, the head again).
    pub(super) reaches: [Reach; 4],
    /// The joints given an [`IkJoint`] (and limits), which are taken off again.
    pub(super) joints: Vec<Entity>,
    /// The rest pose, for the body's following.
    pub rest: RestPose,
    /// The character's forward in the rest pose, world space.
    pub forward: Vec3,
    /// The targets the planted feet's legs reach for, with stepping.
    pub plants: Option<[Entity; 2]>,
    /// The forearms' [`IkTwist`](crate::IkTwist)s, where they have twist bones.
    pub(super) twists: Vec<Entity>,
    /// What it was built from: it is built again when they change.
    pub(super) bone_map: Vec<IkHumanoidBoneName>,
    pub(super) grounding: bool,
    pub(super) stepping: bool,
}

/// An effector's joints: from the first joint down to the `end` bone (a hand, a foot, the
/// head), which is the effector.
#[derive(Clone, Copy, Debug)]
pub(super) struct Reach {
    pub(super) end: Entity,
    /// The end's parent, the last joint of a goal of position only (the end bone cannot
    /// move its own origin).
    pub(super) parent: Entity,
    /// How many joints above the end belong to the effector.
    pub(super) ancestors: u32,
}

impl Reach {
    /// The joints for a goal that turns the end bone (`turned`) or only places it.
    pub(super) fn joints(&self, turned: bool) -> IkJoints {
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
    pub(super) reach: Reach,
    /// The knee's index in the chain's joint list.
    pub(super) knee: u32,
    /// The grounding's target for the foot, with `grounding`.
    pub(super) grounded: Option<Entity>,
    /// The sole below the ankle, in the foot's frame: where the grounded foot stands.
    pub(super) sole: Vec3,
}

impl Built {
    /// Whether `humanoid` asks for another rig than this one.
    pub(super) fn is_for(&self, humanoid: &IkHumanoid) -> bool {
        self.bone_map == humanoid.bone_map
            && self.grounding == humanoid.grounding
            && self.stepping == humanoid.stepping.is_some()
    }

    /// The upper body's tree with `humanoid`'s goals, each blended by its own weight
    /// ([`IkBlend::PerEffector`]: an arm by its hand's, the shared spine by the largest),
    /// all of it by the humanoid's.
    fn upper_tree(&self, humanoid: &IkHumanoid, mut tree: IkTree) -> IkTree {
        let mut goals = [None; 4];
        goals[LEFT_HAND] = humanoid.left_hand;
        goals[RIGHT_HAND] = humanoid.right_hand;
        goals[HEAD] = humanoid.head;
        goals[LOOK_AT] = humanoid.look_at;
        // A NaN or out-of-range weight is passed on, for the solve to report.
        let weights = goals.map(|goal| goal.map_or(0.0, |goal| goal.weight));
        tree.settings.weight = humanoid.weight;
        tree.settings.blend = IkBlend::PerEffector;
        tree.settings.iterations = humanoid.iterations;
        tree.settings.tolerance = humanoid.tolerance;
        // Only the goals there are: an effector out of the solve would still cost its
        // rows. Without any, the left hand's stands in, at weight 0 (the tree idles).
        let present = (0..goals.len()).filter(|index| goals[*index].is_some());
        let indices: Vec<usize> = match present.clone().count() {
            0 => vec![LEFT_HAND],
            _ => present.collect(),
        };
        tree.effectors = indices
            .into_iter()
            .map(|index| {
                let goal = goals[index];
                let orientation = match index {
                    LOOK_AT => IkOrientation::LookAt {
                        axis: self.look_axis,
                    },
                    _ => orientation(goal),
                };
                let reach = self.reaches[index];
                IkEffector {
                    joints: reach.joints(orientation != IkOrientation::Free),
                    end_effector: reach.end,
                    target: goal.map_or(IkTarget::Point(Vec3::ZERO), |goal| goal.target.into()),
                    orientation,
                    pole: match index {
                        LEFT_HAND | RIGHT_HAND => pole(goal, self.elbows[index]),
                        _ => None,
                    },
                    weight: weights[index],
                    ..IkEffector::default()
                }
            })
            .collect();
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
                // The grounding lays its targets over the animation by the humanoid's
                // weight (between the animated sole and the ground): the leg reaches
                // them in full, and only at 0 is left to the animation.
                chain.settings.weight = if humanoid.weight > 0.0 {
                    1.0
                } else {
                    humanoid.weight
                };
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

/// Despawns a rig's solves and targets and takes its joints' models off.
pub(super) fn take_apart_rig(commands: &mut Commands, root: Entity, rig: &Built) {
    let targets = rig
        .legs
        .iter()
        .filter_map(|leg| leg.grounded)
        .chain(rig.plants.into_iter().flatten());
    for part in [rig.upper]
        .into_iter()
        .chain(rig.legs.iter().map(|leg| leg.chain))
        .chain(targets)
        .chain(rig.twists.iter().copied())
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
        entity.remove::<(IkGrounding, GroundProbes)>();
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

/// Passes each changed [`IkHumanoid`]'s goals on to its solves, and its weight to its
/// grounding (a solve is written only when something in it changes, so an unchanged
/// humanoid costs its solves nothing).
pub(crate) fn pass_goals(
    humanoids: Query<(Entity, Ref<IkHumanoid>, Ref<IkHumanoidState>)>,
    mut trees: Query<&mut IkTree, With<IkHumanoidPart>>,
    mut chains: Query<&mut IkChain, With<IkHumanoidPart>>,
    mut groundings: Query<&mut IkGrounding>,
) {
    for (root, humanoid, state) in &humanoids {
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
        if rig.grounding
            && let Ok(mut grounding) = groundings.get_mut(root)
            && grounding.weight.to_bits() != humanoid.weight.to_bits()
        {
            grounding.weight = humanoid.weight;
        }
    }
}
