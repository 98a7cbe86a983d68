//! From the IK components to the solver's skeleton and goals, for chains and trees alike:
//! the union of the effectors' joints (parents first), the fixed bones between them,
//! each effector's frame, target, eye and pole.

use bevy_ecs::prelude::*;
use bevy_math::{Quat, Vec3};
use jacobian_ik::{Effector, Goal, GoalKind, IkError, Joint, Skeleton};

use crate::cache::{IkCache, Resolution, ResolvedJoints, StoredPose, Translations, refill};
use crate::components::{IkBlend, IkEffector, IkMethod, IkOrientation, IkSettings};
use crate::hierarchy::{Hierarchy, MAX_DEPTH, Reads, line_of_sight};
use crate::status::IkInvalid;

/// An effector this close to a joint (in the joint's local units) sits on it.
const ON_JOINT: f32 = 1e-6;

/// This frame's pose of one solve as the gather reads it: the solver's skeleton and goals,
/// and the rotation each joint held. Per-thread scratch (only this frame's solve reads
/// it), so it is not kept in every chain's [`IkCache`]; in `Vec`s, which grow once a
/// thread and cost less a push than the caches' inline arrays.
#[derive(Clone, Debug, Default)]
pub(crate) struct Gathered {
    pub skeleton: Skeleton,
    pub goals: Vec<Goal>,
    /// The rotation each joint's `Transform` held, and the rotation that means (see
    /// `as_rotation`).
    pub held: Vec<Quat>,
    pub read: Vec<Quat>,
}

/// One chain or tree as this frame's solve reads it.
#[derive(Clone, Copy)]
pub(crate) struct Solve<'a> {
    /// The entity of the chain or tree.
    pub owner: Entity,
    pub effectors: &'a [IkEffector],
    pub settings: &'a IkSettings,
    /// Whether the component was added or edited since the last solve.
    pub changed: bool,
}

/// Builds `work`'s skeleton and goals from `effectors` of the chain or tree `owner`. A
/// joint whose parent is not listed hangs under the nearest listed ancestor, the bones in
/// between composed into its frame; without one it is a root on its parent's world
/// transform. Sets `cache.dependent` when a transform read is turned by another solve.
///
/// The joint entities are resolved again only when `changed` (the component was edited)
/// or when a joint's parent is no longer the one it had (the hierarchy changed); every
/// frame reads each joint's transform once.
pub(crate) fn gather(
    Solve {
        owner,
        effectors,
        settings,
        changed,
    }: Solve,
    cache: &mut IkCache,
    work: &mut Gathered,
    hierarchy: &Hierarchy,
) -> Result<(), IkInvalid> {
    if effectors.is_empty() {
        return Err(IkInvalid::InvalidParameter {
            name: "effectors",
            requirement: "at least one",
        });
    }
    for effector in effectors {
        if !(effector.weight.is_finite() && effector.weight >= 0.0) {
            return Err(IkInvalid::InvalidParameter {
                name: "effector weight",
                requirement: "finite and at least 0",
            });
        }
        if settings.blend == IkBlend::PerEffector && effector.weight > 1.0 {
            return Err(IkInvalid::InvalidParameter {
                name: "effector weight",
                requirement: "at most 1 with IkBlend::PerEffector",
            });
        }
    }
    // (An edit of the component accepts whatever joints it now names.)
    if let Resolution::Moved(joint) = cache.joints.state
        && !changed
    {
        return Err(IkInvalid::HierarchyChanged(joint));
    }
    if changed || cache.joints.state != Resolution::Resolved {
        resolve(effectors, cache, hierarchy)?;
    }
    match pose(owner, effectors, settings, cache, work, hierarchy) {
        Err(PoseError::Stale(joint)) => {
            // The hierarchy changed under the joints. The same joints (a limb moved to
            // another body) solve on; other ones (a tip-and-ancestors chain that would
            // now turn some new, unrelated parent) wait for the component to be edited.
            let before = cache.joints.entities.clone();
            resolve(effectors, cache, hierarchy)?;
            if cache.joints.entities != before {
                cache.joints.state = Resolution::Moved(joint);
                return Err(IkInvalid::HierarchyChanged(joint));
            }
            pose(owner, effectors, settings, cache, work, hierarchy).map_err(|error| match error {
                PoseError::Invalid(reason) => reason,
                PoseError::Stale(joint) => IkInvalid::HierarchyChanged(joint),
            })
        }
        Err(PoseError::Invalid(reason)) => Err(reason),
        Ok(()) => Ok(()),
    }
}

