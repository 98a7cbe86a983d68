//! Full-body humanoids in a whole Bevy frame (`-- humanoids`): `N` mannequins (Mixamo's
//! names, the skeleton in centimetres under a scaled armature, rest rotations far from
//! the identity), each an `IkHumanoid` with a head goal (position and rotation), two hand
//! goals moving along circles, and both feet grounded on a flat floor.
//!
//! As in `-- arms`, the app with the plugin and the same app without it run one frame
//! each in turn; the IK time is the median of the paired differences. Three worlds of
//! this size, one frame each in turn, push each other out of the caches, which a game's
//! one world does not: the full body is also timed with the apps in blocks of 30 frames. The variants split
//! it: the upper body alone (head and hands, no grounding), the grounded legs alone (no
//! goal for the upper body), and the ground casts' own time (summed inside the caster, a
//! plane: a physics engine's ray cast costs more).
//!
//! `--profile` runs only the full body's app with the plugin, many frames, for a profiler.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use bevy_app::prelude::*;
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use bevy_jacobian_ik::mannequin::{Scheme, spawn_mannequin};
use bevy_jacobian_ik::{
    GroundCast, GroundHit, HumanoidBone as B, IkGroundingPlugin, IkHumanoid, IkHumanoidGoal,
    IkStatus, KinematicsPlugin,
};
use bevy_math::{Dir3, Quat, Vec3};
use bevy_tasks::{ComputeTaskPool, TaskPoolBuilder};
use bevy_transform::components::Transform;
use bevy_transform::{TransformPlugin, TransformSystems};

use crate::arms::{flag, run_child, sizes, spread};

/// Nanoseconds spent inside the ground caster.
static CAST_NANOS: AtomicU64 = AtomicU64::new(0);

/// A flat floor at height 0, timed.
#[derive(SystemParam)]
struct Floor<'s> {
    _none: Local<'s, ()>,
}

impl GroundCast for Floor<'static> {
    fn cast(
        _caster: &mut Floor<'_>,
        _character: Entity,
        origin: Vec3,
        direction: Dir3,
        max_distance: f32,
    ) -> Option<GroundHit> {
        let start = Instant::now();
        let distance = origin.y / -direction.y;
        let hit =
            (direction.y < 0.0 && (0.0..=max_distance).contains(&distance)).then(|| GroundHit {
                point: origin + direction * distance,
                normal: Vec3::Y,
            });
        CAST_NANOS.fetch_add(start.elapsed().as_nanos() as u64, Ordering::Relaxed);
        hit
    }
}

/// Which goals each humanoid has.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Goals {
    /// Head, hands and grounded feet.
    Full,
    /// Head and hands.
    Upper,
    /// Grounded feet.
    Legs,
}

/// Each humanoid's goal targets and their paths' centres.
#[derive(Resource)]
struct Targets {
    goals: Vec<[(Entity, Vec3); 3]>,
    frame: u32,
}

/// Moves the hands along circles (3 mm a frame) and the head back and forth.
fn move_targets(mut targets: ResMut<Targets>, mut transforms: Query<&mut Transform>) {
    targets.frame += 1;
    let t = targets.frame as f32 / 60.0;
    for (index, goals) in targets.goals.iter().enumerate() {
        let phase = index as f32 * 0.37;
        let circle = |speed: f32| {
            let a = t * speed + phase;
            Vec3::new(a.cos(), a.sin(), 0.5 * a.cos()) * 0.08
        };
        let offsets = [
            Vec3::new(0.0, -0.02, 0.03 * (t * 2.0 + phase).sin()),
            circle(2.2),
            circle(-2.4),
        ];
        for ((entity, centre), offset) in goals.iter().zip(offsets) {
            if let Ok(mut transform) = transforms.get_mut(*entity) {
                transform.translation = *centre + offset;
            }
        }
    }
}

/// What turns the humanoids' joints.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Turns {
    /// `KinematicsPlugin`, reaching for the goals.
    Ik,
    /// Nothing.
    Still,
    /// A stand-in for an animation: a system that sets every joint's rotation every frame.
    Animated,
}

/// Every joint of every mannequin, with its rest rotation.
#[derive(Resource)]
struct Joints(Vec<(Entity, Quat)>);

/// Sways every joint about its rest rotation, a little more each frame.
fn animate(targets: Res<Targets>, joints: Res<Joints>, mut transforms: Query<&mut Transform>) {
    let t = targets.frame as f32 / 60.0;
    for (index, (joint, rest)) in joints.0.iter().enumerate() {
        if let Ok(mut transform) = transforms.get_mut(*joint) {
            transform.rotation = *rest * Quat::from_rotation_z(0.05 * (t + index as f32).sin());
        }
    }
}

