//! The unit tests of `rigs`.

use super::*;

#[test]
fn skeleton_lists_parents_first_and_names_once() {
    for (index, joint) in KYLE_SKELETON.iter().enumerate() {
        if let Some(parent) = joint.parent {
            let parent_index = KYLE_SKELETON.iter().position(|j| j.name == parent);
            assert!(parent_index.is_some_and(|p| p < index), "{}", joint.name);
        }
        assert_eq!(
            KYLE_SKELETON
                .iter()
                .filter(|j| j.name == joint.name)
                .count(),
            1
        );
    }
}

#[test]
fn right_arm_has_the_documented_proportions() {
    let chain = kyle_right_arm(JointModel::Adaptive);
    let points = chain.joint_positions();
    assert!((points[1].distance(points[0]) - 0.24).abs() < 0.01);
    assert!((points[2].distance(points[1]) - 0.31).abs() < 0.01);
    assert!(
        chain
            .effector_position(0)
            .distance(rest(KYLE_RIGHT_EFFECTOR))
            - 0.02
            < 1e-6
    );
    let straight_reach = chain.reach(0);
    assert!((0.68..0.72).contains(&straight_reach), "{straight_reach}");
}

#[test]
fn arms_tree_matches_the_right_arm_chain_and_mirrors_it() {
    for spine in [false, true] {
        let tree = kyle_arms_tree(JointModel::Ball, spine);
        tree.validate().unwrap();
        assert_eq!(tree.joints.len(), if spine { 7 } else { 6 });
        let chain = kyle_right_arm(JointModel::Ball);
        let right = tree.effector_position(0);
        assert!(right.distance(chain.effector_position(0)) < 1e-6);
        let left = tree.effector_position(1);
        assert!(
            left.distance(right * Vec3::new(-1.0, 1.0, 1.0)) < 1e-6,
            "{left} {right}"
        );
    }
}

#[test]
fn random_targets_are_reproducible_and_within_reach() {
    let chain = kyle_right_arm(JointModel::Ball);
    let a = reachable_targets(&chain, 50, 7);
    let b = reachable_targets(&chain, 50, 7);
    assert_eq!(a, b);
    let shoulder = chain.joint_positions()[0];
    assert!(
        a.iter()
            .all(|t| t.distance(shoulder) <= chain.reach(0) + 1e-5)
    );
}
