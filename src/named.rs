//! Chains and trees given by joint names, for rigs that appear later (a glTF scene being
//! spawned), with joint limits measured from the pose the rig spawned in.

use bevy_ecs::name::Name;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemState;
use bevy_log::warn;
use bevy_reflect::prelude::*;
use bevy_transform::components::Transform;

use crate::components::{IkChain, IkEffector, IkJointLimits, IkJoints, IkTree};

/// Frames after which a chain or tree whose names have not appeared is reported (once):
/// about five seconds at 60 fps, longer than any scene takes to spawn.
pub const NAME_WAIT_FRAMES: u32 = 300;

/// One effector given by names: the joint named `tip` and its `ancestors` nearest
/// ancestors, reaching with the entity named `end_effector`.
#[derive(Reflect, Clone, Debug, PartialEq, Default)]
#[reflect(Default, Debug)]
pub struct IkNamedEffector {
    /// Name of the effector's last joint.
    pub tip: String,
    /// How many of the tip's ancestors also belong to it.
    pub ancestors: u32,
    /// Name of the end effector entity: the tip or one of its descendants.
    pub end_effector: String,
    /// The target, offset, orientation, pole and weight (its joints and end effector
    /// are replaced by the named ones).
    pub effector: IkEffector,
}

impl IkNamedEffector {
    /// The joint named `tip` and its `ancestors` nearest ancestors, whose effector is the
    /// entity named `end_effector`, set up as `effector`.
    pub fn new(
        tip: impl Into<String>,
        ancestors: u32,
        end_effector: impl Into<String>,
        effector: IkEffector,
    ) -> Self {
        Self {
            tip: tip.into(),
            ancestors,
            end_effector: end_effector.into(),
            effector,
        }
    }
}

/// Limits for the joint named `joint`, measured from the pose the rig spawned in: its
/// `rest` is that pose's rotation times the `rest` given (identity: the spawned pose
/// itself), so a rig whose rest rotations are not the identity (Mixamo-style) keeps
/// sensible limits.
#[derive(Reflect, Clone, Debug, PartialEq, Default)]
#[reflect(Default, Debug)]
pub struct IkNamedLimits {
    /// Name of the joint.
    pub joint: String,
    /// The limits, relative to the spawned pose.
    pub limits: IkJointLimits,
}

impl IkNamedLimits {
    /// `limits` on the joint named `joint`, relative to its spawned pose.
    pub fn new(joint: impl Into<String>, limits: IkJointLimits) -> Self {
        Self {
            joint: joint.into(),
            limits,
        }
    }
}

/// An [`IkChain`] described by the `Name`s of its joints, for rigs loaded from glTF
/// (Mixamo-style names, any scale). Put it on the scene's root entity, next to its
/// `SceneRoot`: once the named entities exist below it, the [`IkChain`] is inserted on
/// the same entity (with the named joints and end effector, everything else taken from
/// `chain`), and each of `limits` as an [`IkJointLimits`] on its joint.
///
/// ```
/// use bevy_ecs::entity::Entity;
/// use bevy_jacobian_ik::{IkChain, IkChainByName, IkJointLimits, IkNamedLimits};
///
/// # let target = Entity::PLACEHOLDER;
/// let right_arm = IkChainByName::new(
///     "Right_Wrist_Joint_01",
///     2,
///     "Right_Middle_Finger_Joint_01c",
///     IkChain::default().with_target(target),
/// )
/// // The elbow bends up to 2.5 rad either way from the pose the rig spawned in.
/// .with_limits(IkNamedLimits::new("Right_Forearm_Joint_01", IkJointLimits::hinge(-2.5, 2.5)));
/// assert_eq!(right_arm.limits.len(), 1);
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
    /// Joint limits by joint name, relative to the spawned pose.
    pub limits: Vec<IkNamedLimits>,
    /// Frames spent looking for the names (a warning after [`NAME_WAIT_FRAMES`]).
    #[reflect(ignore)]
    frames_waited: u32,
}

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
            limits: Vec::new(),
            frames_waited: 0,
        }
    }

    /// The same chain with `limits` on a named joint.
    pub fn with_limits(mut self, limits: IkNamedLimits) -> Self {
        self.limits.push(limits);
        self
    }
}

