//! The tree systems: gather each [`IkTree`]'s joints of this frame and solve all of its
//! effectors at once (trees in parallel), then write the rotations.

use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_math::{Affine3A, Vec3};
use bevy_tasks::ComputeTaskPool;
use bevy_transform::components::Transform;
use jacobian_ik::{Effector, Goal, SolveOutcome, Tree, TreeJoint, TreeSolver};

use crate::components::{
    IkInvalid, IkJoint, IkJointLimits, IkOrientation, IkState, IkStatus, IkTree,
};
use crate::systems::{
    Hierarchy, PerJoint, effector_in_joint_frame, effector_in_tip_frame, effector_point, invalid,
    resolve_joints, target_goal,
};

/// Deeper hierarchies than this are treated as broken (a guard, not a real limit).
const MAX_DEPTH: usize = 4096;
/// An effector this close to a joint (in the joint's local units) sits on it.
const ON_JOINT: f32 = 1e-6;

/// Per-tree scratch kept between frames: the gathered tree, its goals, the solver's
/// buffers and the joint entities. Added with every [`IkTree`].
#[derive(Component, Clone, Default, Debug)]
pub struct IkTreeCache {
    tree: Tree,
    goals: Vec<Goal>,
    solver: TreeSolver,
    /// The joint entities in the solver's order (parents first).
    entities: Vec<Entity>,
    /// Each effector's tip joint.
    tips: Vec<Entity>,
    /// Scratch: one effector's joints; the joints by depth.
    listed: Vec<Entity>,
    by_depth: Vec<(usize, Entity)>,
    /// Whether this frame's solve has rotations to write.
    pending_write: bool,
}

impl IkTreeCache {
    /// The joint entities of the last solve, every parent before its children.
    pub fn joints(&self) -> &[Entity] {
        &self.entities
    }

    /// Each effector's distance to its target (metres) and angle to its target rotation
    /// (radians, 0 without an orientation goal) after the last solve, in the order of
    /// [`IkTree::effectors`].
    pub fn effector_errors(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        self.solver.effector_errors()
    }

    /// The tree's bones of the last solve: each joint with the tree joint it hangs
    /// under, as `(parent, child)`.
    pub fn bones(&self) -> impl Iterator<Item = (Entity, Entity)> + '_ {
        self.tree
            .joints
            .iter()
            .zip(&self.entities)
            .filter_map(|(joint, entity)| Some((self.entities[joint.parent?], *entity)))
    }

    /// Each effector's last joint, in the order of [`IkTree::effectors`].
    pub fn tips(&self) -> &[Entity] {
        &self.tips
    }

    /// Each effector's world-space target in the last solve.
    pub fn targets(&self) -> impl Iterator<Item = Vec3> + '_ {
        self.goals.iter().map(|goal| goal.position)
    }
}

/// Solves every enabled [`IkTree`] into its [`IkTreeCache`], in parallel on Bevy's
/// compute pool when there is one (trees are independent: one that shares joints with
/// another, or hangs below another's joints, is not coordinated with it; put such
/// effectors in one tree).
pub fn solve_ik_trees(
    mut trees: Query<(Entity, &IkTree, &mut IkStatus, &mut IkTreeCache)>,
    hierarchy: Hierarchy,
    joint_models: Query<&'static IkJoint>,
    joint_limits: Query<&'static IkJointLimits>,
) {
    let per_joint = PerJoint {
        models: (!joint_models.is_empty()).then_some(&joint_models),
        limits: (!joint_limits.is_empty()).then_some(&joint_limits),
    };
    let solve = |(entity, tree, mut status, mut cache): (
        Entity,
        &IkTree,
        Mut<IkStatus>,
        Mut<IkTreeCache>,
    )| {
        // Scratch space: writing it is not a change anyone needs to see.
        let cache = cache.bypass_change_detection();
        cache.pending_write = false;
        let next = if tree.enabled {
            match solve_tree(tree, cache, &hierarchy, &per_joint) {
                Ok(next) => {
                    cache.pending_write = true;
                    next
                }
                Err(reason) => {
                    if status.state != IkState::Invalid(reason) {
                        warn!("IK tree {entity}: {reason}");
                    }
                    IkStatus {
                        iterations: 0,
                        state: IkState::Invalid(reason),
                        ..*status
                    }
                }
            }
        } else {
            IkStatus {
                state: IkState::Disabled,
                iterations: 0,
                ..*status
            }
        };
        if *status != next {
            *status = next;
        }
    };
    // `par_iter` needs the compute pool (a headless app may have none).
    if ComputeTaskPool::try_get().is_some() && trees.iter().len() > 1 {
        trees.par_iter_mut().for_each(solve);
    } else {
        trees.iter_mut().for_each(solve);
    }
}

