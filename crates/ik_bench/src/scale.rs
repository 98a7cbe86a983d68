//! Scale in Bevy: N robots, each right arm chasing its own moving target, solved by the
//! plugin's systems. Time per frame of the IK systems, chains per second, thread
//! scaling, and heap allocations per frame (a counting allocator).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use bevy_app::App;
use bevy_ecs::schedule::{ExecutorKind, ScheduleLabel};
use bevy_jacobian_ik::{IkState, IkStatus, KinematicsPlugin};
use bevy_tasks::{ComputeTaskPool, TaskPoolBuilder};
use bevy_transform::components::Transform;
use glam::Vec3;

use crate::Options;
use crate::arms::run_child;
use crate::harness::{fit_exponent, summarize};
use crate::robots::spawn_robot;

struct Counting;

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The schedule that holds the plugin's systems and nothing else, so a run of it is the
/// time of the IK systems alone.
#[derive(ScheduleLabel, Debug, Clone, PartialEq, Eq, Hash)]
struct Ik;

const START: Vec3 = Vec3::new(-0.45, 1.1, 0.25);
const LEFT_START: Vec3 = Vec3::new(0.4, 1.2, 0.3);

/// What each robot solves: its right arm as an `IkChain`, or both hands on the shared
/// ribs as an `IkTree`.
#[derive(Clone, Copy, PartialEq)]
pub enum Kind {
    Chains,
    Trees,
}

impl Kind {
    fn mode(self) -> &'static str {
        match self {
            Kind::Chains => "scale",
            Kind::Trees => "scale-trees",
        }
    }
}

pub fn run(options: &Options, kind: Kind) {
    let Some(threads) = options.threads else {
        // A compute pool is set once per process: measure each thread count in a child.
        match kind {
            Kind::Chains => {
                println!(
                    "## Scale in Bevy: N robots, each right arm chasing its own moving target\n"
                );
                println!(
                    "Time of the plugin's IK systems per frame (all of its sets), median (10th-90th percentile) over the measured frames, after a warm-up. Targets move about 1.5 mm a frame; tolerance 1 mm; default method (Levenberg-Marquardt).\n"
                );
                println!(
                    "| threads | chains | IK time per frame | chains solved per second | iterations per chain per frame | heap allocations per frame |"
                );
            }
            Kind::Trees => {
                println!(
                    "## Scale in Bevy: N robots, both hands of each on the shared ribs chasing their own moving targets (`-- scale-trees`)\n"
                );
                println!(
                    "Time of the plugin's IK systems per frame, as above: one `IkTree` a robot (seven joints, two effectors).\n"
                );
                println!(
                    "| threads | trees | IK time per frame | trees solved per second | iterations per tree per frame | heap allocations per frame |"
                );
            }
        }
        println!("|---|---|---|---|---|---|");
        let mut series = Vec::new();
        for threads in [1usize, 2] {
            let args = vec![
                kind.mode().to_string(),
                "--threads".into(),
                threads.to_string(),
            ];
            let mut points = Vec::new();
            run_child("scale", args, options.smoke, |stdout| {
                for line in stdout.lines() {
                    println!("{line}");
                    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
                    if let (Some(n), Some(ms)) = (
                        cells.get(2).and_then(|c| c.parse::<f64>().ok()),
                        cells
                            .get(3)
                            .and_then(|c| c.split(' ').next()?.parse::<f64>().ok()),
                    ) {
                        points.push((n, ms));
                    }
                }
            });
            let exponent = fit_exponent(
                &points.iter().map(|p| p.0).collect::<Vec<_>>(),
                &points.iter().map(|p| p.1).collect::<Vec<_>>(),
            );
            series.push((
                if threads == 1 {
                    "1 thread"
                } else {
                    "2 threads"
                },
                points,
                exponent,
            ));
        }
        println!();
        let unit = match kind {
            Kind::Chains => "chains",
            Kind::Trees => "trees",
        };
        for (name, _, exponent) in &series {
            println!("Growth with {unit}, {name}: time ~ {unit}^{exponent:.2}.");
        }
        println!();
        if let Some(dir) = &options.svg
            && kind == Kind::Chains
        {
            let plot: Vec<(&str, Vec<(f64, f64)>)> =
                series.iter().map(|(n, p, _)| (*n, p.clone())).collect();
            crate::svg::write(
                &dir.join("bench-time-vs-chains.svg"),
                "IK time per frame vs chains",
                "chains",
                "ms per frame",
                &plot,
            );
        }
        return;
    };
    ComputeTaskPool::get_or_init(|| TaskPoolBuilder::new().num_threads(threads).build());
    let sizes: &[usize] = match (options.smoke, kind) {
        (true, _) => &[1, 100],
        (false, Kind::Chains) => &[1, 100, 1_000, 10_000],
        (false, Kind::Trees) => &[1, 100, 1_000],
    };
    for &n in sizes {
        measure(threads, n, options.smoke, kind);
    }
}

