//! Scale in a whole Bevy frame: N robots in an `App` with `TransformPlugin`, each right
//! arm chasing its own target that moves a given distance a frame. The IK time is the
//! median frame of the app with `KinematicsPlugin` minus the median frame of the same
//! app without it, measured interleaved, so everything the IK costs counts: its
//! systems, their scheduling, and the propagation of the joints it moved.
//!
//! A third app, without the plugin, turns the same three arm joints of every robot a
//! little each frame by a plain system: its frame minus the plain one is what Bevy's
//! propagation of the turned arms costs whoever turns them, the part of the IK time no
//! IK can avoid.

use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_jacobian_ik::{IkState, IkStatus};
use bevy_tasks::{ComputeTaskPool, TaskPoolBuilder};
use bevy_transform::components::Transform;
use bevy_transform::{TransformPlugin, TransformSystems};
use glam::{Quat, Vec3};
use jacobian_ik::rigs::KYLE_RIGHT_ARM;

use crate::Options;
use crate::arms::{Arms, TurnedJoint, run_child};
use crate::harness::summarize;
use crate::robots::spawn_robot;

const START: Vec3 = Vec3::new(-0.45, 1.1, 0.25);
/// Radius of each target's circle, metres.
const RADIUS: f32 = 0.05;

/// The plugin as this version of the crate adds it.
fn add_ik(app: &mut App) {
    app.add_plugins(bevy_jacobian_ik::KinematicsPlugin::default());
}

/// Sets every [`TurnedJoint`]'s rotation to a small angle that changes every frame, as
/// the IK does when its targets move.
fn turn_arms(targets: Res<Targets>, mut joints: Query<&mut Transform, With<TurnedJoint>>) {
    let angle = 0.1 * (targets.frame as f32 * targets.speed).sin();
    for mut transform in &mut joints {
        transform.rotation = Quat::from_rotation_z(angle);
    }
}

/// Each target's start and phase; the frame number.
#[derive(Resource)]
struct Targets {
    targets: Vec<(Entity, Vec3, f32)>,
    /// Radians of the circle per frame.
    speed: f32,
    frame: u32,
}

/// Moves every target along its circle, `RADIUS * speed` metres a frame.
fn move_targets(mut targets: ResMut<Targets>, mut transforms: Query<&mut Transform>) {
    let targets = &mut *targets;
    targets.frame += 1;
    let angle = targets.frame as f32 * targets.speed;
    for (target, start, phase) in &targets.targets {
        if let Ok(mut transform) = transforms.get_mut(*target) {
            let wobble = Vec3::new((angle + phase).cos(), (angle + phase).sin(), 0.0) * RADIUS;
            transform.translation = *start + wobble;
        }
    }
}

/// The scene: `robots` Kyle robots on a grid, each with its right arm's target and, as
/// `arms` says, its chain or its turned joints.
fn app(robots: usize, speed: f32, arms: Arms) -> App {
    let mut app = App::new();
    app.add_plugins(TransformPlugin);
    match arms {
        Arms::Ik => add_ik(&mut app),
        Arms::Still => {}
        Arms::Turned => {
            app.add_systems(PostUpdate, turn_arms.before(TransformSystems::Propagate));
        }
    }
    let mut targets = Vec::with_capacity(robots);
    let side = (robots as f64).sqrt().ceil() as usize;
    let world = app.world_mut();
    for i in 0..robots {
        let (origin, skeleton) = spawn_robot(world, i, side);
        let phase = i as f32 * 0.7;
        let start = origin + START;
        let target = world
            .spawn(Transform::from_translation(
                start + Vec3::new(phase.cos(), phase.sin(), 0.0) * RADIUS,
            ))
            .id();
        targets.push((target, start, phase));
        match arms {
            Arms::Ik => {
                world.spawn(skeleton.right_arm_chain(target));
            }
            Arms::Still => {}
            Arms::Turned => {
                for name in KYLE_RIGHT_ARM {
                    let joint = skeleton.joint(name).expect("a Kyle arm joint");
                    world.entity_mut(joint).insert(TurnedJoint);
                }
            }
        }
    }
    app.insert_resource(Targets {
        targets,
        speed,
        frame: 0,
    })
    .add_systems(Update, move_targets);
    app
}