/// Why this frame's pose could not be gathered.
enum PoseError {
    /// This joint's parent is not the one it had when the joints were resolved.
    Stale(Entity),
    Invalid(IkInvalid),
}

impl From<IkInvalid> for PoseError {
    fn from(reason: IkInvalid) -> Self {
        PoseError::Invalid(reason)
    }
}

/// Resolves the effectors' joint lists into `cache`: the union of their joints, parents
/// first, each one's parent entity, each effector's last joint and pole joint.
fn resolve(
    effectors: &[IkEffector],
    cache: &mut IkCache,
    hierarchy: &Hierarchy,
) -> Result<(), IkInvalid> {
    let IkCache { joints, pose, .. } = cache;
    joints.state = Resolution::Unresolved;
    // The input pose stored for the joints stays theirs while the joints stay the same
    // (an edit of the weight, say).
    let previous = core::mem::take(&mut joints.entities);
    joints.tips.clear();
    joints.poles.clear();
    for effector in effectors {
        hierarchy.resolve_joints(&effector.joints, &mut joints.listed)?;
        for &entity in &joints.listed {
            if !joints.entities.contains(&entity) {
                joints.entities.push(entity);
            }
        }
        joints.tips.extend(joints.listed.last().copied());
    }

    // Parents before children: a parent is nearer the root than its children. One
    // effector's list is in order already.
    if effectors.len() > 1 {
        joints.by_depth.clear();
        for &entity in &joints.entities {
            let mut depth = 0;
            let mut current = entity;
            while let Some((_, Some(parent))) = hierarchy.local(current) {
                current = parent;
                depth += 1;
                if depth > MAX_DEPTH {
                    return Err(IkInvalid::BadTransform(entity));
                }
            }
            joints.by_depth.push((depth, entity));
        }
        joints.by_depth.sort_by_key(|(depth, _)| *depth);
        joints.entities.clear();
        let ResolvedJoints {
            entities, by_depth, ..
        } = joints;
        entities.extend(by_depth.iter().map(|(_, entity)| *entity));
    }
    joints.parents.clear();
    for &entity in &joints.entities {
        let (_, parent) = hierarchy
            .local(entity)
            .ok_or(IkInvalid::MissingJoint(entity))?;
        joints.parents.push(parent);
    }
    movers(effectors, joints, hierarchy)?;
    // Each pole's joint, as an index in the skeleton.
    for effector in effectors {
        let Some(pole) = effector.pole else {
            joints.poles.push(None);
            continue;
        };
        hierarchy.resolve_joints(&effector.joints, &mut joints.listed)?;
        let elbow = (pole.joint >= 1)
            .then(|| joints.listed.get(pole.joint as usize))
            .flatten()
            .and_then(|entity| joints.entities.iter().position(|e| e == entity))
            .ok_or(IkInvalid::InvalidParameter {
                name: "pole joint",
                requirement: "the index of one of the effector's joints after the first",
            })?;
        joints.poles.push(Some(elbow));
    }
    if joints.entities != previous {
        pose.forget();
    }
    joints.state = Resolution::Resolved;
    Ok(())
}

/// Which effectors list each of the resolved joints, into `joints.movers` (a chain's one
/// lists them all).
fn movers(
    effectors: &[IkEffector],
    joints: &mut ResolvedJoints,
    hierarchy: &Hierarchy,
) -> Result<(), IkInvalid> {
    joints.movers.clear();
    let all = if effectors.len() == 1 { 1 } else { 0 };
    joints.movers.resize(joints.entities.len(), all);
    if effectors.len() > 1 {
        for (k, effector) in effectors.iter().enumerate() {
            hierarchy.resolve_joints(&effector.joints, &mut joints.listed)?;
            for entity in &joints.listed {
                if let Some(index) = joints.entities.iter().position(|e| e == entity) {
                    joints.movers[index] |= 1 << k.min(31);
                }
            }
        }
    }
    Ok(())
}

