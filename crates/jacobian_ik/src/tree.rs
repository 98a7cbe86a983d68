//! Several end effectors on one tree of joints, solved together: both hands of a
//! character bending a shared spine, or a hand and a look-at on one neck.
//!
//! The Jacobian has one block of rows per effector (three for its position, three more
//! for an orientation goal), each scaled by that effector's weights, and one column per
//! degree of freedom of the tree. A joint moves only the effectors below it, so the
//! other effectors' rows of its columns are zero. The step methods are those of a
//! single chain, on all rows at once; selectively damped least squares damps each
//! effector's block separately (Buss & Kim 2005 wrote it for several effectors).

use core::f32::consts::PI;

use glam::{Affine3A, Mat3A, Quat, Vec3, Vec3A};
use nalgebra::DVector;

use crate::chain::world_rotation;
use crate::solver::{MAX_HALVINGS, STALL_FRACTION, aim_error};
use crate::{Goal, IkError, Joint, JointModel, SolveOutcome, SolveReport, SolveSettings};

/// One joint of a [`Tree`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TreeJoint {
    /// The joint's local transform and degrees of freedom.
    pub joint: Joint,
    /// Index of the tree joint it hangs under (smaller than its own), or `None` for a
    /// root.
    pub parent: Option<usize>,
    /// The transform of this joint's parent frame: relative to the parent joint's frame
    /// (bones between them that do not move, identity when the joint hangs directly
    /// under it), or in world space for a root.
    pub frame: Affine3A,
}

/// An end effector fixed in the frame of one joint of a [`Tree`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effector {
    /// Index of the joint the effector is fixed to.
    pub joint: usize,
    /// Position in that joint's local frame.
    pub offset: Vec3,
    /// Rotation in that joint's local frame (for orientation goals).
    pub rotation: Quat,
}

/// Joints in a tree (each after its parent) with several end effectors.
///
/// ```
/// use glam::{Affine3A, Vec3};
/// use jacobian_ik::{Goal, Joint, JointModel, SolveSettings, Tree, TreeSolver};
///
/// // A spine with two arms, each ending in a hand.
/// let mut tree = Tree::default();
/// let spine = tree.add_root(Affine3A::IDENTITY, Joint::new(Vec3::ZERO, JointModel::Ball));
/// for side in [-1.0, 1.0] {
///     let shoulder = tree.add_joint(spine, Joint::new(Vec3::new(0.2 * side, 0.5, 0.0), JointModel::Ball));
///     let elbow = tree.add_joint(shoulder, Joint::new(Vec3::new(0.3 * side, 0.0, 0.0), JointModel::Ball));
///     tree.add_effector(elbow, Vec3::new(0.3 * side, 0.0, 0.0));
/// }
/// let goals = [Goal::position(Vec3::new(-0.5, 0.3, 0.3)), Goal::position(Vec3::new(0.6, 0.6, 0.2))];
/// let report = TreeSolver::default()
///     .solve(&mut tree, &goals, &SolveSettings { max_iterations: 50, ..Default::default() })
///     .unwrap();
/// assert!(report.error < 1e-3);
/// assert!(tree.effector_position(1).distance(goals[1].position) < 1e-3);
/// ```
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Tree {
    /// The joints, every one after its parent.
    pub joints: Vec<TreeJoint>,
    /// The end effectors.
    pub effectors: Vec<Effector>,
}

impl Tree {
    /// Adds a root joint whose parent frame is `base` (world) and returns its index.
    pub fn add_root(&mut self, base: Affine3A, joint: Joint) -> usize {
        self.joints.push(TreeJoint {
            joint,
            parent: None,
            frame: base,
        });
        self.joints.len() - 1
    }

    /// Adds a joint directly under joint `parent` and returns its index.
    pub fn add_joint(&mut self, parent: usize, joint: Joint) -> usize {
        self.joints.push(TreeJoint {
            joint,
            parent: Some(parent),
            frame: Affine3A::IDENTITY,
        });
        self.joints.len() - 1
    }

    /// Adds an end effector at `offset` in joint `joint`'s frame and returns its index.
    pub fn add_effector(&mut self, joint: usize, offset: Vec3) -> usize {
        self.effectors.push(Effector {
            joint,
            offset,
            rotation: Quat::IDENTITY,
        });
        self.effectors.len() - 1
    }

    /// World transform of every joint (forward kinematics). Assumes a valid tree.
    pub fn world_transforms(&self) -> Vec<Affine3A> {
        let mut world: Vec<Affine3A> = Vec::with_capacity(self.joints.len());
        for joint in &self.joints {
            let parent = match joint.parent {
                Some(parent) => world[parent] * joint.frame,
                None => joint.frame,
            };
            world.push(parent * joint.joint.local_matrix());
        }
        world
    }

