//! What a game pays for many chains: `N` bare three-joint arms in a whole Bevy frame
//! (`-- arms`).
//!
//! Each arm is a root entity with a shoulder, an elbow and a wrist under it and a
//! fingertip below the wrist (five entities), a target entity of its own and its
//! `IkChain` on an entity of its own. The targets move smoothly along circles inside the
//! reach, about 4.5 mm a frame. Three apps with `TransformPlugin` run interleaved, one
//! frame each in turn:
//! - **with IK**: `KinematicsPlugin` turns the arms towards the targets;
//! - **without**: the same world, nothing turns the arms;
//! - **turned**: a plain system sets the three joints' rotations every frame.
//!
//! The IK time is the median over the frames of the frame with IK minus the frame
//! without that ran just after it (a pair shares the machine's state, so this is
//! steadier than the difference of the medians): everything the plugin costs counts,
//! its systems, their scheduling and the propagation of what they wrote. The floor is
//! the same of the turned frame: what Bevy's propagation of three turned joints an arm
//! costs, whoever turns them.
//!
//! The residual is the distance from each fingertip's `GlobalTransform` to its target's
//! after the frame (what is drawn), over every arm and measured frame.
//!
//! `--profile` runs only the app with the plugin, many frames (or `--frames N`), for a
//! profiler.
//!
//! This file uses only the public API that the plugin has had since its first release
//! (`KinematicsPlugin`, `IkChain::new`, `IkStatus`), so the same file builds as a binary
//! of its own beside an older commit's bench (`crates/ik_bench/before.sh`) and the two
//! are measured side by side.

use std::process::Command;
use std::time::Instant;

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_jacobian_ik::{IkChain, IkStatus, KinematicsPlugin};
use bevy_tasks::{ComputeTaskPool, TaskPoolBuilder};
use bevy_transform::components::{GlobalTransform, Transform};
use bevy_transform::{TransformPlugin, TransformSystems};
use glam::{Quat, Vec3};

/// Bone lengths: upper arm, forearm, hand (to the fingertip), metres.
const BONES: [f32; 3] = [0.3, 0.25, 0.08];
/// Centre of each target's circle, from the arm's root.
const CENTRE: Vec3 = Vec3::new(0.25, -0.3, 0.15);
/// Radius of each target's circle, metres.
const RADIUS: f32 = 0.06;
/// How far a target moves a frame, metres.
const STEP: f32 = 0.0045;

/// What turns the arms (here and in `frame`'s robots).
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Arms {
    /// `KinematicsPlugin`, reaching for the targets.
    Ik,
    /// Nothing: the arms stay put.
    Still,
    /// A plain system that sets each joint's rotation every frame.
    Turned,
}

/// A joint that the plain system of [`Arms::Turned`] turns ([`turn_joints`] here).
#[derive(Component)]
pub(crate) struct TurnedJoint;

/// Each arm's target, circle centre, phase and fingertip; the frame number.
#[derive(Resource)]
struct Scene {
    arms: Vec<Arm>,
    frame: u32,
}

struct Arm {
    joints: [Entity; 3],
    target: Entity,
    centre: Vec3,
    phase: f32,
    fingertip: Entity,
}

/// Moves every target `STEP` along its circle.
fn move_targets(mut scene: ResMut<Scene>, mut transforms: Query<&mut Transform>) {
    let scene = &mut *scene;
    scene.frame += 1;
    let angle = scene.frame as f32 * STEP / RADIUS;
    for arm in &scene.arms {
        if let Ok(mut transform) = transforms.get_mut(arm.target) {
            let turn = angle + arm.phase;
            transform.translation =
                arm.centre + Vec3::new(turn.cos(), turn.sin(), 0.5 * turn.cos()) * RADIUS;
        }
    }
}

/// Sets every [`TurnedJoint`]'s rotation to an angle that changes every frame, about as
/// much as the IK turns the joints when its targets move.
fn turn_joints(scene: Res<Scene>, mut joints: Query<&mut Transform, With<TurnedJoint>>) {
    let angle = 0.3 + 0.1 * (scene.frame as f32 * STEP / RADIUS).sin();
    for mut transform in &mut joints {
        transform.rotation = Quat::from_rotation_z(angle);
    }
}

