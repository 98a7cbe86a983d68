//! Helpers shared by the integration tests (each test file is a crate of its own and
//! uses only some of them).

use glam::{Quat, Vec3};
use jacobian_ik::Method;
use jacobian_ik::rigs::SplitMix64;

/// Every method by a short name, with the parameters the README recommends: the
/// coursework's fixed transpose first, then the ones that choose their own steps.
#[allow(dead_code)]
pub const METHODS: [(&str, Method); 6] = [
    ("transpose", Method::COURSEWORK_TRANSPOSE),
    ("adaptive transpose", Method::AdaptiveTranspose),
    ("pseudo-inverse", Method::PSEUDO_INVERSE),
    ("DLS", Method::COURSEWORK_DLS),
    ("LM", Method::LEVENBERG_MARQUARDT),
    ("SDLS", Method::SDLS),
];

/// A random rotation of at most `range` radians.
#[allow(dead_code)]
pub fn random_turn(random: &mut SplitMix64, range: f32) -> Quat {
    let axis = Vec3::new(
        random.range(-1.0, 1.0),
        random.range(-1.0, 1.0),
        random.range(-1.0, 1.0),
    )
    .normalize_or(Vec3::X);
    Quat::from_axis_angle(axis, random.range(0.0, range))
}
