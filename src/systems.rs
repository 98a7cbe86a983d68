//! The IK systems: gather joint poses of this frame, solve in parallel, write rotations.

use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_math::{Affine3A, Quat, Vec3};
use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, Ordering};

use bevy_tasks::ComputeTaskPool;
use bevy_transform::components::Transform;
use jacobian_ik::{Goal, IkError, Joint, SolveOutcome, SolveReport, Solver};
use smallvec::SmallVec;

use crate::components::{
    IkChain, IkInvalid, IkJoint, IkJointLimits, IkJoints, IkOrientation, IkState, IkStatus,
    IkTarget,
};
use crate::workers::Workers;

/// Deeper hierarchies than this are treated as broken (a guard, not a real limit).
const MAX_DEPTH: usize = 4096;

/// Per-chain scratch kept between frames so the steady-state path does not allocate:
/// the gathered chain, the solver's buffers, the resolved joint entities, and the pose
/// waiting to be written. Added with every [`IkChain`].
#[derive(Component, Default, Debug)]
pub struct IkSolveCache {
    pub(crate) chain: jacobian_ik::Chain,
    pub(crate) solver: Solver,
    pub(crate) entities: Vec<Entity>,
    pub(crate) pending_write: bool,
    pub(crate) target: Vec3,
    /// `entities` as of the last check that no two chains share a joint (inline, next to
    /// `entities`, so comparing them every frame costs no memory traffic).
    pub(crate) claimed: SmallVec<[Entity; 4]>,
}

