//! One solve's frame, for chains and trees alike: the settings checked, the pose
//! gathered, the solver run and blended over the input pose, and the status it ends in.

use bevy_ecs::prelude::*;
use bevy_log::warn;
use jacobian_ik::{SolveOutcome, Solver};

use super::gather::{Gathered, Solve, gather, invalid, measure_as_is};
use super::{IkDefinitionItem, Workspace};
use crate::cache::{IkCache, Write, refill};
use crate::components::{IkBlend, IkEffector, IkMethod, IkSettings};
use crate::hierarchy::Hierarchy;
use crate::status::{IkInvalid, IkState, IkStatus};

/// Solves one chain or tree and returns its new status; `None` when it turned out to
/// read a joint another solve turns and `ordered` is false (it waits for that one).
pub(super) fn next_status(
    entity: Entity,
    definition: &IkDefinitionItem,
    status: IkStatus,
    cache: &mut IkCache,
    hierarchy: &Hierarchy,
    work: &mut Workspace,
    ordered: bool,
) -> Option<IkStatus> {
    let (effectors, settings) = match definition.get() {
        Ok(solve) => solve,
        Err(reason) => {
            // (The one left when the other goes is checked then, edited or not.)
            cache.last.settings_checked = false;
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
    let read = Solve {
        owner: entity,
        effectors,
        settings,
        changed: definition.is_changed(),
    };
    let result = prepare(read, cache, gathered, hierarchy).and_then(|()| {
        if cache.frame.dependent && !ordered {
            return Ok(None);
        }
        solve(settings, effectors, cache, gathered, solver).map(Some)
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
    read @ Solve { settings, .. }: Solve,
    cache: &mut IkCache,
    work: &mut Gathered,
    hierarchy: &Hierarchy,
) -> Result<(), IkInvalid> {
    // Checked once after each edit (the change detection of the chain or tree): the
    // checks cost a solve of an arm more than its gather's hierarchy walk does.
    if read.changed || !cache.last.settings_checked {
        cache.last.settings_checked = false;
        settings
            .solve_settings()
            .validate()
            .map_err(|e| invalid(e, &cache.joints.entities))?;
        if !(0.0..=1.0).contains(&settings.weight) {
            return Err(IkInvalid::InvalidParameter {
                name: "weight",
                requirement: "between 0 and 1",
            });
        }
        cache.last.settings_checked = true;
    }
    gather(read, cache, work, hierarchy)?;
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
    effectors: &[IkEffector],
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
        .map_err(|e| invalid(e, &cache.joints.entities))?;
    let outcome = report.outcome;
    let (mut error, mut angle_error) = (report.error, report.angle_error);
    // (The stored pose fits the joint list, as the skeleton does: see `gather`.)
    for (solved, joint) in cache.pose.solved.iter_mut().zip(&skeleton.joints) {
        *solved = joint.rotation;
    }
    let per_effector = settings.blend == IkBlend::PerEffector
        && effectors.iter().any(|effector| effector.weight < 1.0);
    if settings.weight < 1.0 || per_effector {
        // Over the input pose, not over what the joints hold (the last blend).
        if per_effector {
            blend_per_effector(settings.weight, effectors, cache, skeleton);
        } else {
            for (joint, input) in skeleton.joints.iter_mut().zip(&cache.pose.input) {
                joint.rotation = input.slerp(joint.rotation, settings.weight).normalize();
            }
            for (joint, translations) in skeleton.joints.iter_mut().zip(&cache.pose.translations) {
                joint.translation = translations.input.lerp(joint.translation, settings.weight);
            }
        }
        (error, angle_error) = solver
            .measure(skeleton, &work.goals)
            .map_err(|e| invalid(e, &cache.joints.entities))?;
        // The state stays the IK pose's: the blend holds the effector off the target by
        // design (the errors say how far), frame after frame.
    }
    record_write(cache, work);
    refill(&mut cache.last.errors, solver.effector_errors());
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

/// Lays each joint of the solved `skeleton` over the input pose by the largest weight
/// of the effectors that list it, times `weight` ([`IkBlend::PerEffector`]): a joint at
/// 1 keeps the solved pose, one at 0 the input pose, to the bit.
fn blend_per_effector(
    weight: f32,
    effectors: &[IkEffector],
    cache: &IkCache,
    skeleton: &mut jacobian_ik::Skeleton,
) {
    let pose = &cache.pose;
    for (index, joint) in skeleton.joints.iter_mut().enumerate() {
        let movers = cache.joints.movers.get(index).copied().unwrap_or(u32::MAX);
        let largest = effectors
            .iter()
            .enumerate()
            .filter(|(k, _)| movers & (1 << (*k).min(31)) != 0)
            .fold(0.0f32, |largest, (_, effector)| {
                largest.max(effector.weight)
            });
        let t = weight * largest;
        if t >= 1.0 {
            continue;
        }
        let input = pose.input[index];
        joint.rotation = if t <= 0.0 {
            input
        } else {
            input.slerp(joint.rotation, t).normalize()
        };
        if let Some(translations) = pose.translations.get(index) {
            joint.translation = if t <= 0.0 {
                translations.input
            } else {
                translations.input.lerp(joint.translation, t)
            };
        }
    }
}

/// Notes the skeleton's rotations (and a stretch's translations) as the ones to write,
/// and whether any differs from what its joint holds (only then is anything written).
/// A joint whose result is the rotation it holds (a solve with nothing to do, a joint
/// it did not turn) keeps the quaternion it holds, to the bit: it is not written, so
/// nothing marks it changed.
fn record_write(cache: &mut IkCache, work: &Gathered) {
    let pose = &mut cache.pose;
    let mut differs = false;
    // (The stored pose fits the joint list, as the skeleton does: see `gather`.)
    let joints = work
        .skeleton
        .joints
        .iter()
        .zip(work.held.iter().zip(&work.read));
    for (written, (joint, (held, read))) in pose.written.iter_mut().zip(joints) {
        *written = if joint.rotation == *read {
            *held
        } else {
            joint.rotation
        };
        differs |= written != held;
    }
    if pose.tracks_translations {
        for (translations, joint) in pose.translations.iter_mut().zip(&work.skeleton.joints) {
            translations.written = joint.translation;
            differs |= translations.written != translations.held;
        }
    }
    cache.frame.write = if differs { Write::Pose } else { Write::Nothing };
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
    // (The stored pose fits the joint list, as the skeleton does: see `gather`.)
    for (solved, joint) in cache.pose.solved.iter_mut().zip(&skeleton.joints) {
        *solved = joint.rotation;
    }
    for (joint, input) in skeleton.joints.iter_mut().zip(&cache.pose.input) {
        joint.rotation = *input;
    }
    for (joint, translations) in skeleton.joints.iter_mut().zip(&cache.pose.translations) {
        joint.translation = translations.input;
    }
    solver
        .measure(skeleton, &work.goals)
        .map_err(|e| invalid(e, &cache.joints.entities))?;
    record_write(cache, work);
    refill(&mut cache.last.errors, solver.effector_errors());
    let (error, angle_error) = cache
        .last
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