/// An [`IkTree`] described by the `Name`s of its effectors' joints: the counterpart of
/// [`IkChainByName`] for several effectors (both feet on a pelvis, both hands on a
/// spine). Once every named entity exists below the entity it is on, the [`IkTree`] is
/// inserted there, with `tree`'s settings and the named effectors, and each of `limits`
/// on its joint.
///
/// ```
/// use bevy_ecs::entity::Entity;
/// use bevy_jacobian_ik::{IkEffector, IkNamedEffector, IkTree, IkTreeByName};
///
/// # let (left, right) = (Entity::PLACEHOLDER, Entity::PLACEHOLDER);
/// let feet = IkTreeByName::new(
///     [
///         IkNamedEffector::new("Left_Shin", 1, "Left_Ankle", IkEffector::default().with_target(left)),
///         IkNamedEffector::new("Right_Shin", 1, "Right_Ankle", IkEffector::default().with_target(right)),
///     ],
///     IkTree::default(),
/// );
/// assert_eq!(feet.effectors.len(), 2);
/// ```
#[derive(Component, Reflect, Clone, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
pub struct IkTreeByName {
    /// The named effectors.
    pub effectors: Vec<IkNamedEffector>,
    /// The settings (its effectors are replaced by the named ones).
    pub tree: IkTree,
    /// Joint limits by joint name, relative to the spawned pose.
    pub limits: Vec<IkNamedLimits>,
    /// Frames spent looking for the names (a warning after [`NAME_WAIT_FRAMES`]).
    #[reflect(ignore)]
    frames_waited: u32,
}

impl IkTreeByName {
    /// A tree of the named `effectors`, solved with `tree`'s settings.
    pub fn new(effectors: impl IntoIterator<Item = IkNamedEffector>, tree: IkTree) -> Self {
        Self {
            effectors: effectors.into_iter().collect(),
            tree,
            limits: Vec::new(),
            frames_waited: 0,
        }
    }

    /// The same tree with `limits` on a named joint.
    pub fn with_limits(mut self, limits: IkNamedLimits) -> Self {
        self.limits.push(limits);
        self
    }
}

/// Limits found by name, each with its joint.
type JointsLimits = Vec<(Entity, IkJointLimits)>;

/// The entities below a root, found by name.
struct Named<'a, 'w, 's> {
    root: Entity,
    children: &'a Query<'w, 's, &'static Children>,
    names: &'a Query<'w, 's, &'static Name>,
}

impl Named<'_, '_, '_> {
    fn find(&self, wanted: &str) -> Option<Entity> {
        self.children.iter_descendants(self.root).find(|entity| {
            self.names
                .get(*entity)
                .is_ok_and(|name| name.as_str() == wanted)
        })
    }

    /// `template` with the joint named `tip` and its `ancestors` nearest ancestors as
    /// joints and the entity named `end_effector` as end effector, or the first name
    /// missing.
    fn effector<'n>(
        &self,
        tip: &'n str,
        ancestors: u32,
        end_effector: &'n str,
        template: &IkEffector,
    ) -> Result<IkEffector, &'n str> {
        let tip = self.find(tip).ok_or(tip)?;
        let end_effector = self.find(end_effector).ok_or(end_effector)?;
        let mut effector = template.clone();
        effector.joints = IkJoints::TipAndAncestors { tip, ancestors };
        effector.end_effector = end_effector;
        Ok(effector)
    }

    /// The `wanted` effectors (tip, ancestors, end effector, template) and `limits`
    /// found, or the first name missing.
    fn find_all<'n>(
        &self,
        wanted: impl IntoIterator<Item = (&'n str, u32, &'n str, &'n IkEffector)>,
        limits: &'n [IkNamedLimits],
        transforms: &Query<&Transform>,
    ) -> Result<(Vec<IkEffector>, JointsLimits), String> {
        let effectors = wanted
            .into_iter()
            .map(|(tip, ancestors, end_effector, template)| {
                self.effector(tip, ancestors, end_effector, template)
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(str::to_owned)?;
        let limits = self.limits(limits, transforms).map_err(str::to_owned)?;
        Ok((effectors, limits))
    }

    /// Each of `limits` with its joint, the rest from the joint's spawned pose, or the
    /// first name missing.
    fn limits<'n>(
        &self,
        limits: &'n [IkNamedLimits],
        transforms: &Query<&Transform>,
    ) -> Result<JointsLimits, &'n str> {
        limits
            .iter()
            .map(|named| {
                let joint = self.find(&named.joint).ok_or(named.joint.as_str())?;
                let spawned = transforms
                    .get(joint)
                    .map_or(bevy_math::Quat::IDENTITY, |t| t.rotation.normalize());
                Ok((joint, named.limits.with_rest(spawned * named.limits.rest)))
            })
            .collect()
    }
}

