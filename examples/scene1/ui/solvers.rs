//! The solvers the Kinematics window shows and edits, and which one moves the right hand.
//!
//! The right arm's chain, the both-hands tree (which moves the right hand while both
//! hands are on) and the head's look-at chain.

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_egui::egui;
use bevy_jacobian_ik::IkCache;
use bevy_jacobian_ik::prelude::*;

use super::super::hands::{BothHands, HeadLook};
use super::super::mode::DemoMode;
use super::super::{IkArm, Target};
use super::history::ErrorHistory;
use super::{UiState, goals, method, status};

#[derive(SystemParam)]
pub struct Solvers<'w, 's> {
    arm: Query<'w, 's, (Entity, &'static mut IkChain, &'static IkStatus), With<IkArm>>,
    trees: Query<
        'w,
        's,
        (
            Entity,
            &'static mut IkTree,
            &'static IkStatus,
            &'static IkCache,
        ),
        With<BothHands>,
    >,
    heads: Query<'w, 's, &'static IkStatus, With<HeadLook>>,
    targets: Query<'w, 's, Entity, With<Target>>,
}

impl Solvers<'_, '_> {
    /// "Options IK", the goals and both hands, and the status. Each component is written
    /// only where the window changed it (a write marks it changed, which the plugin
    /// answers by resolving its joints again).
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        state: &mut UiState,
        mode: &mut DemoMode,
        history: &ErrorHistory,
    ) {
        let Ok((arm, mut chain, chain_status)) = self.arm.single_mut() else {
            return;
        };
        // The tree, while it moves the right hand.
        let mut tree = self.trees.single_mut().ok().filter(|_| mode.both_hands);

        let mut settings = chain.settings;
        method::section(ui, &mut state.methods, &mut settings);
        // The closed form takes position goals only: its orientation switch is greyed
        // (and off: see `mode::apply_mode`).
        let two_bone = matches!(settings.method, IkMethod::TwoBone { .. });
        // "IK enabled" is the tree's while both hands are on.
        let (solver, mut enabled) = match &tree {
            Some((entity, tree, ..)) => (*entity, tree.settings.enabled),
            None => (arm, settings.enabled),
        };
        method::enabled_row(ui, state, &mut enabled, solver, self.targets.single().ok());
        match &mut tree {
            Some((_, tree, ..)) if tree.settings.enabled != enabled => {
                tree.settings.enabled = enabled;
            }
            Some(_) => {}
            None => settings.enabled = enabled,
        }
        if settings != chain.settings {
            chain.settings = settings;
        }

        ui.separator();
        let mut orientation = chain.effector.orientation;
        let mut weights = tree
            .as_ref()
            .map_or([1.0; 2], |(_, tree, ..)| hand_weights(tree));
        goals::section(
            ui,
            mode,
            &mut orientation,
            &mut weights,
            two_bone,
            &mut state.spots,
        );
        if orientation != chain.effector.orientation {
            chain.effector.orientation = orientation;
        }
        if let Some((_, tree, ..)) = &mut tree
            && hand_weights(tree) != weights
        {
            for (effector, weight) in tree.effectors.iter_mut().zip(weights) {
                effector.weight = weight;
            }
        }

        ui.separator();
        let hands = tree.as_ref().map(|(.., cache)| *cache);
        let report = status::Report {
            status: tree
                .as_ref()
                .map_or(chain_status, |(_, _, status, _)| *status),
            hands,
            orientation: chain.effector.orientation != IkOrientation::Free,
            head_aim: mode.look.then(|| head_aim(&self.heads, hands)).flatten(),
        };
        status::section(ui, &report, history);
    }
}

/// How far the head's line of sight passes the sphere: with both hands (`hands`, the
/// tree's cache) the tree's third effector, else (or with the two-bone method, which
/// leaves the look-at to it) the head's own chain.
fn head_aim(heads: &Query<&IkStatus, With<HeadLook>>, hands: Option<&IkCache>) -> Option<f32> {
    hands
        .and_then(|cache| cache.effector_errors().nth(2).map(|(aim, _)| aim))
        .or_else(|| heads.single().ok().map(|status| status.error))
}

/// The hands' weights in the tree, right then left.
fn hand_weights(tree: &IkTree) -> [f32; 2] {
    [0, 1].map(|k| tree.effectors[k].weight)
}
