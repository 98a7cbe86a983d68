//! Forward kinematics for the solver, and the Jacobian: how fast each end effector moves
//! (and turns) when each joint rotates.
//!
//! Every column is computed in the joint's parent frame and mapped to world with the
//! parent's linear part, so parents with non-uniform scale are handled exactly:
//! rotating joint `i` by `theta` about a parent-frame axis `b` moves an effector by
//! `L_parent (b x r) theta` to first order, where `r` is the joint-to-effector vector in
//! the parent frame, built from relative vectors (not world differences, which lose
//! precision far from the origin). With a similarity parent this is the textbook
//! `a x (s - p)` (Buss 2004, section 2).

use glam::{Affine3A, Mat3A, Vec3A};

use crate::goal::{EffectorError, Goal};
use crate::skeleton::{Joint, JointModel, Skeleton};

/// Cross products below this (relative to the lengths involved) count as zero.
const DEGENERATE: f32 = 1e-6;

/// World transforms of a skeleton's pose.
#[derive(Clone, Debug, Default)]
pub(crate) struct Pose {
    /// Each joint's local transform (`T * R * S`).
    pub local: Vec<Affine3A>,
    /// World transform of each joint's parent frame.
    pub parent_world: Vec<Affine3A>,
    /// World transform of each joint.
    pub world: Vec<Affine3A>,
    /// World position of each effector.
    pub effector: Vec<Vec3A>,
    /// Whether each joint's frame below its parent differs from the identity (a product
    /// saved per joint and evaluation otherwise).
    pub framed: Vec<bool>,
    /// The world point the transforms are relative to (the first root's frame origin):
    /// coordinates stay small however far from the world origin the skeleton stands, so
    /// `f32` keeps its precision for the limb.
    pub origin: Vec3A,
}

impl Pose {
    /// Notes which joints of `skeleton` have a frame other than the identity below their
    /// parent, and sizes the buffers (no allocation once they have grown).
    pub fn prepare(&mut self, skeleton: &Skeleton) {
        self.size(skeleton);
        for (framed, joint) in self.framed.iter_mut().zip(&skeleton.joints) {
            *framed = Self::is_framed(joint);
        }
    }

    /// Sizes the buffers for `skeleton` and notes its origin, leaving `framed` to the
    /// caller (see [`Pose::is_framed`]).
    pub fn size(&mut self, skeleton: &Skeleton) {
        let n = skeleton.joints.len();
        self.origin = skeleton
            .joints
            .first()
            .map_or(Vec3A::ZERO, |joint| joint.frame.translation);
        if self.world.len() != n {
            for buffer in [&mut self.local, &mut self.parent_world, &mut self.world] {
                buffer.resize(n, Affine3A::IDENTITY);
            }
            self.framed.resize(n, false);
        }
        if self.effector.len() != skeleton.effectors.len() {
            self.effector.resize(skeleton.effectors.len(), Vec3A::ZERO);
        }
    }

    /// Whether `joint` has a frame other than the identity below its parent.
    pub fn is_framed(joint: &Joint) -> bool {
        joint.parent.is_some() && joint.frame != Affine3A::IDENTITY
    }

    /// Forward kinematics of `skeleton` (as last prepared) into the buffers.
    pub fn evaluate(&mut self, skeleton: &Skeleton) {
        let n = skeleton.joints.len();
        let (local, parent_world, world) = (
            &mut self.local[..n],
            &mut self.parent_world[..n],
            &mut self.world[..n],
        );
        let origin = self.origin;
        let mut previous = Affine3A::IDENTITY;
        for (j, (joint, framed)) in skeleton.joints.iter().zip(&self.framed).enumerate() {
            let matrix = joint.local_matrix();
            let parent = match joint.parent {
                // A chain: the joint just before, still in a register.
                Some(parent) if parent + 1 == j && !*framed => previous,
                Some(parent) if *framed => world[parent] * joint.frame,
                Some(parent) => world[parent],
                None => {
                    let mut base = joint.frame;
                    base.translation -= origin;
                    base
                }
            };
            previous = parent * matrix;
            local[j] = matrix;
            parent_world[j] = parent;
            world[j] = previous;
        }
        for (position, effector) in self.effector.iter_mut().zip(&skeleton.effectors) {
            *position = world[effector.joint].transform_point3a(effector.offset.into());
        }
    }
}