/// The scene: `count` arms on a grid, each with its target and, as `arms` says, its
/// chain or its turned joints.
fn app(count: usize, arms: Arms) -> App {
    let mut app = scene(count, arms);
    if arms == Arms::Ik {
        spawn_chains(app.world_mut());
    }
    app
}

/// An `IkChain` for every arm of the scene.
fn spawn_chains(world: &mut World) {
    let chains: Vec<IkChain> = world
        .resource::<Scene>()
        .arms
        .iter()
        .map(|arm| IkChain::new(arm.joints, arm.fingertip, arm.target))
        .collect();
    world.spawn_batch(chains);
}

/// [`app`] without the chains.
fn scene(count: usize, arms: Arms) -> App {
    let mut app = App::new();
    app.add_plugins(TransformPlugin);
    match arms {
        Arms::Ik => {
            app.add_plugins(KinematicsPlugin::default());
        }
        Arms::Still => {}
        Arms::Turned => {
            app.add_systems(PostUpdate, turn_joints.before(TransformSystems::Propagate));
        }
    }
    let side = (count as f64).sqrt().ceil() as usize;
    let world = app.world_mut();
    let mut scene = Vec::with_capacity(count);
    for i in 0..count {
        let origin = Vec3::new((i % side) as f32, 1.5, (i / side) as f32);
        let root = world.spawn(Transform::from_translation(origin)).id();
        let shoulder = world.spawn((Transform::IDENTITY, ChildOf(root))).id();
        let elbow = world
            .spawn((Transform::from_xyz(0.0, -BONES[0], 0.0), ChildOf(shoulder)))
            .id();
        let wrist = world
            .spawn((Transform::from_xyz(0.0, -BONES[1], 0.0), ChildOf(elbow)))
            .id();
        let fingertip = world
            .spawn((Transform::from_xyz(0.0, -BONES[2], 0.0), ChildOf(wrist)))
            .id();
        let phase = i as f32 * 0.7;
        let centre = origin + CENTRE;
        let start = centre + Vec3::new(phase.cos(), phase.sin(), 0.5 * phase.cos()) * RADIUS;
        let target = world.spawn(Transform::from_translation(start)).id();
        if arms == Arms::Turned {
            for joint in [shoulder, elbow, wrist] {
                world.entity_mut(joint).insert(TurnedJoint);
            }
        }
        scene.push(Arm {
            joints: [shoulder, elbow, wrist],
            target,
            centre,
            phase,
            fingertip,
        });
    }
    app.insert_resource(Scene {
        arms: scene,
        frame: 0,
    })
    .add_systems(Update, move_targets);
    app.finish();
    app.cleanup();
    app
}

/// Median, 10th and 90th percentiles of `samples` (sorted in place).
pub(crate) fn spread(samples: &mut [f64]) -> (f64, f64, f64) {
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.1), at(0.9))
}

/// The value after `flag` in `args`.
pub(crate) fn flag<'a>(args: &'a [String], flag: &str) -> Option<&'a String> {
    args.iter()
        .position(|a| a == flag)
        .and_then(|i| args.get(i + 1))
}

/// The sizes `--{name}` lists (`1,1000`), or `smoke`'s or `full`'s without it.
pub(crate) fn sizes(args: &[String], name: &str, smoke: &[usize], full: &[usize]) -> Vec<usize> {
    match flag(args, &format!("--{name}")) {
        Some(list) => list.split(',').filter_map(|n| n.parse().ok()).collect(),
        None if args.iter().any(|a| a == "--smoke") => smoke.to_vec(),
        None => full.to_vec(),
    }
}