/// Writes the rotations the trees were solved to this frame, one tree after the other.
pub fn write_ik_trees(mut trees: Query<&mut IkTreeCache>, mut transforms: Query<&mut Transform>) {
    for mut cache in &mut trees {
        let cache = cache.bypass_change_detection();
        if !cache.pending_write {
            continue;
        }
        cache.pending_write = false;
        for (entity, joint) in cache.entities.iter().zip(&cache.tree.joints) {
            let rotation = joint.joint.rotation;
            // The solver never produces a non-finite rotation; this is the last guard.
            if rotation.is_finite()
                && let Ok(mut transform) = transforms.get_mut(*entity)
                && transform.rotation != rotation
            {
                transform.rotation = rotation;
            }
        }
    }
}

/// Gathers the tree's pose of this frame, solves it, and blends the result; the status
/// it ends in.
fn solve_tree(
    tree: &IkTree,
    cache: &mut IkTreeCache,
    hierarchy: &Hierarchy,
    per_joint: &PerJoint,
) -> Result<IkStatus, IkInvalid> {
    let settings = tree.settings();
    settings.validate().map_err(|e| invalid(e, &[]))?;
    if !(0.0..=1.0).contains(&tree.weight) {
        return Err(IkInvalid::InvalidParameter {
            name: "weight",
            requirement: "between 0 and 1",
        });
    }
    if tree.effectors.is_empty() {
        return Err(IkInvalid::InvalidParameter {
            name: "effectors",
            requirement: "at least one",
        });
    }
    gather(tree, cache, hierarchy, per_joint)?;
    let report = cache
        .solver
        .solve(&mut cache.tree, &cache.goals, &settings)
        .map_err(|e| invalid(e, &cache.entities))?;
    let mut outcome = report.outcome;
    let (mut error, mut angle_error) = (report.error, report.angle_error);
    if tree.weight < 1.0 {
        for (joint, gathered) in cache
            .tree
            .joints
            .iter_mut()
            .zip(cache.solver.initial_rotations())
        {
            joint.joint.rotation = gathered
                .slerp(joint.joint.rotation, tree.weight)
                .normalize();
        }
        // The errors of the blended pose, of the effectors that count.
        (error, angle_error) = (0.0, 0.0);
        let world = cache.tree.world_transforms();
        for (k, goal) in cache.goals.iter().enumerate() {
            if goal.position_weight > 0.0 {
                let effector = cache.tree.effectors[k];
                let tip = world[effector.joint];
                let at = tip.transform_point3(effector.offset);
                error = error.max(goal.position_error(at, &tip));
            }
            if let Some(rotation) = goal.rotation
                && goal.rotation_weight > 0.0
            {
                let angle = cache.tree.effector_rotation(k).angle_between(rotation);
                angle_error = angle_error.max(angle);
            }
        }
        let within = error <= settings.tolerance && angle_error <= settings.angular_tolerance;
        if outcome == SolveOutcome::Converged && !within {
            outcome = SolveOutcome::Moving;
        }
    }
    Ok(IkStatus {
        error,
        angle_error,
        iterations: report.iterations,
        state: match outcome {
            SolveOutcome::Converged => IkState::Converged,
            SolveOutcome::Moving => IkState::Moving,
            SolveOutcome::Stalled => IkState::Unreachable,
        },
    })
}

