//! A chain that cannot be solved logs one warning per new reason, not one per frame.
//! (Its own test binary: it installs a global log subscriber that counts warnings.)

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use bevy::log::tracing::{self, Event, Level, Subscriber};
use bevy::log::tracing_subscriber::layer::{Context, Layer, SubscriberExt};
use bevy::log::tracing_subscriber::registry;
use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;
use common::{TestApp, spawn_robot};

struct CountWarnings(Arc<AtomicUsize>);

impl<S: Subscriber> Layer<S> for CountWarnings {
    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        if *event.metadata().level() == Level::WARN {
            self.0.fetch_add(1, Ordering::SeqCst);
        }
    }
}

#[test]
fn one_warning_per_reason() {
    let warnings = Arc::new(AtomicUsize::new(0));
    tracing::subscriber::set_global_default(registry().with(CountWarnings(warnings.clone())))
        .expect("no other subscriber in this test binary");

    let mut app = common::app();
    let world = app.world_mut();
    let (robot, skeleton) = spawn_robot(world, Transform::default());
    let target = Vec3::new(-0.45, 1.1, 0.25);
    let chain = world.spawn(skeleton.right_arm_chain(target)).id();
    let count = || warnings.load(Ordering::SeqCst);

    app.run_frames(5);
    assert_eq!(count(), 0);

    app.component_mut::<IkChain>(chain).settings.method =
        IkMethod::DampedLeastSquares { lambda: -1.0 };
    app.run_frames(10);
    assert_eq!(
        count(),
        1,
        "one warning for the bad lambda, not one a frame"
    );

    app.component_mut::<IkChain>(chain).effector.target = IkTarget::Point(Vec3::NAN);
    app.component_mut::<IkChain>(chain).settings.method = IkMethod::default();
    app.run_frames(10);
    assert_eq!(count(), 2, "a new reason warns once more");

    app.component_mut::<IkChain>(chain).effector.target = IkTarget::Point(target);
    app.run_frames(10);
    assert_eq!(count(), 2);
    assert_eq!(app.component::<IkStatus>(chain).state, IkState::Converged);

    // A chain by name whose names never appear (a typo: the joint is `..._01`) is
    // reported once.
    app.world_mut().entity_mut(robot).insert(IkChainByName::new(
        "Right_Wrist_Joint_1",
        2,
        "Right_Middle_Finger_Joint_01c",
        IkChain::default().with_target(target),
    ));
    for _ in 0..(bevy_jacobian_ik::NAME_WAIT_FRAMES + 20) {
        app.update();
    }
    assert_eq!(
        count(),
        3,
        "one warning for the missing names, not one a frame"
    );
    assert!(app.world().get::<IkChain>(robot).is_none());
}