/// `count` humanoids on a grid 2 m apart, their joints turned as `turns` says.
fn app(count: usize, goals: Goals, turns: Turns) -> App {
    let ik = turns == Turns::Ik;
    let mut app = App::new();
    app.add_plugins(TransformPlugin);
    if turns == Turns::Animated {
        app.add_systems(PostUpdate, animate.before(TransformSystems::Propagate));
    }
    if ik {
        app.add_plugins((
            KinematicsPlugin::default(),
            IkGroundingPlugin::<Floor>::default(),
        ));
    }
    let side = (count as f64).sqrt().ceil() as usize;
    let world = app.world_mut();
    let mut all = Vec::with_capacity(count);
    let mut joints = Vec::new();
    for i in 0..count {
        let origin = Vec3::new((i % side) as f32 * 2.0, 0.0, (i / side) as f32 * 2.0);
        let root = world.spawn(Transform::from_translation(origin)).id();
        let mannequin = spawn_mannequin(&mut world.commands(), root, Scheme::Mixamo);
        world.flush();
        for joint in &mannequin.joints {
            if let Some(transform) = world.get::<Transform>(*joint) {
                joints.push((*joint, transform.rotation));
            }
        }
        let head_rest = Quat::from_rotation_y(0.2);
        let targets = [
            (B::Head, Vec3::new(0.0, -0.03, 0.05)),
            (B::LeftHand, Vec3::new(-0.15, -0.2, 0.25)),
            (B::RightHand, Vec3::new(0.15, -0.2, 0.25)),
        ]
        .map(|(bone, offset)| {
            let centre = origin + mannequin.rest(bone) + offset;
            let target = world.spawn(Transform::from_translation(centre)).id();
            (target, centre)
        });
        if ik {
            let upper = goals != Goals::Legs;
            let goal = |index: usize| upper.then(|| IkHumanoidGoal::new(targets[index].0));
            world
                .entity_mut(targets[0].0)
                .insert(Transform::from_translation(targets[0].1).with_rotation(head_rest));
            world.entity_mut(root).insert(IkHumanoid {
                head: goal(0).map(|goal| goal.with_rotation(0.3)),
                left_hand: goal(1),
                right_hand: goal(2),
                grounding: goals != Goals::Upper,
                ..Default::default()
            });
        }
        all.push(targets);
    }
    app.insert_resource(Targets {
        goals: all,
        frame: 0,
    })
    .insert_resource(Joints(joints))
    .add_systems(Update, move_targets);
    app.finish();
    app.cleanup();
    app
}