/// Which joints move which effector, the rows of the effectors being solved, and the
/// columns: everything about the Jacobian's shape that stays the same for the whole of
/// one root's iterations, worked out once by [`Layout::select`].
#[derive(Clone, Debug, Default)]
pub(crate) struct Layout {
    /// Joints in the skeleton.
    pub joints: usize,
    /// `on_path[k * joints + j]`: joint `j` moves effector `k`.
    pub on_path: Vec<bool>,
    /// The effectors being solved (one root's subtree).
    pub active: Vec<bool>,
    /// Each effector's first row (meaningful for active effectors).
    pub row: Vec<usize>,
    /// Rows in all: 3 per active effector, 6 with an orientation goal.
    pub rows: usize,
    /// The joint of each column (non-decreasing).
    pub column_joint: Vec<usize>,
    /// The joints with columns, in order, with their columns.
    pub moving: Vec<Moving>,
    /// The active effectors' blocks of rows, in effector order.
    pub blocks: Vec<Block>,
    /// Whether some active effector has an orientation goal.
    pub oriented: bool,
    /// Joints that get no column however they move an active effector (all but the two
    /// joints of each two-bone limb); empty for none.
    pub held: Vec<bool>,
}

/// A joint with columns in the Jacobian.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Moving {
    /// The joint's index in the skeleton.
    pub joint: usize,
    /// Its first column.
    pub column: usize,
    /// Its number of columns (degrees of freedom).
    pub dofs: usize,
    /// A hinge's unit axis in the joint's frame (zero for other models): the axis is
    /// part of the layout's shape, so it is normalised once, not every iteration.
    pub hinge: Vec3A,
}

/// One active effector's block of rows.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Block {
    /// The effector.
    pub effector: usize,
    /// Its first row.
    pub row: usize,
    /// The position rows' weight.
    pub position_weight: f64,
    /// The orientation rows' weight, for an orientation goal.
    pub rotation_weight: Option<f64>,
}

impl Layout {
    /// The paths of every effector (over the whole skeleton, not only active ones).
    pub fn paths(&mut self, skeleton: &Skeleton) {
        let n = skeleton.joints.len();
        self.joints = n;
        self.on_path.clear();
        self.on_path.resize(n * skeleton.effectors.len(), false);
        for k in 0..skeleton.effectors.len() {
            for j in skeleton.path(k) {
                self.on_path[k * n + j] = true;
            }
        }
    }

    /// Whether joint `j` moves effector `k`.
    #[inline]
    pub fn moves(&self, k: usize, j: usize) -> bool {
        self.on_path[k * self.joints + j]
    }

    /// The rows, blocks and columns for the effectors in `active`.
    pub fn select(&mut self, skeleton: &Skeleton, goals: &[Goal]) {
        self.row.clear();
        self.blocks.clear();
        self.rows = 0;
        for (k, (goal, active)) in goals.iter().zip(&self.active).enumerate() {
            self.row.push(self.rows);
            if *active {
                self.blocks.push(Block {
                    effector: k,
                    row: self.rows,
                    position_weight: f64::from(goal.position_weight),
                    rotation_weight: goal.is_oriented().then(|| f64::from(goal.rotation_weight)),
                });
                self.rows += goal.kind.rows();
            }
        }
        self.oriented = self.blocks.iter().any(|b| b.rotation_weight.is_some());
        self.column_joint.clear();
        self.moving.clear();
        for (j, joint) in skeleton.joints.iter().enumerate() {
            let moves_any = !self.held.get(j).copied().unwrap_or(false)
                && (0..skeleton.effectors.len()).any(|k| self.active[k] && self.moves(k, j));
            if moves_any {
                let dofs = joint.model.dofs();
                self.moving.push(Moving {
                    joint: j,
                    column: self.column_joint.len(),
                    dofs,
                    hinge: match joint.model {
                        JointModel::Hinge { axis } => Vec3A::from(axis).normalize(),
                        _ => Vec3A::ZERO,
                    },
                });
                self.column_joint.extend(core::iter::repeat_n(j, dofs));
            }
        }
    }
}

impl Layout {
    /// Takes each moving hinge's axis from `skeleton` again: a skeleton of the same shape
    /// may turn its hinges about other axes (see `Shape`).
    pub fn refresh_hinges(&mut self, skeleton: &Skeleton) {
        for moving in &mut self.moving {
            if let JointModel::Hinge { axis } = skeleton.joints[moving.joint].model {
                moving.hinge = Vec3A::from(axis).normalize();
            }
        }
    }
}

