//! rapier3d 0.36's multibody `inverse_kinematics` (damped least squares over the
//! multibody's body Jacobian) as a peer, on the chain converted to revolute joints.

use glam::{Quat, Vec3};
use jacobian_ik::Skeleton;
use rapier3d::dynamics::{
    GenericJointBuilder, InverseKinematicsOption, JointAxesMask, MultibodyJointHandle,
    MultibodyJointSet, RigidBodyBuilder, RigidBodySet,
};
use rapier3d::math::{DVector, Pose, Rotation, Vector};

use crate::limb::{Hinge, line};

fn vector(v: Vec3) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

fn rotation(q: Quat) -> Rotation {
    Rotation::from_xyzw(q.x, q.y, q.z, q.w)
}

/// The arm as a rapier multibody: a fixed root body at the chain's base, one dynamic
/// body per hinge, and the last body's origin on the effector (rapier's IK moves a
/// link's origin).
pub struct RapierArm {
    bodies: RigidBodySet,
    multibodies: MultibodyJointSet,
    tip: MultibodyJointHandle,
    ndofs: usize,
}

impl RapierArm {
    pub fn new(chain: &Skeleton, hinges: &[Hinge]) -> Self {
        let chain = line(chain);
        let (_, base_rotation, base_translation) = chain.base.to_scale_rotation_translation();
        let mut bodies = RigidBodySet::new();
        let mut multibodies = MultibodyJointSet::new();
        let mut parent = bodies.insert(
            RigidBodyBuilder::fixed()
                .pose(Pose::from_parts(
                    vector(base_translation),
                    rotation(base_rotation),
                ))
                .build(),
        );
        let mut tip = MultibodyJointHandle::invalid();
        for (i, hinge) in hinges.iter().enumerate() {
            // A revolute joint turns about its frames' X axis: `align` takes X to the
            // hinge axis, so that parent * frame1 * Rx(angle) * frame2^-1 is our
            // parent * T(translation) * R(rotation) * R(axis, angle).
            let align = rotation(Quat::from_rotation_arc(Vec3::X, hinge.axis));
            let frame1 = Pose::from_parts(vector(hinge.translation), rotation(hinge.rotation))
                * Pose::from_rotation(align);
            // The last body's origin is the effector: frame2 = (-effector, align).
            let anchor2 = if i + 1 == hinges.len() {
                -vector(chain.effector)
            } else {
                Vector::ZERO
            };
            let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                .local_frame1(frame1)
                .local_frame2(Pose::from_parts(anchor2, align))
                .build();
            let body = bodies.insert(RigidBodyBuilder::dynamic().can_sleep(false).build());
            tip = multibodies
                .insert(parent, body, joint, true)
                .expect("a tree of bodies");
            parent = body;
        }
        let (multibody, _) = multibodies.get_mut(tip).expect("just inserted");
        multibody.forward_kinematics(&bodies, true);
        let ndofs = multibody.ndofs();
        assert_eq!(ndofs, hinges.len(), "one degree of freedom per hinge");
        Self {
            bodies,
            multibodies,
            tip,
            ndofs,
        }
    }

    /// Displacements of zero: the rest pose.
    pub fn rest(&self) -> DVector {
        DVector::zeros(self.ndofs)
    }

    /// The effector with the hinges at rest plus `displacements` (radians).
    pub fn effector(&self, displacements: &[f32]) -> Vec3 {
        let (multibody, link) = self.multibodies.get(self.tip).expect("inserted");
        let pose =
            multibody.forward_kinematics_single_link(&self.bodies, link, Some(displacements), None);
        Vec3::new(pose.translation.x, pose.translation.y, pose.translation.z)
    }

    /// Runs rapier's solver from the rest pose plus `displacements`, which it overwrites.
    pub fn solve(&self, target: Vec3, options: &InverseKinematicsOption, out: &mut DVector) {
        let (multibody, link) = self.multibodies.get(self.tip).expect("inserted");
        multibody.inverse_kinematics(
            &self.bodies,
            link,
            options,
            &Pose::from_translation(vector(target)),
            |_| true,
            out,
        );
    }
}

/// Position only, as every solver in the table: the angular rows are left free.
pub fn options(damping: f32, max_iters: usize) -> InverseKinematicsOption {
    InverseKinematicsOption {
        damping,
        max_iters,
        constrained_axes: JointAxesMask::LIN_AXES,
        ..InverseKinematicsOption::default()
    }
}
