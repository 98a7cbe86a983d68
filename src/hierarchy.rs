//! Read access to the hierarchy of this frame's local transforms, as one system
//! parameter: world poses, the parent of a joint, an effector's frame, per-joint
//! components.

use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use bevy_math::{Affine3A, Quat, Vec3, Vec3A};
use bevy_transform::components::Transform;
use jacobian_ik::{Goal, Joint};

use crate::cache::IkDriven;
use crate::components::{IkJoint, IkJointLimits, IkJointModel, IkJoints, IkOrientation, IkTarget};
use crate::status::IkInvalid;

/// Deeper hierarchies than this are treated as broken (a guard, not a real limit).
pub(crate) const MAX_DEPTH: usize = 4096;

/// The hierarchy as the IK systems read it: each entity's local [`Transform`] of this
/// frame (not last frame's `GlobalTransform`, so a target moved in `Update` is reached
/// the same frame), its parent, and the per-joint [`IkJoint`] and [`IkJointLimits`].
#[derive(SystemParam)]
pub struct IkHierarchy<'w, 's> {
    transforms: Query<
        'w,
        's,
        (
            &'static Transform,
            Option<&'static ChildOf>,
            Option<&'static IkDriven>,
        ),
    >,
    models: Query<'w, 's, &'static IkJoint>,
    limits: Query<'w, 's, &'static IkJointLimits>,
}

/// [`IkHierarchy`] with what is known for the whole frame: whether any entity has an
/// [`IkJoint`] or [`IkJointLimits`] at all (most apps have neither: no lookup per joint
/// then).
pub(crate) struct Hierarchy<'a, 'w, 's> {
    params: &'a IkHierarchy<'w, 's>,
    models: bool,
    limits: bool,
}

/// What one solve's gather read: whether any transform it read is turned by another
/// chain or tree (then it must be solved after that one, from its result).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Reads {
    /// The entity of the chain or tree being gathered.
    pub owner: Entity,
    /// A transform read belongs to a joint another solve turns.
    pub depends: bool,
}

impl Reads {
    fn note(&mut self, driven: Option<&IkDriven>) {
        if driven.is_some_and(|driven| driven.owner != self.owner) {
            self.depends = true;
        }
    }
}

impl<'w, 's> IkHierarchy<'w, 's> {
    /// The view for one frame's solves.
    pub(crate) fn frame(&self) -> Hierarchy<'_, 'w, 's> {
        Hierarchy {
            params: self,
            models: !self.models.is_empty(),
            limits: !self.limits.is_empty(),
        }
    }

    /// World transform of `entity` composed from this frame's local `Transform`s, or
    /// `None` if it has no `Transform` (or its ancestry is absurdly deep).
    pub fn world(&self, entity: Entity) -> Option<Affine3A> {
        self.world_reading(
            entity,
            &mut Reads {
                owner: Entity::PLACEHOLDER,
                depends: false,
            },
        )
    }

    /// [`IkHierarchy::world`], noting what it reads.
    fn world_reading(&self, entity: Entity, reads: &mut Reads) -> Option<Affine3A> {
        let (transform, parent, driven) = self.transforms.get(entity).ok()?;
        reads.note(driven);
        self.above(transform.compute_affine(), parent, reads)
    }

    /// The world position of `entity` (the translation of [`IkHierarchy::world`]), noting
    /// what it reads: without a parent, its translation as it stands.
    fn position_reading(&self, entity: Entity, reads: &mut Reads) -> Option<Vec3> {
        let (transform, parent, driven) = self.transforms.get(entity).ok()?;
        reads.note(driven);
        match parent {
            None => Some(transform.translation),
            Some(_) => self
                .above(transform.compute_affine(), parent, reads)
                .map(|world| world.translation.into()),
        }
    }

    /// `world` (a transform below `parent`) composed with `parent` and its ancestors.
    fn above<'a>(
        &'a self,
        mut world: Affine3A,
        mut parent: Option<&'a ChildOf>,
        reads: &mut Reads,
    ) -> Option<Affine3A> {
        for _ in 0..MAX_DEPTH {
            let Some(child_of) = parent else {
                return Some(world);
            };
            let Ok((transform, next, driven)) = self.transforms.get(child_of.parent()) else {
                // The parent has no Transform: Bevy's propagation stops there too.
                return Some(world);
            };
            reads.note(driven);
            world = transform.compute_affine() * world;
            parent = next;
        }
        None
    }

    /// The local transform and parent of `entity`.
    pub fn local(&self, entity: Entity) -> Option<(&Transform, Option<Entity>)> {
        let (transform, parent, _) = self.transforms.get(entity).ok()?;
        Some((transform, parent.map(ChildOf::parent)))
    }

    /// The local transform and parent of `entity`, noting what it reads.
    fn local_reading(
        &self,
        entity: Entity,
        reads: &mut Reads,
    ) -> Option<(&Transform, Option<Entity>)> {
        let (transform, parent, driven) = self.transforms.get(entity).ok()?;
        reads.note(driven);
        Some((transform, parent.map(ChildOf::parent)))
    }

    /// The local transform, the parent and the chain or tree that turns `entity`.
    pub(crate) fn local_driven(
        &self,
        entity: Entity,
    ) -> Option<(&Transform, Option<Entity>, Option<Entity>)> {
        let (transform, parent, driven) = self.transforms.get(entity).ok()?;
        Some((
            transform,
            parent.map(ChildOf::parent),
            driven.map(IkDriven::owner),
        ))
    }
}

