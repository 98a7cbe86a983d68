//! Chains given by joint names, for rigs that appear later (a glTF scene being spawned).

use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_reflect::prelude::*;

use crate::components::{IkChain, IkJoints};

/// An [`IkChain`] described by the `Name`s of its joints, for rigs loaded from glTF
/// (Mixamo-style names, any scale). Put it on the scene's root entity, next to its
/// `SceneRoot`: once entities named `tip` and `end_effector` exist below it, the
/// [`IkChain`] is inserted on the same entity, with `tip` and its `ancestors` nearest
/// ancestors as joints and everything else taken from `chain`.
///
/// ```
/// use bevy_ecs::entity::Entity;
/// use bevy_jacobian_ik::{IkChain, IkChainByName};
///
/// # let target = Entity::PLACEHOLDER;
/// let right_arm = IkChainByName::new(
///     "Right_Wrist_Joint_01",
///     2,
///     "Right_Middle_Finger_Joint_01c",
///     IkChain::default().with_target(target),
/// );
/// assert_eq!(right_arm.ancestors, 2);
/// ```
#[derive(Component, Reflect, Clone, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
pub struct IkChainByName {
    /// Name of the chain's last joint.
    pub tip: String,
    /// How many of the tip's ancestors also belong to the chain.
    pub ancestors: u32,
    /// Name of the end effector entity: the tip or one of its descendants.
    pub end_effector: String,
    /// The target, method and every other setting (its joints and effector are
    /// replaced by the named ones).
    pub chain: IkChain,
    /// Frames spent looking for the names (a warning after [`NAME_WAIT_FRAMES`]).
    #[reflect(ignore)]
    frames_waited: u32,
}

/// Frames after which a chain whose names have not appeared is reported (once): about
/// five seconds at 60 fps, longer than any scene takes to spawn.
pub const NAME_WAIT_FRAMES: u32 = 300;

impl IkChainByName {
    /// A chain over the joint named `tip` and its `ancestors` nearest ancestors, whose
    /// effector is the entity named `end_effector`, set up as `chain`.
    pub fn new(
        tip: impl Into<String>,
        ancestors: u32,
        end_effector: impl Into<String>,
        chain: IkChain,
    ) -> Self {
        Self {
            tip: tip.into(),
            ancestors,
            end_effector: end_effector.into(),
            chain,
            frames_waited: 0,
        }
    }
}

/// Inserts the [`IkChain`] of every [`IkChainByName`] whose joints have appeared.
pub fn resolve_chains_by_name(
    mut commands: Commands,
    mut pending: Query<(Entity, &mut IkChainByName), Without<IkChain>>,
    children: Query<&Children>,
    names: Query<&Name>,
) {
    for (root, mut named) in &mut pending {
        let find = |wanted: &str| {
            children
                .iter_descendants(root)
                .find(|entity| names.get(*entity).is_ok_and(|name| name.as_str() == wanted))
        };
        let (Some(tip), Some(end_effector)) = (find(&named.tip), find(&named.end_effector)) else {
            // Not spawned yet: look again next frame, and say so once if it takes long
            // (a misspelt name).
            let named = named.bypass_change_detection();
            named.frames_waited = named.frames_waited.saturating_add(1);
            if named.frames_waited == NAME_WAIT_FRAMES {
                warn!(
                    "IkChainByName on {root}: after {NAME_WAIT_FRAMES} frames there is still no `{}` and `{}` below it",
                    named.tip, named.end_effector
                );
            }
            continue;
        };
        let mut chain = named.chain.clone();
        chain.effector.joints = IkJoints::TipAndAncestors {
            tip,
            ancestors: named.ancestors,
        };
        chain.effector.end_effector = end_effector;
        commands.entity(root).insert(chain);
    }
}
