//! What the plugin's IK systems allocate per frame once warmed up: chains and trees
//! chasing targets that move every frame, chains whose wrist's twist an `IkTwist` spreads
//! over the forearm, legs grounded on a step by `IkGrounding`, and FK controllers applied
//! every frame, run by `KinematicsPlugin` in an app with `MinimalPlugins` and
//! `TransformPlugin`. The plugin's own code allocates nothing; what is counted are the
//! tasks Bevy allocates to run its systems and their parallel iterations. (Its own test
//! binary: it counts every allocation of the process.)
//!
//! Bevy's compute pool has two threads, so the solve and the write-back of `solve_ik`
//! iterate in parallel batches. Counted are the allocations from the start of
//! `KinematicsSystems::Prepare` to the end of `KinematicsSystems::Write` on every thread
//! except Bevy's IO and async compute pool threads, which the plugin does not use (they
//! may allocate on their own at any time, e.g. starting late on a cold machine).

mod common;
// The counting allocator, shared with the solver's allocation test.
#[path = "../crates/jacobian_ik/tests/counting/mod.rs"]
mod counting;

use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use std::time::Duration;

use bevy::ecs::schedule::ExecutorKind;
use bevy::prelude::*;
use bevy::tasks::ComputeTaskPool;
use bevy::time::TimeUpdateStrategy;
use bevy::transform::TransformSystems;
use bevy_jacobian_ik::jacobian_ik::rigs::KYLE_RIGHT_ARM;
use bevy_jacobian_ik::mannequin::{Scheme, spawn_mannequin};
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{
    HumanoidBone as B, IkGrounding, IkGroundingPlugin, IkGroundingState, IkHumanoid,
    IkHumanoidGoal, IkHumanoidState, IkHumanoidStepping, IkTwist, IkTwistBone,
};
use common::ground::{Terrain, TestGround, leg_feet};
use common::spawn_robot;
use counting::Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// Allocations are counted while this is set.
static COUNTING: AtomicBool = AtomicBool::new(false);

/// Set while the test measures: the IK systems' frames then turn `COUNTING` on and off.
static MEASURING: AtomicBool = AtomicBool::new(false);

thread_local! {
    /// Set on Bevy's IO and async compute pool threads, whose allocations are not counted.
    static EXCLUDED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.load(Ordering::Relaxed) && !EXCLUDED.try_with(Cell::get).unwrap_or(true) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting(count);

/// Runs first in the IK systems' frame.
fn start_counting() {
    COUNTING.store(MEASURING.load(Ordering::SeqCst), Ordering::SeqCst);
}

/// Runs last in the IK systems' frame.
fn stop_counting() {
    COUNTING.store(false, Ordering::SeqCst);
}

/// The task pools on `threads` threads, with a compute pool of as many (with two, the
/// solve runs on the pool: `TaskPoolOptions::with_num_threads(2)` alone gives the IO and
/// async compute pools a thread each and the compute pool one, and a query's parallel
/// iteration on a one-thread pool runs on the calling thread). Bevy's IO and async
/// compute threads are excluded from the count.
fn task_pools(threads: usize) -> TaskPoolPlugin {
    let exclude: Arc<dyn Fn() + Send + Sync> = Arc::new(|| EXCLUDED.with(|e| e.set(true)));
    let mut options = TaskPoolOptions::with_num_threads(threads);
    options.compute.min_threads = threads;
    options.compute.max_threads = threads;
    options.io.on_thread_spawn = Some(exclude.clone());
    options.async_compute.on_thread_spawn = Some(exclude);
    TaskPoolPlugin {
        task_pool_options: options,
    }
}

/// The scenes' ground (a step), 60 frames a second, and the counting window around the
/// IK's sets.
fn counted(app: &mut App) {
    app.add_plugins(IkGroundingPlugin::<TestGround>::default())
        .insert_resource(Terrain::Step {
            right: -0.03,
            left: 0.02,
        })
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f32(
            1.0 / 60.0,
        )));
    app.add_systems(
        PostUpdate,
        (
            start_counting.before(KinematicsSystems::Prepare),
            stop_counting
                .after(KinematicsSystems::Write)
                .before(TransformSystems::Propagate),
        ),
    );
}