/// The weighted Jacobian of the active effectors: one column per degree of freedom,
/// column-major.
#[derive(Clone, Debug, Default)]
pub(crate) struct Jacobian {
    /// Unit rotation axis of each column, in its joint's parent frame.
    pub axis: Vec<Vec3A>,
    /// `rows` values per column: each active effector's position rows (weighted), then
    /// its orientation rows (weighted) when it has an orientation goal.
    pub values: Vec<f64>,
    /// Scratch: the vector from joint `j` to effector `k` in `j`'s parent frame, at
    /// `k * joints + j` (for joints on the effector's path).
    to_effector: Vec<Vec3A>,
}

impl Jacobian {
    /// Sizes the buffers for `layout` and zeroes the values. The rows of effectors a
    /// joint does not move are never written, so they stay zero for every
    /// [`Jacobian::build`] of this layout.
    pub fn prepare(&mut self, skeleton: &Skeleton, layout: &Layout) {
        let size = layout.joints * skeleton.effectors.len();
        if self.to_effector.len() != size {
            self.to_effector.resize(size, Vec3A::ZERO);
        }
        let columns = layout.column_joint.len();
        self.axis.resize(columns, Vec3A::ZERO);
        self.values.clear();
        self.values.resize(layout.rows * columns, 0.0);
    }

    /// Builds the columns of `layout` (as last prepared) for `skeleton` in `pose`, aimed
    /// at the errors `aim` (the adaptive axes follow them); `locked` joints get zero
    /// columns.
    pub fn build(
        &mut self,
        skeleton: &Skeleton,
        pose: &Pose,
        layout: &Layout,
        goals: &[Goal],
        aim: &[EffectorError],
        locked: Option<&[bool]>,
    ) {
        self.effectors_in_joint_frames(skeleton, pose, layout);
        for moving in &layout.moving {
            let j = moving.joint;
            let joint = &skeleton.joints[j];
            let linear = pose.parent_world[j].matrix3;
            let axes = self.joint_axes(joint, moving, linear, layout, goals, aim);
            // A stiff joint's columns are scaled by its mobility (weighted least squares;
            // its turn is scaled again in the step); a locked joint's are zero.
            let mobility = if locked.is_some_and(|locked| locked[j]) {
                0.0
            } else {
                joint.mobility()
            };
            self.joint_columns(moving, &axes, linear, mobility, layout, aim);
        }
    }

    /// The backward pass: each effector in the parent frame of every joint above it, from
    /// the joints' local matrices (relative vectors only).
    #[inline]
    fn effectors_in_joint_frames(&mut self, skeleton: &Skeleton, pose: &Pose, layout: &Layout) {
        let n = layout.joints;
        for block in &layout.blocks {
            let k = block.effector;
            let effector = &skeleton.effectors[k];
            let mut local = Vec3A::from(effector.offset);
            let mut joint = Some(effector.joint);
            while let Some(j) = joint {
                let matrix = &pose.local[j];
                let r = matrix.matrix3 * local;
                self.to_effector[k * n + j] = r;
                local = matrix.translation + r;
                let bone = &skeleton.joints[j];
                if pose.framed[j] {
                    local = bone.frame.transform_point3a(local);
                }
                joint = bone.parent;
            }
        }
    }

    /// The rotation axes of one moving `joint`'s columns (in its parent frame, whose
    /// linear part is `linear`); as many as its columns.
    #[inline]
    fn joint_axes(
        &self,
        joint: &Joint,
        moving: &Moving,
        linear: Mat3A,
        layout: &Layout,
        goals: &[Goal],
        aim: &[EffectorError],
    ) -> [Vec3A; 3] {
        let mut axes = [Vec3A::ZERO; 3];
        match joint.model {
            JointModel::Adaptive => {
                axes[0] = self.adaptive_axis(layout, goals, aim, linear, moving.joint);
            }
            JointModel::Ball => axes = [Vec3A::X, Vec3A::Y, Vec3A::Z],
            // (A unit rotation of a unit axis: unit to rounding.)
            JointModel::Hinge { .. } => axes[0] = joint.rotation * moving.hinge,
        }
        axes
    }