/// This frame's pose of the resolved joints, the effectors' frames and the goals, into
/// `work`.
fn pose(
    owner: Entity,
    effectors: &[IkEffector],
    settings: &IkSettings,
    cache: &mut IkCache,
    work: &mut Gathered,
    hierarchy: &Hierarchy,
) -> Result<(), PoseError> {
    let mut reads = Reads {
        owner,
        depends: false,
    };
    // The joints are filled in place (see `joints`), the effectors pushed.
    let count = cache.joints.entities.len();
    if work.skeleton.joints.len() != count {
        work.skeleton
            .joints
            .resize(count, Joint::new(Vec3::ZERO, Default::default()));
    }
    work.skeleton.effectors.clear();
    work.goals.clear();
    // A resolve that failed part-way may leave a joint list the stored pose is not
    // for: stored only while the lengths agree.
    cache.pose.fit(cache.joints.entities.len());
    let stretches = keep_translations(settings, &cache.joints, &mut cache.pose);
    cache.frame.depth = joints(settings, cache, stretches, work, hierarchy, &mut reads)?;
    let several = effectors.len() > 1;
    for (k, (effector, &tip)) in effectors.iter().zip(&cache.joints.tips).enumerate() {
        let which = Which {
            k,
            tip,
            several,
            blend: settings.blend,
        };
        let goal = goal(which, effector, &cache.joints, work, hierarchy, &mut reads)?;
        work.goals.push(goal);
    }
    cache.frame.dependent = reads.depends;
    let last = &mut cache.last;
    refill(
        &mut last.links,
        work.skeleton
            .joints
            .iter()
            .map(|joint| joint.parent.map_or(u32::MAX, |parent| parent as u32)),
    );
    refill(
        &mut last.targets,
        work.goals.iter().map(|goal| goal.position),
    );
    Ok(())
}

/// Whether the solve's translations are kept (only a stretch changes them: then they are
/// kept as the rotations are, and after it, with another method or no stretch, the bones
/// go back to the input's), with room for each of `joints`' joints.
fn keep_translations(
    settings: &IkSettings,
    joints: &ResolvedJoints,
    pose: &mut StoredPose,
) -> bool {
    let stretches = matches!(
        settings.method,
        IkMethod::TwoBone { stretch, .. } if stretch > 0.0
    ) || pose.tracks_translations;
    pose.tracks_translations = stretches;
    if stretches
        && (pose.translations.len() != joints.entities.len()
            || pose
                .translations
                .iter()
                .zip(&joints.entities)
                .any(|(translations, entity)| translations.joint != *entity))
    {
        // Another joint list: each joint keeps what was kept for it (a stretched bone
        // must not become the input), a new one starts from what it holds.
        let kept = core::mem::take(&mut pose.translations);
        pose.translations
            .extend(joints.entities.iter().map(|&joint| {
                kept.iter()
                    .find(|translations| translations.joint == joint)
                    .copied()
                    .unwrap_or(Translations {
                        joint,
                        input: Vec3::NAN,
                        written: Vec3::NAN,
                        held: Vec3::NAN,
                    })
            }));
        // A joint the list no longer has keeps no bone a stretch lengthened.
        let entities = &joints.entities;
        pose.dropped.extend(kept.into_iter().filter(|translations| {
            translations.written.is_finite()
                && translations.written != translations.input
                && !entities.contains(&translations.joint)
        }));
    }
    stretches
}