    /// World position of effector `index`. Assumes a valid tree.
    pub fn effector_position(&self, index: usize) -> Vec3 {
        let effector = self.effectors[index];
        self.world_transforms()[effector.joint].transform_point3(effector.offset)
    }

    /// World rotation of effector `index`'s frame. Assumes a valid tree.
    pub fn effector_rotation(&self, index: usize) -> Quat {
        let effector = self.effectors[index];
        world_rotation(&self.world_transforms()[effector.joint]) * effector.rotation
    }

    /// Checks the tree's structure and transforms: at least one joint and one effector,
    /// parents before children, finite transforms, non-zero scales, valid limits.
    pub fn validate(&self) -> Result<(), IkError> {
        if self.joints.is_empty() {
            return Err(IkError::EmptyChain);
        }
        if self.effectors.is_empty() {
            return Err(IkError::InvalidParameter {
                name: "effectors",
                requirement: "at least one",
            });
        }
        for (index, joint) in self.joints.iter().enumerate() {
            if joint.parent.is_some_and(|parent| parent >= index) {
                return Err(IkError::InvalidParameter {
                    name: "parent",
                    requirement: "a joint earlier in the tree",
                });
            }
            if !joint.frame.is_finite() {
                return Err(IkError::NonFiniteBase);
            }
            // A collapsed parent frame (a zero-scaled parent) leaves nothing to move.
            if joint.frame.matrix3.determinant().abs() < 1e-24 {
                return Err(IkError::DegenerateScale { joint: index });
            }
            joint.joint.check(index)?;
        }
        for effector in &self.effectors {
            if effector.joint >= self.joints.len() {
                return Err(IkError::InvalidParameter {
                    name: "effector joint",
                    requirement: "a joint of the tree",
                });
            }
            if !(effector.offset.is_finite()
                && effector.rotation.is_finite()
                && effector.rotation.length_squared() > 1e-12)
            {
                return Err(IkError::NonFiniteEffector);
            }
        }
        Ok(())
    }
}

/// One effector's error against its goal.
#[derive(Clone, Copy, Debug, Default)]
struct EffectorError {
    /// `target - effector`, world.
    position: Vec3A,
    /// Rotation vector from the effector frame to the target rotation, world.
    rotation: Vec3A,
    distance: f32,
    angle: f32,
    /// For an aim goal, the line of sight's direction; zero otherwise.
    sight: Vec3A,
}

/// Which error buffer a measurement fills.
#[derive(Clone, Copy)]
enum Slot {
    /// The accepted pose's errors.
    Errors,
    /// The errors the step aims at.
    Aim,
    /// A trial step's errors.
    Candidate,
}

/// Reusable state of tree solves. Keep one per tree: its buffers are reused between
/// frames.
#[derive(Clone, Debug, Default)]
pub struct TreeSolver {
    /// World transform of each joint's parent frame.
    parent_world: Vec<Affine3A>,
    /// Inverse linear part of `parent_world`.
    parent_inverse: Vec<Mat3A>,
    world: Vec<Affine3A>,
    /// World position of each effector.
    effector_world: Vec<Vec3A>,
    /// `on_path[k * joints + j]`: joint `j` moves effector `k`.
    on_path: Vec<bool>,
    /// Each effector's reach: the bone lengths from its path's root to it.
    reach: Vec<f32>,
    /// Each effector's first row.
    row: Vec<usize>,
    /// The root joints above the effectors, in effector order.
    roots: Vec<usize>,
    /// The effectors of the subtree being solved.
    active: Vec<bool>,
    rows: usize,
    errors: Vec<EffectorError>,
    candidate: Vec<EffectorError>,
    aim: Vec<EffectorError>,
    column_joint: Vec<usize>,
    column_axis: Vec<Vec3A>,
    columns: Vec<DVector<f64>>,
    error: DVector<f64>,
    delta: Vec<f32>,
    saved: Vec<Quat>,
    step_from: Vec<Quat>,
    locked: Vec<bool>,
    initial: Vec<Quat>,
}