/// The rotation a joint's `Transform::rotation` means: a non-unit quaternion would scale
/// the joint, Bevy users mean the rotation (a glTF importer's 0.99999994 long one, say).
pub(crate) fn as_rotation(rotation: Quat) -> Quat {
    if rotation.length_squared() > 1e-12 {
        rotation.normalize()
    } else {
        rotation
    }
}

impl Hierarchy<'_, '_, '_> {
    /// World transform of `entity` (see [`IkHierarchy::world`]), noting what it reads.
    pub fn world(&self, entity: Entity, reads: &mut Reads) -> Option<Affine3A> {
        self.params.world_reading(entity, reads)
    }

    /// The local transform and parent of `entity`.
    pub fn local(&self, entity: Entity) -> Option<(&Transform, Option<Entity>)> {
        self.params.local(entity)
    }

    /// The local transform, the parent and the chain or tree that turns `entity`.
    pub fn local_driven(
        &self,
        entity: Entity,
    ) -> Option<(&Transform, Option<Entity>, Option<Entity>)> {
        self.params.local_driven(entity)
    }

    /// Makes `joint` the solver's joint for `entity` with local `transform` (all but its
    /// parent and frame): its [`IkJoint`] model or `default_model`, its stiffness, and
    /// its [`IkJointLimits`]. In place: a joint is some 200 bytes, and the gather fills
    /// the skeleton's joints every frame.
    pub fn fill_joint(
        &self,
        joint: &mut Joint,
        entity: Entity,
        transform: &Transform,
        default_model: IkJointModel,
    ) {
        let settings = if self.models {
            self.params.models.get(entity).ok().copied()
        } else {
            None
        };
        joint.model = settings.and_then(|j| j.model).unwrap_or(default_model);
        joint.limits = if self.limits {
            self.params.limits.get(entity).ok().map(|l| l.0)
        } else {
            None
        };
        joint.translation = transform.translation;
        joint.rotation = as_rotation(transform.rotation);
        joint.scale = transform.scale;
        joint.stiffness = settings.map_or(0.0, |j| j.stiffness);
    }

    /// Fills `entities` with the joints of `joints`, root first, checked to form a line
    /// from parent to child.
    pub fn resolve_joints(
        &self,
        joints: &IkJoints,
        entities: &mut Vec<Entity>,
    ) -> Result<(), IkInvalid> {
        entities.clear();
        match joints {
            IkJoints::Listed(listed) => {
                entities.extend_from_slice(listed);
                for pair in listed.windows(2) {
                    let (_, parent) = self
                        .local(pair[1])
                        .ok_or(IkInvalid::MissingJoint(pair[1]))?;
                    if parent != Some(pair[0]) {
                        return Err(IkInvalid::NotAnAncestorLine(pair[1]));
                    }
                }
            }
            IkJoints::TipAndAncestors { tip, ancestors } => {
                let mut current = *tip;
                entities.push(current);
                for _ in 0..*ancestors {
                    let (_, parent) = self
                        .local(current)
                        .ok_or(IkInvalid::MissingJoint(current))?;
                    current = parent.ok_or(IkInvalid::TooFewAncestors(*tip))?;
                    entities.push(current);
                }
                entities.reverse();
            }
        }
        match entities.first() {
            Some(first) if self.local(*first).is_none() => Err(IkInvalid::MissingJoint(*first)),
            Some(_) => Ok(()),
            None => Err(IkInvalid::NoJoints),
        }
    }

    /// The first entity at or above `end_effector` that `joint` accepts (given the entity
    /// and `offset` in `end_effector`'s frame as a position and rotation in the entity's
    /// frame; returning what it says about it), and that position and rotation. `joint`
    /// sees every entity on the way, up to the one it accepts.
    pub fn effector_in_joint_frame<T>(
        &self,
        end_effector: Entity,
        offset: Vec3,
        reads: &mut Reads,
        mut joint: impl FnMut(Entity, Vec3, Quat) -> Option<T>,
    ) -> Result<(T, Vec3, Quat), IkInvalid> {
        let mut point = offset;
        let mut rotation = Quat::IDENTITY;
        let mut current = end_effector;
        for _ in 0..MAX_DEPTH {
            if let Some(found) = joint(current, point, rotation) {
                return Ok((found, point, rotation));
            }
            let (transform, parent) = self
                .params
                .local_reading(current, reads)
                .ok_or(IkInvalid::MissingEffector(end_effector))?;
            point = transform.transform_point(point);
            rotation = transform.rotation * rotation;
            current = parent.ok_or(IkInvalid::EffectorNotBelowChain(end_effector))?;
        }
        Err(IkInvalid::EffectorNotBelowChain(end_effector))
    }

    /// The nearest of `joints` at or above `parent`, if any, and the transform from its
    /// frame to `parent`'s: the bones in between that no effector lists do not move.
    /// Without one, `None` and `parent`'s world transform.
    /// Also returns how many ancestors were composed.
    pub fn frame_below(
        &self,
        parent: Option<Entity>,
        joints: &[Entity],
        joint: Entity,
        reads: &mut Reads,
    ) -> Result<(Option<usize>, Affine3A, usize), IkInvalid> {
        let mut frame = Affine3A::IDENTITY;
        let mut current = parent;
        for depth in 0..MAX_DEPTH {
            let Some(entity) = current else {
                return Ok((None, frame, depth));
            };
            if let Some(index) = joints.iter().position(|e| *e == entity) {
                return Ok((Some(index), frame, depth));
            }
            let Some((transform, next)) = self.params.local_reading(entity, reads) else {
                // An ancestor without a Transform: Bevy's propagation stops there too.
                return Ok((None, frame, depth));
            };
            // (The first one is the frame: no product with the identity.)
            frame = if depth == 0 {
                transform.compute_affine()
            } else {
                transform.compute_affine() * frame
            };
            current = next;
        }
        Err(IkInvalid::BadTransform(joint))
    }

    /// The goal for `target` and `orientation`.
    pub fn target_goal(
        &self,
        target: IkTarget,
        orientation: IkOrientation,
        reads: &mut Reads,
    ) -> Result<Goal, IkInvalid> {
        let (target, target_rotation) = match target {
            // The rotation costs a decomposition: only for orientation goals.
            IkTarget::Entity(target)
                if matches!(orientation, IkOrientation::MatchTarget { .. }) =>
            {
                let world = self
                    .world(target, reads)
                    .ok_or(IkInvalid::MissingTarget(target))?;
                let (_, rotation, _) = world.to_scale_rotation_translation();
                (world.translation.into(), rotation.normalize())
            }
            IkTarget::Entity(target) => {
                let position = self
                    .params
                    .position_reading(target, reads)
                    .ok_or(IkInvalid::MissingTarget(target))?;
                (position, Quat::IDENTITY)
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

    /// The point in `end_effector`'s frame that should reach the target: `offset`, or for
    /// a look-at the point on the axis from `offset` (the eye) at the target's distance:
    /// the line from the eye through it is the line of sight that the aim goal turns.
    pub fn effector_point(
        &self,
        end_effector: Entity,
        offset: Vec3,
        orientation: IkOrientation,
        target: Vec3,
        reads: &mut Reads,
    ) -> Result<Vec3, IkInvalid> {
        let IkOrientation::LookAt { axis } = orientation else {
            return Ok(offset);
        };
        let world = self
            .world(end_effector, reads)
            .ok_or(IkInvalid::MissingEffector(end_effector))?;
        let (eye, sight) = line_of_sight(&world, offset, axis);
        // The axis's world length per local unit (the effector's frame may be scaled).
        let stretch = sight.length();
        if !(axis.is_finite() && stretch.is_finite() && stretch > 1e-12) {
            return Err(IkInvalid::InvalidParameter {
                name: "look-at axis",
                requirement: "finite and not zero",
            });
        }
        // A target on the eye gives no direction; aim a millimetre out, which stalls still.
        let distance = eye.distance(target).max(1e-3);
        Ok(offset + axis * (distance / stretch))
    }
}

/// A look-at's eye (the point at `offset` in the effector's frame `world`) and its line
/// of sight (the look-at `axis` in world space, as long as the frame scales it): the one
/// place the gather, the status of a solve that did not run and the debug drawing take
/// them from.
pub(crate) fn line_of_sight(world: &Affine3A, offset: Vec3, axis: Vec3) -> (Vec3, Vec3A) {
    (
        world.transform_point3(offset),
        world.matrix3 * Vec3A::from(axis),
    )
}
