//! What resolving a solve's entities gives: its joints (parents first), their parents,
//! each effector's last joint and pole joint. Written by the gather when the component
//! is edited or the hierarchy changes under the joints; read every frame.

use bevy_ecs::entity::Entity;

use super::{PerEffector, PerJoint};

/// Where the resolved joint lists stand.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum Resolution {
    /// Not resolved (yet, or a resolve failed part-way): the next gather resolves.
    #[default]
    Unresolved,
    /// The lists below are the component's joints.
    Resolved,
    /// This joint's parent changed so that the component now names other joints than
    /// the ones listed: the solve waits for the component to be edited.
    Moved(Entity),
}

/// A solve's joints as resolved from its component and the hierarchy.
#[derive(Clone, Debug, Default)]
pub(crate) struct ResolvedJoints {
    pub state: Resolution,
    /// The joint entities in the skeleton's order (parents first).
    pub entities: PerJoint<Entity>,
    /// Each joint's parent entity when the joints were resolved.
    pub parents: PerJoint<Option<Entity>>,
    /// Each effector's last joint.
    pub tips: PerEffector<Entity>,
    /// Each effector's pole joint, as an index in the skeleton.
    pub poles: PerEffector<Option<usize>>,
    /// Which effectors list each joint: bit `k` for effector `k` (the 32nd and later
    /// share the last bit), for [`IkBlend::PerEffector`](crate::IkBlend::PerEffector).
    pub movers: PerJoint<u32>,
    /// Scratch of the resolve: one effector's joints; the joints by depth.
    pub listed: Vec<Entity>,
    pub by_depth: Vec<(usize, Entity)>,
}

impl ResolvedJoints {
    /// Where `joint` is in the joint list.
    pub fn index_of(&self, joint: Entity) -> Option<usize> {
        self.entities.iter().position(|entity| *entity == joint)
    }
}
