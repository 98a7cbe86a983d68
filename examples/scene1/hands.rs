//! Both hands: the left hand reaches for a blue sphere too, in one `IkTree` with the right.
//!
//! The tree shares the ribs between the hands when "lean with the ribs" is on (for the
//! Jacobian methods: the two-bone method's limbs are the arms), and takes the right arm's
//! method and parameters from the Kinematics window, so the window's settings apply to
//! both hands.

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_jacobian_ik::kyle::{KyleSkeleton, WRIST_TO_RIBS};
use bevy_jacobian_ik::prelude::*;

use super::IkArm;
use super::goals::{GoalEntities, Pole};
use super::mode::DemoMode;

/// The blue sphere the left hand reaches for.
#[derive(Component)]
pub struct LeftTarget;

/// The entity carrying the both-hands `IkTree` (the ribs joint).
#[derive(Component)]
pub struct BothHands;

/// Where the blue sphere starts: in front of the robot, within the left arm's reach.
pub const LEFT_TARGET_START: Vec3 = Vec3::new(0.40, 1.16, 0.30);

/// Ancestors of each wrist in the tree: forearm and upper arm, plus the shoulder and the
/// ribs when the ribs lean.
const ARM_ANCESTORS: u32 = 2;

/// The ribs lean at most 20 degrees from upright and twist at most 20 either way.
pub fn ribs_limits() -> IkJointLimits {
    let limit = 20f32.to_radians();
    IkJointLimits::cone(Vec3::Y, limit, -limit, limit)
}

/// The tree over both arms, disabled until switched on: the right hand reaches for
/// `right_target`, the left for `left_target`.
pub fn both_hands_tree(
    skeleton: &KyleSkeleton,
    right_target: Entity,
    left_target: Entity,
) -> IkTree {
    let mut tree = skeleton.both_hands_tree(right_target, left_target);
    tree.settings.enabled = false;
    tree
}

/// What switching both hands changes in the scene, as `DemoMode` asks for it.
#[derive(SystemParam)]
pub struct HandSwitches<'w, 's> {
    trees: Query<'w, 's, &'static mut IkTree, With<BothHands>>,
    left_targets: Query<'w, 's, &'static mut Visibility, (With<LeftTarget>, Without<Pole>)>,
}

impl HandSwitches<'_, '_> {
    /// Both hands on (the tree solves, the chain rests; "IK enabled" moves over, and the
    /// blue sphere is shown) or off.
    pub fn set_active(&mut self, chain: &mut IkChain, on: bool) {
        let Ok(mut tree) = self.trees.single_mut() else {
            return;
        };
        if on {
            tree.settings.enabled = chain.settings.enabled;
            chain.settings.enabled = false;
        } else {
            chain.settings.enabled = tree.settings.enabled;
            tree.settings.enabled = false;
        }
        for mut visibility in &mut self.left_targets {
            *visibility = if on {
                Visibility::Inherited
            } else {
                Visibility::Hidden
            };
        }
    }
}

/// A pole on `effector`'s elbow (the wrist's parent: the joint before the last of the
/// hand's path, which ends at the wrist), or `None` for a path that names no elbow.
fn elbow_pole(effector: &IkEffector, entity: Entity) -> Option<IkPole> {
    let IkJoints::TipAndAncestors { ancestors, .. } = effector.joints else {
        return None;
    };
    let joint = ancestors.checked_sub(1).filter(|&joint| joint >= 1)?;
    Some(IkPole { entity, joint })
}

/// The head's look-at chain (neck and head, the face's +Z towards the white sphere).
#[derive(Component)]
pub struct HeadLook;

/// Limits for the neck and the head, so the look-at turns the head as a person would:
/// each swings at most 35 degrees and twists at most 40 either way about the spine.
pub fn neck_limits() -> IkJointLimits {
    IkJointLimits::cone(Vec3::Y, 35f32.to_radians(), -0.7, 0.7)
}

/// The head's look-at: a chain of the neck and the head, turning the face (+Z) towards
/// `target`. Disabled until switched on.
pub fn head_look_chain(skeleton: &KyleSkeleton, target: Entity) -> IkChain {
    let mut chain = skeleton.head_look_chain(target);
    chain.settings.enabled = false;
    chain
}

/// Copies the right arm chain's method and parameters (as the Kinematics window sets
/// them) to the tree, and its orientation goal to the right hand; with the pole on, each
/// elbow bends towards its own pole (the right one the chain's). With the head's
/// look-at on, it is the chain's job while the right arm's chain solves, and the tree's
/// third effector while both hands are on (the neck hangs under the ribs the hands
/// lean, so it is solved with them), but for the two-bone method, which solves position
/// goals only (and whose limbs are the arms: the ribs do not lean): then the head's
/// chain looks.
pub fn sync_tree_settings(
    chains: Query<&IkChain, (With<IkArm>, Without<HeadLook>)>,
    mut heads: Query<&mut IkChain, With<HeadLook>>,
    mut trees: Query<&mut IkTree, With<BothHands>>,
    mode: Res<DemoMode>,
    poles: Res<GoalEntities>,
) {
    let (Ok(chain), Ok(mut tree), Ok(mut head)) =
        (chains.single(), trees.single_mut(), heads.single_mut())
    else {
        return;
    };
    let two_bone = matches!(chain.settings.method, IkMethod::TwoBone { .. });
    let solving = match mode.both_hands {
        true => tree.settings.enabled,
        false => chain.settings.enabled,
    };
    // The head moves between the tree and its chain a frame apart: the one it leaves
    // lets its joints go in the frame it leaves (see `IkDriven`), so the one it joins
    // finds them free the frame after instead of reporting them shared.
    let tree_looks = mode.look && mode.both_hands && solving && !two_bone;
    let in_tree = tree_looks && !head.settings.enabled;
    let head_enabled = mode.look && solving && !tree_looks && tree.effectors.len() <= 2;
    if head.settings.enabled != head_enabled {
        head.settings.enabled = head_enabled;
    }
    let mut wanted = tree.clone();
    // The chain's method and parameters; the tree keeps its own weight and switch.
    wanted.settings = IkSettings {
        weight: tree.settings.weight,
        enabled: tree.settings.enabled,
        ..chain.settings
    };
    wanted.effectors[0].orientation = chain.effector.orientation;
    wanted.effectors.truncate(2);
    // The hands' paths up to the ribs (a joint both hands share), or the arms only: the
    // two-bone method poses the two joints at the top of each path that move that hand
    // only, which below the ribs would be the shoulder and the upper arm.
    let lean = mode.lean && !two_bone;
    for (effector, pole) in wanted
        .effectors
        .iter_mut()
        .zip([poles.pole, poles.left_pole])
    {
        if let IkJoints::TipAndAncestors { ancestors, .. } = &mut effector.joints {
            *ancestors = if lean { WRIST_TO_RIBS } else { ARM_ANCESTORS };
        }
        effector.pole = mode.pole.then(|| elbow_pole(effector, pole)).flatten();
    }
    if in_tree {
        // The head's effector as its chain has it (joints, eye, look-at; weight 1).
        wanted.effectors.push(head.effector.clone());
    }
    if *tree != wanted {
        *tree = wanted;
    }
}
