//! Forward kinematics: joints posed by typed X/Y/Z angles, as in the coursework's window.

use bevy_ecs::entity::MapEntities;
use bevy_ecs::prelude::*;
use bevy_log::warn;
use bevy_math::{Quat, Vec3};
use bevy_reflect::prelude::*;
use bevy_transform::components::Transform;
pub use jacobian_ik::fk::{angles_from_rotation, rotation_from_angles};

/// Poses joints from per-joint X, Y, Z angles in degrees, each joint's local rotation
/// becoming `qz * qy * qx`.
///
/// Angles are applied when `apply` is set (the window's Rotate button, or a tick in an
/// inspector), and read back from the joints when `capture` is set; both flags clear
/// once done. [`FkController::new`] sets `capture`, so adding a controller shows the
/// current pose without moving the joints.
#[derive(Component, Reflect, Clone, Debug, PartialEq, Default)]
#[reflect(Component, Default, Debug)]
pub struct FkController {
    /// The joints and their angles.
    #[entities]
    pub joints: Vec<FkJoint>,
    /// Set to write the angles to the joints on the next update.
    pub apply: bool,
    /// Set to read the joints' current angles into `joints` on the next update.
    pub capture: bool,
}

/// One joint posed by forward kinematics.
#[derive(Reflect, MapEntities, Clone, Copy, Debug, PartialEq)]
pub struct FkJoint {
    /// The joint entity.
    #[entities]
    pub joint: Entity,
    /// Rotation about X, Y and Z in degrees (X applied first).
    pub angles: Vec3,
}

impl FkController {
    /// A controller over `joints` that reads their current angles on the next update.
    pub fn new(joints: impl IntoIterator<Item = Entity>) -> Self {
        Self {
            joints: joints
                .into_iter()
                .map(|joint| FkJoint {
                    joint,
                    angles: Vec3::ZERO,
                })
                .collect(),
            apply: false,
            capture: true,
        }
    }

    /// Sets the angles (degrees) of `joint`, if the controller has it, and asks for them
    /// to be applied. Returns whether the joint was found.
    pub fn set_angles(&mut self, joint: Entity, angles: Vec3) -> bool {
        let found = self.joints.iter_mut().find(|j| j.joint == joint);
        if let Some(fk) = found {
            fk.angles = angles;
            self.apply = true;
            true
        } else {
            false
        }
    }

    /// The local rotation the controller gives joint `index`.
    pub fn rotation(&self, index: usize) -> Option<Quat> {
        self.joints
            .get(index)
            .map(|j| rotation_from_angles(j.angles))
    }
}

/// Captures and applies requested [`FkController`] angles.
pub fn apply_fk_controllers(
    mut controllers: Query<(Entity, &mut FkController)>,
    mut transforms: Query<&mut Transform>,
) {
    for (entity, mut controller) in &mut controllers {
        if !(controller.apply || controller.capture) {
            continue;
        }
        let controller = &mut *controller;
        // Angles set to be applied win over a pending capture (e.g. `new` then
        // `set_angles` before the first update).
        if controller.capture && !controller.apply {
            for fk in &mut controller.joints {
                match transforms.get(fk.joint) {
                    Ok(transform) => fk.angles = angles_from_rotation(transform.rotation),
                    Err(_) => warn!(
                        "FK controller {entity}: joint {} has no Transform",
                        fk.joint
                    ),
                }
            }
        }
        controller.capture = false;
        if controller.apply {
            for fk in &controller.joints {
                if !fk.angles.is_finite() {
                    warn!(
                        "FK controller {entity}: angles {} of joint {} are not finite; joint left as it was",
                        fk.angles, fk.joint
                    );
                    continue;
                }
                match transforms.get_mut(fk.joint) {
                    Ok(mut transform) => transform.rotation = rotation_from_angles(fk.angles),
                    Err(_) => warn!(
                        "FK controller {entity}: joint {} has no Transform",
                        fk.joint
                    ),
                }
            }
            controller.apply = false;
        }
    }
}