impl TreeSolver {
    /// Moves `tree`'s joints so that every effector approaches its goal (`goals[k]` for
    /// effector `k`): a weighted least-squares compromise when they cannot all be met,
    /// the weights (`Goal::position_weight`, `Goal::rotation_weight`) saying which
    /// matters more; a zero weight takes that error out. Joint limits are enforced.
    /// Poles are for single chains and are rejected here. On error the tree is left
    /// exactly as it was.
    ///
    /// The report gives the largest position and angle errors of the effectors that
    /// count, and the iterations of all subtrees together;
    /// [`TreeSolver::effector_errors`] gives each effector's errors.
    pub fn solve(
        &mut self,
        tree: &mut Tree,
        goals: &[Goal],
        settings: &SolveSettings,
    ) -> Result<SolveReport, IkError> {
        settings.validate()?;
        tree.validate()?;
        if goals.len() != tree.effectors.len() {
            return Err(IkError::InvalidParameter {
                name: "goals",
                requirement: "one per effector",
            });
        }
        for goal in goals {
            goal.validate(usize::MAX)?;
            if goal.pole.is_some() {
                return Err(IkError::InvalidParameter {
                    name: "pole",
                    requirement: "none on a tree (poles are for single chains)",
                });
            }
        }
        self.initial.clear();
        self.initial
            .extend(tree.joints.iter().map(|j| j.joint.rotation));
        let limited = tree.joints.iter().any(|j| j.joint.limits.is_some());
        if limited {
            clamp_all(tree);
        }
        self.evaluate(tree);
        if let Err(error) = self.check_bones(tree) {
            self.reset(tree);
            return Err(error);
        }
        // Effectors under different roots share no joint: each root's subtree is solved
        // on its own, so one that cannot reach its targets does not hold up the others.
        self.roots.clear();
        for effector in &tree.effectors {
            let root = self.path_root(tree, effector.joint);
            if !self.roots.contains(&root) {
                self.roots.push(root);
            }
        }
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Converged;
        for group in 0..self.roots.len() {
            let root = self.roots[group];
            self.active.clear();
            for effector in &tree.effectors {
                let active = self.path_root(tree, effector.joint) == root;
                self.active.push(active);
            }
            let (used, ended) = match self.solve_group(tree, goals, settings, limited) {
                Ok(result) => result,
                Err(error) => {
                    self.reset(tree);
                    return Err(error);
                }
            };
            iterations += used;
            outcome = match (outcome, ended) {
                (SolveOutcome::Stalled, _) | (_, SolveOutcome::Stalled) => SolveOutcome::Stalled,
                (SolveOutcome::Moving, _) | (_, SolveOutcome::Moving) => SolveOutcome::Moving,
                _ => SolveOutcome::Converged,
            };
        }
        // Every effector's error in the final pose.
        self.active.clear();
        self.active.resize(tree.effectors.len(), true);
        self.measure(tree, goals, Slot::Errors);
        let counted = |weight: f32, value: f32| if weight > 0.0 { value } else { 0.0 };
        let (error, angle_error) =
            self.errors
                .iter()
                .zip(goals)
                .fold((0.0f32, 0.0f32), |(distance, angle), (e, goal)| {
                    (
                        distance.max(counted(goal.position_weight, e.distance)),
                        angle.max(counted(goal.rotation_weight, e.angle)),
                    )
                });
        Ok(SolveReport {
            error,
            angle_error,
            iterations,
            outcome,
        })
    }