    /// The columns of one moving joint about `axes`, scaled by its `mobility` (none for
    /// zero: the rows are written as zeros).
    #[inline]
    fn joint_columns(
        &mut self,
        moving: &Moving,
        axes: &[Vec3A; 3],
        linear: Mat3A,
        mobility: f32,
        layout: &Layout,
        aim: &[EffectorError],
    ) {
        let (n, rows, j) = (layout.joints, layout.rows, moving.joint);
        let free = mobility > 0.0;
        // A rotation axis is a pseudovector: under a mirrored parent frame (negative
        // determinant) the world turns the other way about the mapped axis.
        let handedness = if layout.oriented && linear.determinant() < 0.0 {
            -1.0
        } else {
            1.0
        };
        let columns = moving.column..moving.column + moving.dofs;
        let axes = &axes[..moving.dofs];
        let mut angular = [Vec3A::ZERO; 3];
        for ((c, axis), angular) in columns.clone().zip(axes).zip(&mut angular) {
            self.axis[c] = *axis;
            if layout.oriented && free {
                *angular = (linear * *axis).normalize_or_zero() * (handedness * mobility);
            }
        }
        // Block by block, each with its joint-to-effector vector read once for all of
        // the joint's columns.
        for block in &layout.blocks {
            if !layout.moves(block.effector, j) {
                continue;
            }
            let r = self.to_effector[block.effector * n + j];
            // An aim goal moves its effector across the line of sight only.
            let sight = aim[block.effector].sight;
            let wp = block.position_weight;
            for ((c, axis), angular) in columns.clone().zip(axes).zip(&angular) {
                // A locked joint's rows are written as zeros.
                let mut moved = Vec3A::ZERO;
                if free {
                    moved = linear * axis.cross(r) * mobility;
                    if sight != Vec3A::ZERO {
                        moved -= sight * sight.dot(moved);
                    }
                }
                let out = &mut self.values[c * rows + block.row..];
                out[0] = wp * f64::from(moved.x);
                out[1] = wp * f64::from(moved.y);
                out[2] = wp * f64::from(moved.z);
                if let Some(wr) = block.rotation_weight {
                    out[3] = wr * f64::from(angular.x);
                    out[4] = wr * f64::from(angular.y);
                    out[5] = wr * f64::from(angular.z);
                }
            }
        }
    }

    /// The coursework's adaptive axis, generalised to any parent frame and to several
    /// effectors: the unit axis `b` (in the parent frame) that maximises
    /// `sum_k w_k^2 e_k . L (b x r_k)`, which is `normalize(sum_k r_k x L^T e_k w_k^2)`.
    /// For one effector and a rotation parent this is the world axis
    /// `(s - p) x (t - p)`, perpendicular to the plane through joint, effector and
    /// target.
    ///
    /// When joint, effector and target are collinear (or the target is reached) the plane
    /// is undefined; a fixed perpendicular of `r` is used so the column stays defined.
    fn adaptive_axis(
        &self,
        layout: &Layout,
        goals: &[Goal],
        aim: &[EffectorError],
        linear: Mat3A,
        j: usize,
    ) -> Vec3A {
        let n = layout.joints;
        let mut sum = Vec3A::ZERO;
        let mut scale = 0.0;
        let mut first = None;
        for block in &layout.blocks {
            let k = block.effector;
            if !layout.moves(k, j) {
                continue;
            }
            let r = self.to_effector[k * n + j];
            let pulled = linear.transpose() * aim[k].position * goals[k].position_weight.powi(2);
            sum += r.cross(pulled);
            scale += r.length() * pulled.length();
            first.get_or_insert(r);
        }
        let length = sum.length();
        if length > DEGENERATE * scale && length > 0.0 {
            sum / length
        } else if let Some(direction) = first.and_then(Vec3A::try_normalize) {
            direction.any_orthonormal_vector()
        } else {
            Vec3A::X
        }
    }

    /// The world-space position column of column `c` for the effector whose rows start
    /// at `row`, unweighted by `weight`.
    pub fn position_column(&self, rows: usize, c: usize, row: usize, weight: f32) -> Vec3A {
        let column = &self.values[c * rows + row..c * rows + row + 3];
        let unweight = if weight > 0.0 {
            1.0 / f64::from(weight)
        } else {
            0.0
        };
        Vec3A::new(
            (column[0] * unweight) as f32,
            (column[1] * unweight) as f32,
            (column[2] * unweight) as f32,
        )
    }
}

#[cfg(test)]
mod tests;
