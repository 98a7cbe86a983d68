//! The IK systems: solve every [`IkChain`] and [`IkTree`] from this frame's poses, in
//! parallel on Bevy's compute pool, then write the joints' rotations.

use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_tasks::ComputeTaskPool;
use bevy_transform::components::Transform;
use bevy_utils::Parallel;
use jacobian_ik::{SolveOutcome, Solver};

use crate::cache::IkCache;
use crate::components::{IkChain, IkEffector, IkInvalid, IkSettings, IkState, IkStatus, IkTree};
use crate::gather::{gather, invalid};
use crate::hierarchy::{Hierarchy, IkHierarchy};

/// Every chain and tree with its status and cache.
type Solves<'w, 's> = Query<
    'w,
    's,
    (
        Entity,
        Option<&'static IkChain>,
        Option<&'static IkTree>,
        &'static mut IkStatus,
        &'static mut IkCache,
    ),
    Or<(With<IkChain>, With<IkTree>)>,
>;

/// Solves every enabled [`IkChain`] and [`IkTree`] into its [`IkCache`], in parallel on
/// Bevy's compute pool when there is one, with one reusable solver per thread.
pub fn solve_ik(mut solves: Solves, hierarchy: IkHierarchy, solvers: Local<Parallel<Solver>>) {
    let hierarchy = hierarchy.frame();
    let solve = |(entity, chain, tree, mut status, mut cache): (
        Entity,
        Option<&IkChain>,
        Option<&IkTree>,
        Mut<IkStatus>,
        Mut<IkCache>,
    )| {
        // Scratch space: writing it is not a change anyone needs to see.
        let cache = cache.bypass_change_detection();
        cache.pending_write = false;
        let next = match (chain, tree) {
            (Some(chain), None) => solvers.scope(|solver| {
                next_status(
                    entity,
                    *status,
                    core::slice::from_ref(&chain.effector),
                    &chain.settings,
                    cache,
                    &hierarchy,
                    solver,
                )
            }),
            (None, Some(tree)) => solvers.scope(|solver| {
                next_status(
                    entity,
                    *status,
                    &tree.effectors,
                    &tree.settings,
                    cache,
                    &hierarchy,
                    solver,
                )
            }),
            _ => invalid_status(
                entity,
                *status,
                IkInvalid::InvalidParameter {
                    name: "IkTree",
                    requirement: "not on the same entity as an IkChain",
                },
            ),
        };
        // Only touch the status when it changes, so change detection stays useful.
        if *status != next {
            *status = next;
        }
    };
    // `par_iter` needs the compute pool (a headless app may have none).
    if ComputeTaskPool::try_get().is_some() && solves.iter().len() > 1 {
        solves.par_iter_mut().for_each(solve);
    } else {
        solves.iter_mut().for_each(solve);
    }
}

/// Solves one chain or tree and returns its new status.
fn next_status(
    entity: Entity,
    status: IkStatus,
    effectors: &[IkEffector],
    settings: &IkSettings,
    cache: &mut IkCache,
    hierarchy: &Hierarchy,
    solver: &mut Solver,
) -> IkStatus {
    if !settings.enabled {
        return IkStatus {
            state: IkState::Disabled,
            iterations: 0,
            ..status
        };
    }
    match solve(effectors, settings, cache, hierarchy, solver) {
        Ok(next) => next,
        Err(reason) => invalid_status(entity, status, reason),
    }
}

/// The status of an entity that cannot be solved, warning once per new reason.
fn invalid_status(entity: Entity, status: IkStatus, reason: IkInvalid) -> IkStatus {
    if status.state != IkState::Invalid(reason) {
        warn!("IK on {entity}: {reason}");
    }
    IkStatus {
        iterations: 0,
        state: IkState::Invalid(reason),
        ..status
    }
}

/// Gathers this frame's pose, solves it, and blends the result over the gathered pose;
/// the status it ends in (errors measured on the pose that will be written).
fn solve(
    effectors: &[IkEffector],
    settings: &IkSettings,
    cache: &mut IkCache,
    hierarchy: &Hierarchy,
    solver: &mut Solver,
) -> Result<IkStatus, IkInvalid> {
    let solve_settings = settings.solve_settings();
    solve_settings
        .validate()
        .map_err(|e| invalid(e, &cache.entities))?;
    if !(0.0..=1.0).contains(&settings.weight) {
        return Err(IkInvalid::InvalidParameter {
            name: "weight",
            requirement: "between 0 and 1",
        });
    }
    gather(effectors, settings, cache, hierarchy)?;
    let report = solver
        .solve(&mut cache.skeleton, &cache.goals, &solve_settings)
        .map_err(|e| invalid(e, &cache.entities))?;
    let mut outcome = report.outcome;
    let (mut error, mut angle_error) = (report.error, report.angle_error);
    let joints = &mut cache.skeleton.joints;
    let initial = solver.initial_rotations();
    if settings.weight < 1.0 {
        for (joint, gathered) in joints.iter_mut().zip(initial) {
            joint.rotation = gathered.slerp(joint.rotation, settings.weight).normalize();
        }
        (error, angle_error) = solver
            .measure(&cache.skeleton, &cache.goals)
            .map_err(|e| invalid(e, &cache.entities))?;
        let within =
            error <= settings.tolerance && angle_error <= settings.angular_tolerance;
        if outcome == SolveOutcome::Converged && !within {
            // Converged as IK, but the blend holds the effector off the target: still
            // moving towards it over the next frames.
            outcome = SolveOutcome::Moving;
        }
    }
    // Only a pose that differs from the gathered one is written.
    cache.pending_write = settings.weight > 0.0
        && cache
            .skeleton
            .joints
            .iter()
            .zip(solver.initial_rotations())
            .any(|(joint, gathered)| joint.rotation != *gathered);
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

/// Writes the rotations this frame's solves found, one chain or tree after the other.
pub fn write_ik(mut caches: Query<&mut IkCache>, mut transforms: Query<&mut Transform>) {
    for mut cache in &mut caches {
        let cache = cache.bypass_change_detection();
        if !cache.pending_write {
            continue;
        }
        cache.pending_write = false;
        for (entity, joint) in cache.entities.iter().zip(&cache.skeleton.joints) {
            // The solver never produces a non-finite rotation; this is the last guard.
            if joint.rotation.is_finite()
                && let Ok(mut transform) = transforms.get_mut(*entity)
                && transform.rotation != joint.rotation
            {
                transform.rotation = joint.rotation;
            }
        }
    }
}