/// Runs `frame` for frames 30 to 329, counting each frame's allocations; the counts as
/// (count, frames) pairs, fewest first.
fn measure(app: &mut App, frame: impl Fn(&mut App, u32)) -> Vec<(usize, usize)> {
    let mut counts: Vec<(usize, usize)> = Vec::new();
    MEASURING.store(true, Ordering::SeqCst);
    for n in 30..330 {
        frame(app, n);
        let allocations = ALLOCATIONS.swap(0, Ordering::SeqCst);
        match counts.iter_mut().find(|(count, _)| *count == allocations) {
            Some((_, frames)) => *frames += 1,
            None => counts.push((allocations, 1)),
        }
    }
    MEASURING.store(false, Ordering::SeqCst);
    counts.sort_unstable();
    counts
}

/// Runs the test `name` again in a child process, on one thread (what this thread
/// allocates reading the child's output is not the IK's: the two-thread test counts
/// every thread but the excluded ones), and checks that it passed and printed
/// `measured`. False when this is the child.
fn in_a_child(name: &str, measured: &str) -> bool {
    if std::env::var_os(ONE_THREAD).is_some() {
        return false;
    }
    EXCLUDED.with(|e| e.set(true));
    let output = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", name, "--nocapture", "--test-threads=1"])
        .env(ONE_THREAD, "1")
        .output()
        .expect("run this test in a child");
    let stdout = String::from_utf8_lossy(&output.stdout);
    print!("{stdout}");
    eprint!("{}", String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "the one-thread case failed");
    assert!(stdout.contains(measured), "the child measured");
    true
}

/// An app on one thread, with the single-threaded executor.
fn one_thread_app() -> App {
    let mut app = common::app_with(task_pools(1));
    app.edit_schedule(PostUpdate, |schedule| {
        schedule.set_executor_kind(ExecutorKind::SingleThreaded);
    });
    app
}

