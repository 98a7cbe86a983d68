//! The right hand's error over the last seconds, which the status plot shows.

use std::collections::VecDeque;

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use super::super::IkArm;
use super::super::hands::BothHands;
use super::super::mode::DemoMode;

/// How far back the plot goes.
pub const HISTORY_SECONDS: f64 = 6.0;

/// The right hand's error over the last [`HISTORY_SECONDS`], as (seconds, millimetres).
#[derive(Resource, Default)]
pub struct ErrorHistory {
    pub samples: VecDeque<[f64; 2]>,
}

/// Records this frame's error of the solver moving the right hand: the tree with both
/// hands on, else the chain.
pub fn record_error(
    time: Res<Time>,
    chains: Query<&IkStatus, With<IkArm>>,
    trees: Query<&IkStatus, With<BothHands>>,
    mode: Res<DemoMode>,
    mut history: ResMut<ErrorHistory>,
) {
    let status = if mode.both_hands {
        trees.single()
    } else {
        chains.single()
    };
    let Ok(status) = status else {
        return;
    };
    if matches!(status.state, IkState::Pending | IkState::Invalid(_)) {
        return;
    }
    let now = time.elapsed_secs_f64();
    history
        .samples
        .push_back([now, f64::from(status.error) * 1000.0]);
    while history
        .samples
        .front()
        .is_some_and(|s| s[0] < now - HISTORY_SECONDS)
    {
        history.samples.pop_front();
    }
}
