//! The demo's switches in one resource, `DemoMode`, and the system the scene follows.
//!
//! Which goals are on, whether both hands reach, whether the head looks at the sphere:
//! the Kinematics window, the command line and the inspector change `DemoMode`;
//! `apply_mode` makes the scene follow it.

use bevy::prelude::*;
use bevy_jacobian_ik::prelude::*;

use super::IkArm;
use super::goals::GoalSwitches;
use super::hands::HandSwitches;

/// The demo's switches. Systems that need a switch read it here, never back from the
/// scene; the scene (components, the gizmo's modes, which spheres are shown) is derived
/// from it by [`apply_mode`]. Reflected, so the inspector shows and edits it.
#[derive(Resource, Reflect, Clone, Copy, Debug, PartialEq)]
#[reflect(Resource, Default)]
pub struct DemoMode {
    /// Joint limits on both arms (`--goals`).
    pub limits: bool,
    /// The right hand matches the white sphere's rotation, and the gizmo rotates the
    /// sphere too (`--goals`).
    pub orientation: bool,
    /// The right elbow bends towards the orange pole, which is shown (`--goals`); with
    /// `both_hands` the left elbow bends towards a pole of its own too.
    pub pole: bool,
    /// The left hand reaches for the blue sphere, which is shown; both arms are solved by
    /// one `IkTree` (`--both-hands`).
    pub both_hands: bool,
    /// With both hands, the ribs lean with the arms (a joint both hands share), but for
    /// the two-bone method (whose limbs are the arms).
    pub lean: bool,
    /// The head looks at the white sphere (`--look`).
    pub look: bool,
    /// The steps and the slope are shown, the feet planted on them, and the arrow keys
    /// walk the robot (`--terrain`).
    pub terrain: bool,
}

/// The scene as `setup` spawns it: every switch off, the ribs free to lean.
impl Default for DemoMode {
    fn default() -> Self {
        Self {
            limits: false,
            orientation: false,
            pole: false,
            both_hands: false,
            lean: true,
            look: false,
            terrain: false,
        }
    }
}

/// Makes the scene follow [`DemoMode`]: each switch that changed since the last run is
/// applied once, so what the window or the inspector edits on the components stays (the
/// joint model after the orientation goal chose ball joints, say). The two-bone method
/// takes no orientation goal (it would make every solve invalid): with it, that switch
/// goes off, whoever set it.
pub fn apply_mode(
    mut mode: ResMut<DemoMode>,
    mut applied: Local<DemoMode>,
    mut goals: GoalSwitches,
    mut hands: HandSwitches,
    mut arms: Query<&mut IkChain, With<IkArm>>,
) {
    let Ok(mut chain) = arms.single_mut() else {
        return;
    };
    if mode.orientation && matches!(chain.settings.method, IkMethod::TwoBone { .. }) {
        mode.orientation = false;
    }
    let (new, old) = (*mode, *applied);
    if new == old {
        return;
    }
    if new.limits != old.limits {
        goals.set_limits(new.limits);
    }
    if new.orientation != old.orientation {
        goals.set_orientation(&mut chain, new.orientation);
    }
    if new.both_hands != old.both_hands {
        hands.set_active(&mut chain, new.both_hands);
    }
    if (new.pole, new.both_hands) != (old.pole, old.both_hands) {
        goals.set_pole(&mut chain, new.pole, new.both_hands);
    }
    *applied = new;
}
