//! The ground the grounding tests stand on: a ground of known heights and normals (a ray
//! cast written for the tests, as a physics engine's would be plugged in), and the
//! robot's legs as chains reaching for the targets the grounding moves.
#![allow(dead_code)]

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_jacobian_ik::kyle::KyleSkeleton;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{GroundCast, GroundHit, IkFoot};

/// The ground: `height` under each point, with the plane's `normal` (a step is two
/// levels, a slope one tilted plane through the origin).
#[derive(Resource, Clone, Copy)]
pub enum Terrain {
    /// Ground at `right` under x < 0 (the robot's right foot), at `left` elsewhere.
    Step { right: f32, left: f32 },
    /// The plane through (0, `height`, 0) with this normal.
    Slope { height: f32, normal: Vec3 },
    /// Ground at 0 under z < `z`, at `height` from there on (a ledge across the way).
    Ledge { z: f32, height: f32 },
}

impl Terrain {
    /// The ground under `origin` along `direction` (straight down here), within `max`.
    pub fn hit(&self, origin: Vec3, direction: Dir3, max: f32) -> Option<GroundHit> {
        let (point_on, normal) = match *self {
            Terrain::Step { right, left } => {
                let height = if origin.x < 0.0 { right } else { left };
                (Vec3::new(0.0, height, 0.0), Vec3::Y)
            }
            Terrain::Slope { height, normal } => (Vec3::new(0.0, height, 0.0), normal.normalize()),
            Terrain::Ledge { z, height } => {
                let height = if origin.z < z { 0.0 } else { height };
                (Vec3::new(0.0, height, 0.0), Vec3::Y)
            }
        };
        let along = direction.dot(normal);
        if along.abs() < 1e-6 {
            return None;
        }
        let distance = (point_on - origin).dot(normal) / along;
        (0.0..=max).contains(&distance).then(|| GroundHit {
            point: origin + direction * distance,
            normal,
        })
    }

    /// The height of the ground under (x, z).
    pub fn height(&self, x: f32, z: f32) -> f32 {
        self.hit(Vec3::new(x, 100.0, z), Dir3::NEG_Y, 1000.0)
            .unwrap()
            .point
            .y
    }
}

#[derive(SystemParam)]
pub struct TestGround<'w> {
    terrain: Res<'w, Terrain>,
}

impl GroundCast for TestGround<'static> {
    fn cast(
        caster: &mut TestGround<'_>,
        _character: Entity,
        origin: Vec3,
        direction: Dir3,
        max_distance: f32,
    ) -> Option<GroundHit> {
        caster.terrain.hit(origin, direction, max_distance)
    }
}

/// The ankle's height above the sole in the rest pose (the skeleton table's).
pub const ANKLE: f32 = 0.11;

/// The robot's feet: each leg a chain (thigh, knee, ankle; the sole reaching for a target
/// of its own with the ground's tilt; the knee a hinge that bends forward), set up
/// further by `leg`; right, then left.
pub fn leg_feet(
    world: &mut World,
    skeleton: &KyleSkeleton,
    leg: impl Fn(IkChain) -> IkChain,
) -> [IkFoot; 2] {
    ["Right", "Left"].map(|side| {
        let joint = |part: &str| skeleton.joint(&format!("{side}_{part}_Joint_01")).unwrap();
        let (thigh, knee, ankle) = (joint("Thigh"), joint("Knee"), joint("Ankle"));
        let target = world.spawn(Transform::default()).id();
        // The knee bends forward only, about its X axis.
        world.entity_mut(knee).insert((
            IkJoint::new(IkJointModel::Hinge { axis: Vec3::X }),
            IkJointLimits::hinge(0.0, 2.4),
        ));
        let sole = Vec3::new(0.0, -ANKLE, 0.0);
        let chain = IkChain::new(vec![thigh, knee, ankle], ankle, target)
            .with_effector_offset(sole)
            .with_orientation(IkOrientation::MatchTarget { weight: 0.5 })
            .with_iterations(60)
            .with_joint_model(IkJointModel::Ball);
        let leg = world.spawn(leg(chain)).id();
        IkFoot {
            leg,
            ankle,
            target,
            sole,
        }
    })
}