fn measure(threads: usize, robots: usize, smoke: bool, kind: Kind) {
    // The plugin's systems (all of its sets) in a schedule of their own, on one thread;
    // the solve spreads over the compute pool.
    let mut app = App::new();
    app.add_plugins(KinematicsPlugin::in_schedule(Ik))
        .edit_schedule(Ik, |schedule| {
            schedule.set_executor_kind(ExecutorKind::SingleThreaded);
        });
    app.finish();
    app.cleanup();
    let world = app.world_mut();
    let mut targets = Vec::with_capacity(robots);
    let side = (robots as f64).sqrt().ceil() as usize;
    for i in 0..robots {
        let (origin, skeleton) = spawn_robot(world, i, side);
        let target = world
            .spawn(Transform::from_translation(origin + START))
            .id();
        targets.push((target, origin + START, i as f32 * 0.7));
        match kind {
            Kind::Chains => {
                world.spawn(skeleton.right_arm_chain(target));
            }
            Kind::Trees => {
                let left = world
                    .spawn(Transform::from_translation(origin + LEFT_START))
                    .id();
                targets.push((left, origin + LEFT_START, i as f32 * 0.7 + 1.0));
                world.spawn(skeleton.both_hands_tree(target, left));
            }
        }
    }

    let (warm_up, frames) = if smoke { (5, 10) } else { (30, 120) };
    let mut times = Vec::with_capacity(frames);
    let mut allocations = 0u64;
    let mut iterations = 0u64;
    let mut statuses = world.query::<&IkStatus>();
    for frame in 0..(warm_up + frames) {
        let t = frame as f32 / 60.0;
        for (target, start, phase) in &targets {
            let wobble = Vec3::new((3.0 * t + phase).cos(), (3.0 * t + phase).sin(), 0.0) * 0.05;
            if let Some(mut transform) = world.get_mut::<Transform>(*target) {
                transform.translation = *start + wobble;
            }
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let start = Instant::now();
        world.run_schedule(Ik);
        let elapsed = start.elapsed().as_secs_f64();
        let allocated = ALLOCATIONS.load(Ordering::Relaxed) - before;
        if frame >= warm_up {
            times.push(elapsed);
            allocations += allocated;
            iterations += statuses
                .iter(world)
                .map(|s| u64::from(s.iterations))
                .sum::<u64>();
        }
    }
    let converged = statuses
        .iter(world)
        .filter(|s| s.state == IkState::Converged)
        .count();
    assert_eq!(converged, robots, "every chain or tree on target");
    let summary = summarize(&mut times);
    println!(
        "| {threads} | {robots} | {:.3} ms ({:.3}-{:.3}) | {:.0} | {:.2} | {:.1} |",
        summary.median * 1e3,
        summary.p10 * 1e3,
        summary.p90 * 1e3,
        robots as f64 / summary.median,
        iterations as f64 / (frames * robots) as f64,
        allocations as f64 / frames as f64
    );
}
