//! The IK systems, for chains and trees alike: solve every independent one from this
//! frame's poses in parallel on Bevy's compute pool and write their rotations (in
//! parallel, each joint once), then solve and write the ones that read another's joints,
//! in order, from the poses just written.

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemState;
use bevy_log::warn;
use bevy_tasks::ComputeTaskPool;
use bevy_transform::components::Transform;
use bevy_utils::Parallel;
use jacobian_ik::{SolveOutcome, Solver};

use crate::cache::{IkCache, IkDriven, IkKeepSkeletons, Translations};
use crate::components::{
    IkChain, IkEffector, IkInvalid, IkMethod, IkSettings, IkState, IkStatus, IkTree,
};
use crate::events::IkStateChanged;
use crate::gather::{Gathered, gather, invalid, measure_as_is};
use crate::hierarchy::{Hierarchy, IkHierarchy};

/// Every chain and tree with its status and cache.
pub(crate) type Solves<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        Option<Ref<'static, IkChain>>,
        Option<Ref<'static, IkTree>>,
        &'static mut IkStatus,
        &'static mut IkCache,
    ),
    Or<(With<IkChain>, With<IkTree>)>,
>;

/// One item of [`Solves`].
type SolveItem<'a> = (
    Entity,
    Option<Ref<'a, IkChain>>,
    Option<Ref<'a, IkTree>>,
    Mut<'a, IkStatus>,
    Mut<'a, IkCache>,
);

/// The hierarchy the solves read, then the joints marked [`IkDriven`] and every
/// transform, which the write-back writes.
type Transforms<'w, 's> = ParamSet<
    'w,
    's,
    (
        IkHierarchy<'static, 'static>,
        Query<'static, 'static, (Entity, &'static mut Transform, &'static IkDriven)>,
        Query<'static, 'static, &'static mut Transform>,
    ),
>;

/// Fewer solves than this are solved on the system's thread: waking the compute pool's
/// threads for their tasks costs more than a few dozen solves.
const PARALLEL_SOLVES: usize = 64;

/// Fewer joints than this are written on the system's thread (see [`PARALLEL_SOLVES`]).
const PARALLEL_JOINTS: usize = 256;

/// What the parallel solve leaves for the systems after it.
#[derive(Resource, Default)]
pub(crate) struct IkFrame {
    /// Solves that read a joint another one turns, with their depth: solved after the
    /// parallel ones, shallowest first.
    dependents: Vec<(usize, Entity)>,
    /// Solves whose joints are not the ones marked [`IkDriven`] for them.
    unclaimed: Vec<Entity>,
    /// Solves whose state changed this frame: (entity, before, now).
    changes: Vec<(Entity, IkState, IkState)>,
}

/// Per-thread lists of the parallel solve.
#[derive(Default)]
pub(crate) struct Lists {
    dependents: Vec<(usize, Entity)>,
    unclaimed: Vec<Entity>,
    changes: Vec<(Entity, IkState, IkState)>,
}

/// One thread's scratch of the solves: the solver and the pose gathered for it.
#[derive(Default)]
pub(crate) struct Workspace {
    solver: Solver,
    gathered: Gathered,
}

/// Solves every enabled [`IkChain`] and [`IkTree`] that reads no joint another one turns
/// into its [`IkCache`], in parallel on Bevy's compute pool when there is one, with one
/// reusable solver and scratch per thread, then writes their rotations (see
/// [`write_solved`]). The others are left to [`solve_dependent_ik`]. One system for both:
/// a frame with few chains pays for one system task, not two.
pub(crate) fn solve_ik(
    mut solves: ParamSet<(Solves, Query<&IkCache>)>,
    mut transforms: Transforms,
    workspaces: Local<Parallel<Workspace>>,
    mut lists: Local<Parallel<Lists>>,
    mut frame: ResMut<IkFrame>,
    keep: Res<IkKeepSkeletons>,
) {
    solve_parallel(
        &mut solves.p0(),
        &transforms.p0(),
        &workspaces,
        &mut lists,
        &mut frame,
        keep.0,
    );
    // (The write-back reads the caches alone: a lookup of the solves' five components a
    // joint would cost more.)
    write_solved(&solves.p1(), &mut transforms, &frame);
}