impl Clone for IkSolveCache {
    /// A copy that has not been through the shared-joint check (its joints are checked
    /// again before a parallel write-back).
    fn clone(&self) -> Self {
        Self {
            chain: self.chain.clone(),
            solver: self.solver.clone(),
            entities: self.entities.clone(),
            pending_write: self.pending_write,
            target: self.target,
            claimed: SmallVec::new(),
        }
    }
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

/// The plugin's persistent worker pool, shared by the solve and the write-back, sized
/// like Bevy's compute pool (which `par_iter` would use). Added by [`KinematicsPlugin`];
/// without it the systems run on the calling thread.
///
/// [`KinematicsPlugin`]: crate::KinematicsPlugin
#[derive(Resource)]
pub struct IkWorkers {
    workers: Workers,
    /// Set by the solve when a chain's joints are not the ones last checked.
    joints_changed: AtomicBool,
    /// Whether the last write-back ran in parallel.
    parallel_write: AtomicBool,
    /// The last shared-joint check, one for every write-back system using this pool.
    claims: JointClaims,
}

impl IkWorkers {
    /// Whether the last write-back ran on the pool: it does unless two chains share a
    /// joint (then they are written one after the other, the last one winning).
    pub fn writes_in_parallel(&self) -> bool {
        self.parallel_write.load(Ordering::Relaxed)
    }
}

impl FromWorld for IkWorkers {
    fn from_world(_: &mut World) -> Self {
        let threads = ComputeTaskPool::try_get().map_or(1, |pool| pool.thread_num());
        Self {
            workers: Workers::new(threads),
            joints_changed: AtomicBool::new(true),
            parallel_write: AtomicBool::new(false),
            claims: JointClaims::default(),
        }
    }
}

/// The solve's per-system state: the list of chains of this frame (kept, so it does
/// not allocate once grown).
#[derive(Default)]
pub struct SolveWork {
    items: Vec<WorkItem>,
}

/// One chain to solve this frame. `'static` stands for the system's world borrow: the
/// items are cleared before `solve_ik_chains` returns.
struct WorkItem {
    entity: Entity,
    chain: *const IkChain,
    cache: *mut IkSolveCache,
    status: Mut<'static, IkStatus>,
}

// SAFETY: the items come from one query iteration in `solve_ik_chains`, so each chain's
// data is reached through one item only, and they are dropped before that system ends.
unsafe impl Send for WorkItem {}
unsafe impl Sync for WorkItem {}

/// The items as a shared pointer, so each part can take its own range mutably.
struct Items(*mut WorkItem, usize);

// SAFETY: parts take disjoint ranges (see `solve_ik_chains`).
unsafe impl Sync for Items {}

/// Chains per part handed to a worker: small enough to balance uneven solves.
const CHAINS_PER_PART: usize = 128;

/// Solves every enabled chain, in parallel on a persistent pool, into its
/// [`IkSolveCache`].
pub fn solve_ik_chains(
    mut chains: Query<(Entity, &IkChain, &mut IkStatus, &mut IkSolveCache)>,
    hierarchy: Hierarchy,
    joint_models: Query<&'static IkJoint>,
    joint_limits: Query<&'static IkJointLimits>,
    mut work: Local<SolveWork>,
    mut pool: Option<ResMut<IkWorkers>>,
) {
    // Most apps have no per-joint override or limit: skip a lookup per joint then.
    let per_joint = PerJoint {
        models: (!joint_models.is_empty()).then_some(&joint_models),
        limits: (!joint_limits.is_empty()).then_some(&joint_limits),
    };
    let work = &mut *work;
    if let Some(pool) = &pool
        && chains.iter().len() > CHAINS_PER_PART
    {
        // Several parts: get the workers spinning while the list is made.
        pool.workers.prepare();
    }
    work.items.clear();
    for (entity, chain, status, mut cache) in &mut chains {
        // Scratch space: writing it is not a change anyone needs to see.
        let cache: *mut IkSolveCache = cache.bypass_change_detection();
        // SAFETY: only the lifetime changes; the item is dropped before this system
        // returns (the `clear` below).
        let status =
            unsafe { core::mem::transmute::<Mut<'_, IkStatus>, Mut<'static, IkStatus>>(status) };
        work.items.push(WorkItem {
            entity,
            chain,
            cache,
            status,
        });
    }
    let items = Items(work.items.as_mut_ptr(), work.items.len());
    let parts = items.1.div_ceil(CHAINS_PER_PART);
    // Capture the wrapper, not its raw pointer field.
    let items = &items;
    let joints_changed = AtomicBool::new(false);
    let solve_part = |part: usize| {
        let start = part * CHAINS_PER_PART;
        let end = (start + CHAINS_PER_PART).min(items.1);
        // SAFETY: every part has its own range of the items.
        let range = unsafe { core::slice::from_raw_parts_mut(items.0.add(start), end - start) };
        for item in range {
            // SAFETY: see `WorkItem`; the chain is only read.
            let (chain, cache) = unsafe { (&*item.chain, &mut *item.cache) };
            let next = next_status(
                item.entity,
                *item.status,
                chain,
                cache,
                &hierarchy,
                &per_joint,
            );
            // A chain on other joints than the ones last checked: the write-back checks
            // again that no two chains share one.
            if cache.entities[..] != cache.claimed[..] {
                joints_changed.store(true, Ordering::Relaxed);
            }
            // Only touch the status when it changes, so change detection stays useful.
            if *item.status != next {
                *item.status = next;
            }
        }
    };
    match pool.as_deref_mut() {
        Some(pool) => {
            pool.workers.run(parts, &solve_part);
            if joints_changed.into_inner() {
                pool.joints_changed.store(true, Ordering::Relaxed);
            }
        }
        None => (0..parts).for_each(solve_part),
    }
    work.items.clear();
}

/// Solves one chain and returns its new status.
fn next_status(
    entity: Entity,
    status: IkStatus,
    chain: &IkChain,
    cache: &mut IkSolveCache,
    hierarchy: &Hierarchy,
    per_joint: &PerJoint,
) -> IkStatus {
    cache.pending_write = false;
    if !chain.enabled {
        return if status.state == IkState::Disabled {
            status
        } else {
            IkStatus {
                state: IkState::Disabled,
                iterations: 0,
                ..status
            }
        };
    }
    match solve_chain(chain, cache, hierarchy, per_joint) {
        Ok(report) => {
            cache.pending_write = report.moved;
            IkStatus {
                error: report.error,
                angle_error: report.angle_error,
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
                iterations: 0,
                state: IkState::Invalid(reason),
                ..status
            }
        }
    }
}

/// Whether any two chains share a joint, from the last check.
#[derive(Default)]
struct JointClaims {
    joints: HashSet<Entity>,
    shared: bool,
    /// The number of chains at the last check (a removed chain frees its joints).
    chains: usize,
}

/// The write-back's per-system state: this frame's chains with rotations to write (kept,
/// so it does not allocate once grown).
#[derive(Default)]
pub struct WriteWork {
    items: Vec<WriteItem>,
}

/// A chain whose rotations are written this frame.
struct WriteItem(*mut IkSolveCache);

// SAFETY: the pointers come from one query iteration in `write_ik_poses` and are used
// only while it runs.
unsafe impl Send for WriteItem {}
unsafe impl Sync for WriteItem {}

/// Writes the rotations solved this frame to the joints' `Transform`s: in parallel when
/// no two chains share a joint (checked again whenever a chain's joints change), else
/// one chain after the other, the last one winning.
pub fn write_ik_poses(
    mut chains: Query<&mut IkSolveCache>,
    transforms: Query<&mut Transform>,
    mut work: Local<WriteWork>,
    mut pool: Option<ResMut<IkWorkers>>,
) {
    let work = &mut *work;
    // Parallel only with a pool, and only when no two chains share a joint.
    let parallel = match pool.as_deref_mut() {
        Some(pool) => {
            let claims = &mut pool.claims;
            let count = chains.iter().len();
            if pool.joints_changed.swap(false, Ordering::Relaxed) || count != claims.chains {
                // Allocates only when the set of joints grows.
                claims.chains = count;
                claims.joints.clear();
                claims.shared = false;
                for mut cache in &mut chains {
                    let cache = cache.bypass_change_detection();
                    for entity in &cache.entities {
                        claims.shared |= !claims.joints.insert(*entity);
                    }
                    cache.claimed.clear();
                    cache.claimed.extend_from_slice(&cache.entities);
                }
            }
            !claims.shared
        }
        None => false,
    };
    work.items.clear();
    for mut cache in &mut chains {
        if cache.pending_write {
            let cache: *mut IkSolveCache = cache.bypass_change_detection();
            work.items.push(WriteItem(cache));
        }
    }
    let items = &work.items;
    let write_part = |part: usize| {
        let end = ((part + 1) * CHAINS_PER_PART).min(items.len());
        for item in &items[part * CHAINS_PER_PART..end] {
            // SAFETY: each item is its own chain's cache (see `WriteItem`).
            let cache = unsafe { &mut *item.0 };
            cache.pending_write = false;
            for (entity, joint) in cache.entities.iter().zip(&cache.chain.joints) {
                // The solver never produces a non-finite rotation; this is the last guard.
                if !joint.rotation.is_finite() {
                    continue;
                }
                // SAFETY: parts run in parallel only when no two chains share a joint
                // (and a chain's own joints are distinct: `claims` counts them too), so
                // no other thread holds this entity's `Transform`.
                if let Ok(mut transform) = unsafe { transforms.get_unchecked(*entity) }
                    && transform.rotation != joint.rotation
                {
                    transform.rotation = joint.rotation;
                }
            }
        }
    };
    let parts = items.len().div_ceil(CHAINS_PER_PART);
    match pool.as_deref_mut() {
        Some(pool) if parallel => pool.workers.run(parts, &write_part),
        _ => (0..parts).for_each(write_part),
    }
    if let Some(pool) = pool.as_deref() {
        pool.parallel_write.store(parallel, Ordering::Relaxed);
    }
    work.items.clear();
}

/// Per-joint components, `None` when no entity has one.
pub(crate) struct PerJoint<'a, 'w, 's> {
    pub(crate) models: Option<&'a Query<'w, 's, &'static IkJoint>>,
    pub(crate) limits: Option<&'a Query<'w, 's, &'static IkJointLimits>>,
}

