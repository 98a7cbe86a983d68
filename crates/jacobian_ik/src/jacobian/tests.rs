//! The unit tests of `jacobian`.

use super::*;
use crate::skeleton::{Chain, Joint};
use glam::{Quat, Vec3};

/// A solver-side view of `skeleton` towards `goals`: the pose, every effector
/// active, and the Jacobian built.
fn built(skeleton: &Skeleton, goals: &[Goal]) -> (Pose, Layout, Jacobian) {
    let mut pose = Pose::default();
    pose.prepare(skeleton);
    pose.evaluate(skeleton);
    let mut layout = Layout::default();
    layout.paths(skeleton);
    layout.active = vec![true; goals.len()];
    layout.select(skeleton, goals);
    let aim: Vec<EffectorError> = skeleton
        .effectors
        .iter()
        .enumerate()
        .map(|(k, e)| {
            EffectorError::measure(
                &goals[k],
                &pose.world[e.joint],
                pose.effector[k],
                e.rotation,
            )
        })
        .collect();
    let mut jacobian = Jacobian::default();
    jacobian.prepare(skeleton, &layout);
    jacobian.build(skeleton, &pose, &layout, goals, &aim, None);
    (pose, layout, jacobian)
}

/// Every column against central differences of every effector's position (and, for
/// effectors with an orientation goal, of its rotation, to `angular_tolerance`).
fn check_against_finite_differences(skeleton: &Skeleton, goals: &[Goal], angular: f32) {
    let (_, layout, jacobian) = built(skeleton, goals);
    assert_eq!(layout.column_joint.len(), skeleton.dofs());
    let h = 1e-3;
    for (c, &j) in layout.column_joint.iter().enumerate() {
        let turned = |h: f32| {
            let mut moved = skeleton.clone();
            let joint = &mut moved.joints[j];
            joint.rotation = Quat::from_axis_angle(jacobian.axis[c].into(), h) * joint.rotation;
            moved
        };
        let (plus, minus) = (turned(h), turned(-h));
        let column = &jacobian.values[c * layout.rows..(c + 1) * layout.rows];
        for (k, goal) in goals.iter().enumerate() {
            let row = layout.row[k];
            let numeric = (plus.effector_position(k) - minus.effector_position(k)) / (2.0 * h);
            let actual = Vec3::new(
                column[row] as f32,
                column[row + 1] as f32,
                column[row + 2] as f32,
            );
            let scale = numeric.length().max(1.0);
            assert!(
                actual.distance(numeric) < 2e-3 * scale,
                "column {c} (joint {j}), effector {k}: {actual} vs {numeric}"
            );
            if goal.is_oriented() {
                let turn = plus.effector_rotation(k) * minus.effector_rotation(k).inverse();
                let numeric = turn.to_scaled_axis() / (2.0 * h);
                let actual = Vec3::new(
                    column[row + 3] as f32,
                    column[row + 4] as f32,
                    column[row + 5] as f32,
                ) / goal.rotation_weight;
                assert!(
                    actual.distance(numeric) < angular,
                    "angular column {c} (joint {j}), effector {k}: {actual} vs {numeric}"
                );
            }
        }
    }
}

fn arm(model: JointModel, base: Affine3A) -> Skeleton {
    Chain::new(base, Vec3::new(-0.09, -0.10, 0.01))
        .with_joint(Joint::new(Vec3::ZERO, model).with_rotation(Quat::from_rotation_z(0.3)))
        .with_joint(
            Joint::new(Vec3::new(-0.17, -0.17, -0.06), model)
                .with_rotation(Quat::from_rotation_x(-0.5))
                .with_scale(Vec3::new(1.5, 0.5, 2.0)),
        )
        .with_joint(
            Joint::new(Vec3::new(-0.17, -0.25, 0.04), model)
                .with_rotation(Quat::from_rotation_y(0.8)),
        )
        .with_effector_rotation(Quat::from_rotation_x(0.4))
        .build()
}

/// Bases: a translation, a rotated 0.01 scale, and a non-uniform scale.
fn bases() -> [Affine3A; 3] {
    [
        Affine3A::from_translation(Vec3::new(-0.19, 1.39, -0.03)),
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(0.01),
            Quat::from_rotation_y(1.0),
            Vec3::new(1.0, 2.0, 3.0),
        ),
        Affine3A::from_scale_rotation_translation(
            Vec3::new(1.0, 2.5, 0.4),
            Quat::from_euler(glam::EulerRot::XYZ, 0.2, -0.7, 0.4),
            Vec3::ZERO,
        ),
    ]
}