/// The parallel solve of [`solve_ik`].
fn solve_parallel(
    solves: &mut Solves,
    hierarchy: &IkHierarchy,
    workspaces: &Parallel<Workspace>,
    lists: &mut Parallel<Lists>,
    frame: &mut IkFrame,
    keep: bool,
) {
    let hierarchy = hierarchy.frame();
    let solve = |(entity, chain, tree, mut status, mut cache): SolveItem| {
        // Scratch space: writing it is not a change anyone needs to see.
        let cache = cache.bypass_change_detection();
        cache.pending_write = false;
        cache.give_back = false;
        // (The write that gives them back clears them; this is the guard for a frame
        // whose write never came, a despawned dependent, say.)
        if !cache.dropped.is_empty() {
            cache.dropped.clear();
        }
        if cache.dependent {
            lists.scope(|lists| lists.dependents.push((cache.depth, entity)));
            return;
        }
        let next = workspaces.scope(|work| {
            let next = next_status(
                entity,
                chain.as_deref(),
                tree.as_deref(),
                changed(&chain, &tree),
                *status,
                cache,
                &hierarchy,
                work,
                false,
            );
            keep_skeleton(cache, &work.gathered, keep);
            next
        });
        if cache.dependent {
            lists.scope(|lists| lists.dependents.push((cache.depth, entity)));
        } else if claims_change(cache, next) || !cache.dropped.is_empty() {
            // (Written one solve after the other, as are the bones it dropped.)
            lists.scope(|lists| lists.unclaimed.push(entity));
        }
        if let Some((before, now)) = update_status(&mut status, next) {
            lists.scope(|lists| lists.changes.push((entity, before, now)));
        }
    };
    // `par_iter` needs the compute pool (a headless app may have none), and pays for
    // its tasks only with enough solves to share.
    if ComputeTaskPool::try_get().is_some() && solves.iter().len() >= PARALLEL_SOLVES {
        solves.par_iter_mut().for_each(solve);
    } else {
        solves.iter_mut().for_each(solve);
    }
    frame.dependents.clear();
    frame.unclaimed.clear();
    frame.changes.clear();
    for lists in lists.iter_mut() {
        frame.dependents.append(&mut lists.dependents);
        frame.unclaimed.append(&mut lists.unclaimed);
        frame.changes.append(&mut lists.changes);
    }
}

/// Sets `status` to `next` (only when it differs, so change detection stays useful), and
/// returns the state it changed from and to, if it did.
fn update_status(status: &mut Mut<IkStatus>, next: Option<IkStatus>) -> Option<(IkState, IkState)> {
    let next = next.filter(|next| **status != *next)?;
    let change = (status.state != next.state).then_some((status.state, next.state));
    **status = next;
    change
}

/// Whether the joints `cache`'s solve should mark as its own differ from the ones it has
/// marked, after a frame that ended in `next`: a solve that turns its joints claims them;
/// a disabled or invalid one lets them go, so that another chain or tree may take them
/// (and one that just stopped gives a stretch's translations back, see `IkCache::give_back`).
fn claims_change(cache: &mut IkCache, next: Option<IkStatus>) -> bool {
    let active =
        next.is_some_and(|next| !matches!(next.state, IkState::Invalid(_) | IkState::Disabled));
    // A solve that stops turning its joints gives back the bones a stretch lengthened:
    // animation seldom keys translations, so nothing else would.
    cache.give_back = cache.active
        && !active
        && cache.tracks_translations
        && cache.translations.iter().any(|t| t.written != t.input);
    cache.active = active;
    if cache.active {
        cache.claimed != cache.entities
    } else {
        !cache.claimed.is_empty()
    }
}

/// Whether the chain or tree was added or edited since the last solve.
fn changed(chain: &Option<Ref<IkChain>>, tree: &Option<Ref<IkTree>>) -> bool {
    chain.as_ref().is_some_and(Ref::is_changed) || tree.as_ref().is_some_and(Ref::is_changed)
}