/// Runs the scene (400 robots with a right-arm chain and a left-arm FK controller, every
/// fourth right arm's twist spread over its forearm; 100 with both hands as a tree,
/// standing on a step on grounded legs) until steady, then counts the allocations of each
/// of 300 IK frames: (count, frames) pairs, fewest first.
fn allocations_per_frame(mut app: App) -> Vec<(usize, usize)> {
    counted(&mut app);
    let world = app.world_mut();
    let mut chains = Vec::new();
    let mut twisted = Vec::new();
    // Enough chains for several batches of the parallel solve.
    for i in 0..400 {
        let (robot, skeleton) = spawn_robot(world, Transform::from_xyz(i as f32 * 2.0, 0.0, 0.0));
        let target = world.spawn(Transform::default()).id();
        let chain = world.spawn(skeleton.right_arm_chain(target)).id();
        // Some chains use other methods, joint models and the FK controller too.
        let mut entity = world.entity_mut(chain);
        let mut component = entity.get_mut::<IkChain>().unwrap();
        match i % 4 {
            1 => component.settings.method = IkMethod::SelectivelyDamped { gamma_max: 0.7 },
            2 => component.settings.joint_model = IkJointModel::Ball,
            3 => component.settings.method = IkMethod::PseudoInverse { threshold: 0.01 },
            _ => {}
        }
        let fk = world.spawn(skeleton.left_arm_controller()).id();
        chains.push((robot, target, fk));
        if i % 4 == 0 {
            let [_, forearm, wrist] = KYLE_RIGHT_ARM.map(|name| skeleton.joint(name).unwrap());
            twisted.push((forearm, wrist));
            let bone = IkTwistBone {
                joint: forearm,
                fraction: 0.5,
            };
            world.spawn(IkTwist::new(wrist, [bone]));
        }
    }
    // Trees: both hands on the shared ribs, each hand chasing its own target.
    let mut trees = Vec::new();
    for i in 0..100 {
        let (robot, skeleton) = spawn_robot(world, Transform::from_xyz(i as f32 * 2.0, 0.0, 10.0));
        let right = world.spawn(Transform::default()).id();
        let left = world.spawn(Transform::default()).id();
        world.spawn(skeleton.both_hands_tree(right, left));
        trees.push((robot, right, left));
        let feet = leg_feet(world, &skeleton, |leg| {
            leg.with_method(IkMethod::LevenbergMarquardt { bias: 0.01 })
        });
        let grounding = IkGrounding::new(skeleton.joint("Root").unwrap(), feet);
        world.entity_mut(robot).insert(grounding);
    }

    let frame = |app: &mut App, n: u32| {
        let world = app.world_mut();
        let t = n as f32 / 60.0;
        for (i, (robot, target, fk)) in chains.iter().enumerate() {
            let x = world.get::<Transform>(*robot).unwrap().translation.x;
            let wobble = Vec3::new(
                0.1 * (t + i as f32).cos(),
                0.1 * (1.3 * t).sin(),
                0.05 * t.sin(),
            );
            world.get_mut::<Transform>(*target).unwrap().translation =
                Vec3::new(x - 0.45, 1.1, 0.25) + wobble;
            let mut controller = world.get_mut::<FkController>(*fk).unwrap();
            controller.joints[1].angles.z = 30.0 * t.sin();
            controller.apply = true;
        }
        for (i, (robot, right, left)) in trees.iter().enumerate() {
            let origin = world.get::<Transform>(*robot).unwrap().translation;
            let wobble = Vec3::new(0.05 * (t + i as f32).cos(), 0.05 * (1.3 * t).sin(), 0.0);
            world.get_mut::<Transform>(*right).unwrap().translation =
                origin + Vec3::new(-0.45, 1.1, 0.25) + wobble;
            world.get_mut::<Transform>(*left).unwrap().translation =
                origin + Vec3::new(0.4, 1.2, 0.3) - wobble;
        }
        app.update();
    };
    for n in 0..30 {
        frame(&mut app, n);
    }
    // The counter sees this thread's allocations and another thread's.
    COUNTING.store(true, Ordering::SeqCst);
    std::hint::black_box(vec![0u8; 16]);
    std::thread::scope(|scope| {
        scope.spawn(|| std::hint::black_box(vec![0u8; 16]));
    });
    COUNTING.store(false, Ordering::SeqCst);
    assert!(
        ALLOCATIONS.swap(0, Ordering::SeqCst) >= 2,
        "the counter works"
    );

    let counts = measure(&mut app, frame);
    let world = app.world_mut();
    let mut statuses = world.query::<&IkStatus>();
    let solved: u32 = statuses.iter(world).map(|s| s.iterations).sum();
    assert!(solved > 0, "the chains iterated in the last frame");
    assert_eq!(
        statuses
            .iter(world)
            .filter(|s| s.state == IkState::Converged)
            .count(),
        700,
        "every chain, tree and leg on target"
    );
    // The grounding and the twist did their work in those frames.
    for (robot, _, _) in &trees {
        let state = world.get::<IkGroundingState>(*robot).unwrap();
        assert!(
            state.grounded(0) && state.grounded(1),
            "both feet on the step"
        );
    }
    for (forearm, wrist) in &twisted {
        let (forearm, wrist) = common::forearm_and_wrist_twist(world, *forearm, *wrist);
        assert!(
            (forearm - wrist).abs() < 1e-3,
            "the twist shared: forearm {forearm} rad, wrist {wrist} rad"
        );
    }
    println!("allocations per IK frame (count, frames): {counts:?}");
    counts
}

