//! The scaffolding the headless test files share: an app with `MinimalPlugins`,
//! `TransformPlugin` and the plugin, Kyle-like robots of Scene1, targets that move along
//! paths, the rendered fingertips, frames run until a state.
//!
//! Each test binary that says `mod common;` compiles its own copy; items some binary does
//! not use are marked `#[allow(dead_code)]`.

pub mod ground;

use bevy::ecs::component::Mutable;
use bevy::prelude::*;
use bevy::transform::TransformPlugin;
use bevy_jacobian_ik::IkCache;
use bevy_jacobian_ik::jacobian_ik::rigs;
use bevy_jacobian_ik::kyle::{KyleSkeleton, Side, spawn_kyle_skeleton};
use bevy_jacobian_ik::prelude::*;

/// A target that moves: its path is a function of the frame number.
#[derive(Component)]
pub struct Path(pub fn(u32) -> Vec3);

/// The frame number, counted by [`move_targets`].
#[derive(Resource, Default)]
pub struct Frame(pub u32);

/// Counts the frame and puts every [`Path`] target where its path is in this frame.
fn move_targets(mut frame: ResMut<Frame>, mut targets: Query<(&Path, &mut Transform)>) {
    frame.0 += 1;
    for (path, mut transform) in &mut targets {
        transform.translation = (path.0)(frame.0);
    }
}

/// `MinimalPlugins`, `TransformPlugin` and the plugin; [`Path`] targets move in
/// `Update`.
#[allow(dead_code)]
pub fn app() -> App {
    app_with(TaskPoolPlugin::default())
}

/// [`app`] with Bevy's task pools set up by `task_pools`.
pub fn app_with(task_pools: TaskPoolPlugin) -> App {
    let mut app = App::new();
    app.add_plugins((
        MinimalPlugins.set(task_pools),
        TransformPlugin,
        KinematicsPlugin::default(),
    ))
    .init_resource::<Frame>()
    .add_systems(Update, move_targets);
    app
}

/// The tests' one-liners on an app: one entity's component read or changed (the entity
/// has it: the call panics otherwise), frames run.
#[allow(dead_code)]
pub trait TestApp {
    /// The `T` of `entity`.
    fn component<T: Component>(&self, entity: Entity) -> &T;
    /// The `T` of `entity`, to change it.
    fn component_mut<T: Component<Mutability = Mutable>>(&mut self, entity: Entity) -> Mut<'_, T>;
    /// Runs `frames` frames.
    fn run_frames(&mut self, frames: u32);
}

impl TestApp for App {
    fn component<T: Component>(&self, entity: Entity) -> &T {
        self.world().get::<T>(entity).unwrap()
    }

    fn component_mut<T: Component<Mutability = Mutable>>(&mut self, entity: Entity) -> Mut<'_, T> {
        self.world_mut().get_mut::<T>(entity).unwrap()
    }

    fn run_frames(&mut self, frames: u32) {
        for _ in 0..frames {
            self.update();
        }
    }
}

/// Spawns a robot entity with `transform` and the Kyle-like skeleton below it.
pub fn spawn_robot(world: &mut World, transform: Transform) -> (Entity, KyleSkeleton) {
    let robot = world.spawn(transform).id();
    let mut commands = world.commands();
    let skeleton = spawn_kyle_skeleton(&mut commands, robot);
    world.flush();
    (robot, skeleton)
}

/// The rendered (propagated) world position of the `side` middle fingertip of
/// `skeleton` (the left finger mirrors the right one).
#[allow(dead_code)]
pub fn fingertip(world: &World, skeleton: &KyleSkeleton, side: Side) -> Vec3 {
    let offset = rigs::kyle_right_finger_tip_offset();
    let (name, offset) = match side {
        Side::Right => (rigs::KYLE_RIGHT_EFFECTOR, offset),
        Side::Left => (rigs::KYLE_LEFT_EFFECTOR, offset * Vec3::new(-1.0, 1.0, 1.0)),
    };
    world
        .get::<GlobalTransform>(skeleton.joint(name).unwrap())
        .unwrap()
        .transform_point(offset)
}

/// One robot at the origin, target entities, and the entity with the IK component.
#[allow(dead_code)]
pub struct Scene {
    pub app: App,
    pub skeleton: KyleSkeleton,
    /// The entity with the `IkChain` or `IkTree` (and its `IkStatus` and `IkCache`).
    pub ik: Entity,
    pub targets: Vec<Entity>,
}