impl PerJoint<'_, '_, '_> {
    /// The solver's joint for `entity` with local `transform`: its [`IkJoint`] model or
    /// `default_model`, and its [`IkJointLimits`].
    pub(crate) fn joint(
        &self,
        entity: Entity,
        transform: &Transform,
        default_model: crate::components::IkJointModel,
    ) -> Joint {
        let model = self
            .models
            .and_then(|models| models.get(entity).ok())
            .map_or(default_model, |j| j.0);
        let limits = self
            .limits
            .and_then(|limits| limits.get(entity).ok())
            .map(|limits| (*limits).into());
        Joint {
            translation: transform.translation,
            // A non-unit quaternion would scale the joint; Bevy users mean the rotation.
            rotation: if transform.rotation.length_squared() > 1e-12 {
                transform.rotation.normalize()
            } else {
                transform.rotation
            },
            scale: transform.scale,
            model: model.into(),
            limits,
        }
    }
}

/// What a solve did, for the status.
struct ChainReport {
    error: f32,
    angle_error: f32,
    iterations: u32,
    outcome: SolveOutcome,
    /// Whether the joints changed without an iteration (limits, pole, blending).
    moved: bool,
}

/// Gathers the chain's pose of this frame and solves it.
fn solve_chain(
    chain: &IkChain,
    cache: &mut IkSolveCache,
    hierarchy: &Hierarchy,
    per_joint: &PerJoint,
) -> Result<ChainReport, IkInvalid> {
    let settings = chain.settings();
    settings
        .validate()
        .map_err(|e| invalid(e, &cache.entities))?;
    if !(0.0..=1.0).contains(&chain.weight) {
        return Err(IkInvalid::InvalidParameter {
            name: "weight",
            requirement: "between 0 and 1",
        });
    }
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
        cache
            .chain
            .joints
            .push(per_joint.joint(entity, transform, chain.joint_model));
    }

    // The base, composed from this frame's local transforms.
    cache.chain.base = base_parent
        .and_then(|parent| world_affine(hierarchy, parent))
        .unwrap_or(Affine3A::IDENTITY);

    let mut goal = target_goal(chain.target, chain.orientation, hierarchy)?;
    cache.target = goal.position;

    // The effector in the last joint's frame: walk up from the effector entity.
    let offset = effector_point(
        chain.end_effector,
        chain.effector_offset,
        chain.orientation,
        goal.position,
        hierarchy,
    )?;
    (cache.chain.effector, cache.chain.effector_rotation) =
        effector_in_tip_frame(chain.end_effector, offset, last, hierarchy)?;
    if let IkOrientation::LookAt { .. } = chain.orientation {
        // The eye, in the tip's frame: the line from it through the effector point aims.
        let (eye, _) =
            effector_in_tip_frame(chain.end_effector, chain.effector_offset, last, hierarchy)?;
        goal.aim_from = Some(eye);
    }
    if let Some(pole) = chain.pole {
        let world =
            world_affine(hierarchy, pole.entity).ok_or(IkInvalid::MissingPole(pole.entity))?;
        goal = goal.with_pole(world.translation.into(), pole.joint as usize);
    }

    let report: SolveReport = cache
        .solver
        .solve_goal(&mut cache.chain, &goal, &settings)
        .map_err(|e| invalid(e, &cache.entities))?;
    let mut result = ChainReport {
        error: report.error,
        angle_error: report.angle_error,
        iterations: report.iterations,
        outcome: report.outcome,
        moved: cache
            .chain
            .joints
            .iter()
            .zip(cache.solver.initial_rotations())
            .any(|(joint, gathered)| joint.rotation != *gathered),
    };
    if chain.weight < 1.0 {
        blend(cache, chain.weight, &goal, &settings, &mut result);
    }
    Ok(result)
}