    /// Iterates on the active effectors (one root's subtree) and returns the iterations
    /// used and how the iterations ended. On error the caller resets the tree.
    fn solve_group(
        &mut self,
        tree: &mut Tree,
        goals: &[Goal],
        settings: &SolveSettings,
        limited: bool,
    ) -> Result<(u32, SolveOutcome), IkError> {
        self.layout(tree, goals);
        let out_of_reach = tree.effectors.iter().enumerate().any(|(k, effector)| {
            let root = self.path_root(tree, effector.joint);
            self.active[k]
                && goals[k].aim_from.is_none()
                && goals[k].position_weight > 0.0
                && Vec3A::from(goals[k].position).distance(self.world[root].translation)
                    > self.reach[k]
        });

        let mut cost = self.measure(tree, goals, Slot::Errors);
        let mut iterations = 0;
        let mut outcome = SolveOutcome::Moving;
        while !self.within(goals, settings, false) {
            if iterations == settings.max_iterations {
                break;
            }
            iterations += 1;
            self.saved.clear();
            self.saved
                .extend(tree.joints.iter().map(|j| j.joint.rotation));
            self.step_from.clear();
            self.step_from.extend_from_slice(&self.saved);
            self.locked.clear();
            self.locked.resize(tree.joints.len(), false);

            // As for a chain: joints that would leave their limits are clamped there and
            // locked, and the step is aimed again from the clamped pose.
            self.aim.clone_from(&self.errors);
            for _pass in 0..=tree.joints.len() {
                self.build(tree, goals, settings);
                if !self.step(settings, goals) {
                    return Err(IkError::NumericalFailure);
                }
                if !limited {
                    break;
                }
                self.rotate(tree, 1.0);
                let mut clamped_any = false;
                for (index, joint) in tree.joints.iter().enumerate() {
                    let Some(limits) = joint.joint.limits else {
                        continue;
                    };
                    if self.locked[index] {
                        continue;
                    }
                    let (clamped, changed) = limits.clamp(joint.joint.model, joint.joint.rotation);
                    if changed {
                        self.locked[index] = true;
                        self.step_from[index] = clamped;
                        clamped_any = true;
                    }
                }
                if !clamped_any {
                    break;
                }
                for (joint, rotation) in tree.joints.iter_mut().zip(&self.step_from) {
                    joint.joint.rotation = *rotation;
                }
                self.evaluate(tree);
                self.measure(tree, goals, Slot::Aim);
            }

            // Accept the step only if the weighted error shrinks; otherwise halve it.
            let mut scale = 1.0;
            let mut accepted = None;
            for _ in 0..=MAX_HALVINGS {
                self.rotate(tree, scale);
                if limited {
                    clamp_all(tree);
                }
                self.evaluate(tree);
                let candidate = self.measure(tree, goals, Slot::Candidate);
                if candidate < cost {
                    accepted = Some(candidate);
                    break;
                }
                scale *= 0.5;
            }
            match accepted {
                Some(candidate)
                    if !out_of_reach
                        || self.within(goals, settings, true)
                        || cost - candidate > STALL_FRACTION * cost =>
                {
                    cost = candidate;
                    core::mem::swap(&mut self.errors, &mut self.candidate);
                }
                _ => {
                    for (joint, rotation) in tree.joints.iter_mut().zip(&self.saved) {
                        joint.joint.rotation = *rotation;
                    }
                    self.evaluate(tree);
                    outcome = SolveOutcome::Stalled;
                    break;
                }
            }
        }
        if self.within(goals, settings, false) {
            outcome = SolveOutcome::Converged;
        }
        Ok((iterations, outcome))
    }

    /// Each effector's distance to its target (metres) and angle to its target rotation
    /// (radians, 0 without one) after the last solve.
    pub fn effector_errors(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        self.errors.iter().map(|e| (e.distance, e.angle))
    }

    /// The joints' rotations when the last solve began (before any clamp into limits).
    pub fn initial_rotations(&self) -> &[Quat] {
        &self.initial
    }

    /// The index of the root joint above `joint`.
    fn path_root(&self, tree: &Tree, mut joint: usize) -> usize {
        while let Some(parent) = tree.joints[joint].parent {
            joint = parent;
        }
        joint
    }

    /// Which joints move which effector, the rows of each effector, and the columns.
    fn layout(&mut self, tree: &Tree, goals: &[Goal]) {
        let n = tree.joints.len();
        self.on_path.clear();
        self.on_path.resize(n * tree.effectors.len(), false);
        for (k, effector) in tree.effectors.iter().enumerate() {
            if !self.active[k] {
                continue;
            }
            let mut joint = Some(effector.joint);
            while let Some(j) = joint {
                self.on_path[k * n + j] = true;
                joint = tree.joints[j].parent;
            }
        }
        self.row.clear();
        self.rows = 0;
        for (goal, active) in goals.iter().zip(&self.active) {
            self.row.push(self.rows);
            if *active {
                self.rows += if goal.rotation.is_some() { 6 } else { 3 };
            }
        }
        self.column_joint.clear();
        for (j, joint) in tree.joints.iter().enumerate() {
            let moves_any = (0..tree.effectors.len()).any(|k| self.on_path[k * n + j]);
            if moves_any {
                let dofs = joint.joint.model.dofs();
                self.column_joint.extend(core::iter::repeat_n(j, dofs));
            }
        }
        let columns = self.column_joint.len();
        if self.error.len() != self.rows {
            self.error = DVector::zeros(self.rows);
        }
        self.columns.truncate(columns);
        for column in &mut self.columns {
            if column.len() != self.rows {
                *column = DVector::zeros(self.rows);
            }
        }
        while self.columns.len() < columns {
            self.columns.push(DVector::zeros(self.rows));
        }
        self.column_axis.clear();
        self.column_axis.resize(columns, Vec3A::ZERO);
        self.delta.clear();
        self.delta.resize(columns, 0.0);
    }