/// The table, one child process per thread count (a compute pool is set once per
/// process), or with `--threads N` the rows of that count.
pub fn run(args: &[String]) {
    let value = |name: &str| flag(args, name);
    let smoke = args.iter().any(|a| a == "--smoke");
    let sizes = sizes(args, "arms", &[1, 100], &[1, 100, 1_000, 10_000]);
    let Some(threads) = value("--threads").and_then(|t| t.parse::<usize>().ok()) else {
        println!("## What a game pays: bare three-joint arms in a whole frame (`-- arms`)\n");
        println!(
            "N arms, each a root with shoulder, elbow and wrist joints and a fingertip (5 entities), a target of its own moving {} mm a frame inside the reach, and its `IkChain` on an entity of its own; default settings. The apps (with the plugin, without it, with a plain system turning the same joints) run one frame each in turn. IK time: the median over the frames of the frame with the plugin minus the frame without just after it; floor: the same of the turned frame (the propagation of three turned joints an arm, whoever turns them). Residual: fingertip to target after the frame, over every arm and frame. Frame times are medians (10th-90th percentile).\n",
            STEP * 1e3
        );
        println!(
            "| threads | arms | IK time | floor | frame with IK | frame without | frame turned | iterations per arm per frame | residual median | residual p95 |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|");
        let mut spawns = Vec::new();
        for threads in [1usize, 2] {
            // Under `ik_bench`, the mode comes first; as a binary of its own, it is not
            // there (and ignored where it is).
            let mut args = vec!["arms".to_string(), "--threads".into(), threads.to_string()];
            args.push("--arms".into());
            args.push(
                sizes
                    .iter()
                    .map(usize::to_string)
                    .collect::<Vec<_>>()
                    .join(","),
            );
            run_child("arms", args, smoke, |stdout| {
                for line in stdout.lines() {
                    match line.strip_prefix(SPAWN_ROW) {
                        Some(row) => spawns.push(row.to_string()),
                        None => println!("{line}"),
                    }
                }
            });
        }
        println!();
        println!(
            "Spawning: {SPAWNED} `IkChain`s spawned at once on arms that stand ready (as a game spawns its characters' IK), in the frame they are spawned and the next ones; the same frames of the app without them beside. Times of the spawn and the frame together.\n"
        );
        println!(
            "| threads | chains spawned | spawn and first frame | worst of the first 5 frames | later frames (median) | frame without (median) |"
        );
        println!("|---|---|---|---|---|---|");
        for row in spawns {
            println!("{row}");
        }
        println!();
        return;
    };
    ComputeTaskPool::get_or_init(|| TaskPoolBuilder::new().num_threads(threads).build());
    if args.iter().any(|a| a == "--profile") {
        // Only the app with the plugin, for a profiler: no other app, no measures; as
        // many frames as `--frames` says, or some 2,000,000 arm-frames.
        let frames = value("--frames").and_then(|frames| frames.parse::<usize>().ok());
        for &count in &sizes {
            let mut app = app(count, Arms::Ik);
            for _ in 0..frames.unwrap_or((2_000_000 / count.max(1)).clamp(100, 20_000)) {
                app.update();
            }
        }
        return;
    }
    for &count in &sizes {
        measure(threads, count, smoke);
    }
    spawning(threads, if smoke { 100 } else { SPAWNED });
}