pub fn run(options: &Options, millimetres: f32) {
    let mode = format!("frame-{millimetres}");
    let Some(threads) = options.threads else {
        println!(
            "## A whole frame in Bevy: N robots, each right arm chasing a target {millimetres} mm a frame (`-- {mode}`)\n"
        );
        println!(
            "An `App` with `TransformPlugin`; the IK time is the median frame with `KinematicsPlugin` minus the median frame without it (interleaved frames of the apps), so scheduling and the propagation of the moved joints count. The propagation floor is the median frame of the same app without the plugin whose arm joints a plain system turns every frame, minus the frame without: what Bevy's propagation of the turned arms costs, whoever turns them. Tolerance 1 mm, Levenberg-Marquardt; `threads` is the size of Bevy's compute pool.\n"
        );
        println!(
            "| threads | chains | IK time per frame | of it, the propagation floor | frame with IK | frame without | frame with turned arms | iterations per chain per frame |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for threads in [1usize, 2] {
            let args = vec![mode.clone(), "--threads".into(), threads.to_string()];
            run_child("frame", args, options.smoke, |stdout| print!("{stdout}"));
        }
        println!();
        return;
    };
    ComputeTaskPool::get_or_init(|| TaskPoolBuilder::new().num_threads(threads).build());
    let sizes: &[usize] = if options.smoke {
        &[100]
    } else {
        &[1_000, 10_000]
    };
    for &robots in sizes {
        measure(threads, robots, millimetres, options.smoke);
    }
}

fn measure(threads: usize, robots: usize, millimetres: f32, smoke: bool) {
    let speed = millimetres * 1e-3 / RADIUS;
    let mut with = app(robots, speed, Arms::Ik);
    let mut without = app(robots, speed, Arms::Still);
    let mut turned = app(robots, speed, Arms::Turned);
    let (warm_up, frames) = if smoke { (5, 10) } else { (30, 150) };
    let mut times = (
        Vec::with_capacity(frames),
        Vec::with_capacity(frames),
        Vec::with_capacity(frames),
    );
    let mut iterations = 0u64;
    let mut statuses = with.world_mut().query::<&IkStatus>();
    for frame in 0..(warm_up + frames) {
        let start = Instant::now();
        with.update();
        let ik = start.elapsed().as_secs_f64();
        let start = Instant::now();
        without.update();
        let plain = start.elapsed().as_secs_f64();
        let start = Instant::now();
        turned.update();
        let turning = start.elapsed().as_secs_f64();
        if frame >= warm_up {
            times.0.push(ik);
            times.1.push(plain);
            times.2.push(turning);
            iterations += statuses
                .iter(with.world())
                .map(|s| u64::from(s.iterations))
                .sum::<u64>();
        }
    }
    let converged = statuses
        .iter(with.world())
        .filter(|s| s.state == IkState::Converged)
        .count();
    assert!(
        converged * 100 >= robots * 99,
        "{converged} of {robots} chains on target"
    );
    let (with, without, turned) = (
        summarize(&mut times.0),
        summarize(&mut times.1),
        summarize(&mut times.2),
    );
    println!(
        "| {threads} | {robots} | {:.3} ms | {:.3} ms | {:.3} ms ({:.3}-{:.3}) | {:.3} ms ({:.3}-{:.3}) | {:.3} ms ({:.3}-{:.3}) | {:.2} |",
        (with.median - without.median) * 1e3,
        (turned.median - without.median) * 1e3,
        with.median * 1e3,
        with.p10 * 1e3,
        with.p90 * 1e3,
        without.median * 1e3,
        without.p10 * 1e3,
        without.p90 * 1e3,
        turned.median * 1e3,
        turned.p10 * 1e3,
        turned.p90 * 1e3,
        iterations as f64 / (frames * robots) as f64,
    );
}