/// Solves one chain or tree and returns its new status; `None` when it turned out to
/// read a joint another solve turns and `ordered` is false (it waits for that one).
#[allow(clippy::too_many_arguments)]
fn next_status(
    entity: Entity,
    chain: Option<&IkChain>,
    tree: Option<&IkTree>,
    changed: bool,
    status: IkStatus,
    cache: &mut IkCache,
    hierarchy: &Hierarchy,
    work: &mut Workspace,
    ordered: bool,
) -> Option<IkStatus> {
    let (effectors, settings) = match (chain, tree) {
        (Some(chain), None) => (core::slice::from_ref(&chain.effector), &chain.settings),
        (None, Some(tree)) => (&tree.effectors[..], &tree.settings),
        _ => {
            let reason = IkInvalid::InvalidParameter {
                name: "IkTree",
                requirement: "not on the same entity as an IkChain",
            };
            return Some(invalid_status(entity, status, reason, (f32::NAN, f32::NAN)));
        }
    };
    if !settings.enabled {
        // Where the effectors stand, whatever moves them now.
        let (error, angle_error) = measure_as_is(entity, effectors, hierarchy);
        return Some(IkStatus {
            state: IkState::Disabled,
            iterations: 0,
            error,
            angle_error,
        });
    }
    let Workspace { solver, gathered } = work;
    let result = prepare(
        entity, effectors, settings, changed, cache, gathered, hierarchy,
    )
    .and_then(|()| {
        if cache.dependent && !ordered {
            return Ok(None);
        }
        solve(settings, cache, gathered, solver).map(Some)
    });
    match result {
        Ok(next) => next,
        Err(reason) => {
            let measured = measure_as_is(entity, effectors, hierarchy);
            Some(invalid_status(entity, status, reason, measured))
        }
    }
}

/// The status of an entity that cannot be solved, with the errors `measured` where its
/// effectors stand (see `measure_as_is`), warning once per new reason.
fn invalid_status(
    entity: Entity,
    status: IkStatus,
    reason: IkInvalid,
    (error, angle_error): (f32, f32),
) -> IkStatus {
    if status.state != IkState::Invalid(reason) {
        warn!("IK on {entity}: {reason}");
    }
    IkStatus {
        error,
        angle_error,
        iterations: 0,
        state: IkState::Invalid(reason),
    }
}

/// Checks the settings and gathers this frame's pose into `work`.
fn prepare(
    entity: Entity,
    effectors: &[IkEffector],
    settings: &IkSettings,
    changed: bool,
    cache: &mut IkCache,
    work: &mut Gathered,
    hierarchy: &Hierarchy,
) -> Result<(), IkInvalid> {
    settings
        .solve_settings()
        .validate()
        .map_err(|e| invalid(e, &cache.entities))?;
    if !(0.0..=1.0).contains(&settings.weight) {
        return Err(IkInvalid::InvalidParameter {
            name: "weight",
            requirement: "between 0 and 1",
        });
    }
    gather(entity, effectors, settings, changed, cache, work, hierarchy)?;
    if let IkMethod::TwoBone { stretch, .. } = settings.method
        && stretch > 0.0
    {
        // The stretch writes the bones' translations; an effector hanging on its limb's
        // lower joint would need its offset (a point, not a joint) lengthened instead.
        let skeleton = &work.skeleton;
        let on_lower = work.goals.iter().enumerate().any(|(k, goal)| {
            skeleton
                .two_bone_limb(k, goal.pole.map(|pole| pole.joint))
                .is_some_and(|(_, lower)| skeleton.effectors[k].joint == lower)
        });
        if on_lower {
            return Err(IkInvalid::InvalidParameter {
                name: "stretch",
                requirement: "a joint below the limb's lower joint in the chain (the wrist, the ankle), whose translation the stretch lengthens",
            });
        }
    }
    Ok(())
}