/// Builds the solver's tree and goals from the effectors' joint lists: the union of
/// their joints, parents first. A joint whose parent is not listed hangs under the
/// nearest listed ancestor, the bones in between composed into its frame; without one
/// it is a root on its parent's world transform.
fn gather(
    tree: &IkTree,
    cache: &mut IkTreeCache,
    hierarchy: &Hierarchy,
    per_joint: &PerJoint,
) -> Result<(), IkInvalid> {
    cache.entities.clear();
    cache.tips.clear();
    cache.tree.joints.clear();
    cache.tree.effectors.clear();
    cache.goals.clear();
    for effector in &tree.effectors {
        if !(effector.weight.is_finite() && effector.weight >= 0.0) {
            return Err(IkInvalid::InvalidParameter {
                name: "effector weight",
                requirement: "finite and at least 0",
            });
        }
        resolve_joints(&effector.joints, &mut cache.listed, hierarchy)?;
        let mut previous = None;
        for &entity in &cache.listed {
            let (_, parent) = hierarchy
                .get(entity)
                .map_err(|_| IkInvalid::MissingJoint(entity))?;
            if previous.is_some() && parent.map(ChildOf::parent) != previous {
                return Err(IkInvalid::NotAnAncestorLine(entity));
            }
            previous = Some(entity);
            if !cache.entities.contains(&entity) {
                cache.entities.push(entity);
            }
        }
        cache.tips.extend(previous);
    }

    // Parents before children: a parent is nearer the root than its children.
    cache.by_depth.clear();
    for &entity in &cache.entities {
        let mut depth = 0;
        let mut current = entity;
        while let Ok((_, Some(parent))) = hierarchy.get(current) {
            current = parent.parent();
            depth += 1;
            if depth > MAX_DEPTH {
                return Err(IkInvalid::BadTransform(entity));
            }
        }
        cache.by_depth.push((depth, entity));
    }
    cache.by_depth.sort_by_key(|(depth, _)| *depth);
    cache.entities.clear();
    cache
        .entities
        .extend(cache.by_depth.iter().map(|(_, entity)| *entity));

    for &entity in &cache.entities {
        let (transform, parent) = hierarchy
            .get(entity)
            .map_err(|_| IkInvalid::MissingJoint(entity))?;
        let (parent, frame) = frame_below_tree(
            parent.map(ChildOf::parent),
            &cache.entities,
            hierarchy,
            entity,
        )?;
        cache.tree.joints.push(TreeJoint {
            joint: per_joint.joint(entity, transform, tree.joint_model),
            parent,
            frame,
        });
    }

    for (effector, tip) in tree.effectors.iter().zip(&cache.tips) {
        let mut goal = target_goal(effector.target, effector.orientation, hierarchy)?;
        let point = effector_point(
            effector.end_effector,
            effector.effector_offset,
            effector.orientation,
            goal.position,
            hierarchy,
        )?;
        // The effector must hang below its own joints, away from the last one (which
        // could not move it: often the effector is that joint itself)...
        let (on_tip, _) = effector_in_tip_frame(effector.end_effector, point, *tip, hierarchy)?;
        if on_tip.length_squared() <= ON_JOINT * ON_JOINT {
            return Err(IkInvalid::ZeroLengthBone(*tip));
        }
        // ...and is fixed to the deepest tree joint that moves it, which may be another
        // effector's (a hand below an arm some other effector moves). A joint the
        // effector sits on does not move it: the one above does.
        let entities = &cache.entities;
        let (joint, offset, rotation) =
            effector_in_joint_frame(effector.end_effector, point, hierarchy, |entity, point| {
                let listed = entities.iter().position(|e| *e == entity)?;
                (point.length_squared() > ON_JOINT * ON_JOINT).then_some(listed)
            })?;
        cache.tree.effectors.push(Effector {
            joint,
            offset,
            rotation,
        });
        if let IkOrientation::LookAt { .. } = effector.orientation {
            // The eye, in the same joint's frame as the effector point.
            let attached = cache.entities[joint];
            let (_, eye, _) = effector_in_joint_frame(
                effector.end_effector,
                effector.effector_offset,
                hierarchy,
                |entity, _| (entity == attached).then_some(()),
            )?;
            goal.aim_from = Some(eye);
        }
        // The effector's weight scales all of its errors; at 0 it is out of the solve.
        goal.position_weight = effector.weight;
        goal.rotation_weight *= effector.weight;
        if effector.weight == 0.0 {
            goal.rotation = None;
        }
        cache.goals.push(goal);
    }
    Ok(())
}

/// The tree joint above `parent` (inclusive), if any, and the transform from its frame
/// to `parent`'s: the bones in between that no effector lists do not move. Without a
/// tree joint above, `None` and `parent`'s world transform.
fn frame_below_tree(
    parent: Option<Entity>,
    entities: &[Entity],
    hierarchy: &Hierarchy,
    joint: Entity,
) -> Result<(Option<usize>, Affine3A), IkInvalid> {
    let mut frame = Affine3A::IDENTITY;
    let mut current = parent;
    for _ in 0..MAX_DEPTH {
        let Some(entity) = current else {
            return Ok((None, frame));
        };
        if let Some(index) = entities.iter().position(|e| *e == entity) {
            return Ok((Some(index), frame));
        }
        let Ok((transform, next)) = hierarchy.get(entity) else {
            // An ancestor without a Transform: Bevy's propagation stops there too.
            return Ok((None, frame));
        };
        frame = transform.compute_affine() * frame;
        current = next.map(ChildOf::parent);
    }
    Err(IkInvalid::BadTransform(joint))
}
