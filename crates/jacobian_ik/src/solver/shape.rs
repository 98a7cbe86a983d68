//! What the layout of a solve depends on: a caller that rebuilds the same skeleton every
//! frame solves the same shape again, and the last solve's layout still holds.

use crate::goal::Goal;
use crate::skeleton::{JointModel, Skeleton};

/// What the layout of a solve depends on: each joint's parent and kind of model, each
/// effector's joint, and each goal's rows and weights. A caller that rebuilds the same
/// skeleton every frame (clearing and pushing its joints) solves the same shape again:
/// then the last solve's paths, rows, columns and sizes still hold, and the skeleton's
/// structure is known to be valid, so only its values are checked. A hinge's axis is not
/// part of the shape (the left and the right knee of one body, solved one after the
/// other by one solver, share theirs): the layout takes it again each solve (see
/// `Layout::refresh_hinges`), and a matching shape checks it.
#[derive(Clone, Debug, Default)]
pub(super) struct Shape {
    /// Whether the layout (paths, and the rows and columns of a single root's
    /// effectors, with the buffers sized for them) is the one of the shape below.
    pub laid_out: bool,
    joints: Vec<(Option<usize>, JointModel)>,
    effectors: Vec<usize>,
    /// Each goal's orientation rows (whether it has them), weights and pole joint (which
    /// names a two-bone limb).
    goals: Vec<(bool, f32, f32, Option<usize>)>,
    /// Whether the method is [`Method::TwoBone`](crate::Method::TwoBone) (which holds the joints outside the
    /// limbs).
    two_bone: bool,
}

impl Shape {
    /// Whether `skeleton` and `goals` have the shape laid out last.
    pub fn matches(&self, skeleton: &Skeleton, goals: &[Goal], two_bone: bool) -> bool {
        self.laid_out
            && self.two_bone == two_bone
            && self.joints.len() == skeleton.joints.len()
            && self.effectors.len() == skeleton.effectors.len()
            && self.goals.len() == goals.len()
            && self
                .joints
                .iter()
                .zip(&skeleton.joints)
                .all(|(&(parent, model), joint)| {
                    parent == joint.parent && same_kind(model, joint.model)
                })
            && self
                .effectors
                .iter()
                .zip(&skeleton.effectors)
                .all(|(&joint, effector)| joint == effector.joint)
            && self
                .goals
                .iter()
                .zip(goals)
                .all(|(&(rotation, wp, wr, pole), goal)| {
                    rotation == goal.is_oriented()
                        && wp == goal.position_weight
                        && wr == goal.rotation_weight
                        && pole == goal.pole.map(|pole| pole.joint)
                })
    }

    /// Notes the shape of `skeleton` and `goals`, now laid out.
    pub fn record(&mut self, skeleton: &Skeleton, goals: &[Goal], two_bone: bool) {
        self.joints.clear();
        self.joints
            .extend(skeleton.joints.iter().map(|j| (j.parent, j.model)));
        self.effectors.clear();
        self.effectors
            .extend(skeleton.effectors.iter().map(|e| e.joint));
        self.goals.clear();
        self.goals.extend(goals.iter().map(|g| {
            let pole = g.pole.map(|pole| pole.joint);
            (g.is_oriented(), g.position_weight, g.rotation_weight, pole)
        }));
        self.two_bone = two_bone;
        self.laid_out = true;
    }
}

/// Whether `now` is the kind of model `recorded` is (a hinge about any valid axis, which
/// the structure's check would pass: see `Joint::check`).
fn same_kind(recorded: JointModel, now: JointModel) -> bool {
    match (recorded, now) {
        (JointModel::Hinge { .. }, JointModel::Hinge { axis }) => {
            axis.is_finite() && axis.length_squared() > 1e-12
        }
        (recorded, now) => recorded == now,
    }
}
