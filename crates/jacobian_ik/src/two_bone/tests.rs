//! The unit tests of the two-bone limb's helpers: soft reach, the angles as unit
//! complex numbers, the affine inverse, frame rotations and the law of cosines.

use core::f32::consts::PI;

use glam::{Affine3A, Quat, Vec3, Vec3A};

use super::geometry::{Bend, Inverse};
use super::reach::soft_reach;
use super::turns::{frame_rotation, half_angle, signed_angle, unit};

#[test]
fn soft_reach_is_smooth_monotone_and_short_of_the_reach() {
    let (reach, soft) = (2.0, 0.1);
    let ds = (1.0 - soft) * reach;
    assert_eq!(soft_reach(1.0, reach, soft), 1.0);
    assert_eq!(soft_reach(3.0, reach, 0.0), reach);
    // The slope on either side of ds is 1.
    let h = 1e-3;
    let left = (soft_reach(ds, reach, soft) - soft_reach(ds - h, reach, soft)) / h;
    let right = (soft_reach(ds + h, reach, soft) - soft_reach(ds, reach, soft)) / h;
    assert!(
        (left - 1.0).abs() < 1e-3 && (right - 1.0).abs() < 0.01,
        "{left} {right}"
    );
    let mut previous = 0.0;
    for i in 0..=4000 {
        let reached = soft_reach(i as f32 * 1e-3, reach, soft);
        assert!(reached >= previous && reached < reach, "{i}: {reached}");
        previous = reached;
    }
    assert!(reach - soft_reach(1e20, reach, soft) < 1e-6);
}

#[test]
fn opposite_directions_turn_the_positive_way() {
    let (x, z) = (Vec3A::X, Vec3A::Z);
    assert_eq!(signed_angle(x, -x, z), PI);
    assert_eq!(signed_angle(x, Vec3A::new(-1.0, -1e-7, 0.0), z), PI);
    assert!((signed_angle(x, Vec3A::Y, z) - PI / 2.0).abs() < 1e-6);
    assert!((signed_angle(x, -Vec3A::Y, z) + PI / 2.0).abs() < 1e-6);
}

#[test]
fn half_angles_without_trigonometry() {
    for i in -999..=999 {
        let angle = i as f32 * PI / 1000.0;
        let (cos, sin) = unit(angle.cos(), angle.sin());
        let (c, s) = half_angle(cos, sin);
        let half = angle / 2.0;
        assert!(
            (c - half.cos()).abs() < 2e-7 && (s - half.sin()).abs() < 2e-7,
            "{angle}: {c} {s}"
        );
        assert!(c >= 0.0 && (c * c + s * s - 1.0).abs() < 3e-7);
    }
    // Half a turn is taken the positive way.
    assert_eq!(half_angle(-1.0, 0.0), (0.0, 1.0));
    assert_eq!(half_angle(-1.0, -0.0), (0.0, 1.0));
    // Small angles keep their precision.
    assert_eq!(half_angle(1.0, 1e-20), (1.0, 5e-21));
    // Scaled, tiny and huge vectors give the same unit direction; zero gives (1, 0).
    for scale in [1e-30, 1.0, 3e25] {
        let (cos, sin) = unit(3.0 * scale, -4.0 * scale);
        assert!(
            (cos - 0.6).abs() < 1e-7 && (sin + 0.8).abs() < 1e-7,
            "{scale}"
        );
    }
    assert_eq!(unit(0.0, 0.0), (1.0, 0.0));
}

#[test]
fn points_map_back_through_the_inverse() {
    let map = Affine3A::from_scale_rotation_translation(
        Vec3::new(0.5, -1.7, 1.1),
        Quat::from_rotation_y(0.7),
        Vec3::new(1.0, -2.0, 3.0),
    );
    let point = Vec3A::new(0.3, 0.4, -2.0);
    let back = Inverse::of(&map).point(map.transform_point3a(point));
    assert!(back.distance(point) < 1e-6, "{back}");
    assert!(
        back.distance(
            map.inverse()
                .transform_point3a(map.transform_point3a(point))
        ) < 1e-6
    );
}

#[test]
fn frames_turn_onto_frames_near_and_beyond_a_third_of_a_turn() {
    let from = [Vec3A::new(0.6, 0.8, 0.0), Vec3A::new(-0.8, 0.6, 0.0)];
    for angle in [0.0, 0.3, 2.0, 2.1, 3.0, PI] {
        for axis in [Vec3::X, Vec3::new(1.0, -2.0, 0.5).normalize()] {
            let rotation = Quat::from_axis_angle(axis, angle);
            let to = from.map(|v| rotation * v);
            let found = frame_rotation(from, to).normalize();
            assert!(
                found.dot(rotation).abs() > 1.0 - 1e-6,
                "{angle} about {axis}: {found} for {rotation}"
            );
        }
    }
}

#[test]
fn the_law_of_cosines_for_a_bend_across_the_bones() {
    // Bones of 3 and 2 across the axis: the textbook triangle.
    let bend = Bend {
        height: 0.0,
        radius: 2.0,
        offset: 3.0,
        current: (0.0, 1.0),
    };
    assert_eq!(bend.range(), (1.0, 5.0));
    // d^2 = 13 = 3^2 + 2^2: a right angle between the bones; 19 = 13 + 3 * 2 for
    // 120 degrees.
    assert!((bend.angle(13f32.sqrt()) - PI / 2.0).abs() < 1e-5);
    assert!((bend.angle(19f32.sqrt()) - 2.0 * PI / 3.0).abs() < 1e-5);
    // Clamped to the range: straight and folded.
    assert!((bend.angle(6.0) - PI).abs() < 1e-6);
    assert_eq!(bend.angle(0.5), 0.0);
}