    /// Forward kinematics into the world buffers.
    fn evaluate(&mut self, tree: &Tree) {
        self.parent_world.clear();
        self.parent_inverse.clear();
        self.world.clear();
        for joint in &tree.joints {
            let parent = match joint.parent {
                Some(parent) => self.world[parent] * joint.frame,
                None => joint.frame,
            };
            self.parent_world.push(parent);
            self.parent_inverse.push(parent.matrix3.inverse());
            self.world.push(parent * joint.joint.local_matrix());
        }
        self.effector_world.clear();
        for effector in &tree.effectors {
            let world = self.world[effector.joint];
            self.effector_world
                .push(world.transform_point3a(effector.offset.into()));
        }
    }

    /// Rejects an effector on its own joint and records each effector's reach.
    fn check_bones(&mut self, tree: &Tree) -> Result<(), IkError> {
        self.reach.clear();
        for (k, effector) in tree.effectors.iter().enumerate() {
            let last = self.effector_world[k].distance(self.world[effector.joint].translation);
            let mut reach = last;
            let mut joint = effector.joint;
            while let Some(parent) = tree.joints[joint].parent {
                reach += self.world[joint]
                    .translation
                    .distance(self.world[parent].translation);
                joint = parent;
            }
            if last <= 1e-6 * reach {
                return Err(IkError::ZeroLengthBone {
                    joint: effector.joint,
                });
            }
            self.reach.push(reach);
        }
        Ok(())
    }

    /// Measures every effector's error into the buffer `into` and returns the weighted
    /// cost.
    fn measure(&mut self, tree: &Tree, goals: &[Goal], into: Slot) -> f32 {
        let slot = match into {
            Slot::Errors => &mut self.errors,
            Slot::Aim => &mut self.aim,
            Slot::Candidate => &mut self.candidate,
        };
        // Taken out for the measurement, which reads the rest of the solver.
        let mut errors = core::mem::take(slot);
        let cost = self.measure_with(tree, goals, &mut errors);
        match into {
            Slot::Errors => self.errors = errors,
            Slot::Aim => self.aim = errors,
            Slot::Candidate => self.candidate = errors,
        }
        cost
    }

    fn measure_with(&self, tree: &Tree, goals: &[Goal], errors: &mut Vec<EffectorError>) -> f32 {
        errors.clear();
        let mut cost = 0.0f32;
        for (k, (effector, goal)) in tree.effectors.iter().zip(goals).enumerate() {
            if let Some(eye) = goal.aim_from {
                let eye = self.world[effector.joint].transform_point3a(eye.into());
                let (position, distance, angle, sight) =
                    aim_error(eye, self.effector_world[k], goal.position.into());
                if self.active[k] {
                    cost += (goal.position_weight * distance).powi(2);
                }
                errors.push(EffectorError {
                    position,
                    rotation: Vec3A::ZERO,
                    distance,
                    angle,
                    sight,
                });
                continue;
            }
            let position = Vec3A::from(goal.position) - self.effector_world[k];
            let distance = position.length();
            let (rotation, angle) = match goal.rotation {
                Some(target) => {
                    let current = world_rotation(&self.world[effector.joint]) * effector.rotation;
                    let mut difference = (target * current.inverse()).normalize();
                    if difference.w < 0.0 {
                        difference = -difference;
                    }
                    let rotation = Vec3A::from(difference.to_scaled_axis());
                    (rotation, rotation.length())
                }
                None => (Vec3A::ZERO, 0.0),
            };
            if self.active[k] {
                cost += (goal.position_weight * distance).powi(2);
                if goal.rotation.is_some() {
                    cost += (goal.rotation_weight * angle).powi(2);
                }
            }
            errors.push(EffectorError {
                position,
                rotation,
                distance,
                angle,
                sight: Vec3A::ZERO,
            });
        }
        cost.sqrt()
    }

    /// Whether every effector meets its goal (in `candidate` when set). A zero weight
    /// takes that error out.
    fn within(&self, goals: &[Goal], settings: &SolveSettings, candidate: bool) -> bool {
        let errors = if candidate {
            &self.candidate
        } else {
            &self.errors
        };
        errors
            .iter()
            .zip(goals)
            .zip(&self.active)
            .all(|((e, goal), active)| {
                let position = goal.position_weight == 0.0 || e.distance <= settings.tolerance;
                let rotation = goal.rotation.is_none()
                    || goal.rotation_weight == 0.0
                    || e.angle <= settings.angular_tolerance;
                !active || (position && rotation)
            })
    }