/// Solves the gathered pose and blends the result over it; the status it ends in
/// (errors measured on the pose that will be written).
fn solve(
    settings: &IkSettings,
    cache: &mut IkCache,
    work: &mut Gathered,
    solver: &mut Solver,
) -> Result<IkStatus, IkInvalid> {
    let idle = settings.weight == 0.0
        || work.goals.iter().all(|goal| {
            goal.position_weight == 0.0 && (!goal.is_oriented() || goal.rotation_weight == 0.0)
        });
    if idle {
        return idle_status(cache, work, solver);
    }
    let solve_settings = settings.solve_settings();
    let skeleton = &mut work.skeleton;
    let report = solver
        .solve(skeleton, &work.goals, &solve_settings)
        .map_err(|e| invalid(e, &cache.entities))?;
    let outcome = report.outcome;
    let (mut error, mut angle_error) = (report.error, report.angle_error);
    cache.solved.clear();
    cache
        .solved
        .extend(skeleton.joints.iter().map(|joint| joint.rotation));
    if settings.weight < 1.0 {
        // Over the input pose, not over what the joints hold (the last blend).
        for (joint, input) in skeleton.joints.iter_mut().zip(&cache.input) {
            joint.rotation = input.slerp(joint.rotation, settings.weight).normalize();
        }
        for (joint, translations) in skeleton.joints.iter_mut().zip(&cache.translations) {
            joint.translation = translations.input.lerp(joint.translation, settings.weight);
        }
        (error, angle_error) = solver
            .measure(skeleton, &work.goals)
            .map_err(|e| invalid(e, &cache.entities))?;
        // The state stays the IK pose's: the blend holds the effector off the target by
        // design (the errors say how far), frame after frame.
    }
    record_write(cache, work);
    cache.errors.clear();
    cache.errors.extend(solver.effector_errors());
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

/// Notes the skeleton's rotations (and a stretch's translations) as the ones to write,
/// and whether any differs from what its joint holds (only then is anything written).
/// A joint whose result is the rotation it holds (a solve with nothing to do, a joint
/// it did not turn) keeps the quaternion it holds, to the bit: it is not written, so
/// nothing marks it changed.
fn record_write(cache: &mut IkCache, work: &Gathered) {
    cache.written.clear();
    cache.written.extend(
        work.skeleton
            .joints
            .iter()
            .zip(work.held.iter().zip(&work.read))
            .map(|(joint, (held, read))| {
                if joint.rotation == *read {
                    *held
                } else {
                    joint.rotation
                }
            }),
    );
    cache.pending_write = cache
        .written
        .iter()
        .zip(&work.held)
        .any(|(written, held)| written != held);
    if cache.tracks_translations {
        for (translations, joint) in cache.translations.iter_mut().zip(&work.skeleton.joints) {
            translations.written = joint.translation;
            cache.pending_write |= translations.written != translations.held;
        }
    }
}

/// The status of a solve with nothing to do: the joints go back to their input pose,
/// and every effector's real errors are measured there.
fn idle_status(
    cache: &mut IkCache,
    work: &mut Gathered,
    solver: &mut Solver,
) -> Result<IkStatus, IkInvalid> {
    let skeleton = &mut work.skeleton;
    // Where IK goes on from when the weight comes back.
    cache.solved.clear();
    cache
        .solved
        .extend(skeleton.joints.iter().map(|joint| joint.rotation));
    for (joint, input) in skeleton.joints.iter_mut().zip(&cache.input) {
        joint.rotation = *input;
    }
    for (joint, translations) in skeleton.joints.iter_mut().zip(&cache.translations) {
        joint.translation = translations.input;
    }
    solver
        .measure(skeleton, &work.goals)
        .map_err(|e| invalid(e, &cache.entities))?;
    record_write(cache, work);
    cache.errors.clear();
    cache.errors.extend(solver.effector_errors());
    let (error, angle_error) = cache
        .errors
        .iter()
        .fold((0.0f32, 0.0f32), |(d, a), (distance, angle)| {
            (d.max(*distance), a.max(*angle))
        });
    Ok(IkStatus {
        error,
        angle_error,
        iterations: 0,
        state: IkState::Idle,
    })
}

/// Keeps a copy of `work`'s skeleton and goals in `cache` when `keep` (see
/// [`IkKeepSkeletons`]), and drops it when not.
fn keep_skeleton(cache: &mut IkCache, work: &Gathered, keep: bool) {
    if keep {
        cache
            .kept
            .get_or_insert_default()
            .copy_from(&work.skeleton, &work.goals);
    } else if cache.kept.is_some() {
        cache.kept = None;
    }
}

/// Writes the rotations of this frame's parallel solves: each joint marked [`IkDriven`]
/// takes its rotation from its solve, in parallel (a joint is written once, by its own
/// task); joints not marked yet (a solve that just started or changed its joints) are
/// written after, one solve after the other.
fn write_solved(caches: &Query<&IkCache>, transforms: &mut Transforms, frame: &IkFrame) {
    let write = |(entity, mut transform, driven): (Entity, Mut<Transform>, &IkDriven)| {
        let Ok(cache) = caches.get(driven.owner) else {
            return;
        };
        if !cache.pending_write || cache.entities.get(driven.index) != Some(&entity) {
            return;
        }
        write_joint(cache, driven.index, &mut transform);
    };
    let mut driven = transforms.p1();
    if ComputeTaskPool::try_get().is_some() && driven.iter().len() >= PARALLEL_JOINTS {
        driven.par_iter_mut().for_each(write);
    } else {
        driven.iter_mut().for_each(write);
    }
    let mut transforms = transforms.p2();
    for &entity in &frame.unclaimed {
        if let Ok(cache) = caches.get(entity) {
            write_cache(cache, &mut transforms);
        }
    }
}

/// Writes `cache`'s solved rotations to its joints, after giving a stretch's
/// translations back if the solve just stopped (see `IkCache::give_back`) and to the
/// joints it no longer lists (see `IkCache::dropped`).
fn write_cache(cache: &IkCache, transforms: &mut Query<&mut Transform>) {
    if cache.give_back {
        give_back_translations(&cache.translations, transforms);
    }
    give_back_translations(&cache.dropped, transforms);
    if !cache.pending_write {
        return;
    }
    for (index, entity) in cache.entities.iter().enumerate() {
        if let Ok(mut transform) = transforms.get_mut(*entity) {
            write_joint(cache, index, &mut transform);
        }
    }
}

/// Gives each joint of `kept` whose translation a stretch wrote, and which still holds
/// it, its input translation back.
fn give_back_translations(kept: &[Translations], transforms: &mut Query<&mut Transform>) {
    for translations in kept {
        if let Ok(mut transform) = transforms.get_mut(translations.joint)
            && transform.translation == translations.written
        {
            transform.translation = translations.input;
        }
    }
}

/// Writes joint `index` of `cache`'s solved pose to its `transform`: the rotation, and
/// the translation where a stretch keeps them. Only what differs is written.
fn write_joint(cache: &IkCache, index: usize, transform: &mut Mut<Transform>) {
    let rotation = cache.written[index];
    // The solver never produces a non-finite pose; this is the last guard.
    if rotation.is_finite() && transform.rotation != rotation {
        transform.rotation = rotation;
    }
    if cache.tracks_translations
        && let Some(translations) = cache.translations.get(index)
        && translations.written.is_finite()
        && transform.translation != translations.written
    {
        transform.translation = translations.written;
    }
}

/// Solves the chains and trees that read a joint another one turns (an arm chain on a
/// spine chain), one after the other, shallowest first, each from the poses written
/// before it this frame, and writes each at once: every status is true of the pose
/// rendered.
pub(crate) fn solve_dependent_ik(
    mut solves: Solves,
    mut transforms: ParamSet<(IkHierarchy, Query<&mut Transform>)>,
    mut frame: ResMut<IkFrame>,
    mut work: Local<Workspace>,
    keep: Res<IkKeepSkeletons>,
) {
    let frame = &mut *frame;
    frame.dependents.sort_unstable();
    for &(_, entity) in &frame.dependents {
        let Ok((entity, chain, tree, mut status, mut cache)) = solves.get_mut(entity) else {
            continue;
        };
        let cache = cache.bypass_change_detection();
        {
            let hierarchy = transforms.p0();
            let hierarchy = hierarchy.frame();
            let changed = changed(&chain, &tree);
            let next = next_status(
                entity,
                chain.as_deref(),
                tree.as_deref(),
                changed,
                *status,
                cache,
                &hierarchy,
                &mut work,
                true,
            );
            keep_skeleton(cache, &work.gathered, keep.0);
            if let Some((before, now)) = update_status(&mut status, next) {
                frame.changes.push((entity, before, now));
            }
            if claims_change(cache, next) {
                frame.unclaimed.push(entity);
            }
        }
        write_cache(cache, &mut transforms.p1());
        cache.pending_write = false;
        cache.dropped.clear();
    }
}

/// What [`claim_ik_joints`] reads and writes.
type Claims<'w, 's> = (
    Commands<'w, 's>,
    ResMut<'w, IkFrame>,
    Query<'w, 's, &'static mut IkCache>,
    Query<'w, 's, &'static IkDriven>,
);

/// Marks the joints of solves that changed them with [`IkDriven`] (and unmarks the ones
/// they left). A joint another live solve already turns stays with it: the newcomer is
/// then reported as [`IkInvalid::SharedJoint`].
///
/// Exclusive, and run only in a frame with claims to change: its marks are in place for
/// the systems after it without a sync point of Bevy's, which would cost every frame.
pub(crate) fn claim_ik_joints(world: &mut World, state: &mut SystemState<Claims>) {
    let (mut commands, mut frame, mut caches, drivers) = state.get_mut(world);
    // The new marks, inserted in one batch after the removals (thousands of chains
    // spawned at once move their joints to the marked archetype together).
    let mut marks = Vec::new();
    for entity in frame.unclaimed.drain(..) {
        let Ok(cache) = caches.get(entity) else {
            continue;
        };
        // A disabled or invalid solve turns nothing: it keeps no joint.
        let wanted: &[Entity] = if cache.active { &cache.entities } else { &[] };
        for &old in &cache.claimed {
            if !wanted.contains(&old) && drivers.get(old).is_ok_and(|driven| driven.owner == entity)
            {
                commands.entity(old).try_remove::<IkDriven>();
            }
        }
        for (index, &joint) in wanted.iter().enumerate() {
            let claim = IkDriven {
                owner: entity,
                index,
            };
            match drivers.get(joint) {
                Ok(driven) if *driven == claim => {}
                Ok(driven) if driven.owner != entity && caches.contains(driven.owner) => {}
                _ => marks.push((joint, claim)),
            }
        }
        if let Ok(mut cache) = caches.get_mut(entity) {
            let cache = cache.bypass_change_detection();
            // Given back by this frame's write.
            cache.dropped.clear();
            cache.claimed.clear();
            if cache.active {
                let IkCache {
                    claimed, entities, ..
                } = cache;
                claimed.extend_from_slice(entities);
            }
        }
    }
    state.apply(world);
    if !marks.is_empty() {
        // A joint despawned since the solve read it has nothing to mark.
        let _ = world.try_insert_batch(marks);
    }
}

/// When a chain or tree goes, so do its status, its cache and its marks on the joints;
/// the bones a stretch lengthened are given back (as when it is disabled).
pub(crate) fn forget_removed<C: Component>(
    removed: On<Remove, C>,
    caches: Query<&IkCache>,
    both: Query<(Has<IkChain>, Has<IkTree>)>,
    drivers: Query<&IkDriven>,
    mut transforms: Query<&mut Transform>,
    mut commands: Commands,
) {
    let entity = removed.entity;
    // An entity with both keeps what the other needs (it is reported invalid anyway).
    if both.get(entity).is_ok_and(|(chain, tree)| chain && tree) {
        return;
    }
    if let Ok(cache) = caches.get(entity) {
        if cache.tracks_translations {
            give_back_translations(&cache.translations, &mut transforms);
            give_back_translations(&cache.dropped, &mut transforms);
        }
        for &joint in &cache.claimed {
            if drivers
                .get(joint)
                .is_ok_and(|driven| driven.owner == entity)
            {
                commands.entity(joint).try_remove::<IkDriven>();
            }
        }
    }
    commands.entity(entity).try_remove::<(IkStatus, IkCache)>();
}

/// Whether a solve read a joint another one turns this frame (see [`solve_dependent_ik`]).
pub(crate) fn has_dependents(frame: Res<IkFrame>) -> bool {
    !frame.dependents.is_empty()
}

/// Whether a solve's joints are not the ones marked for it (see [`claim_ik_joints`]).
pub(crate) fn has_unclaimed(frame: Res<IkFrame>) -> bool {
    !frame.unclaimed.is_empty()
}

/// Whether a solve's state changed this frame.
pub(crate) fn state_changed(frame: Res<IkFrame>) -> bool {
    !frame.changes.is_empty()
}

/// Triggers [`IkStateChanged`] for every solve whose state changed this frame (in no
/// particular order between solves). Exclusive, so the observers run here and now (each
/// event's observers' commands applied before the next event): commands would need a
/// sync point of their own every frame (two of Bevy's allocations), whether a state
/// changed or not.
pub(crate) fn announce_state_changes(world: &mut World) {
    let mut changes = core::mem::take(&mut world.resource_mut::<IkFrame>().changes);
    for (entity, previous, state) in changes.drain(..) {
        world.trigger(IkStateChanged {
            entity,
            previous,
            state,
        });
        world.flush();
    }
    // The buffer goes back, so the next change allocates nothing (only the solve
    // systems note changes).
    world.resource_mut::<IkFrame>().changes = changes;
}