/// The table, one child process per thread count, or with `--threads N` its rows.
pub fn run(args: &[String]) {
    let smoke = args.iter().any(|a| a == "--smoke");
    let sizes = sizes(args, "humanoids", &[1, 10], &[1, 100, 1_000]);
    let Some(threads) = flag(args, "--threads").and_then(|t| t.parse::<usize>().ok()) else {
        println!("## Full-body humanoids in a whole frame (`-- humanoids`)\n");
        println!(
            "N mannequins (Mixamo's names, centimetres under a scaled armature), each an `IkHumanoid` with a head goal (position and rotation) and two hand goals moving 3 mm a frame, both feet grounded on a flat floor. IK time: the median over the frames of the frame with the plugin minus the frame without it just after; per variant. In blocks: the same two apps run 30 frames each in turn instead of one (warm caches, as a game's one world runs), the median of the blocks' differences. Floor: the same for an app without the plugin whose system turns every joint every frame, as an animation does (what propagating a turned skeleton costs, IK or not). Casts: the time inside the ground caster (a plane), per frame. Residual: the largest of each humanoid's solves' errors, median and p95.\n"
        );
        println!(
            "| threads | humanoids | IK time, full body | the same in blocks of frames | per humanoid | floor: an animation's propagation | upper body alone | grounded legs alone | ground casts | frame without | iterations a solve a frame | residual median, p95 |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
        for threads in [1usize, 2] {
            let list = sizes
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(",");
            let args = vec![
                "humanoids".to_string(),
                "--threads".into(),
                threads.to_string(),
                "--humanoids".into(),
                list,
            ];
            run_child("humanoids", args, smoke, |stdout| print!("{stdout}"));
        }
        println!();
        return;
    };
    ComputeTaskPool::get_or_init(|| TaskPoolBuilder::new().num_threads(threads).build());
    if args.iter().any(|a| a == "--profile") {
        // Only the full body with the plugin (or with `--goals upper` or `legs`, that
        // variant), many frames, for a profiler.
        let goals = match flag(args, "--goals").map(String::as_str) {
            Some("upper") => Goals::Upper,
            Some("legs") => Goals::Legs,
            _ => Goals::Full,
        };
        for &count in &sizes {
            let mut app = app(count, goals, Turns::Ik);
            for _ in 0..(200_000 / count.max(1)).clamp(100, 20_000) {
                app.update();
            }
        }
        return;
    }
    for &count in &sizes {
        measure(threads, count, smoke);
    }
}

/// What [`time`] measured.
struct Timed {
    /// The IK time, median of the paired differences, seconds.
    ik: f64,
    /// The time inside the caster a frame, seconds.
    casts: f64,
    /// The frame without the plugin, median, seconds.
    bare: f64,
    /// The animated frame without the plugin minus the frame without, median, seconds.
    floor: f64,
    /// Every solve's error, every frame.
    errors: Vec<f64>,
    /// Iterations a solve a frame.
    iterations: f64,
}

/// The IK time of `goals` at `count` humanoids, and what goes with it.
fn time(count: usize, goals: Goals, smoke: bool) -> Timed {
    let mut with = app(count, goals, Turns::Ik);
    let mut without = app(count, goals, Turns::Still);
    let mut animated = app(count, goals, Turns::Animated);
    let mut floors = Vec::new();
    let (warm_up, frames) = if smoke {
        (5, 10)
    } else {
        (60, (20_000 / count.max(1)).clamp(100, 2_000))
    };
    let mut differences = Vec::new();
    let mut plain = Vec::new();
    let mut casts = Duration::ZERO;
    let mut errors = Vec::new();
    let mut iterations = 0u64;
    let mut statuses = with.world_mut().query::<&IkStatus>();
    for frame in 0..(warm_up + frames) {
        CAST_NANOS.store(0, Ordering::Relaxed);
        let [ik, bare, swayed] = [&mut with, &mut without, &mut animated].map(|app| {
            let start = Instant::now();
            app.update();
            start.elapsed().as_secs_f64()
        });
        let cast = CAST_NANOS.load(Ordering::Relaxed);
        if frame >= warm_up {
            differences.push(ik - bare);
            floors.push(swayed - bare);
            plain.push(bare);
            casts += Duration::from_nanos(cast);
            errors.extend(statuses.iter(with.world()).map(|s| f64::from(s.error)));
            iterations += statuses
                .iter(with.world())
                .map(|s| u64::from(s.iterations))
                .sum::<u64>();
        }
    }
    let solves = errors.len().max(1) as f64;
    Timed {
        ik: spread(&mut differences).0,
        casts: casts.as_secs_f64() / frames as f64,
        bare: spread(&mut plain).0,
        floor: spread(&mut floors).0,
        errors,
        iterations: iterations as f64 / solves,
    }
}

/// The full body's IK time with the apps run in blocks of frames instead of one frame
/// each in turn: each block starts with the caches of the app before it, and its later
/// frames run warm, as a game's one world does frame after frame. The median over the
/// rounds of (the median frame of a block with the plugin) minus (the median frame of
/// the block without it just after).
fn time_in_blocks(count: usize, smoke: bool) -> f64 {
    let mut with = app(count, Goals::Full, Turns::Ik);
    let mut without = app(count, Goals::Full, Turns::Still);
    let (rounds, block) = if smoke { (2, 5) } else { (9, 30) };
    let block_median = |app: &mut App| {
        let mut times: Vec<f64> = (0..block)
            .map(|_| {
                let start = Instant::now();
                app.update();
                start.elapsed().as_secs_f64()
            })
            .collect();
        spread(&mut times).0
    };
    for _ in 0..2 {
        block_median(&mut with);
        block_median(&mut without);
    }
    let mut differences: Vec<f64> = (0..rounds)
        .map(|_| block_median(&mut with) - block_median(&mut without))
        .collect();
    spread(&mut differences).0
}

fn measure(threads: usize, count: usize, smoke: bool) {
    let blocks = time_in_blocks(count, smoke);
    let mut full = time(count, Goals::Full, smoke);
    let upper = time(count, Goals::Upper, smoke);
    let legs = time(count, Goals::Legs, smoke);
    let (median, _, _) = spread(&mut full.errors);
    let p95 = full.errors[((full.errors.len() - 1) as f64 * 0.95).round() as usize];
    println!(
        "| {threads} | {count} | {:.3} ms | {:.3} ms | {:.1} µs | {:.3} ms | {:.3} ms | {:.3} ms | {:.3} ms | {:.3} ms | {:.2} | {:.3} mm, {:.3} mm |",
        full.ik * 1e3,
        blocks * 1e3,
        full.ik * 1e6 / count as f64,
        full.floor * 1e3,
        upper.ik * 1e3,
        legs.ik * 1e3,
        full.casts * 1e3,
        full.bare * 1e3,
        full.iterations,
        median * 1e3,
        p95 * 1e3,
    );
}
