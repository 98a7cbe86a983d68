//! Feet on uneven ground, headless: a ground of known heights and normals (a ray cast
//! written for the test, as a physics engine's would be plugged in), the robot's legs as
//! chains reaching for the targets the grounding moves.

mod common;

use std::time::Duration;

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_jacobian_ik::jacobian_ik::rigs;
use bevy_jacobian_ik::kyle::KyleSkeleton;
use bevy_jacobian_ik::prelude::*;
use bevy_jacobian_ik::{GroundCast, GroundHit, IkGrounding, IkGroundingPlugin, IkGroundingState};
use common::TestApp;
use common::ground::{ANKLE, Terrain, TestGround, leg_feet};

struct Standing {
    app: App,
    skeleton: KyleSkeleton,
    robot: Entity,
    legs: [Entity; 2],
}

impl Standing {
    fn joint(&self, name: &str) -> Entity {
        self.skeleton.joint(name).unwrap()
    }

    fn grounding(&self) -> &IkGrounding {
        self.app.component::<IkGrounding>(self.robot)
    }

    fn grounding_state(&self) -> &IkGroundingState {
        self.app.component::<IkGroundingState>(self.robot)
    }

    fn world(&self, entity: Entity) -> GlobalTransform {
        *self.app.component::<GlobalTransform>(entity)
    }

    /// The sole of each foot (right, left) and the sole's normal, rendered.
    fn soles(&self) -> [(Vec3, Vec3); 2] {
        ["Right_Ankle_Joint_01", "Left_Ankle_Joint_01"].map(|name| {
            let ankle = self.world(self.joint(name));
            (
                ankle.transform_point(Vec3::new(0.0, -ANKLE, 0.0)),
                ankle.rotation() * Vec3::Y,
            )
        })
    }

    fn run(&mut self, frames: u32) {
        self.app.run_frames(frames);
    }
}

/// The robot standing on `terrain`, its legs as chains (thigh, knee, ankle; the sole
/// reaching for a target with the ground's tilt; the knee a hinge that bends forward) and its
/// `Root` grounded, set up by `grounding`; 60 frames a second.
fn standing(terrain: Terrain, grounding: impl FnOnce(&mut IkGrounding)) -> Standing {
    standing_with(terrain, |_| {}, grounding)
}

/// [`standing`], with `plugins` added to the app after the test's grounding plugin.
fn standing_with(
    terrain: Terrain,
    plugins: impl FnOnce(&mut App),
    grounding: impl FnOnce(&mut IkGrounding),
) -> Standing {
    let mut app = common::app();
    app.add_plugins(IkGroundingPlugin::<TestGround>::default())
        .insert_resource(terrain)
        .insert_resource(TimeUpdateStrategy::ManualDuration(Duration::from_secs_f32(
            1.0 / 60.0,
        )));
    plugins(&mut app);
    let world = app.world_mut();
    let (robot, skeleton) = common::spawn_robot(world, Transform::default());
    let feet = leg_feet(world, &skeleton, |leg| {
        leg.with_method(IkMethod::LevenbergMarquardt { bias: 0.01 })
    });
    let legs = [feet[0].leg, feet[1].leg];
    let mut ground = IkGrounding::new(skeleton.joint("Root").unwrap(), feet);
    grounding(&mut ground);
    world.entity_mut(robot).insert(ground);
    Standing {
        app,
        skeleton,
        robot,
        legs,
    }
}

/// The right foot's ground 8 cm lower than the left's, the left's 3 cm up.
const STEP: Terrain = Terrain::Step {
    right: -0.08,
    left: 0.03,
};

/// The robot standing on [`STEP`] after 90 frames, grounded as [`IkGrounding::new`] sets
/// it up.
fn standing_on_the_step() -> Standing {
    let mut standing = standing(STEP, |_| {});
    standing.run(90);
    standing
}

/// The Root joint's rest translation (the skeleton table's).
fn root_rest(standing: &Standing) -> Vec3 {
    rigs::kyle_joint("Root").unwrap().rest_position + standing.world(standing.robot).translation()
}

