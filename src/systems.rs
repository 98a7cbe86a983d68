//! The IK systems: gather joint poses of this frame, solve in parallel, write rotations.

use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_math::{Affine3A, Vec3};
use bevy_transform::components::Transform;
use jacobian_ik::{IkError, Joint, SolveOutcome, SolveReport, Solver};

use crate::components::{IkChain, IkInvalid, IkJoint, IkJoints, IkState, IkStatus, IkTarget};

/// Deeper hierarchies than this are treated as broken (a guard, not a real limit).
const MAX_DEPTH: usize = 4096;

/// Per-chain scratch kept between frames so the steady-state path does not allocate:
/// the gathered chain, the solver's buffers, the resolved joint entities, and the pose
/// waiting to be written. Added with every [`IkChain`].
#[derive(Component, Default, Debug, Clone)]
pub struct IkSolveCache {
    pub(crate) chain: jacobian_ik::Chain,
    pub(crate) solver: Solver,
    pub(crate) entities: Vec<Entity>,
    pub(crate) pending_write: bool,
    pub(crate) target: Vec3,
}

impl IkSolveCache {
    /// The joint entities of the last solve, root first.
    pub fn joints(&self) -> &[Entity] {
        &self.entities
    }

    /// The world-space target of the last solve.
    pub fn target(&self) -> Vec3 {
        self.target
    }

    /// Makes [`IkSolveCache::axes`] show the current pose's axes even when the last solve
    /// needed no iteration (debug drawing).
    pub fn refresh_axes(&mut self) {
        self.solver.refresh_axes(&self.chain, self.target);
    }

    /// World rotation axis and Jacobian column of each degree of freedom of the last
    /// iteration, with the joint each belongs to.
    pub fn axes(&self) -> impl Iterator<Item = (Entity, Vec3, Vec3)> + '_ {
        let mut owners = self
            .chain
            .joints
            .iter()
            .zip(&self.entities)
            .flat_map(|(joint, entity)| core::iter::repeat_n(*entity, joint.model.dofs()));
        self.solver
            .axes_and_columns()
            .filter_map(move |(axis, column)| owners.next().map(|e| (e, axis, column)))
    }
}

/// Read access to the hierarchy's local transforms.
pub(crate) type Hierarchy<'w, 's> = Query<'w, 's, (&'static Transform, Option<&'static ChildOf>)>;

/// World transform of `entity` composed from this frame's local `Transform`s (not last
/// frame's `GlobalTransform`), or `None` if it has no `Transform`.
pub(crate) fn world_affine(hierarchy: &Hierarchy, entity: Entity) -> Option<Affine3A> {
    let (transform, mut parent) = hierarchy.get(entity).ok()?;
    let mut world = transform.compute_affine();
    for _ in 0..MAX_DEPTH {
        let Some(child_of) = parent else {
            return Some(world);
        };
        let Ok((transform, next)) = hierarchy.get(child_of.parent()) else {
            // The parent has no Transform: Bevy's propagation stops there too.
            return Some(world);
        };
        world = transform.compute_affine() * world;
        parent = next;
    }
    None
}

/// Solves every enabled chain, in parallel, into its [`IkSolveCache`].
pub fn solve_ik_chains(
    mut chains: Query<(Entity, &IkChain, &mut IkStatus, &mut IkSolveCache)>,
    hierarchy: Hierarchy,
    joint_models: Query<&IkJoint>,
) {
    // Most apps have no per-joint override: skip a lookup per joint then.
    let overrides = (!joint_models.is_empty()).then_some(&joint_models);
    chains
        .par_iter_mut()
        .for_each(|(entity, chain, mut status, mut cache)| {
            // Scratch space: writing it is not a change anyone needs to see.
            let cache = cache.bypass_change_detection();
            cache.pending_write = false;
            if !chain.enabled {
                if status.state != IkState::Disabled {
                    status.state = IkState::Disabled;
                    status.iterations = 0;
                }
                return;
            }
            let result = solve_chain(chain, cache, &hierarchy, overrides);
            let next = match result {
                Ok(report) => {
                    cache.pending_write = report.iterations > 0;
                    IkStatus {
                        error: report.error,
                        iterations: report.iterations,
                        state: match report.outcome {
                            SolveOutcome::Converged => IkState::Converged,
                            SolveOutcome::Moving => IkState::Moving,
                            SolveOutcome::Stalled => IkState::Unreachable,
                        },
                    }
                }
                Err(reason) => {
                    if status.state != IkState::Invalid(reason) {
                        warn!("IK chain {entity}: {reason}");
                    }
                    IkStatus {
                        error: status.error,
                        iterations: 0,
                        state: IkState::Invalid(reason),
                    }
                }
            };
            // Only touch the status when it changes, so change detection stays useful.
            if *status != next {
                *status = next;
            }
        });
}

/// Writes the rotations solved this frame to the joints' `Transform`s.
pub fn write_ik_poses(mut chains: Query<&mut IkSolveCache>, mut transforms: Query<&mut Transform>) {
    for mut cache in &mut chains {
        if !cache.pending_write {
            continue;
        }
        let cache = cache.bypass_change_detection();
        cache.pending_write = false;
        for (entity, joint) in cache.entities.iter().zip(&cache.chain.joints) {
            // The solver never produces a non-finite rotation; this is the last guard.
            if !joint.rotation.is_finite() {
                continue;
            }
            if let Ok(mut transform) = transforms.get_mut(*entity)
                && transform.rotation != joint.rotation
            {
                transform.rotation = joint.rotation;
            }
        }
    }
}