    /// Clamps the errors in `aim` and builds the weighted Jacobian of the current pose
    /// (the adaptive joints' planes follow the clamped errors, as the step does).
    fn build(&mut self, tree: &Tree, goals: &[Goal], settings: &SolveSettings) {
        self.clamp_aim(settings);
        let n = tree.joints.len();
        let mut c = 0;
        while c < self.column_joint.len() {
            let j = self.column_joint[c];
            let joint = &tree.joints[j].joint;
            let linear = self.parent_world[j].matrix3;
            let position = self.world[j].translation;
            // Each effector's offset from the joint, in the joint's parent frame.
            let to_effector =
                |k: usize| self.parent_inverse[j] * (self.effector_world[k] - position);
            let mut axes = [Vec3A::ZERO; 3];
            let dofs = match joint.model {
                JointModel::Adaptive => {
                    // The axis that best serves all effectors below:
                    // maximise sum_k w_k^2 e_k . L (b x r_k).
                    let mut sum = Vec3A::ZERO;
                    let mut scale = 0.0;
                    let mut first = None;
                    for (k, goal) in goals.iter().enumerate() {
                        if !self.on_path[k * n + j] {
                            continue;
                        }
                        let r = to_effector(k);
                        let pulled = linear.transpose()
                            * self.aim[k].position
                            * goal.position_weight.powi(2);
                        sum += r.cross(pulled);
                        scale += r.length() * pulled.length();
                        first.get_or_insert(r);
                    }
                    let length = sum.length();
                    axes[0] = if length > 1e-6 * scale && length > 0.0 {
                        sum / length
                    } else if let Some(direction) = first.and_then(Vec3A::try_normalize) {
                        direction.any_orthonormal_vector()
                    } else {
                        Vec3A::X
                    };
                    1
                }
                JointModel::Ball => {
                    axes = [Vec3A::X, Vec3A::Y, Vec3A::Z];
                    3
                }
                JointModel::Hinge { axis } => {
                    axes[0] = (Mat3A::from_quat(joint.rotation) * Vec3A::from(axis)).normalize();
                    1
                }
            };
            for axis in &axes[..dofs] {
                let column = &mut self.columns[c];
                column.fill(0.0);
                let locked = self.locked.get(j).copied().unwrap_or(false);
                if !locked {
                    let angular = (linear * *axis).normalize_or_zero();
                    for (k, goal) in goals.iter().enumerate() {
                        if !self.on_path[k * n + j] {
                            continue;
                        }
                        let mut moved = linear * axis.cross(to_effector(k));
                        // An aim goal moves its effector across the line of sight only.
                        let sight = self.aim[k].sight;
                        moved -= sight * sight.dot(moved);
                        let row = self.row[k];
                        let wp = f64::from(goal.position_weight);
                        for i in 0..3 {
                            column[row + i] = wp * f64::from(moved[i]);
                        }
                        if goal.rotation.is_some() {
                            let wr = f64::from(goal.rotation_weight);
                            for i in 0..3 {
                                column[row + 3 + i] = wr * f64::from(angular[i]);
                            }
                        }
                    }
                }
                self.column_axis[c] = *axis;
                c += 1;
            }
        }
    }

    /// Clamps each error aimed at (Buss & Kim's `D_max`: a fraction of the effector's
    /// reach, and of pi for rotations), for the adaptive axes and the step alike.
    fn clamp_aim(&mut self, settings: &SolveSettings) {
        let Some(fraction) = settings.error_clamp else {
            return;
        };
        for (e, reach) in self.aim.iter_mut().zip(&self.reach) {
            let limit = fraction * reach;
            // The step's own error (for an aim goal the sideways error, not the chord).
            let length = e.position.length();
            if length > limit {
                e.position *= limit / length;
            }
            let limit = fraction * PI;
            if e.angle > limit {
                e.rotation *= limit / e.angle;
                e.angle = limit;
            }
        }
    }

    /// The step for the current Jacobian and (clamped) `aim` errors into `delta`, scaled
    /// so that no joint turns more than `max_joint_step`.
    fn step(&mut self, settings: &SolveSettings, goals: &[Goal]) -> bool {
        for (k, goal) in goals.iter().enumerate() {
            if !self.active[k] {
                continue;
            }
            let e = self.aim[k];
            let aim = e.position;
            let row = self.row[k];
            let wp = f64::from(goal.position_weight);
            for i in 0..3 {
                self.error[row + i] = wp * f64::from(aim[i]);
            }
            if goal.rotation.is_some() {
                let turn = e.rotation;
                let wr = f64::from(goal.rotation_weight);
                for i in 0..3 {
                    self.error[row + 3 + i] = wr * f64::from(turn[i]);
                }
            }
        }
        if !settings
            .method
            .step_rows(&self.columns, &self.error, &mut self.delta)
        {
            return false;
        }
        let largest = self.largest_turn();
        if largest > settings.max_joint_step {
            let shrink = settings.max_joint_step / largest;
            self.delta.iter_mut().for_each(|d| *d *= shrink);
        }
        true
    }