#[test]
fn feet_stand_on_a_step_and_the_pelvis_drops_for_the_lower_one() {
    let standing = standing_on_the_step();
    // By hand: the lowest foot needs the pelvis 8 cm down.
    let root = standing.world(standing.joint("Root")).translation();
    assert!(
        (root - (root_rest(&standing) - Vec3::Y * 0.08)).length() < 1e-4,
        "{root}"
    );
    assert!((standing.grounding_state().pelvis_offset() + 0.08).abs() < 1e-5);
    for (sole, normal) in standing.soles() {
        let ground = STEP.height(sole.x, sole.z);
        assert!((sole.y - ground).abs() < 1e-3, "sole {sole} over {ground}");
        assert!(normal.angle_between(Vec3::Y).to_degrees() < 2.0);
    }
    for leg in standing.legs {
        let status = standing.app.component::<IkStatus>(leg);
        assert_eq!(status.state, IkState::Converged, "{status:?}");
    }
}

#[test]
fn feet_on_a_slope_turn_to_its_normal_and_stand_still() {
    let normal = Vec3::new(0.0, 1.0, -0.2).normalize(); // rising towards +z, 11 degrees
    let terrain = Terrain::Slope {
        height: -0.02,
        normal,
    };
    let mut standing = standing(terrain, |_| {});
    standing.run(90);
    for leg in standing.legs {
        let status = standing.app.component::<IkStatus>(leg);
        assert_eq!(status.state, IkState::Converged, "{status:?}");
    }
    let soles = standing.soles();
    for (sole, sole_normal) in soles {
        let ground = terrain.height(sole.x, sole.z);
        assert!((sole.y - ground).abs() < 1e-3, "sole {sole} over {ground}");
        let off = sole_normal.angle_between(normal).to_degrees();
        assert!(off < 2.0, "the sole is {off} degrees off the slope");
    }
    // By hand, from the skeleton table: each foot's ground under its rest sole, the
    // ankle over the tilted sole, and the drop that brings that ankle as close to the
    // thigh as the rest pose has it (or 0.98 of the bones' length, if that is more);
    // the pelvis takes the lowest.
    let at = |name: &str| rigs::kyle_joint(name).unwrap().rest_position;
    let tilt = Quat::from_rotation_arc(Vec3::Y, normal);
    let mut by_hand = 0.0f32;
    for side in ["Right", "Left"] {
        let [thigh, knee, ankle] =
            ["Thigh", "Knee", "Ankle"].map(|part| at(&format!("{side}_{part}_Joint_01")));
        let sole = ankle - Vec3::Y * ANKLE;
        let ground = terrain.height(sole.x, sole.z);
        let ankle_at = Vec3::new(sole.x, ground, sole.z) + tilt * (Vec3::Y * ANKLE);
        let reach =
            (0.98 * (thigh.distance(knee) + knee.distance(ankle))).max(thigh.distance(ankle));
        // |ankle_at - thigh - y d| = reach, the larger root.
        let v = ankle_at - thigh;
        let d = v.y + (v.y * v.y - (v.length_squared() - reach * reach)).sqrt();
        by_hand = by_hand.min(ground.min(d));
    }
    let offset = standing.grounding_state().pelvis_offset();
    assert!((offset - by_hand).abs() < 1e-4, "{offset} vs {by_hand}");
    let root = standing.world(standing.joint("Root")).translation();
    assert!((root - (root_rest(&standing) + Vec3::Y * by_hand)).length() < 1e-4);

    // 100 frames standing still: nothing moves.
    let joints: Vec<Entity> = standing.skeleton.joints().map(|(_, e)| e).collect();
    let pose = |standing: &Standing| -> Vec<Transform> {
        joints
            .iter()
            .map(|e| *standing.app.component::<Transform>(*e))
            .collect()
    };
    let before = pose(&standing);
    for frame in 0..100 {
        standing.run(1);
        let now = pose(&standing);
        for (a, b) in before.iter().zip(&now) {
            assert!(
                a.translation.distance(b.translation) < 1e-6
                    && common::turn_between(a.rotation, b.rotation) < 1e-5,
                "frame {frame}: {a:?} became {b:?}"
            );
        }
    }
}