/// Gathers the chain's pose of this frame and solves it.
fn solve_chain(
    chain: &IkChain,
    cache: &mut IkSolveCache,
    hierarchy: &Hierarchy,
    joint_models: Option<&Query<&IkJoint>>,
) -> Result<SolveReport, IkInvalid> {
    let settings = chain.settings();
    settings.validate().map_err(|e| invalid(e, cache))?;
    resolve_joints(&chain.joints, &mut cache.entities, hierarchy)?;
    let Some(&last) = cache.entities.last() else {
        return Err(IkInvalid::NoJoints);
    };

    // Joints, checked to form a line from parent to child; the first one's parent is
    // the chain's base.
    cache.chain.joints.clear();
    let mut previous: Option<Entity> = None;
    let mut base_parent: Option<Entity> = None;
    for &entity in &cache.entities {
        let (transform, parent) = hierarchy
            .get(entity)
            .map_err(|_| IkInvalid::MissingJoint(entity))?;
        let parent = parent.map(ChildOf::parent);
        match previous {
            Some(previous) if parent != Some(previous) => {
                return Err(IkInvalid::NotAnAncestorLine(entity));
            }
            Some(_) => {}
            None => base_parent = parent,
        }
        previous = Some(entity);
        let model = joint_models
            .and_then(|models| models.get(entity).ok())
            .map_or(chain.joint_model, |j| j.0);
        cache.chain.joints.push(Joint {
            translation: transform.translation,
            // A non-unit quaternion would scale the joint; Bevy users mean the rotation.
            rotation: if transform.rotation.length_squared() > 1e-12 {
                transform.rotation.normalize()
            } else {
                transform.rotation
            },
            scale: transform.scale,
            model: model.into(),
            limits: None,
        });
    }

    // The base, composed from this frame's local transforms.
    cache.chain.base = base_parent
        .and_then(|parent| world_affine(hierarchy, parent))
        .unwrap_or(Affine3A::IDENTITY);

    // The effector in the last joint's frame: walk up from the effector entity.
    cache.chain.effector = effector_in_tip_frame(chain, last, hierarchy)?;

    cache.target = match chain.target {
        IkTarget::Entity(target) => world_affine(hierarchy, target)
            .ok_or(IkInvalid::MissingTarget(target))?
            .translation
            .into(),
        IkTarget::Point(point) => point,
    };

    cache
        .solver
        .solve(&mut cache.chain, cache.target, &settings)
        .map_err(|e| invalid(e, cache))
}

/// Fills `entities` with the chain's joints, root first.
fn resolve_joints(
    joints: &IkJoints,
    entities: &mut Vec<Entity>,
    hierarchy: &Hierarchy,
) -> Result<(), IkInvalid> {
    entities.clear();
    match joints {
        IkJoints::Listed(listed) => entities.extend_from_slice(listed),
        IkJoints::TipAndAncestors { tip, ancestors } => {
            let mut current = *tip;
            entities.push(current);
            for _ in 0..*ancestors {
                let (_, parent) = hierarchy
                    .get(current)
                    .map_err(|_| IkInvalid::MissingJoint(current))?;
                current = parent.ok_or(IkInvalid::TooFewAncestors(*tip))?.parent();
                entities.push(current);
            }
            entities.reverse();
        }
    }
    if entities.is_empty() {
        return Err(IkInvalid::NoJoints);
    }
    Ok(())
}

fn effector_in_tip_frame(
    chain: &IkChain,
    tip: Entity,
    hierarchy: &Hierarchy,
) -> Result<Vec3, IkInvalid> {
    let mut point = chain.effector_offset;
    let mut current = chain.end_effector;
    for _ in 0..MAX_DEPTH {
        if current == tip {
            return Ok(point);
        }
        let (transform, parent) = hierarchy
            .get(current)
            .map_err(|_| IkInvalid::MissingEffector(chain.end_effector))?;
        point = transform.transform_point(point);
        current = parent
            .ok_or(IkInvalid::EffectorNotBelowChain(chain.end_effector))?
            .parent();
    }
    Err(IkInvalid::EffectorNotBelowChain(chain.end_effector))
}

/// Names the entity behind a solver error.
fn invalid(error: IkError, cache: &IkSolveCache) -> IkInvalid {
    let entity = |index: usize| {
        cache
            .entities
            .get(index)
            .copied()
            .unwrap_or(Entity::PLACEHOLDER)
    };
    match error {
        IkError::EmptyChain => IkInvalid::NoJoints,
        IkError::NonFiniteTarget => IkInvalid::NonFiniteTarget,
        IkError::NonFiniteBase => IkInvalid::BadTransform(entity(0)),
        IkError::NonFiniteEffector => {
            IkInvalid::BadTransform(entity(cache.entities.len().saturating_sub(1)))
        }
        IkError::NonFiniteJoint { joint } | IkError::DegenerateScale { joint } => {
            IkInvalid::BadTransform(entity(joint))
        }
        IkError::ZeroLengthBone { joint } => IkInvalid::ZeroLengthBone(entity(joint)),
        IkError::InvalidParameter { name, requirement } => IkInvalid::InvalidParameter {
            // The component calls the solver's `max_iterations` `iterations`.
            name: if name == "max_iterations" {
                "iterations"
            } else {
                name
            },
            requirement,
        },
        IkError::NumericalFailure => IkInvalid::NumericalFailure,
    }
}