/// Lays the solved pose over the gathered (animated) one with `weight`, and reports the
/// error of the blended pose.
fn blend(
    cache: &mut IkSolveCache,
    weight: f32,
    goal: &Goal,
    settings: &jacobian_ik::SolveSettings,
    result: &mut ChainReport,
) {
    for (joint, gathered) in cache
        .chain
        .joints
        .iter_mut()
        .zip(cache.solver.initial_rotations())
    {
        joint.rotation = gathered.slerp(joint.rotation, weight).normalize();
    }
    result.moved = weight > 0.0 && result.moved;
    result.error = goal.position_error(
        cache.chain.end_effector_position(),
        &cache.chain.tip_matrix(),
    );
    if let Some(rotation) = goal.rotation {
        result.angle_error = cache.chain.end_effector_rotation().angle_between(rotation);
    }
    let within = result.error <= settings.tolerance
        && (goal.rotation.is_none() || result.angle_error <= settings.angular_tolerance);
    if result.outcome == SolveOutcome::Converged && !within {
        // Converged as IK, but the blend holds the effector off the target: still
        // moving towards it over the next frames.
        result.outcome = SolveOutcome::Moving;
    }
}

/// The rotation part of an affine transform (columns normalised).
fn world_rotation(world: &Affine3A) -> Quat {
    let (_, rotation, _) = world.to_scale_rotation_translation();
    rotation.normalize()
}