#[test]
fn a_steep_slope_tilts_the_feet_at_most_max_tilt() {
    let normal = Vec3::new(0.6, 1.0, 0.0).normalize(); // 31 degrees
    let terrain = Terrain::Slope {
        height: 0.0,
        normal,
    };
    let mut standing = standing(terrain, |grounding| grounding.max_tilt = 0.3);
    standing.run(90);
    for (_, sole_normal) in standing.soles() {
        let tilt = sole_normal.angle_between(Vec3::Y);
        assert!((tilt - 0.3).abs() < 0.035, "tilted {tilt} rad");
        // Towards the slope's normal.
        assert!(sole_normal.x > 0.0);
    }
}

/// Both legs' thigh, knee and ankle rotations.
fn leg_rotations(standing: &Standing) -> Vec<Quat> {
    ["Right", "Left"]
        .into_iter()
        .flat_map(|side| {
            ["Thigh", "Knee", "Ankle"].map(|part| {
                let joint = standing.joint(&format!("{side}_{part}_Joint_01"));
                standing.app.component::<Transform>(joint).rotation
            })
        })
        .collect()
}

#[test]
fn feet_over_nothing_follow_the_animation_and_the_pelvis_stays() {
    // Ground 2 m down: beyond the rays (the character jumped off a ledge).
    let terrain = Terrain::Step {
        right: -2.0,
        left: -2.0,
    };
    let mut standing = standing(terrain, |_| {});
    let rest = leg_rotations(&standing);
    standing.run(30);
    assert!(!standing.grounding_state().grounded(0) && !standing.grounding_state().grounded(1));
    assert_eq!(standing.grounding_state().pelvis_offset(), 0.0);
    let root = standing.world(standing.joint("Root")).translation();
    assert!(root.distance(root_rest(&standing)) < 1e-6);
    let now = leg_rotations(&standing);
    for (a, b) in rest.iter().zip(&now) {
        assert!(common::turn_between(*a, *b) < 1e-3, "{a:?} became {b:?}");
    }
}

#[test]
fn a_step_down_is_taken_smoothly() {
    let mut standing = standing(
        Terrain::Step {
            right: 0.0,
            left: 0.0,
        },
        |grounding| {
            grounding.smoothing = 0.1;
        },
    );
    standing.run(10);
    assert_eq!(standing.grounding_state().pelvis_offset(), 0.0);
    // The ground under the right foot drops 10 cm at once.
    standing.app.insert_resource(Terrain::Step {
        right: -0.1,
        left: 0.0,
    });
    let mut last = 0.0;
    for frame in 0..60 {
        standing.run(1);
        let offset = standing.grounding_state().pelvis_offset();
        // Each frame a part of the way (1 - e^(-1/6) of what is left), never past.
        let expected = -0.1 * (1.0 - (-(frame + 1) as f32 / 6.0).exp());
        assert!(
            (offset - expected).abs() < 1e-4,
            "frame {frame}: {offset} vs {expected}"
        );
        assert!(offset <= last && offset >= -0.1);
        last = offset;
    }
}

#[test]
fn ground_rising_under_a_foot_is_taken_at_once_and_falling_ground_eased() {
    let mut standing = standing(
        Terrain::Step {
            right: 0.0,
            left: 0.0,
        },
        |_| {},
    );
    standing.run(60);
    // The ground under the left foot rises 5 cm (a swing foot over a step): the sole is
    // on it in the very next frame, and in every frame after, never in it.
    let raised = Terrain::Step {
        right: 0.0,
        left: 0.05,
    };
    standing.app.insert_resource(raised);
    for frame in 0..30 {
        standing.run(1);
        let [_, (left, _)] = standing.soles();
        assert!(
            (left.y - 0.05).abs() < 1e-3,
            "frame {frame}: the left sole at {left}"
        );
    }
    // It falls away again: the foot eases down, as the smoothing says.
    standing.app.insert_resource(Terrain::Step {
        right: 0.0,
        left: 0.0,
    });
    standing.run(1);
    let [_, (left, _)] = standing.soles();
    // One frame of 1/60 s against 0.08 s: e^(-0.208) of the 5 cm left, 4.06 cm.
    let expected = 0.05 * (-1.0f32 / 60.0 / 0.08).exp();
    assert!(
        (left.y - expected).abs() < 1e-3,
        "the left sole at {left}, not {expected} up"
    );
}

