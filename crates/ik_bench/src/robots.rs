//! Kyle robots on a grid, as the Bevy benchmarks with many robots spawn them.

use bevy_ecs::world::World;
use bevy_jacobian_ik::kyle::{KyleSkeleton, spawn_kyle_skeleton};
use bevy_transform::components::Transform;
use glam::Vec3;

/// Spawns robot `i` of a grid `side` robots wide, 2 m apart, with its skeleton: its
/// origin and its skeleton's joints.
pub fn spawn_robot(world: &mut World, i: usize, side: usize) -> (Vec3, KyleSkeleton) {
    let origin = Vec3::new((i % side) as f32 * 2.0, 0.0, (i / side) as f32 * 2.0);
    let robot = world.spawn(Transform::from_translation(origin)).id();
    let mut commands = world.commands();
    let skeleton = spawn_kyle_skeleton(&mut commands, robot);
    world.flush();
    (origin, skeleton)
}