/// The resolved joints' local transforms into `work`'s skeleton, each from its input
/// pose or the last result (see [`IkSettings::repeatable`]), with the input pose noted
/// in the cache. Returns how many ancestors the first joint has.
fn joints(
    settings: &IkSettings,
    cache: &mut IkCache,
    stretches: bool,
    work: &mut Gathered,
    hierarchy: &Hierarchy,
    reads: &mut Reads,
) -> Result<usize, PoseError> {
    let IkCache { joints, pose, .. } = cache;
    work.held.clear();
    work.read.clear();
    // The closed-form limb solves from the input pose too: the same target and pole
    // then give the same pose, whatever the last frame did.
    let from_input = settings.repeatable || matches!(settings.method, IkMethod::TwoBone { .. });
    let mut first_depth = 0;
    // (Each list taken as a slice once: a `SmallVec` checks where it lives at each use.)
    let (entities, parents) = (&joints.entities[..], &joints.parents[..]);
    let (input, solved, written) = (&mut pose.input[..], &pose.solved[..], &pose.written[..]);
    for (index, &entity) in entities.iter().enumerate() {
        let (transform, parent, driver) = hierarchy
            .local_driven(entity)
            .ok_or(IkInvalid::MissingJoint(entity))?;
        if parent != parents[index] {
            return Err(PoseError::Stale(entity));
        }
        if let Some(other) = driver
            && other != reads.owner
        {
            return Err(IkInvalid::SharedJoint(entity, other).into());
        }
        let (parent, frame) = match parent {
            // The common case: directly under the joint before it.
            Some(parent) if index > 0 && entities[index - 1] == parent => {
                (Some(index - 1), bevy_math::Affine3A::IDENTITY)
            }
            _ => {
                let (parent, frame, depth) =
                    hierarchy.frame_below(parent, &entities[..index], entity, reads)?;
                if index == 0 {
                    first_depth = depth;
                }
                (parent, frame)
            }
        };
        let joint = &mut work.skeleton.joints[index];
        hierarchy.fill_joint(joint, entity, transform, settings.joint_model);
        joint.parent = parent;
        joint.frame = frame;
        work.read.push(joint.rotation);
        // A joint that holds what IK wrote last was written by nothing else since: its
        // input is the one stored then, and IK goes on from its own last result.
        let held = transform.rotation;
        let kept = held == written[index];
        if !kept {
            input[index] = joint.rotation;
        }
        if from_input {
            joint.rotation = input[index];
        } else if kept {
            joint.rotation = solved[index];
        }
        work.held.push(held);
        if stretches {
            let translations = &mut pose.translations[index];
            translations.held = transform.translation;
            if translations.held != translations.written {
                translations.input = translations.held;
            }
            joint.translation = translations.input;
        }
    }
    Ok(first_depth)
}

/// Which effector a goal is for: its index, its last joint, whether the solve has
/// others, and what its weight blends.
#[derive(Clone, Copy)]
struct Which {
    k: usize,
    tip: Entity,
    several: bool,
    blend: IkBlend,
}

/// An effector's frame into `work`'s skeleton, and its goal: the target, the eye of a
/// look-at, the pole, the weights.
fn goal(
    Which {
        k,
        tip,
        several,
        blend,
    }: Which,
    effector: &IkEffector,
    joints: &ResolvedJoints,
    work: &mut Gathered,
    hierarchy: &Hierarchy,
    reads: &mut Reads,
) -> Result<Goal, PoseError> {
    let mut goal = hierarchy.target_goal(effector.target, effector.orientation, reads)?;
    let point = hierarchy.effector_point(
        effector.end_effector,
        effector.effector_offset,
        effector.orientation,
        goal.position,
        reads,
    )?;
    // The effector must hang below its own joints, away from the last one (which could
    // not move it: often the effector is that joint itself), and is fixed to the deepest
    // joint that moves it, which may be another effector's (a hand below an arm some
    // other effector moves): on the way up to its last joint, the first listed one it is
    // away from (a joint the effector sits on does not move it: the one above does).
    // With one effector that is its own last joint.
    // A goal that orients or aims the effector is moved by the joint it sits on too (a
    // hand's rotation, a head's aim): that one may be its last.
    let turns = effector.orientation != IkOrientation::Free;
    let entities = &joints.entities;
    let mut deepest = None;
    let (on_tip, _, tip_rotation) = hierarchy.effector_in_joint_frame(
        effector.end_effector,
        point,
        reads,
        |entity, point, rotation| {
            if several
                && deepest.is_none()
                && (turns || point.length_squared() > ON_JOINT * ON_JOINT)
                && let Some(listed) = entities.iter().position(|e| *e == entity)
            {
                deepest = Some((listed, point, rotation));
            }
            (entity == tip).then_some(point)
        },
    )?;
    if !turns && on_tip.length_squared() <= ON_JOINT * ON_JOINT {
        return Err(IkInvalid::ZeroLengthBone(tip).into());
    }
    // (The tip is listed, and the effector is away from it or turned by it.)
    let (joint, offset, rotation) = deepest.unwrap_or((entities.len() - 1, on_tip, tip_rotation));
    work.skeleton.effectors.push(Effector {
        joint,
        offset,
        rotation,
    });
    if let IkOrientation::LookAt { .. } = effector.orientation {
        // The eye, in the same joint's frame as the effector point.
        let attached = joints.entities[joint];
        let (_, eye, _) = hierarchy.effector_in_joint_frame(
            effector.end_effector,
            effector.effector_offset,
            reads,
            |entity, _, _| (entity == attached).then_some(()),
        )?;
        goal.kind = GoalKind::Aim { from: eye };
    }
    if let (Some(pole), Some(elbow)) = (effector.pole, joints.poles[k]) {
        let world = hierarchy
            .world(pole.entity, reads)
            .ok_or(IkInvalid::MissingPole(pole.entity))?;
        goal = goal.with_pole(world.translation.into(), elbow);
    }
    // The effector's weight scales all of its errors (or, blending each effector on
    // its own, it counts in full); at 0 it is out of the solve.
    let weight = match blend {
        IkBlend::Solve => effector.weight,
        IkBlend::PerEffector if effector.weight > 0.0 => 1.0,
        IkBlend::PerEffector => 0.0,
    };
    goal.position_weight = weight;
    goal.rotation_weight *= weight;
    if weight == 0.0 && goal.is_oriented() {
        goal.kind = GoalKind::Reach;
    }
    Ok(goal)
}

