//! The plugin's per-frame path makes no heap allocation once warmed up: chains chasing
//! targets that move every frame, solved by the plugin's systems. (Its own test binary:
//! it counts every allocation of the process.)
//!
//! Bevy's compute pool has two threads, so the plugin's worker pool solves on two: the
//! test's thread and one IK worker, and every thread's allocations are counted except
//! those of Bevy's own pool threads, which the plugin does not use (they may allocate
//! on their own at any time, e.g. starting late on a cold machine).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use bevy::ecs::schedule::ExecutorKind;
use bevy::prelude::*;
use bevy::tasks::{ComputeTaskPool, TaskPoolBuilder};
use bevy_jacobian_ik::fk::apply_fk_controllers;
use bevy_jacobian_ik::kyle::spawn_kyle_skeleton;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{solve_ik_chains, write_ik_poses};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// Allocations are counted while this is set.
static COUNTING: AtomicBool = AtomicBool::new(false);

thread_local! {
    /// Set on Bevy's pool threads, whose allocations are not counted.
    static EXCLUDED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTING.load(Ordering::Relaxed) && !EXCLUDED.try_with(Cell::get).unwrap_or(true) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steady_state_frames_do_not_allocate() {
    ComputeTaskPool::get_or_init(|| {
        TaskPoolBuilder::new()
            .num_threads(2)
            .on_thread_spawn(|| EXCLUDED.with(|e| e.set(true)))
            .build()
    });
    let mut world = World::new();
    // What `KinematicsPlugin` adds: the worker pool (sized like the compute pool).
    world.init_resource::<bevy_jacobian_ik::IkWorkers>();
    let mut chains = Vec::new();
    // Enough chains for several parts of the worker pool (128 chains a part).
    for i in 0..400 {
        let robot = world
            .spawn(Transform::from_xyz(i as f32 * 2.0, 0.0, 0.0))
            .id();
        let mut commands = world.commands();
        let skeleton = spawn_kyle_skeleton(&mut commands, robot);
        world.flush();
        let target = world.spawn(Transform::default()).id();
        let chain = world.spawn(skeleton.right_arm_chain(target)).id();
        // Some chains use other methods, joint models and the FK controller too.
        let mut entity = world.entity_mut(chain);
        let mut component = entity.get_mut::<IkChain>().unwrap();
        match i % 4 {
            1 => component.method = IkMethod::SelectivelyDamped { gamma_max: 0.7 },
            2 => component.joint_model = IkJointModel::Ball,
            3 => component.method = IkMethod::PseudoInverse { threshold: 0.01 },
            _ => {}
        }
        let fk = world.spawn(skeleton.left_arm_controller()).id();
        chains.push((robot, target, fk));
    }
    let mut schedule = Schedule::default();
    schedule.set_executor_kind(ExecutorKind::SingleThreaded);
    schedule.add_systems((apply_fk_controllers, solve_ik_chains, write_ik_poses).chain());

    let mut frame = |world: &mut World, n: u32| {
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
        schedule.run(world);
    };
    for n in 0..30 {
        frame(&mut world, n);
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

    COUNTING.store(true, Ordering::SeqCst);
    for n in 30..330 {
        frame(&mut world, n);
    }
    COUNTING.store(false, Ordering::SeqCst);
    let allocations = ALLOCATIONS.load(Ordering::SeqCst);

    let mut statuses = world.query::<&IkStatus>();
    let solved: u32 = statuses.iter(&world).map(|s| s.iterations).sum();
    assert!(solved > 0, "the chains iterated in the last frame");
    assert!(statuses.iter(&world).all(|s| s.state == IkState::Converged));
    assert_eq!(allocations, 0, "allocations in 300 steady-state frames");
}