    /// Every joint's rotation vector in this step, by joint (columns are grouped by
    /// joint).
    fn turns(&self, scale: f32) -> impl Iterator<Item = (usize, Vec3A)> + '_ {
        let mut c = 0;
        core::iter::from_fn(move || {
            let joint = *self.column_joint.get(c)?;
            let mut rotation_vector = Vec3A::ZERO;
            while c < self.column_joint.len() && self.column_joint[c] == joint {
                rotation_vector += self.column_axis[c] * (self.delta[c] * scale);
                c += 1;
            }
            Some((joint, rotation_vector))
        })
    }

    fn largest_turn(&self) -> f32 {
        self.turns(1.0).fold(0.0, |m, (_, v)| m.max(v.length()))
    }

    /// Sets the joints to their step-start rotations turned by `scale * delta`.
    fn rotate(&self, tree: &mut Tree, scale: f32) {
        for (joint, rotation) in tree.joints.iter_mut().zip(&self.step_from) {
            joint.joint.rotation = *rotation;
        }
        for (j, rotation_vector) in self.turns(scale) {
            let turn = Quat::from_scaled_axis(rotation_vector.into());
            tree.joints[j].joint.rotation = (turn * self.step_from[j]).normalize();
        }
    }

    fn reset(&self, tree: &mut Tree) {
        for (joint, rotation) in tree.joints.iter_mut().zip(&self.initial) {
            joint.joint.rotation = *rotation;
        }
    }
}

