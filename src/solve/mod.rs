//! The solve path, for chains and trees alike: every solve that reads no joint another
//! one turns is solved from this frame's poses in parallel on Bevy's compute pool and
//! written (in parallel, each joint once); then the ones that read another's joints, in
//! order, from the poses just written. The rooms:
//!
//! - `gather`: from the components and the hierarchy to the solver's skeleton and goals;
//! - `status`: one solve's frame (the checks, the solver, the blend, the status);
//! - `write`: the write-back into the joints' `Transform`s;
//! - `dependent`: the solves that wait for others.

mod dependent;
pub(crate) mod gather;
mod status;
pub(crate) mod write;

use bevy_ecs::batching::BatchingStrategy;
use bevy_ecs::prelude::*;
use bevy_ecs::query::QueryData;
use bevy_tasks::ComputeTaskPool;
use bevy_transform::components::Transform;
use bevy_utils::Parallel;
use jacobian_ik::Solver;

pub(crate) use dependent::{has_dependents, solve_dependent_ik};

use crate::cache::{IkCache, IkDriven, IkKeepSkeletons, Write};
use crate::components::{IkChain, IkEffector, IkSettings, IkTree};
use crate::hierarchy::IkHierarchy;
use crate::status::{IkInvalid, IkState, IkStatus};
use gather::Gathered;
use status::next_status;
use write::write_solved;

/// A chain or a tree as the systems read it: what it solves ([`IkDefinitionItem::get`])
/// and whether it was edited, alike for both.
#[derive(QueryData)]
pub(crate) struct IkDefinition {
    chain: Option<Ref<'static, IkChain>>,
    tree: Option<Ref<'static, IkTree>>,
}

impl IkDefinitionItem<'_, '_> {
    /// The effectors and the settings of the chain or the tree (one entity holds one of
    /// them: both on one entity is invalid).
    pub fn get(&self) -> Result<(&[IkEffector], &IkSettings), IkInvalid> {
        match (&self.chain, &self.tree) {
            (Some(chain), None) => Ok((core::slice::from_ref(&chain.effector), &chain.settings)),
            (None, Some(tree)) => Ok((&tree.effectors[..], &tree.settings)),
            _ => Err(IkInvalid::InvalidParameter {
                name: "IkTree",
                requirement: "not on the same entity as an IkChain",
            }),
        }
    }

    /// Whether the chain or tree was added or edited since the last solve.
    pub fn is_changed(&self) -> bool {
        self.chain.as_ref().is_some_and(Ref::is_changed)
            || self.tree.as_ref().is_some_and(Ref::is_changed)
    }

    /// Whether the entity holds a chain and a tree (which is invalid).
    pub fn is_both(&self) -> bool {
        self.chain.is_some() && self.tree.is_some()
    }
}

/// A solve: its definition, status and cache.
#[derive(QueryData)]
#[query_data(mutable)]
pub(crate) struct IkSolve {
    entity: Entity,
    definition: IkDefinition,
    status: &'static mut IkStatus,
    cache: &'static mut IkCache,
}

/// Every chain and tree with its status and cache.
pub(crate) type Solves<'w, 's> = Query<'w, 's, IkSolve, Or<(With<IkChain>, With<IkTree>)>>;

/// The hierarchy the solves read, then the joints marked [`IkDriven`] and every
/// transform, which the write-back writes.
pub(super) type Transforms<'w, 's> = ParamSet<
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

/// Batches of solves a pool thread takes, about. Bevy splits each table into batches of
/// the largest table's share of the threads; solves differ in cost (a humanoid's upper
/// body costs several times its two legs) and chains and trees sit in tables of their
/// own, so one batch a thread would leave a table of costly trees to one thread while
/// the other finishes its cheap legs and waits. With several, the threads even out.
const BATCHES_PER_THREAD: usize = 8;

/// Fewer joints than this are written on the system's thread (see [`PARALLEL_SOLVES`]).
pub(super) const PARALLEL_JOINTS: usize = 256;

/// What the parallel solve leaves for the systems after it.
#[derive(Resource, Default)]
pub(crate) struct IkFrame {
    /// Solves that read a joint another one turns, with their depth: solved after the
    /// parallel ones, shallowest first.
    pub dependents: Vec<(usize, Entity)>,
    /// Solves whose joints are not the ones marked [`IkDriven`] for them.
    pub unclaimed: Vec<Entity>,
    /// Solves whose state changed this frame: (entity, before, now).
    pub changes: Vec<(Entity, IkState, IkState)>,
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
    pub solver: Solver,
    pub gathered: Gathered,
}

/// Solves every enabled [`IkChain`] and [`IkTree`] that reads no joint another one turns
/// into its [`IkCache`], in parallel on Bevy's compute pool when there is one, with one
/// reusable solver and scratch per thread, then writes their rotations (see
/// `write::write_solved`). The others are left to [`solve_dependent_ik`]. One system for both:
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
    // (The thread's workspace is taken once a batch, not once a solve.)
    let solve = |work: &mut Workspace, item: IkSolveItem| {
        let IkSolveItem {
            entity,
            definition,
            mut status,
            mut cache,
        } = item;
        // Scratch space: writing it is not a change anyone needs to see.
        let cache = cache.bypass_change_detection();
        cache.frame.write = Write::Nothing;
        // (The write that gives them back clears them; this is the guard for a frame
        // whose write never came, a despawned dependent, say.)
        if !cache.pose.dropped.is_empty() {
            cache.pose.dropped.clear();
        }
        if cache.frame.dependent {
            lists.scope(|lists| lists.dependents.push((cache.frame.depth, entity)));
            return;
        }
        let next = next_status(entity, &definition, *status, cache, &hierarchy, work, false);
        keep_skeleton(cache, &work.gathered, keep);
        if cache.frame.dependent {
            lists.scope(|lists| lists.dependents.push((cache.frame.depth, entity)));
        } else if cache.claims_change(next) || !cache.pose.dropped.is_empty() {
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
        solves
            .par_iter_mut()
            .batching_strategy(BatchingStrategy::new().batches_per_thread(BATCHES_PER_THREAD))
            .for_each_init(
                || workspaces.borrow_local_mut(),
                |work, item| solve(work, item),
            );
    } else {
        let mut work = workspaces.borrow_local_mut();
        solves.iter_mut().for_each(|item| solve(&mut work, item));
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
pub(super) fn update_status(
    status: &mut Mut<IkStatus>,
    next: Option<IkStatus>,
) -> Option<(IkState, IkState)> {
    let next = next.filter(|next| **status != *next)?;
    let change = (status.state != next.state).then_some((status.state, next.state));
    **status = next;
    change
}

/// Keeps a copy of `work`'s skeleton and goals in `cache` when `keep` (see
/// [`IkKeepSkeletons`]), and drops it when not.
pub(super) fn keep_skeleton(cache: &mut IkCache, work: &Gathered, keep: bool) {
    if keep {
        cache
            .last
            .kept
            .get_or_insert_default()
            .copy_from(&work.skeleton, &work.goals);
    } else if cache.last.kept.is_some() {
        cache.last.kept = None;
    }
}
