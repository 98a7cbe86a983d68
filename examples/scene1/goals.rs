//! The goals beyond the coursework: joint limits, the sphere's rotation, the elbow poles.
//!
//! `DemoMode` switches them (from the Kinematics window, `--goals` or the inspector).

use bevy::ecs::system::SystemParam;
use bevy::prelude::*;
use bevy_jacobian_ik::jacobian_ik::rigs::{
    KYLE_LEFT_ARM, KYLE_LEFT_EFFECTOR, KYLE_RIGHT_ARM, KYLE_RIGHT_EFFECTOR, kyle_joint,
};
use bevy_jacobian_ik::prelude::*;
use transform_gizmo_bevy::{GizmoMode, GizmoOptions};

use super::{IkArm, Target};

/// A pole an elbow bends towards (an orange sphere; drag it like the target): the right
/// elbow's, or with both hands the left one's too.
#[derive(Component)]
pub struct Pole {
    /// The left elbow's (shown with both hands only).
    pub left: bool,
}

/// Where the right elbow's pole starts: behind and below the right elbow.
pub const POLE_START: Vec3 = Vec3::new(-0.55, 0.95, -0.45);

/// Where the left elbow's pole starts: the right one's mirror image.
pub const LEFT_POLE_START: Vec3 = Vec3::new(0.55, 0.95, -0.45);

/// The entities the goal switches act on.
#[derive(Resource)]
pub struct GoalEntities {
    pub arm: [Entity; 3],
    /// The left arm, limited too (it reaches by IK when both hands are on).
    pub left_arm: [Entity; 3],
    pub pole: Entity,
    /// The left elbow's pole (with both hands).
    pub left_pole: Entity,
}

/// Human-like limits for an arm (`joints` and the `effector` joint), each about the bone
/// to the next joint: the shoulder swings 100 degrees and twists 60 either way, the elbow
/// 130 and 20, the wrist 70 and 30.
pub fn arm_limits(joints: [&str; 3], effector: &str) -> [IkJointLimits; 3] {
    let bone = |from: &str, to: &str| {
        let position = |name: &str| kyle_joint(name).expect("a Kyle joint").rest_position;
        position(to) - position(from)
    };
    let [shoulder, elbow, wrist] = joints;
    [
        IkJointLimits::cone(bone(shoulder, elbow), 100f32.to_radians(), -1.05, 1.05),
        IkJointLimits::cone(bone(elbow, wrist), 130f32.to_radians(), -0.35, 0.35),
        IkJointLimits::cone(bone(wrist, effector), 70f32.to_radians(), -0.52, 0.52),
    ]
}

/// What switching a goal changes in the scene, as `DemoMode` asks for it.
#[derive(SystemParam)]
pub struct GoalSwitches<'w, 's> {
    commands: Commands<'w, 's>,
    entities: Res<'w, GoalEntities>,
    gizmo: ResMut<'w, GizmoOptions>,
    poles: Query<'w, 's, (&'static Pole, &'static mut Visibility)>,
}

impl GoalSwitches<'_, '_> {
    /// Human-like limits on both arms' joints, or none.
    pub fn set_limits(&mut self, on: bool) {
        let right = self
            .entities
            .arm
            .iter()
            .zip(arm_limits(KYLE_RIGHT_ARM, KYLE_RIGHT_EFFECTOR));
        let left = self
            .entities
            .left_arm
            .iter()
            .zip(arm_limits(KYLE_LEFT_ARM, KYLE_LEFT_EFFECTOR));
        for (joint, limits) in right.chain(left) {
            if on {
                self.commands.entity(*joint).insert(limits);
            } else {
                self.commands.entity(*joint).remove::<IkJointLimits>();
            }
        }
    }

    /// Match the sphere's rotation (and let the gizmo rotate it), or position only. Three
    /// adaptive joints have three degrees of freedom, too few for a position and a
    /// rotation: the orientation goal switches the arm to ball joints.
    pub fn set_orientation(&mut self, chain: &mut IkChain, on: bool) {
        chain.effector.orientation = if on {
            chain.settings.joint_model = IkJointModel::Ball;
            IkOrientation::MATCH_TARGET
        } else {
            IkOrientation::Free
        };
        self.gizmo.gizmo_modes = if on {
            GizmoMode::all_translate() | GizmoMode::all_rotate()
        } else {
            GizmoMode::all_translate()
        };
    }

    /// Bend the right elbow (joint 1 of the chain) towards its pole, or not; the poles
    /// in use are shown: the right one with `on`, the left one with both hands too (the
    /// tree gives its hands the poles of [`GoalEntities`] while `DemoMode::pole` is on:
    /// see `hands::sync_tree_settings`).
    pub fn set_pole(&mut self, chain: &mut IkChain, on: bool, both_hands: bool) {
        chain.effector.pole = on.then_some(IkPole {
            entity: self.entities.pole,
            joint: 1,
        });
        for (pole, mut visibility) in &mut self.poles {
            *visibility = if on && (both_hands || !pole.left) {
                Visibility::Inherited
            } else {
                Visibility::Hidden
            };
        }
    }
}

/// With an orientation goal, axes at the sphere and at the fingertip (they coincide when
/// the rotation is matched); with the poles shown, a line from each elbow to its pole.
pub fn draw_goals(
    mut gizmos: Gizmos,
    chains: Query<&IkChain, With<IkArm>>,
    poles: Query<(&Pole, &Visibility)>,
    globals: Query<&GlobalTransform>,
    targets: Query<Entity, With<Target>>,
    entities: Res<GoalEntities>,
) {
    let Ok(chain) = chains.single() else {
        return;
    };
    if chain.effector.orientation != IkOrientation::Free {
        if let Some(target) = targets.single().ok().and_then(|t| globals.get(t).ok()) {
            gizmos.axes(target.compute_transform().with_scale(Vec3::ONE), 0.12);
        }
        if let Ok(effector) = globals.get(chain.effector.end_effector) {
            let mut frame = effector.compute_transform().with_scale(Vec3::ONE);
            frame.translation = effector.transform_point(chain.effector.effector_offset);
            gizmos.axes(frame, 0.08);
        }
    }
    // A line from each elbow to the pole it bends towards, while that pole is shown.
    for (pole_entity, elbow) in [
        (entities.pole, entities.arm[1]),
        (entities.left_pole, entities.left_arm[1]),
    ] {
        if let Ok((_, visibility)) = poles.get(pole_entity)
            && *visibility != Visibility::Hidden
            && let (Ok(pole), Ok(elbow)) = (globals.get(pole_entity), globals.get(elbow))
        {
            gizmos.line(
                elbow.translation(),
                pole.translation(),
                Color::srgba(1.0, 0.55, 0.1, 0.8),
            );
        }
    }
}