#[test]
fn a_controller_stepping_up_at_once_leaves_the_feet_and_the_pelvis_where_they_stand() {
    // The left foot on a 10 cm step, the right on the floor the character stands on.
    let mut standing = standing(
        Terrain::Step {
            right: 0.0,
            left: 0.1,
        },
        |_| {},
    );
    standing.run(60);
    assert!(standing.grounding_state().pelvis_offset().abs() < 1e-6);
    let pelvis = standing.joint("Root");
    let before = standing.world(pelvis).translation();
    // A controller puts the character on the step at once: its ground plane is 10 cm up.
    standing
        .app
        .component_mut::<Transform>(standing.robot)
        .translation
        .y = 0.1;
    for frame in 0..40 {
        standing.run(1);
        // The pelvis keeps its height in the world (it drops in the character's frame
        // for the right foot, now 10 cm below the plane) and both soles stay on the
        // ground they stood on.
        let pelvis_at = standing.world(pelvis).translation();
        assert!(
            (pelvis_at.y - before.y).abs() < 1e-4,
            "frame {frame}: the pelvis at {pelvis_at}, {before} before"
        );
        for (sole, _) in standing.soles() {
            let ground = if sole.x < 0.0 { 0.0 } else { 0.1 };
            assert!(
                (sole.y - ground).abs() < 1e-3,
                "frame {frame}: a sole at {sole} over {ground}"
            );
        }
    }
    assert!((standing.grounding_state().pelvis_offset() + 0.1).abs() < 1e-5);

    // Beyond the grounding's range (a teleport onto a platform 1 m up), the smoothing
    // starts over: the ground is taken at once, and the pelvis does not hang 1 m below.
    standing.app.insert_resource(Terrain::Step {
        right: 1.1,
        left: 1.1,
    });
    standing
        .app
        .component_mut::<Transform>(standing.robot)
        .translation
        .y = 1.1;
    standing.run(1);
    assert!(
        standing.grounding_state().pelvis_offset().abs() < 1e-6,
        "{}",
        standing.grounding_state().pelvis_offset()
    );
}

#[test]
fn disabled_grounding_puts_the_pelvis_back() {
    let mut standing = standing(
        Terrain::Step {
            right: -0.1,
            left: 0.0,
        },
        |_| {},
    );
    standing.run(30);
    assert!(standing.grounding_state().pelvis_offset() < -0.09);
    standing
        .app
        .component_mut::<IkGrounding>(standing.robot)
        .enabled = false;
    standing.run(1);
    let root = standing.world(standing.joint("Root")).translation();
    assert!(root.distance(root_rest(&standing)) < 1e-6);
}

#[test]
fn the_weight_scales_the_pelvis_drop_and_the_feet_from_the_animation_to_the_ground() {
    let mut standing = standing_on_the_step();
    let rest = root_rest(&standing);
    let root = |standing: &Standing| standing.world(standing.joint("Root")).translation();
    assert!((root(&standing) - (rest - Vec3::Y * 0.08)).length() < 1e-4);
    // Half: the pelvis drops half as far, and each sole stands half way between where
    // the animation puts it (the rest pose: on the ground plane) and its ground.
    standing
        .app
        .component_mut::<IkGrounding>(standing.robot)
        .weight = 0.5;
    standing.run(10);
    assert!(
        (root(&standing) - (rest - Vec3::Y * 0.04)).length() < 1e-4,
        "{}",
        root(&standing)
    );
    for (sole, _) in standing.soles() {
        let ground = STEP.height(sole.x, sole.z);
        assert!(
            (sole.y - 0.5 * ground).abs() < 1e-3,
            "sole {sole} over {ground}"
        );
    }
    // None: the pelvis keeps its input translation to the bit, and the soles stand where
    // the animation puts them.
    standing
        .app
        .component_mut::<IkGrounding>(standing.robot)
        .weight = 0.0;
    standing.run(10);
    let input = rigs::kyle_joint("Root").unwrap().rest_position;
    assert_eq!(
        standing
            .app
            .component::<Transform>(standing.joint("Root"))
            .translation
            .to_array()
            .map(f32::to_bits),
        input.to_array().map(f32::to_bits)
    );
    for (sole, _) in standing.soles() {
        assert!(sole.y.abs() < 1e-3, "sole {sole}");
    }
    // The smoothing went on underneath: back at full weight at once.
    standing
        .app
        .component_mut::<IkGrounding>(standing.robot)
        .weight = 1.0;
    standing.run(1);
    assert!((root(&standing) - (rest - Vec3::Y * 0.08)).length() < 1e-4);
    // A weight out of range is refused: nothing moves, nothing becomes NaN.
    for weight in [f32::NAN, -0.5, 1.5] {
        standing
            .app
            .component_mut::<IkGrounding>(standing.robot)
            .weight = weight;
        standing.run(1);
        assert!((root(&standing) - (rest - Vec3::Y * 0.08)).length() < 1e-4);
    }
}