const MODELS: [JointModel; 3] = [
    JointModel::Adaptive,
    JointModel::Ball,
    JointModel::Hinge {
        axis: Vec3::new(0.3, 1.0, -0.2),
    },
];

#[test]
fn chain_columns_match_finite_differences_for_every_joint_model() {
    for base in bases() {
        for model in MODELS {
            let chain = arm(model, base);
            let target = base.transform_point3(Vec3::new(-0.3, -0.2, 0.3));
            check_against_finite_differences(&chain, &[Goal::position(target)], 0.0);
        }
    }
}

/// Mirrored bases (negative scale, as mirrored rigs and some exporters leave them):
/// a reflection, and a rotated, uniformly scaled reflection.
fn mirrored_bases() -> [Affine3A; 2] {
    [
        Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0)),
        Affine3A::from_scale_rotation_translation(
            Vec3::new(0.5, -0.5, 0.5),
            Quat::from_euler(glam::EulerRot::XYZ, 0.2, -0.7, 0.4),
            Vec3::new(3.0, 1.0, -2.0),
        ),
    ]
}

#[test]
fn angular_columns_match_finite_differences_of_the_effector_rotation() {
    // Bases without shear (rotation and uniform scale, mirrored or not), where the
    // angular column is exact (the scaled joint is made uniform here for the same
    // reason).
    let bases = bases();
    for base in bases[..2].iter().chain(&mirrored_bases()) {
        for model in &MODELS[1..] {
            let mut chain = arm(*model, *base);
            chain.joints[1].scale = Vec3::splat(1.3);
            let goal = Goal::position(Vec3::ONE).with_rotation(Quat::IDENTITY, 0.5);
            check_against_finite_differences(&chain, &[goal], 2e-3);
        }
    }
}