#[allow(dead_code)]
impl Scene {
    /// The robot, a target entity at each of `targets`, and an entity with what `ik`
    /// makes of the skeleton and the target entities.
    pub fn new<B: Bundle>(
        targets: &[Vec3],
        ik: impl FnOnce(&KyleSkeleton, &[Entity]) -> B,
    ) -> Self {
        let mut app = app();
        let world = app.world_mut();
        let (_, skeleton) = spawn_robot(world, Transform::default());
        let targets: Vec<Entity> = targets
            .iter()
            .map(|t| world.spawn(Transform::from_translation(*t)).id())
            .collect();
        let component = ik(&skeleton, &targets);
        let ik = world.spawn(component).id();
        Scene {
            app,
            skeleton,
            ik,
            targets,
        }
    }

    pub fn joint(&self, name: &str) -> Entity {
        self.skeleton.joint(name).unwrap()
    }

    pub fn status(&self) -> IkStatus {
        *self.app.component::<IkStatus>(self.ik)
    }

    /// The IK entity's `T` (its `IkChain` or `IkTree`).
    pub fn ik<T: Component>(&self) -> &T {
        self.app.component::<T>(self.ik)
    }

    pub fn ik_mut<T: Component<Mutability = Mutable>>(&mut self) -> Mut<'_, T> {
        self.app.component_mut::<T>(self.ik)
    }

    /// The local transform of `entity`, to move it.
    pub fn transform_mut(&mut self, entity: Entity) -> Mut<'_, Transform> {
        self.app.component_mut::<Transform>(entity)
    }

    /// What the last solve gathered and found.
    pub fn cache(&self) -> &IkCache {
        self.ik()
    }

    /// The rendered (propagated) fingertip of `side`.
    pub fn fingertip(&self, side: Side) -> Vec3 {
        fingertip(self.app.world(), &self.skeleton, side)
    }

    /// Spawns a target that follows `path`, from where the path starts.
    pub fn spawn_on_path(&mut self, path: fn(u32) -> Vec3) -> Entity {
        let start = Transform::from_translation(path(0));
        self.app.world_mut().spawn((start, Path(path))).id()
    }

    /// Makes target `index` follow `path`.
    pub fn set_path(&mut self, index: usize, path: fn(u32) -> Vec3) {
        let target = self.targets[index];
        self.app.world_mut().entity_mut(target).insert(Path(path));
    }

    /// Asserts that the state is `state` (the message shows the whole status).
    #[track_caller]
    pub fn assert_state(&self, state: IkState) {
        let status = self.status();
        assert_eq!(status.state, state, "{status:?}");
    }

    /// Runs `frames` frames.
    pub fn run(&mut self, frames: u32) {
        self.app.run_frames(frames);
    }

    /// Runs frames until the state is `state` (at most `frames`); returns the frames used.
    pub fn run_until(&mut self, state: IkState, frames: u32) -> Option<u32> {
        (1..=frames).find(|_| {
            self.app.update();
            self.status().state == state
        })
    }

    /// Every remaining joint of the robot has a finite local and propagated transform
    /// (despawned joints are gone, not broken).
    pub fn all_transforms_finite(&self) -> bool {
        let world = self.app.world();
        self.skeleton.joints().all(|(_, joint)| {
            world.get::<Transform>(joint).is_none_or(|t| t.is_finite())
                && world
                    .get::<GlobalTransform>(joint)
                    .is_none_or(|g| g.affine().is_finite())
        })
    }
}

/// The signed angle (radians) of `rotation`'s twist about the unit `axis`: the tests'
/// own measure, beside the library's.
#[allow(dead_code)]
pub fn twist_about(rotation: Quat, axis: Vec3) -> f32 {
    let rotation = if rotation.w < 0.0 {
        -rotation
    } else {
        rotation
    };
    2.0 * Vec3::new(rotation.x, rotation.y, rotation.z)
        .dot(axis)
        .atan2(rotation.w)
}

/// The twist (radians) of `forearm` and of `wrist` about the forearm's bone (towards the
/// wrist), each from the identity rest, as `IkTwist` measures it.
#[allow(dead_code)]
pub fn forearm_and_wrist_twist(world: &World, forearm: Entity, wrist: Entity) -> (f32, f32) {
    let wrist_local = world.get::<Transform>(wrist).unwrap();
    let axis = wrist_local.translation.normalize();
    (
        twist_about(world.get::<Transform>(forearm).unwrap().rotation, axis),
        twist_about(wrist_local.rotation, axis),
    )
}

/// The angle (radians) of the turn from `b` to `a`, exact near 0: `Quat::angle_between`
/// takes the `acos` of the dot product, which for a rotation whose length rounds a unit
/// in the last place off 1 is some 5e-4 for the rotation against itself (or NaN above 1).
#[allow(dead_code)]
pub fn turn_between(a: Quat, b: Quat) -> f32 {
    let turn = a * b.conjugate();
    2.0 * turn.xyz().length().atan2(turn.w.abs())
}