/// The soles (right, left) after 90 frames on `terrain`, with `joint` (between the
/// grounding's pelvis and the legs, or the pelvis itself) turned by a solve of its own:
/// a one-joint chain whose effector, the joint `effector` below it, reaches for the
/// point it would be at with `joint` turned `angle` radians about `axis` (a target in
/// `joint`'s parent frame, which for the hips moves as the grounding drops the pelvis;
/// the pelvis's parent, the robot, does not move, so a turned pelvis stands on flat
/// ground). Also returns how far `joint` turned, and asserts that every solve converged.
fn soles_with_turned(
    terrain: Terrain,
    turned: Option<(&str, &str, Vec3, f32)>,
) -> ([(Vec3, Vec3); 2], f32) {
    let mut standing = standing(terrain, |_| {});
    let mut solves = standing.legs.to_vec();
    let mut turn = None;
    if let Some((name, below, axis, angle)) = turned {
        let effector = standing.joint(below);
        let joint = match name {
            // A bone put in between the robot and the pelvis (an ancestor of the pelvis).
            "Base" => {
                let robot = standing.robot;
                let world = standing.app.world_mut();
                let base = world.spawn((Transform::default(), ChildOf(robot))).id();
                world.entity_mut(effector).insert(ChildOf(base));
                base
            }
            name => standing.joint(name),
        };
        let world = standing.app.world_mut();
        let local = *world.get::<Transform>(joint).unwrap();
        let offset = world.get::<Transform>(effector).unwrap().translation;
        let parent = world.get::<ChildOf>(joint).unwrap().parent();
        let point =
            local.translation + local.rotation * (Quat::from_axis_angle(axis, angle) * offset);
        let target = world
            .spawn((Transform::from_translation(point), ChildOf(parent)))
            .id();
        solves.push(
            world
                .spawn(IkChain::new(vec![joint], effector, target).with_iterations(30))
                .id(),
        );
        turn = Some((joint, local.rotation));
    }
    standing.run(90);
    for solve in solves {
        let status = standing.app.component::<IkStatus>(solve);
        assert_eq!(status.state, IkState::Converged, "{status:?}");
    }
    let turned = turn.map_or(0.0, |(joint, rest)| {
        let now = standing.app.component::<Transform>(joint).rotation;
        now.angle_between(rest)
    });
    (standing.soles(), turned)
}