/// Runs this program again as the `name` child with `args` (and `--smoke` if `smoke`),
/// gives its standard output to `stdout`, then, if the child failed, prints its error
/// output and exits. (The other benchmarks that measure in children use it from here:
/// this file builds as a binary of its own too.)
pub(crate) fn run_child(name: &str, mut args: Vec<String>, smoke: bool, stdout: impl FnOnce(&str)) {
    if smoke {
        args.push("--smoke".into());
    }
    let exe = std::env::current_exe().expect("own path");
    let output = Command::new(&exe)
        .args(&args)
        .output()
        .unwrap_or_else(|error| panic!("run the {name} child: {error:?}"));
    stdout(&String::from_utf8_lossy(&output.stdout));
    if !output.status.success() {
        eprintln!(
            "{name} child failed: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        std::process::exit(1);
    }
}

/// Chains spawned at once by the spawning rows.
const SPAWNED: usize = 2_000;
/// How a child marks its spawning rows.
const SPAWN_ROW: &str = "spawn";

/// Spawns `count` chains at once on arms that stand ready, and times the frames that
/// follow against the app without chains.
fn spawning(threads: usize, count: usize) {
    let mut rounds = Vec::new();
    for _ in 0..5 {
        let mut with = scene(count, Arms::Ik);
        let mut without = scene(count, Arms::Still);
        for _ in 0..20 {
            with.update();
            without.update();
        }
        let mut frames = Vec::new();
        let mut plain = Vec::new();
        for frame in 0..30 {
            let start = Instant::now();
            if frame == 0 {
                spawn_chains(with.world_mut());
            }
            with.update();
            frames.push(start.elapsed().as_secs_f64());
            let start = Instant::now();
            without.update();
            plain.push(start.elapsed().as_secs_f64());
        }
        rounds.push((frames, plain));
    }
    // Each figure is the median of five fresh apps.
    let median = |mut values: Vec<f64>| spread(&mut values).0;
    let first = median(rounds.iter().map(|(f, _)| f[0]).collect());
    let worst = median(
        rounds
            .iter()
            .map(|(f, _)| f[..5].iter().copied().fold(0.0, f64::max))
            .collect(),
    );
    let later = median(
        rounds
            .iter()
            .map(|(f, _)| median(f[5..].to_vec()))
            .collect(),
    );
    let plain = median(rounds.iter().map(|(_, p)| median(p.clone())).collect());
    println!(
        "{SPAWN_ROW}| {threads} | {count} | {:.2} ms | {:.2} ms | {:.3} ms | {:.3} ms |",
        first * 1e3,
        worst * 1e3,
        later * 1e3,
        plain * 1e3
    );
}

fn measure(threads: usize, count: usize, smoke: bool) {
    let mut apps = [
        app(count, Arms::Ik),
        app(count, Arms::Still),
        app(count, Arms::Turned),
    ];
    // Enough frames for a steady median of a small world, as many as fit a few seconds.
    let (warm_up, frames) = if smoke {
        (5, 10)
    } else {
        (60, (200_000 / count.max(1)).clamp(150, 20_000))
    };
    let mut times: [Vec<f64>; 3] = Default::default();
    let mut iterations = 0u64;
    let mut residuals = Vec::new();
    let mut statuses = apps[0].world_mut().query::<&IkStatus>();
    for frame in 0..(warm_up + frames) {
        for (app, times) in apps.iter_mut().zip(&mut times) {
            let start = Instant::now();
            app.update();
            let elapsed = start.elapsed().as_secs_f64();
            if frame >= warm_up {
                times.push(elapsed);
            }
        }
        if frame >= warm_up {
            let world = apps[0].world();
            iterations += statuses
                .iter(world)
                .map(|s| u64::from(s.iterations))
                .sum::<u64>();
            let scene = world.resource::<Scene>();
            residuals.extend(scene.arms.iter().map(|arm| {
                let at = |entity| {
                    world
                        .get::<GlobalTransform>(entity)
                        .map(GlobalTransform::translation)
                };
                match (at(arm.fingertip), at(arm.target)) {
                    (Some(tip), Some(target)) => f64::from(tip.distance(target)),
                    _ => f64::INFINITY,
                }
            }));
        }
    }
    // Frame by frame, the apps ran one after the other: a pair shares the machine's
    // state (a core's clock, a pool thread asleep or awake), so the median of the
    // pairs' differences is steadier than the difference of the medians.
    let paired = |a: &[f64], b: &[f64]| {
        let mut differences: Vec<f64> = a.iter().zip(b).map(|(a, b)| a - b).collect();
        spread(&mut differences).0
    };
    let ik = paired(&times[0], &times[1]);
    let floor = paired(&times[2], &times[1]);
    let [with, without, turned] = times.each_mut().map(|t| spread(t));
    let (residual, _, _) = spread(&mut residuals);
    let p95 = residuals[((residuals.len() - 1) as f64 * 0.95).round() as usize];
    let ms = |(median, p10, p90): (f64, f64, f64)| {
        format!("{:.3} ms ({:.3}-{:.3})", median * 1e3, p10 * 1e3, p90 * 1e3)
    };
    println!(
        "| {threads} | {count} | {:.4} ms | {:.4} ms | {} | {} | {} | {:.2} | {:.3} mm | {:.3} mm |",
        ik * 1e3,
        floor * 1e3,
        ms(with),
        ms(without),
        ms(turned),
        iterations as f64 / (frames * count) as f64,
        residual * 1e3,
        p95 * 1e3,
    );
}

/// As a binary of its own (see the module docs).
#[allow(dead_code)]
fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    run(&args);
}
