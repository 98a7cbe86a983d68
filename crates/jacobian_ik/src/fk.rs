//! Forward kinematics angles: per-joint X/Y/Z angles in degrees, as the CAV coursework's
//! window typed them.

use glam::{EulerRot, Quat, Vec3};

/// The local rotation for X, Y, Z angles in degrees: three quaternions about the
/// canonical axes combined as `qz * qy * qx`, so X is applied first.
///
/// ```
/// use glam::{Quat, Vec3};
/// use jacobian_ik::fk::rotation_from_angles;
///
/// let q = rotation_from_angles(Vec3::new(90.0, 0.0, 0.0));
/// assert!(q.abs_diff_eq(Quat::from_rotation_x(core::f32::consts::FRAC_PI_2), 1e-6));
/// ```
pub fn rotation_from_angles(degrees: Vec3) -> Quat {
    // Whole turns first: the remainder is exact in `f32`, while radians of a large angle
    // are not (1e9 degrees would turn by -109.8 instead of 280).
    let radians = |degrees: f32| (degrees % 360.0).to_radians();
    let qx = Quat::from_rotation_x(radians(degrees.x));
    let qy = Quat::from_rotation_y(radians(degrees.y));
    let qz = Quat::from_rotation_z(radians(degrees.z));
    qz * qy * qx
}

/// The X, Y, Z angles in degrees that [`rotation_from_angles`] turns into `rotation`
/// (Y in [-90, 90], X and Z in (-180, 180]), so a window can show a joint's current
/// pose without moving it.
pub fn angles_from_rotation(rotation: Quat) -> Vec3 {
    // glam's ZYX order is intrinsic Z, then Y, then X: exactly qz * qy * qx.
    let (z, y, x) = rotation.normalize().to_euler(EulerRot::ZYX);
    // `+ 0.0` turns -0 into 0, which a window would otherwise print as "-0".
    Vec3::new(x.to_degrees(), y.to_degrees(), z.to_degrees()) + Vec3::ZERO
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_z_times_y_times_x() {
        let angles = Vec3::new(30.0, 45.0, 60.0);
        let q = rotation_from_angles(angles);
        // Applying X first: rotate (1, 0, 0) about X (no change), then Y, then Z.
        let v = Vec3::X;
        let by_hand = Quat::from_rotation_z(60f32.to_radians())
            * (Quat::from_rotation_y(45f32.to_radians())
                * (Quat::from_rotation_x(30f32.to_radians()) * v));
        assert!((q * v).distance(by_hand) < 1e-6);
        // And it differs from the opposite order.
        let xyz = Quat::from_rotation_x(30f32.to_radians())
            * Quat::from_rotation_y(45f32.to_radians())
            * Quat::from_rotation_z(60f32.to_radians());
        assert!((xyz * Vec3::Y).distance(q * Vec3::Y) > 0.1);
    }

    #[test]
    fn large_angles_turn_by_their_remainder_of_whole_turns() {
        for (large, small) in [
            (1e9, 280.0),
            (-1e9, -280.0),
            (3600.5, 0.5),
            (1e20, 1e20 % 360.0),
            (720.0 + 45.0, 45.0),
        ] {
            for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
                let q = rotation_from_angles(axis * large);
                let expected = rotation_from_angles(axis * small);
                assert!(
                    q.abs_diff_eq(expected, 1e-6) || q.abs_diff_eq(-expected, 1e-6),
                    "{large} degrees about {axis}: {q} instead of {expected}"
                );
            }
        }
    }

    #[test]
    fn angles_round_trip() {
        for angles in [
            Vec3::new(10.0, -20.0, 30.0),
            Vec3::new(-170.0, 80.0, 5.0),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(45.0, 0.0, -120.0),
        ] {
            let back = angles_from_rotation(rotation_from_angles(angles));
            assert!(
                (back - angles).abs().max_element() < 1e-3,
                "{angles} -> {back}"
            );
        }
    }
}
