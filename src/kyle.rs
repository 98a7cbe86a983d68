//! Spawns the Kyle-like skeleton of the coursework's Scene1 as Bevy entities, and the
//! IK and FK components of its two arms.

use bevy_ecs::prelude::*;
use bevy_math::Vec3;
use bevy_transform::components::Transform;
use jacobian_ik::rigs::{
    KYLE_LEFT_ARM, KYLE_LEFT_EFFECTOR, KYLE_RIGHT_ARM, KYLE_RIGHT_EFFECTOR, KYLE_SKELETON,
    kyle_right_finger_tip_offset,
};

use crate::{
    FkController, IkChain, IkEffector, IkJointModel, IkJoints, IkOrientation, IkSolverSettings,
    IkTarget, IkTree,
};

/// A side of the robot (its own right and left).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The robot's right (-X).
    Right,
    /// The robot's left (+X).
    Left,
}

/// Ancestors of a wrist up to and including the ribs: forearm, upper arm, shoulder, ribs.
pub const WRIST_TO_RIBS: u32 = 4;

/// The spawned skeleton: every joint entity by name.
#[derive(Clone, Debug)]
pub struct KyleSkeleton {
    /// The `Root` joint (child of the entity passed to [`spawn_kyle_skeleton`]).
    pub root: Entity,
    joints: Vec<(&'static str, Entity)>,
}

impl KyleSkeleton {
    /// The joint entity with this name (as in [`jacobian_ik::rigs::KYLE_SKELETON`]).
    pub fn joint(&self, name: &str) -> Option<Entity> {
        self.joints
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, e)| *e)
    }

    /// Every joint, parents before children.
    pub fn joints(&self) -> impl Iterator<Item = (&'static str, Entity)> + '_ {
        self.joints.iter().copied()
    }

    fn expect(&self, name: &str) -> Entity {
        self.joint(name)
            .unwrap_or_else(|| panic!("{name} is part of the Kyle skeleton"))
    }

    /// Scene1's IK chain: the right wrist and its two ancestors, reaching with the middle
    /// fingertip for `target`.
    pub fn right_arm_chain(&self, target: impl Into<IkTarget>) -> IkChain {
        IkChain::new(
            IkJoints::TipAndAncestors {
                tip: self.expect(KYLE_RIGHT_ARM[2]),
                ancestors: 2,
            },
            self.expect(KYLE_RIGHT_EFFECTOR),
            target,
        )
        .with_effector_offset(kyle_right_finger_tip_offset())
    }

    /// One hand as an [`IkTree`] effector: the `side`'s wrist and its `ancestors` nearest
    /// ancestors ([`WRIST_TO_RIBS`] reaches the ribs), the middle fingertip reaching for
    /// `target`.
    pub fn hand_effector(
        &self,
        side: Side,
        ancestors: u32,
        target: impl Into<IkTarget>,
    ) -> IkEffector {
        let (arm, effector, mirror) = match side {
            Side::Right => (KYLE_RIGHT_ARM, KYLE_RIGHT_EFFECTOR, Vec3::ONE),
            Side::Left => (KYLE_LEFT_ARM, KYLE_LEFT_EFFECTOR, Vec3::new(-1.0, 1.0, 1.0)),
        };
        IkEffector::new(
            IkJoints::TipAndAncestors {
                tip: self.expect(arm[2]),
                ancestors,
            },
            self.expect(effector),
            target,
        )
        // The left finger mirrors the right one.
        .with_effector_offset(kyle_right_finger_tip_offset() * mirror)
    }

    /// Both hands solved together on the ribs they share, the right fingertip reaching
    /// for `right` and the left for `left`.
    pub fn both_hands_tree(&self, right: impl Into<IkTarget>, left: impl Into<IkTarget>) -> IkTree {
        IkTree::new([
            self.hand_effector(Side::Right, WRIST_TO_RIBS, right),
            self.hand_effector(Side::Left, WRIST_TO_RIBS, left),
        ])
    }

    /// The head's look-at: a chain of the neck and the head (ball joints), turning the
    /// face (+Z) towards `target`.
    pub fn head_look_chain(&self, target: impl Into<IkTarget>) -> IkChain {
        let head = self.expect("Head");
        IkChain::new(
            IkJoints::TipAndAncestors {
                tip: head,
                ancestors: 1,
            },
            head,
            target,
        )
        .with_joint_model(IkJointModel::Ball)
        .with_orientation(IkOrientation::LookAt { axis: Vec3::Z })
    }

    /// Scene1's FK controller: shoulder, elbow and wrist of the left arm.
    pub fn left_arm_controller(&self) -> FkController {
        FkController::new(KYLE_LEFT_ARM.map(|name| self.expect(name)))
    }
}

/// Spawns the skeleton under `parent` (the robot entity, whose transform places the
/// robot; the skeleton's rest pose has its feet at the parent's origin). Each joint gets
/// a `Name` and a `Transform` whose translation is the bone from its parent.
pub fn spawn_kyle_skeleton(commands: &mut Commands, parent: Entity) -> KyleSkeleton {
    let mut joints: Vec<(&'static str, Entity)> = Vec::with_capacity(KYLE_SKELETON.len());
    for joint in KYLE_SKELETON {
        let (parent_entity, parent_position) = match joint.parent {
            Some(name) => {
                let index = joints
                    .iter()
                    .position(|(n, _)| *n == name)
                    .expect("parents come first");
                let parent_rest = KYLE_SKELETON[index].rest_position;
                (joints[index].1, parent_rest)
            }
            None => (parent, Vec3::ZERO),
        };
        let entity = commands
            .spawn((
                Name::new(joint.name),
                Transform::from_translation(joint.rest_position - parent_position),
                ChildOf(parent_entity),
            ))
            .id();
        joints.push((joint.name, entity));
    }
    KyleSkeleton {
        root: joints[0].1,
        joints,
    }
}