/// Clamps every limited joint into its limits.
fn clamp_all(tree: &mut Tree) {
    for joint in &mut tree.joints {
        if let Some(limits) = joint.joint.limits {
            joint.joint.rotation = limits.clamp(joint.joint.model, joint.joint.rotation).0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A spine with two three-joint arms of mixed joint models, a scaled and rotated
    /// frame between the spine and the left arm, and non-uniform scale in the right arm.
    fn two_arms() -> Tree {
        let mut tree = Tree::default();
        let base = Affine3A::from_rotation_translation(
            Quat::from_rotation_y(0.3),
            Vec3::new(0.1, 1.0, -0.2),
        );
        let spine = tree.add_root(
            base,
            Joint::new(Vec3::ZERO, JointModel::Ball).with_rotation(Quat::from_rotation_x(0.2)),
        );
        let chest = tree.add_joint(
            spine,
            Joint::new(Vec3::Y * 0.3, JointModel::Hinge { axis: Vec3::Z }),
        );
        let right = tree.add_joint(
            chest,
            Joint::new(Vec3::new(-0.2, 0.1, 0.0), JointModel::Ball)
                .with_scale(Vec3::new(1.0, 1.3, 0.8))
                .with_rotation(Quat::from_rotation_z(-0.4)),
        );
        let right_elbow = tree.add_joint(
            right,
            Joint::new(Vec3::new(-0.25, 0.0, 0.0), JointModel::Adaptive),
        );
        tree.add_effector(right_elbow, Vec3::new(-0.3, 0.0, 0.05));
        tree.joints.push(TreeJoint {
            joint: Joint::new(Vec3::ZERO, JointModel::Ball)
                .with_rotation(Quat::from_rotation_z(0.5)),
            parent: Some(chest),
            frame: Affine3A::from_scale_rotation_translation(
                Vec3::splat(1.2),
                Quat::from_rotation_x(0.3),
                Vec3::new(0.2, 0.1, 0.0),
            ),
        });
        let left = tree.joints.len() - 1;
        let left_elbow = tree.add_joint(
            left,
            Joint::new(
                Vec3::new(0.25, 0.0, 0.0),
                JointModel::Hinge { axis: Vec3::Y },
            )
            .with_rotation(Quat::from_rotation_y(0.6)),
        );
        tree.add_effector(left_elbow, Vec3::new(0.3, 0.0, 0.0));
        tree.effectors[1].rotation = Quat::from_rotation_x(0.7);
        tree
    }

    /// A solver with every effector active, its Jacobian built for `tree`'s pose.
    fn built(tree: &Tree, goals: &[Goal], settings: &SolveSettings) -> TreeSolver {
        let mut solver = TreeSolver {
            active: vec![true; goals.len()],
            ..Default::default()
        };
        solver.layout(tree, goals);
        solver.evaluate(tree);
        solver.check_bones(tree).unwrap();
        solver.measure(tree, goals, Slot::Aim);
        solver.build(tree, goals, settings);
        solver
    }

    #[test]
    fn columns_match_finite_differences_for_every_effector() {
        let tree = two_arms();
        tree.validate().unwrap();
        let goals = [
            Goal::position(Vec3::new(-0.6, 1.1, 0.3)),
            Goal::position(Vec3::new(0.5, 1.5, 0.2)).with_rotation(Quat::from_rotation_y(1.0), 1.0),
        ];
        let solver = built(&tree, &goals, &SolveSettings::default());
        assert_eq!(solver.rows, 9);
        // Ball, hinge, ball, adaptive, ball, hinge.
        assert_eq!(solver.columns.len(), 3 + 1 + 3 + 1 + 3 + 1);
        let h = 1e-3;
        for (c, column) in solver.columns.iter().enumerate() {
            let mut moved = tree.clone();
            let joint = &mut moved.joints[solver.column_joint[c]].joint;
            joint.rotation =
                Quat::from_axis_angle(solver.column_axis[c].into(), h) * joint.rotation;
            for k in 0..2 {
                let row = solver.row[k];
                let expected = (moved.effector_position(k) - tree.effector_position(k)) / h;
                let actual = Vec3::new(
                    column[row] as f32,
                    column[row + 1] as f32,
                    column[row + 2] as f32,
                );
                assert!(
                    actual.distance(expected) < 2e-3 * (1.0 + expected.length()),
                    "column {c}, effector {k}: {actual} vs {expected}"
                );
            }
            // The second effector's angular rows: the world rotation vector per radian.
            let turn = moved.effector_rotation(1) * tree.effector_rotation(1).inverse();
            let expected = turn.to_scaled_axis() / h;
            let actual = Vec3::new(column[6] as f32, column[7] as f32, column[8] as f32);
            assert!(
                actual.distance(expected) < 5e-3,
                "angular column {c}: {actual} vs {expected}"
            );
        }
    }

    #[test]
    fn the_adaptive_axis_serves_the_clamped_errors() {
        // One adaptive joint with two effectors: one far off its target (its error is
        // clamped to half the reach), one near. The axis maximises the clamped step's
        // gain, sum_k r_k x e_k, not the unclamped one.
        let mut tree = Tree::default();
        let joint = tree.add_root(
            Affine3A::IDENTITY,
            Joint::new(Vec3::ZERO, JointModel::Adaptive),
        );
        tree.add_effector(joint, Vec3::X);
        tree.add_effector(joint, Vec3::Y);
        let goals = [
            Goal::position(Vec3::new(1.0, 0.0, 10.0)),
            Goal::position(Vec3::new(0.1, 1.0, 0.0)),
        ];
        let settings = SolveSettings::default();
        let unclamped: Vec<Vec3A> = (0..2)
            .map(|k| Vec3A::from(goals[k].position - tree.effector_position(k)))
            .collect();
        let solver = built(&tree, &goals, &settings);
        assert!((solver.aim[0].position.length() - 0.5).abs() < 1e-6);
        let axis =
            |errors: &[Vec3A]| (Vec3A::X.cross(errors[0]) + Vec3A::Y.cross(errors[1])).normalize();
        let clamped: Vec<Vec3A> = solver.aim.iter().map(|e| e.position).collect();
        let built = solver.column_axis[0];
        assert!(
            built.distance(axis(&clamped)) < 1e-5,
            "{built} vs {}",
            axis(&clamped)
        );
        assert!(built.distance(axis(&unclamped)) > 1e-2);
    }

    #[test]
    fn a_joint_moves_only_the_effectors_below_it() {
        let tree = two_arms();
        let goals = [Goal::position(Vec3::ONE), Goal::position(Vec3::ONE)];
        let solver = built(&tree, &goals, &SolveSettings::default());
        for (c, column) in solver.columns.iter().enumerate() {
            let joint = solver.column_joint[c];
            let right = column.rows(0, 3).norm();
            let left = column.rows(3, 3).norm();
            match joint {
                0 | 1 => assert!(right > 0.0 && left > 0.0, "shared joint {joint}"),
                2 | 3 => assert!(right > 0.0 && left == 0.0, "right joint {joint}"),
                _ => assert!(right == 0.0 && left > 0.0, "left joint {joint}"),
            }
        }
    }
}