/// The goal for `target` and `orientation`, from this frame's local transforms.
pub(crate) fn target_goal(
    target: IkTarget,
    orientation: IkOrientation,
    hierarchy: &Hierarchy,
) -> Result<Goal, IkInvalid> {
    let (target, target_rotation) = match target {
        IkTarget::Entity(target) => {
            let world = world_affine(hierarchy, target).ok_or(IkInvalid::MissingTarget(target))?;
            // The rotation costs a decomposition: only for orientation goals.
            let rotation = match orientation {
                IkOrientation::MatchTarget { .. } => world_rotation(&world),
                _ => Quat::IDENTITY,
            };
            (world.translation.into(), rotation)
        }
        IkTarget::Point(point) => (point, Quat::IDENTITY),
    };
    let goal = Goal::position(target);
    Ok(match orientation {
        // A look-at aims a point on its axis (see `effector_point`).
        IkOrientation::Free | IkOrientation::LookAt { .. } => goal,
        IkOrientation::MatchTarget { weight } => goal.with_rotation(target_rotation, weight),
        IkOrientation::Fixed { rotation, weight } => {
            // A typed rotation may not be unit length; a zero one fails validation.
            let rotation = if rotation.length_squared() > 1e-12 {
                rotation.normalize()
            } else {
                rotation
            };
            goal.with_rotation(rotation, weight)
        }
    })
}

/// The point in `end_effector`'s frame that should reach the target: `offset`, or for a
/// look-at the point on the axis from `offset` (the eye) at the target's distance: the
/// line from the eye through it is the line of sight that the aim goal turns.
pub(crate) fn effector_point(
    end_effector: Entity,
    offset: Vec3,
    orientation: IkOrientation,
    target: Vec3,
    hierarchy: &Hierarchy,
) -> Result<Vec3, IkInvalid> {
    let IkOrientation::LookAt { axis } = orientation else {
        return Ok(offset);
    };
    let world =
        world_affine(hierarchy, end_effector).ok_or(IkInvalid::MissingEffector(end_effector))?;
    // The axis's world length per local unit (the effector's frame may be scaled).
    let stretch = (world.matrix3 * axis).length();
    if !(axis.is_finite() && stretch.is_finite() && stretch > 1e-12) {
        return Err(IkInvalid::InvalidParameter {
            name: "look-at axis",
            requirement: "finite and not zero",
        });
    }
    let eye = world.transform_point3(offset);
    // A target on the eye gives no direction; aim a millimetre out, which stalls still.
    let distance = eye.distance(target).max(1e-3);
    Ok(offset + axis * (distance / stretch))
}

/// Fills `entities` with the chain's joints, root first.
pub(crate) fn resolve_joints(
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

/// The position and rotation of `offset` in `end_effector`'s frame, in the tip joint's
/// frame.
pub(crate) fn effector_in_tip_frame(
    end_effector: Entity,
    offset: Vec3,
    tip: Entity,
    hierarchy: &Hierarchy,
) -> Result<(Vec3, Quat), IkInvalid> {
    effector_in_joint_frame(end_effector, offset, hierarchy, |e, _| {
        (e == tip).then_some(())
    })
    .map(|((), point, rotation)| (point, rotation))
}

/// The first entity at or above `end_effector` that `joint` accepts (given the entity
/// and the effector's position in its frame; returning what it says about it), and
/// `offset` in `end_effector`'s frame as a position and rotation in that entity's frame.
pub(crate) fn effector_in_joint_frame<T>(
    end_effector: Entity,
    offset: Vec3,
    hierarchy: &Hierarchy,
    joint: impl Fn(Entity, Vec3) -> Option<T>,
) -> Result<(T, Vec3, Quat), IkInvalid> {
    let mut point = offset;
    let mut rotation = Quat::IDENTITY;
    let mut current = end_effector;
    for _ in 0..MAX_DEPTH {
        if let Some(found) = joint(current, point) {
            return Ok((found, point, rotation));
        }
        let (transform, parent) = hierarchy
            .get(current)
            .map_err(|_| IkInvalid::MissingEffector(end_effector))?;
        point = transform.transform_point(point);
        rotation = transform.rotation * rotation;
        current = parent
            .ok_or(IkInvalid::EffectorNotBelowChain(end_effector))?
            .parent();
    }
    Err(IkInvalid::EffectorNotBelowChain(end_effector))
}

/// Names the entity behind a solver error (`entities` in the solver's joint order).
pub(crate) fn invalid(error: IkError, entities: &[Entity]) -> IkInvalid {
    let entity = |index: usize| entities.get(index).copied().unwrap_or(Entity::PLACEHOLDER);
    match error {
        IkError::EmptyChain => IkInvalid::NoJoints,
        IkError::NonFiniteTarget => IkInvalid::NonFiniteTarget,
        IkError::NonFiniteBase => IkInvalid::BadTransform(entity(0)),
        IkError::NonFiniteEffector => {
            IkInvalid::BadTransform(entity(entities.len().saturating_sub(1)))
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