#[test]
fn steady_state_ik_frames_allocate_only_bevys_tasks() {
    let counts = allocations_per_frame(common::app_with(task_pools(2)));
    assert_eq!(
        ComputeTaskPool::get().thread_num(),
        2,
        "the solve runs on a pool of two threads"
    );
    // Measured 38 to 40 a frame (mostly 39) over 300 frames, on this project's 2-core
    // machine (on another of its kind 36 to 45, mostly 39; 19 to 23 while the solve took
    // one batch a thread; 16 to 24 before the grounding and the twist joined the scene;
    // 25 to 28 before the solve and the write-back became one system and the sync points
    // went): none is the plugin's own
    // (see the test on one thread below, where the same window allocates nothing at
    // all). Every frame there are
    // - 5 system tasks of the multi-threaded executor (112 bytes each): the FK
    //   controllers, the grounding, `solve_ik`, the twist and `stop_counting`; the name
    //   resolution, the dependent solves, the claims and the state events run only when
    //   there is something to do (and the exclusive ones need no sync point of Bevy's),
    // - 2 `par_iter_mut` scopes, the solve's and the write-back's, each with its queue
    //   of spawned tasks (a 504-byte block) and one task per batch (120 bytes): the
    //   write-back's 2 batches on two threads, and the solve's 20 here (each table of
    //   solves, chains apart from trees, in batches of a sixteenth of the largest: eight
    //   a thread, so that the threads share a table of costly trees):
    // 29 in all. On top, depending on timing: an async-executor `Runner` (8192 and 640
    // bytes, and two of 40) when the thread of a scope has to wait for the pool's tasks
    // and runs the executor meanwhile (two every frame on this project's 2-core
    // machines), and a 504-byte block whenever the executor's global queue has taken 31
    // more tasks. So the count is not the same every frame: the typical frame is held
    // close to what is measured, the worst one to what timing can stack on it (an
    // allocation of the plugin's own in each of the 700 solves, or in each of the
    // solve's batches, exceeds both).
    let (fewest, most) = (counts[0].0, counts[counts.len() - 1].0);
    let mut seen = 0;
    let median = counts
        .iter()
        .find(|(_, frames)| {
            seen += frames;
            seen * 2 >= 300
        })
        .map_or(usize::MAX, |(count, _)| *count);
    assert!(
        fewest >= FIXED_PER_FRAME,
        "the window sees every task of the IK frame: {counts:?}"
    );
    assert!(
        median <= MEDIAN_PER_FRAME,
        "allocations in the median of 300 steady-state frames: {counts:?}"
    );
    assert!(
        most <= MOST_PER_FRAME,
        "allocations in each of 300 steady-state frames: {counts:?}"
    );
}

/// The environment variable that makes this binary the one-thread case's child.
const ONE_THREAD: &str = "IK_ALLOCATIONS_ONE_THREAD";

/// On one thread (a compute pool of one, where a query's parallel iteration runs
/// inline, and a single-threaded `PostUpdate`) nothing in the IK frame allocates: not
/// the solve of chains and trees, not the write-back, not the claims or the state
/// events. Bevy's compute pool is set once a process, so this runs in a child process
/// of this test binary.
#[test]
fn steady_state_ik_frames_allocate_nothing_on_one_thread() {
    if in_a_child(
        "steady_state_ik_frames_allocate_nothing_on_one_thread",
        "allocations per IK frame",
    ) {
        return;
    }
    let app = one_thread_app();
    let counts = allocations_per_frame(app);
    assert_eq!(ComputeTaskPool::get().thread_num(), 1);
    assert_eq!(counts, vec![(0, 300)], "no allocation in any IK frame");
}

/// The allocations every steady-state IK frame makes (see the test's last comment).
const FIXED_PER_FRAME: usize = 29;

/// In the median frame: the fixed ones, two `Runner`s (4 each) and some of the
/// executor's queue blocks: 39 measured on two machines (the 2-core AMD EPYC ones, on
/// 2026-12-24 and 2026-12-25), and two of headroom.
const MEDIAN_PER_FRAME: usize = 41;

/// At most, in the frame where timing stacks a third `Runner` and more queue blocks on
/// the median's: 40 and 45 measured (one frame of 300 on 2026-12-25), and four of
/// headroom.
const MOST_PER_FRAME: usize = 49;