#[test]
fn a_joint_another_solve_turns_leaves_the_feet_where_the_animation_puts_them() {
    // The hips swayed 5 degrees (the right thigh down) on a step, the pelvis (the
    // grounding's own joint) leaning 5 degrees forward on flat ground, and a bone above
    // the pelvis leaning everything back (flat ground too): each turned by a
    // solve other than the legs'. The feet stay where they stand without the turn (the
    // grounding reads the input pose, not last frame's result).
    let flat = Terrain::Step {
        right: 0.0,
        left: 0.0,
    };
    let angle = 5f32.to_radians();
    for (terrain, turned) in [
        (STEP, ("Hip", "Right_Thigh_Joint_01", Vec3::Z, angle)),
        (flat, ("Root", "Ribs", Vec3::X, angle)),
        // A bone above the pelvis, at the robot's origin, leaning the whole body 3
        // degrees back: the feet stay, the legs bend.
        (flat, ("Base", "Root", Vec3::X, -3f32.to_radians())),
    ] {
        let angle = turned.3.abs();
        let (plain, _) = soles_with_turned(terrain, None);
        let (soles, turn) = soles_with_turned(terrain, Some(turned));
        assert!(
            (turn - angle).abs() < 0.01,
            "{} turned {turn} rad",
            turned.0
        );
        for ((sole, normal), (plain, _)) in soles.iter().zip(&plain) {
            let ground = terrain.height(sole.x, sole.z);
            assert!((sole.y - ground).abs() < 1e-3, "sole {sole} over {ground}");
            assert!(normal.angle_between(Vec3::Y).to_degrees() < 2.0);
            assert!(
                sole.distance(*plain) < 1e-3,
                "{} turned: the sole at {sole}, without the turn at {plain}",
                turned.0
            );
        }
    }
}

/// A second ground, which counts its casts.
#[derive(SystemParam)]
struct CountingGround<'w> {
    terrain: Res<'w, Terrain>,
    casts: ResMut<'w, Casts>,
}

#[derive(Resource, Default)]
struct Casts(u32);

impl GroundCast for CountingGround<'static> {
    fn cast(
        caster: &mut CountingGround<'_>,
        _character: Entity,
        origin: Vec3,
        direction: Dir3,
        max_distance: f32,
    ) -> Option<GroundHit> {
        caster.casts.0 += 1;
        caster.terrain.hit(origin, direction, max_distance)
    }
}

#[test]
fn a_second_grounding_plugin_adds_nothing() {
    // The test's caster first, then one that counts its casts: the second plugin is
    // refused, so no ray goes through it, and the feet are grounded once.
    let mut standing = standing_with(
        STEP,
        |app| {
            app.init_resource::<Casts>()
                .add_plugins(IkGroundingPlugin::<CountingGround>::default());
        },
        |_| {},
    );
    standing.run(30);
    assert_eq!(standing.app.world().resource::<Casts>().0, 0);
    assert!((standing.grounding_state().pelvis_offset() + 0.08).abs() < 1e-5);
}

#[test]
fn a_leg_switched_off_after_its_solve_is_grounded_from_its_stored_input() {
    // The left leg's chain switched off once it stands on its step: its joints keep the
    // bend it wrote (nothing else writes them), and no solve marks them any more. The
    // grounding still finds that foot where the animation (the rest pose) puts it, from
    // the leg's stored input, not from the bend: its target stays where it was.
    let mut standing = standing_on_the_step();
    let target = standing.grounding().feet[1].target;
    let transform = |standing: &Standing| *standing.app.component::<Transform>(target);
    let before = transform(&standing);
    let offset = standing.grounding_state().pelvis_offset();
    let knee = standing.joint("Left_Knee_Joint_01");
    let bent = standing.app.component::<Transform>(knee).rotation;
    assert!(common::turn_between(bent, Quat::IDENTITY) > 0.1, "{bent}");
    standing
        .app
        .component_mut::<IkChain>(standing.legs[1])
        .settings
        .enabled = false;
    for frame in 0..30 {
        standing.run(1);
        let world = standing.app.world();
        assert!(world.get::<bevy_jacobian_ik::IkDriven>(knee).is_none());
        assert_eq!(world.get::<Transform>(knee).unwrap().rotation, bent);
        let now = transform(&standing);
        assert!(
            now.translation.distance(before.translation) < 1e-5
                && common::turn_between(now.rotation, before.rotation) < 1e-5,
            "frame {frame}: {before:?} became {now:?}"
        );
        assert!((standing.grounding_state().pelvis_offset() - offset).abs() < 1e-6);
    }
}

/// How many errors said that `IkGroundingPlugin::<TestGround>` was refused.
static TEST_GROUND_REFUSED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// A log layer that counts them.
struct Refusals;