/// The largest distance and angle of `effectors` (those that count: a weight above 0)
/// to their goals in this frame's pose as it stands, without a solve: what the status of
/// a solve that did not run (disabled, invalid) says. `NaN` for both when an effector or
/// a target cannot be found or placed: a status never holds a number that looks like
/// success where nothing was measured.
pub(crate) fn measure_as_is(
    owner: Entity,
    effectors: &[IkEffector],
    hierarchy: &Hierarchy,
) -> (f32, f32) {
    let mut reads = Reads {
        owner,
        depends: false,
    };
    let mut largest = (0.0f32, 0.0f32);
    for effector in effectors
        .iter()
        .filter(|effector| effector.weight > 0.0 || effector.weight.is_nan())
    {
        let mut measure = || {
            let goal = hierarchy
                .target_goal(effector.target, effector.orientation, &mut reads)
                .ok()?;
            let world = hierarchy.world(effector.end_effector, &mut reads)?;
            let point = hierarchy
                .effector_point(
                    effector.end_effector,
                    effector.effector_offset,
                    effector.orientation,
                    goal.position,
                    &mut reads,
                )
                .ok()?;
            let distance = world.transform_point3(point).distance(goal.position);
            let angle = match (effector.orientation, goal.rotation()) {
                (IkOrientation::LookAt { axis }, _) => {
                    let (eye, sight) = line_of_sight(&world, effector.effector_offset, axis);
                    Vec3::from(sight).angle_between(goal.position - eye)
                }
                (_, Some(rotation)) => {
                    let (_, held, _) = world.to_scale_rotation_translation();
                    held.normalize().angle_between(rotation)
                }
                _ => 0.0,
            };
            (distance.is_finite() && angle.is_finite()).then_some((distance, angle))
        };
        let Some((distance, angle)) = measure() else {
            return (f32::NAN, f32::NAN);
        };
        largest = (largest.0.max(distance), largest.1.max(angle));
    }
    largest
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
        IkError::DegenerateAxis { joint } => IkInvalid::DegenerateAxis(entity(joint)),
        IkError::ZeroLengthBone { joint } => IkInvalid::ZeroLengthBone(entity(joint)),
        IkError::InvalidParameter { name, requirement } => IkInvalid::InvalidParameter {
            // The components' names for the solver's parameters.
            name: match name {
                "max_iterations" => "iterations",
                "rotation_weight" => "orientation weight",
                other => other,
            },
            requirement,
        },
        IkError::NumericalFailure => IkInvalid::NumericalFailure,
    }
}
