//! What the plugin tells observers: a chain's or tree's state changed.

use bevy_ecs::prelude::*;
use bevy_reflect::prelude::*;

use crate::solve::IkFrame;
use crate::status::IkState;

/// Triggered on an [`IkChain`] or [`IkTree`] entity when its [`IkStatus::state`]
/// changes (from `Pending` to the first solve's state, `Converged` to `Unreachable`, to
/// `Invalid(reason)`, or from one invalid reason to another), after the frame's solves
/// are written, so a game reacts without polling the status.
///
/// ```
/// use bevy_ecs::prelude::*;
/// use bevy_jacobian_ik::{IkState, IkStateChanged};
///
/// fn out_of_reach(changed: On<IkStateChanged>) {
///     if changed.state == IkState::Unreachable {
///         println!("{} cannot reach its target: take a step", changed.entity);
///     }
/// }
///
/// let mut world = World::new();
/// world.add_observer(out_of_reach);
/// ```
///
/// [`IkChain`]: crate::IkChain
/// [`IkTree`]: crate::IkTree
/// [`IkStatus::state`]: crate::IkStatus::state
#[derive(EntityEvent, Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Debug)]
pub struct IkStateChanged {
    /// The chain or tree.
    pub entity: Entity,
    /// The state before this frame's solve.
    pub previous: IkState,
    /// The state now.
    pub state: IkState,
}

/// Whether a solve's state changed this frame.
pub(crate) fn state_changed(frame: Res<IkFrame>) -> bool {
    !frame.changes.is_empty()
}

/// Triggers [`IkStateChanged`] for every solve whose state changed this frame (in no
/// particular order between solves). Exclusive, so the observers run here and now (each
/// event's observers' commands applied before the next event): commands would need a
/// sync point of their own every frame (two of Bevy's allocations), whether a state
/// changed or not.
pub(crate) fn announce_state_changes(world: &mut World) {
    let mut changes = core::mem::take(&mut world.resource_mut::<IkFrame>().changes);
    for (entity, previous, state) in changes.drain(..) {
        world.trigger(IkStateChanged {
            entity,
            previous,
            state,
        });
        world.flush();
    }
    // The buffer goes back, so the next change allocates nothing (only the solve
    // systems note changes).
    world.resource_mut::<IkFrame>().changes = changes;
}