impl<S: bevy::log::tracing::Subscriber> bevy::log::tracing_subscriber::Layer<S> for Refusals {
    fn on_event(
        &self,
        event: &bevy::log::tracing::Event<'_>,
        _: bevy::log::tracing_subscriber::layer::Context<'_, S>,
    ) {
        struct Message(String);
        impl bevy::log::tracing::field::Visit for Message {
            fn record_debug(
                &mut self,
                field: &bevy::log::tracing::field::Field,
                value: &dyn std::fmt::Debug,
            ) {
                if field.name() == "message" {
                    self.0 = format!("{value:?}");
                }
            }
        }
        let mut message = Message(String::new());
        event.record(&mut message);
        if *event.metadata().level() == bevy::log::Level::ERROR
            && message
                .0
                .split_once(" is not added")
                .is_some_and(|(refused, _)| refused.contains("TestGround"))
        {
            TEST_GROUND_REFUSED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        }
    }
}

#[test]
fn a_refused_grounding_plugin_says_so_when_added_before_the_log() {
    // Both grounding plugins before Bevy's LogPlugin (as `DefaultPlugins` may come
    // after them): the refusal is logged once the log is there.
    let mut app = common::app();
    app.init_resource::<Casts>()
        .insert_resource(Terrain::Step {
            right: 0.0,
            left: 0.0,
        })
        .add_plugins((
            IkGroundingPlugin::<CountingGround>::default(),
            IkGroundingPlugin::<TestGround>::default(),
            bevy::log::LogPlugin {
                custom_layer: |_| Some(Box::new(Refusals)),
                ..default()
            },
        ));
    app.finish();
    app.update();
    assert_eq!(
        TEST_GROUND_REFUSED.load(std::sync::atomic::Ordering::Relaxed),
        1
    );
}

#[cfg(feature = "mesh-ground")]
#[test]
fn mesh_ground_finds_the_floor_under_the_feet_and_not_the_robots_own_meshes() {
    use bevy::camera::primitives::MeshAabb;
    use bevy_jacobian_ik::MeshGround;

    let mut app = common::app();
    app.add_plugins((
        bevy::asset::AssetPlugin::default(),
        IkGroundingPlugin::<MeshGround>::default(),
    ))
    .init_asset::<Mesh>();
    let world = app.world_mut();
    // A floor whose top is 6 cm below the robot's feet, and a box on the right ankle
    // (the robot's own mesh, which a ray from above would meet first).
    let floor = Mesh::from(Cuboid::new(4.0, 0.1, 4.0));
    let shoe = Mesh::from(Cuboid::new(0.1, 0.05, 0.2));
    let aabbs = [floor.compute_aabb().unwrap(), shoe.compute_aabb().unwrap()];
    let mut meshes = world.resource_mut::<Assets<Mesh>>();
    let (floor, shoe) = (meshes.add(floor), meshes.add(shoe));
    world.spawn((
        Mesh3d(floor),
        Transform::from_xyz(0.0, -0.11, 0.0),
        aabbs[0],
        // What a renderer adds to every mesh (the ray cast reads it).
        Visibility::default(),
    ));
    let (robot, skeleton) = common::spawn_robot(world, Transform::default());
    let ankle = skeleton.joint("Right_Ankle_Joint_01").unwrap();
    world.spawn((Mesh3d(shoe), Transform::default(), aabbs[1], ChildOf(ankle)));
    let feet = leg_feet(world, &skeleton, |leg| leg);
    world
        .entity_mut(robot)
        .insert(IkGrounding::new(skeleton.joint("Root").unwrap(), feet).with_smoothing(0.0));
    // Propagate once so the meshes' global transforms are where they stand.
    app.run_frames(5);
    let state = app.component::<IkGroundingState>(robot);
    assert!(state.grounded(0) && state.grounded(1));
    assert!(
        (state.pelvis_offset() + 0.06).abs() < 1e-4,
        "{}",
        state.pelvis_offset()
    );
    for side in ["Right", "Left"] {
        let ankle = skeleton.joint(&format!("{side}_Ankle_Joint_01")).unwrap();
        let sole = app
            .component::<GlobalTransform>(ankle)
            .transform_point(Vec3::new(0.0, -ANKLE, 0.0));
        assert!((sole.y + 0.06).abs() < 1e-3, "{side} sole at {sole}");
    }
}