/// A spine with two three-joint arms of mixed joint models, a scaled and rotated
/// frame between the spine and the left arm, and non-uniform scale in the right arm.
fn two_arms() -> Skeleton {
    let mut tree = Skeleton::default();
    let base =
        Affine3A::from_rotation_translation(Quat::from_rotation_y(0.3), Vec3::new(0.1, 1.0, -0.2));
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
    let left = tree.add_joint_in(
        chest,
        Affine3A::from_scale_rotation_translation(
            Vec3::splat(1.2),
            Quat::from_rotation_x(0.3),
            Vec3::new(0.2, 0.1, 0.0),
        ),
        Joint::new(Vec3::ZERO, JointModel::Ball).with_rotation(Quat::from_rotation_z(0.5)),
    );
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

#[test]
fn tree_columns_match_finite_differences_with_a_mirrored_arm() {
    // The left arm hangs in a mirrored frame: its rotation rows turn the other way.
    let mut tree = two_arms();
    let left = 4;
    tree.joints[left].frame *= Affine3A::from_scale(Vec3::new(-1.0, 1.0, 1.0));
    tree.validate().unwrap();
    let goals = [
        Goal::position(Vec3::new(-0.6, 1.1, 0.3)),
        Goal::position(Vec3::new(0.5, 1.5, 0.2)).with_rotation(Quat::from_rotation_y(1.0), 1.0),
    ];
    check_against_finite_differences(&tree, &goals, 5e-3);
}

#[test]
fn tree_columns_match_finite_differences_for_every_effector() {
    let tree = two_arms();
    tree.validate().unwrap();
    let goals = [
        Goal::position(Vec3::new(-0.6, 1.1, 0.3)),
        Goal::position(Vec3::new(0.5, 1.5, 0.2)).with_rotation(Quat::from_rotation_y(1.0), 1.0),
    ];
    let (_, layout, _) = built(&tree, &goals);
    assert_eq!(layout.rows, 9);
    // Ball, hinge, ball, adaptive, ball, hinge.
    assert_eq!(layout.column_joint.len(), 3 + 1 + 3 + 1 + 3 + 1);
    check_against_finite_differences(&tree, &goals, 5e-3);
}

#[test]
fn a_joint_moves_only_the_effectors_below_it() {
    let tree = two_arms();
    let goals = [Goal::position(Vec3::ONE), Goal::position(Vec3::ONE)];
    let (_, layout, jacobian) = built(&tree, &goals);
    for (c, &joint) in layout.column_joint.iter().enumerate() {
        let column = &jacobian.values[c * 6..(c + 1) * 6];
        let norm = |rows: &[f64]| rows.iter().map(|v| v * v).sum::<f64>();
        let (right, left) = (norm(&column[..3]), norm(&column[3..]));
        match joint {
            0 | 1 => assert!(right > 0.0 && left > 0.0, "shared joint {joint}"),
            2 | 3 => assert!(right > 0.0 && left == 0.0, "right joint {joint}"),
            _ => assert!(right == 0.0 && left > 0.0, "left joint {joint}"),
        }
    }
}

#[test]
fn the_adaptive_axis_is_the_coursework_axis_for_rigid_parents() {
    let chain = arm(JointModel::Adaptive, Affine3A::from_rotation_y(0.4));
    let mut chain = chain;
    chain.joints[1].scale = Vec3::ONE;
    let target = Vec3A::new(-0.3, -0.2, 0.3);
    let (pose, layout, jacobian) = built(&chain, &[Goal::position(target.into())]);
    for (c, &j) in layout.column_joint.iter().enumerate() {
        let world_axis = pose.parent_world[j].matrix3 * jacobian.axis[c];
        let p = pose.world[j].translation;
        let s = pose.effector[0];
        let coursework = (target - p).cross(target - s).normalize();
        assert!(
            world_axis.distance(coursework) < 1e-5,
            "{world_axis:?} vs {coursework:?}"
        );
    }
}

#[test]
fn the_adaptive_axis_serves_the_errors_aimed_at() {
    // One adaptive joint with two effectors: the axis maximises the gain of both
    // errors, sum_k r_k x e_k.
    let mut tree = Skeleton::default();
    let joint = tree.add_root(
        Affine3A::IDENTITY,
        Joint::new(Vec3::ZERO, JointModel::Adaptive),
    );
    tree.add_effector(joint, Vec3::X);
    tree.add_effector(joint, Vec3::Y);
    let goals = [
        Goal::position(Vec3::new(1.0, 0.0, 0.5)),
        Goal::position(Vec3::new(0.1, 1.0, 0.0)),
    ];
    let (_, _, jacobian) = built(&tree, &goals);
    let errors = [Vec3A::new(0.0, 0.0, 0.5), Vec3A::new(0.1, 0.0, 0.0)];
    let expected = (Vec3A::X.cross(errors[0]) + Vec3A::Y.cross(errors[1])).normalize();
    assert!(
        jacobian.axis[0].distance(expected) < 1e-5,
        "{} vs {expected}",
        jacobian.axis[0]
    );
}

#[test]
fn collinear_targets_give_finite_unit_axes() {
    // A straight chain along +X with the target on its line, and a diagonal bone in a
    // centimetre-scaled rig.
    let straight = Chain::new(Affine3A::IDENTITY, Vec3::X)
        .with_joint(Joint::new(Vec3::ZERO, JointModel::Adaptive))
        .with_joint(Joint::new(Vec3::X, JointModel::Adaptive))
        .build();
    let centimetres = Chain::new(
        Affine3A::from_scale(Vec3::splat(0.01)),
        Vec3::new(30.0, 30.0, 0.0),
    )
    .with_joint(Joint::new(Vec3::ZERO, JointModel::Adaptive))
    .build();
    for (chain, targets) in [
        (
            &straight,
            vec![Vec3::new(3.0, 0.0, 0.0), Vec3::new(2.0, 0.0, 0.0), Vec3::X],
        ),
        (&centimetres, vec![Vec3::new(0.15, 0.15, 0.0)]),
    ] {
        for target in targets {
            let (_, _, jacobian) = built(chain, &[Goal::position(target)]);
            for (axis, column) in jacobian.axis.iter().zip(jacobian.values.chunks(3)) {
                assert!(
                    axis.is_finite() && (axis.length() - 1.0).abs() < 1e-5,
                    "{axis}"
                );
                assert!(column.iter().all(|v| v.is_finite()));
            }
        }
    }
}