/// Counts a frame of waiting for `missing` below `root`, and says so once if it takes
/// long (a misspelt name).
fn wait(frames_waited: &mut u32, root: Entity, kind: &str, missing: &str) {
    *frames_waited = frames_waited.saturating_add(1);
    if *frames_waited == NAME_WAIT_FRAMES {
        warn!(
            "{kind} on {root}: after {NAME_WAIT_FRAMES} frames there is still no `{missing}` below it"
        );
    }
}

/// What [`resolve_by_name`] reads and writes.
pub type ResolveByName<'w, 's> = (
    Commands<'w, 's>,
    Query<'w, 's, (Entity, &'static mut IkChainByName), Without<IkChain>>,
    Query<'w, 's, (Entity, &'static mut IkTreeByName), Without<IkTree>>,
    Query<'w, 's, &'static Children>,
    Query<'w, 's, &'static Name>,
    Query<'w, 's, &'static Transform>,
);

/// Inserts the [`IkChain`] of every [`IkChainByName`] and the [`IkTree`] of every
/// [`IkTreeByName`] whose named entities have appeared, with their limits.
///
/// Exclusive, so what it inserts is there for this frame's solve without a sync point of
/// Bevy's; [`KinematicsPlugin`](crate::KinematicsPlugin) runs it only while a rig is
/// still to be found ([`waiting_for_names`]).
pub fn resolve_by_name(world: &mut World, state: &mut SystemState<ResolveByName>) {
    let (mut commands, mut chains, mut trees, children, names, transforms) = state.get_mut(world);
    for (root, mut named) in &mut chains {
        let by_name = Named {
            root,
            children: &children,
            names: &names,
        };
        let wanted = (
            named.tip.as_str(),
            named.ancestors,
            named.end_effector.as_str(),
            &named.chain.effector,
        );
        let found = by_name.find_all([wanted], &named.limits, &transforms).map(
            |(mut effectors, limits)| {
                let mut chain = named.chain.clone();
                chain.effector = effectors.pop().unwrap_or_default();
                (chain, limits)
            },
        );
        let frames_waited = &mut named.bypass_change_detection().frames_waited;
        settle(&mut commands, root, found, frames_waited, "IkChainByName");
    }
    for (root, mut named) in &mut trees {
        let by_name = Named {
            root,
            children: &children,
            names: &names,
        };
        let wanted = named.effectors.iter().map(|effector| {
            (
                effector.tip.as_str(),
                effector.ancestors,
                effector.end_effector.as_str(),
                &effector.effector,
            )
        });
        let found =
            by_name
                .find_all(wanted, &named.limits, &transforms)
                .map(|(effectors, limits)| {
                    let mut tree = named.tree.clone();
                    tree.effectors = effectors;
                    (tree, limits)
                });
        let frames_waited = &mut named.bypass_change_detection().frames_waited;
        settle(&mut commands, root, found, frames_waited, "IkTreeByName");
    }
    state.apply(world);
}

/// Whether an [`IkChainByName`] or an [`IkTreeByName`] is still to be found (the run
/// condition of [`resolve_by_name`]).
pub fn waiting_for_names(
    chains: Query<(), (With<IkChainByName>, Without<IkChain>)>,
    trees: Query<(), (With<IkTreeByName>, Without<IkTree>)>,
) -> bool {
    !chains.is_empty() || !trees.is_empty()
}

/// Inserts a `found` chain or tree on `root` and its limits on their joints, or counts a
/// frame of waiting for the name missing.
fn settle<C: Component>(
    commands: &mut Commands,
    root: Entity,
    found: Result<(C, JointsLimits), String>,
    frames_waited: &mut u32,
    kind: &str,
) {
    match found {
        Ok((component, limits)) => {
            for (joint, limits) in limits {
                commands.entity(joint).insert(limits);
            }
            commands.entity(root).insert(component);
        }
        Err(missing) => wait(frames_waited, root, kind, &missing),
    }
}
