//! The plugin's system sets: [`KinematicsSystems`], in a room below every other, so each
//! job's module can order its systems by them.

use bevy_ecs::prelude::*;

/// The plugin's system sets, named after their jobs. Three run in this order:
/// [`Prepare`](Self::Prepare), [`Solve`](Self::Solve), [`Write`](Self::Write); the
/// others are the steps inside `Prepare` and `Write`, in the order listed.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum KinematicsSystems {
    /// Before the solve: [`ApplyFk`](Self::ApplyFk), [`FindByName`](Self::FindByName),
    /// [`Humanoid`](Self::Humanoid), [`Ground`](Self::Ground). Systems that move targets or joints for this frame's
    /// solve go before or in here.
    Prepare,
    /// In `Prepare`: [`FkController`](crate::FkController) angles are applied and captured.
    ApplyFk,
    /// In `Prepare`: [`IkChainByName`](crate::IkChainByName) chains and [`IkTreeByName`](crate::IkTreeByName) trees are found.
    FindByName,
    /// In `Prepare`: each [`IkHumanoid`](crate::IkHumanoid) finds its bones and builds its
    /// solves, passes its goals on to them and moves its pelvis.
    Humanoid,
    /// In `Prepare`: the grounding ([`IkGrounding`](crate::IkGrounding)) places the
    /// feet's targets on the ground and lowers the pelvis.
    Ground,
    /// Solves every [`IkChain`](crate::IkChain) and [`IkTree`](crate::IkTree) from this frame's local transforms, and
    /// writes the solved rotations to the joints' `Transform`s (but those of the chains
    /// and trees that read a joint another one turns: they wait for `Write`).
    Solve,
    /// After the solve: [`SolveDependents`](Self::SolveDependents),
    /// [`Claim`](Self::Claim), [`Twist`](Self::Twist), [`Announce`](Self::Announce).
    Write,
    /// In `Write`: the chains and trees that read a joint another one turns are solved
    /// and written, one after the other.
    SolveDependents,
    /// In `Write`: the joints each solve turns are marked
    /// [`IkDriven`](crate::IkDriven).
    Claim,
    /// In `Write`: each [`IkTwist`](crate::IkTwist) spreads its source's twist over its bones.
    Twist,
    /// In `Write`: [`IkStateChanged`](crate::IkStateChanged) is triggered for every state that changed.
    Announce,
}