/// Runs 12 humanoids (the `mannequin` with `IkHumanoid`: head and hands chasing moving
/// targets, six of them walking with stepping, six with grounded feet on a step) until
/// steady, then counts the allocations of each of 300 IK frames, as
/// [`allocations_per_frame`] does.
fn humanoid_allocations_per_frame(mut app: App) -> Vec<(usize, usize)> {
    counted(&mut app);
    let world = app.world_mut();
    let mut goals = Vec::new();
    for i in 0..12 {
        let walking = i % 2 == 0;
        let root = world
            .spawn(Transform::from_xyz(i as f32 * 2.0, 0.0, 0.0))
            .id();
        let mannequin = spawn_mannequin(&mut world.commands(), root, Scheme::Mixamo);
        world.flush();
        let origin = Vec3::new(i as f32 * 2.0, 0.0, 0.0);
        let targets = [B::Head, B::LeftHand, B::RightHand].map(|bone| {
            let at = origin + mannequin.rest(bone);
            (world.spawn(Transform::from_translation(at)).id(), at)
        });
        world.entity_mut(root).insert(IkHumanoid {
            head: Some(IkHumanoidGoal::new(targets[0].0)),
            left_hand: Some(IkHumanoidGoal::new(targets[1].0)),
            right_hand: Some(IkHumanoidGoal::new(targets[2].0)),
            grounding: !walking,
            stepping: walking.then(IkHumanoidStepping::default),
            ..Default::default()
        });
        goals.push((targets, walking));
    }
    let frame = |app: &mut App, n: u32| {
        let world = app.world_mut();
        let t = n as f32 / 60.0;
        for (targets, walking) in &goals {
            // The walkers go forward 4 mm a frame; the others' hands circle.
            let ahead = if *walking {
                Vec3::Z * 0.004 * n as f32
            } else {
                Vec3::ZERO
            };
            for (index, (target, at)) in targets.iter().enumerate() {
                let circle = Vec3::new((t + index as f32).cos(), (1.3 * t).sin(), 0.0) * 0.05;
                let offset = if index == 0 { Vec3::ZERO } else { circle };
                world.get_mut::<Transform>(*target).unwrap().translation = *at + ahead + offset;
            }
        }
        app.update();
    };
    for n in 0..30 {
        frame(&mut app, n);
    }
    let counts = measure(&mut app, frame);
    let world = app.world_mut();
    let mut states = world.query::<&IkHumanoidState>();
    assert_eq!(
        states
            .iter(world)
            .filter(|state| state.bones().is_some())
            .count(),
        12,
        "every humanoid built"
    );
    // The walkers walked 1.3 m in those frames, so their feet stepped; the others stood.
    let mut humanoids = world.query::<(&IkHumanoid, &IkHumanoidState)>();
    for (humanoid, state) in humanoids.iter(world) {
        let bones = state.bones().unwrap();
        let at = |bone| {
            world
                .get::<GlobalTransform>(bones.get(bone).unwrap())
                .unwrap()
                .translation()
        };
        let (foot, hips) = (at(B::LeftFoot), at(B::Hips));
        if humanoid.stepping.is_some() {
            assert!(foot.z > 0.9 && hips.z > 1.2, "a walker at {foot}, {hips}");
        } else {
            assert!(hips.z.abs() < 0.05, "a stander's hips at {hips}");
        }
    }
    println!("allocations per humanoid IK frame (count, frames): {counts:?}");
    counts
}

#[test]
fn steady_state_humanoid_frames_allocate_nothing_on_one_thread() {
    if in_a_child(
        "steady_state_humanoid_frames_allocate_nothing_on_one_thread",
        "allocations per humanoid IK frame",
    ) {
        return;
    }
    let app = one_thread_app();
    let counts = humanoid_allocations_per_frame(app);
    assert_eq!(
        counts,
        vec![(0, 300)],
        "no allocation in any humanoid IK frame"
    );
}
