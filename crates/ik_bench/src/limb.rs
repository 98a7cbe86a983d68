//! A single limb as the peers see it: its base, its effector offset, and its joints as
//! revolute hinges.

use glam::{Affine3A, Quat, Vec3};
use jacobian_ik::{JointModel, Skeleton};

/// One revolute joint of the converted chain: offset and rest rotation from its parent,
/// axis in its own frame.
pub struct Hinge {
    pub translation: Vec3,
    pub rotation: Quat,
    pub axis: Vec3,
}

/// A single limb's base (its first joint's parent frame, world) and effector offset (in
/// its last joint's frame).
pub struct Line {
    pub base: Affine3A,
    pub effector: Vec3,
}

/// The base and effector of a skeleton that is a single limb (as a `Chain` builds it):
/// every joint directly under the one before, one effector on the last joint, its
/// frame not turned.
pub fn line(skeleton: &Skeleton) -> Line {
    let single = skeleton.joints.iter().enumerate().all(|(i, joint)| {
        joint.parent == i.checked_sub(1) && (i == 0 || joint.frame == Affine3A::IDENTITY)
    });
    assert!(
        single
            && skeleton.effectors.len() == 1
            && skeleton.effectors[0].joint + 1 == skeleton.joints.len()
            && skeleton.effectors[0].rotation == Quat::IDENTITY,
        "a single limb"
    );
    Line {
        base: skeleton.joints[0].frame,
        effector: skeleton.effectors[0].offset,
    }
}

/// The chain as revolute joints: hinges as they are, each ball joint as three coincident
/// hinges about X, Y and Z (the same reachable set; adaptive joints are ball joints
/// whose axis the solver picks).
pub fn hinges(chain: &Skeleton) -> Vec<Hinge> {
    let mut out = Vec::new();
    for joint in &chain.joints {
        match joint.model {
            JointModel::Hinge { axis } => out.push(Hinge {
                translation: joint.translation,
                rotation: joint.rotation,
                axis: axis.normalize(),
            }),
            JointModel::Ball | JointModel::Adaptive => {
                for (i, axis) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().enumerate() {
                    out.push(Hinge {
                        translation: if i == 0 {
                            joint.translation
                        } else {
                            Vec3::ZERO
                        },
                        rotation: if i == 0 {
                            joint.rotation
                        } else {
                            Quat::IDENTITY
                        },
                        axis,
                    });
                }
            }
        }
    }
    out
}
