//! The body that follows its goals: the pelvis moved towards its goal (or, with
//! stepping, kept under the head's), and the feet planted, each stepping when the body
//! has left it too far behind or turned too far from it.

use bevy_ecs::prelude::*;
use bevy_math::{Affine3A, Quat, Vec3};
use bevy_time::Time;
use bevy_transform::components::Transform;

use super::names::HumanoidBone as B;
use super::{IkHumanoid, IkHumanoidState, IkHumanoidStepping};
use crate::ground::{GroundProbes, IkGroundingState};
use crate::hierarchy::IkHierarchy;

/// The rest pose the body's following is measured from, in the character root's frame.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct RestPose {
    pub hips: Vec3,
    pub hips_rotation: Quat,
    pub head: Vec3,
    pub head_rotation: Quat,
    pub feet: [Vec3; 2],
    pub feet_rotation: [Quat; 2],
    /// Where each foot stands on the ground, from its ankle along the ground: to below
    /// the middle of the foot with toes (as the grounding's sole), else none.
    pub soles: [Vec3; 2],
    pub thighs: [Vec3; 2],
    /// Each leg's length, thigh to knee to ankle.
    pub legs: [f32; 2],
}

/// How far a planted leg may stretch, as a share of its length: the pelvis stays low
/// enough for both, so the planted feet hold.
const LEG_STRETCH: f32 = 0.98;

/// How far a planted foot may hold the hips below where the head would have them before
/// it steps (at half of it), metres.
const MAX_DROP: f32 = 0.03;

/// Where a foot stands, in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Plant {
    at: Vec3,
    rotation: Quat,
}

/// A step under way: foot 0 (left) or 1 (right), from where it stood to where the body
/// wants it, `elapsed` seconds into it.
#[derive(Clone, Copy, Debug)]
struct Step {
    foot: usize,
    from: Plant,
    elapsed: f32,
}

/// The planted feet and the step under way.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Feet {
    planted: Option<[Plant; 2]>,
    step: Option<Step>,
    /// The hips' world position in the last frame, for the body's speed.
    hips: Option<Vec3>,
    /// How far each planted foot held the hips below the head's, in the last frame.
    drops: [f32; 2],
    /// How far the body has turned after the head's goal about up, from the root's
    /// facing, radians.
    body_yaw: f32,
}

impl Feet {
    /// The foot stepping now, if one is.
    pub fn stepping(&self) -> Option<B> {
        self.step.map(|step| [B::LeftFoot, B::RightFoot][step.foot])
    }

    /// One frame of `dt` seconds of the feet: each planted one on the `ground` found
    /// under it (its height above the root's plane, if found), the step under way taken
    /// on towards its `landing` (and planted there at its end), or a step started when
    /// one is due; the feet's poses this frame.
    fn advance(
        &mut self,
        wanted: &[Plant; 2],
        landing: &[Plant; 2],
        ground: [Option<f32>; 2],
        standing: bool,
        dt: f32,
        stepping: &IkHumanoidStepping,
    ) -> [Plant; 2] {
        let drops = self.drops;
        let planted = self.planted.get_or_insert(*wanted);
        for foot in 0..2 {
            if let Some(height) = ground[foot]
                && self.step.is_none_or(|step| step.foot != foot)
            {
                planted[foot].at.y = wanted[foot].at.y + height;
            }
        }
        let mut poses = *planted;
        match &mut self.step {
            Some(step) => {
                step.elapsed += dt;
                let s = (step.elapsed / stepping.time.max(1e-3)).clamp(0.0, 1.0);
                poses[step.foot] = stepping_pose(step.from, landing[step.foot], s, stepping.height);
                if s >= 1.0 {
                    planted[step.foot] = poses[step.foot];
                    self.step = None;
                }
            }
            None => {
                if let Some(foot) = due(drops, planted, wanted, stepping, standing) {
                    self.step = Some(Step {
                        foot,
                        from: planted[foot],
                        elapsed: 0.0,
                    });
                }
            }
        }
        poses
    }
}

/// The hips' target for the body to follow the head (with stepping and a head goal, and
/// no pelvis goal): the head's target less the rest pose's hips-to-head offset, no higher
/// than the rest pose's hips, and low enough for the planted feet to be in reach; turned
/// about up after the head goal's rotation (when it has one) once that has turned more
/// than the stepping's `body_turn` from the body (noted in `body_yaw`); in world space,
/// with the goal's weight and whether it turns the hips.
fn under_the_head(
    humanoid: &IkHumanoid,
    state: &IkHumanoidState,
    root: Affine3A,
    hierarchy: &IkHierarchy,
    drops: &mut [f32; 2],
    body_yaw: &mut f32,
) -> Option<(Affine3A, f32, bool)> {
    let stepping = humanoid.stepping?;
    let rig = state.rig.as_ref()?;
    let rest = &rig.rest;
    let head = humanoid.head?;
    let target = hierarchy.world(head.target)?;
    let at = Vec3::from(target.translation);
    let (_, root_rotation, _) = root.to_scale_rotation_translation();
    let turned = head.rotation_weight > 0.0;
    if turned {
        // The head goal's turn about up from the rest pose's head, and the body after it,
        // at most `body_turn` behind.
        let (_, rotation, _) = target.to_scale_rotation_translation();
        let rest_head = root_rotation * rest.head_rotation;
        let head_yaw = yaw_angle(rotation * rest_head.inverse(), rig.forward);
        let lag = stepping.body_turn.max(0.0);
        let behind = wrap(head_yaw - *body_yaw);
        if behind.abs() > lag {
            *body_yaw = wrap(*body_yaw + behind - lag.copysign(behind));
        }
    } else {
        *body_yaw = 0.0;
    }
    let turn = Quat::from_rotation_y(*body_yaw);
    let rest_hips = root.transform_point3(rest.hips);
    let mut hips = at + turn * root.transform_vector3(rest.hips - rest.head);
    hips.y = hips.y.min(rest_hips.y);
    let height = hips.y;
    let stepping = state.feet.step.map(|step| step.foot);
    for (foot, plant) in state.feet.planted.into_iter().flatten().enumerate() {
        if stepping == Some(foot) {
            continue;
        }
        let thigh = root.transform_vector3(rest.thighs[foot] - rest.hips);
        // As far as the rest pose stretches the leg, or a little short of straight.
        let standing = rest.thighs[foot].distance(rest.feet[foot]);
        let reach = (LEG_STRETCH * rest.legs[foot]).max(standing);
        let off = hips + thigh - plant.at;
        let along = reach * reach - off.x * off.x - off.z * off.z;
        let limit = if along > 0.0 {
            plant.at.y - thigh.y + along.sqrt()
        } else {
            f32::NEG_INFINITY
        };
        drops[foot] = (height - limit).max(0.0);
        // (Lower still if need be: a planted foot does not slide.)
        if limit.is_finite() {
            hips.y = hips.y.min(limit);
        }
    }
    let hips_rotation = (turn * root_rotation * rest.hips_rotation).normalize();
    Some((
        Affine3A::from_rotation_translation(hips_rotation, hips),
        head.weight,
        turned,
    ))
}

/// `angle` wrapped into `[-pi, pi]`.
fn wrap(angle: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    (angle + PI).rem_euclid(TAU) - PI
}

/// Where `humanoid`'s `hips` should go, in their parent's frame (translation, rotation),
/// with the goal's weight and whether it turns them: its pelvis goal's target, or, with
/// stepping, under its head (noting in `drops` how far each planted foot held them down).
fn pelvis_goal(
    root: Entity,
    hips: Entity,
    humanoid: &IkHumanoid,
    state: &IkHumanoidState,
    hierarchy: &IkHierarchy,
    drops: &mut [f32; 2],
    body_yaw: &mut f32,
) -> Option<(Vec3, Quat, f32, bool)> {
    let root_frame = hierarchy.world(root).unwrap_or(Affine3A::IDENTITY);
    let (target, weight, turned) = match humanoid.pelvis {
        Some(goal) => hierarchy
            .world(goal.target)
            .map(|target| (target, goal.weight, goal.rotation_weight > 0.0)),
        None => under_the_head(humanoid, state, root_frame, hierarchy, drops, body_yaw),
    }
    .filter(|(_, weight, _)| weight * humanoid.weight > 0.0)?;
    let parent = hierarchy
        .local(hips)
        .and_then(|(_, parent)| parent)
        .and_then(|parent| hierarchy.world(parent))
        .unwrap_or(Affine3A::IDENTITY);
    let (_, rotation, translation) = (parent.inverse() * target).to_scale_rotation_translation();
    (translation.is_finite() && rotation.is_finite()).then_some((
        translation,
        rotation,
        (weight * humanoid.weight).min(1.0),
        turned,
    ))
}

/// Moves each humanoid's hips towards its pelvis goal (or, with stepping, under its head),
/// from their input pose (the animation's, or the one they held before the humanoid moved
/// them), and back to it when the goal goes.
pub(crate) fn follow_pelvis(
    mut humanoids: Query<(
        Entity,
        &IkHumanoid,
        &mut IkHumanoidState,
        Option<&IkGroundingState>,
    )>,
    mut transforms: ParamSet<(IkHierarchy, Query<&mut Transform>)>,
) {
    for (root, humanoid, mut state, grounding) in &mut humanoids {
        let Some(rig) = &state.rig else {
            continue;
        };
        let follows_head = humanoid.stepping.is_some() && humanoid.head.is_some();
        if humanoid.pelvis.is_none() && !follows_head && state.pelvis.written.is_none() {
            // No goal for the pelvis, and nothing of the humanoid's to put back.
            continue;
        }
        let hips = rig.bones.bone(B::Hips);
        let mut drops = [0.0; 2];
        let mut body_yaw = state.feet.body_yaw;
        let local_goal = pelvis_goal(
            root,
            hips,
            humanoid,
            &state,
            &transforms.p0(),
            &mut drops,
            &mut body_yaw,
        );
        let state = state.bypass_change_detection();
        state.feet.drops = drops;
        state.feet.body_yaw = body_yaw;
        let mut query = transforms.p1();
        let Ok(mut transform) = query.get_mut(hips) else {
            continue;
        };
        let current = (transform.translation, transform.rotation);
        let ours = state.pelvis.written.is_some_and(|(translation, rotation)| {
            rotation == current.1
                && (translation == current.0
                    || grounding.and_then(IkGroundingState::written_pelvis) == Some(current.0))
        });
        if !ours {
            state.pelvis.input = current;
        }
        let (input_translation, input_rotation) = state.pelvis.input;
        match local_goal {
            Some((translation, rotation, weight, turned)) => {
                let translation = input_translation.lerp(translation, weight);
                let rotation = if turned {
                    input_rotation.slerp(rotation, weight).normalize()
                } else {
                    input_rotation
                };
                if (transform.translation, transform.rotation) != (translation, rotation) {
                    transform.translation = translation;
                    transform.rotation = rotation;
                }
                state.pelvis.written = Some((translation, rotation));
            }
            None => {
                if ours && state.pelvis.written.take().is_some() {
                    transform.translation = input_translation;
                    transform.rotation = input_rotation;
                }
            }
        }
    }
}

/// The rotation about up (world Y) that `rotation` turns the forward `forward` by.
fn yaw(rotation: Quat, forward: Vec3) -> Quat {
    Quat::from_rotation_y(yaw_angle(rotation, forward))
}

/// The angle about up (world Y) that `rotation` turns the forward `forward` by, radians
/// (0 when it has no direction).
fn yaw_angle(rotation: Quat, forward: Vec3) -> f32 {
    let turned = rotation * forward;
    let angle = wrap(turned.x.atan2(turned.z) - forward.x.atan2(forward.z));
    if angle.is_finite() { angle } else { 0.0 }
}

/// Where the body wants its feet: the rest pose's feet about the hips as they stand now
/// (turned by the hips' turn about up), on the root's ground.
fn wanted(rest: &RestPose, root: Affine3A, hips: Affine3A, forward: Vec3) -> [Plant; 2] {
    let (_, root_rotation, _) = root.to_scale_rotation_translation();
    let (_, hips_rotation, _) = hips.to_scale_rotation_translation();
    let turn = yaw(
        hips_rotation * (root_rotation * rest.hips_rotation).inverse(),
        forward,
    );
    let hips_at = Vec3::from(hips.translation);
    [0, 1].map(|foot| {
        let mut at = hips_at + turn * root.transform_vector3(rest.feet[foot] - rest.hips);
        at.y = root.transform_point3(rest.feet[foot]).y;
        Plant {
            at,
            rotation: (turn * root_rotation * rest.feet_rotation[foot]).normalize(),
        }
    })
}

/// A step's pose `s` of the way through (0 to 1): eased along the ground, lifted by
/// `height` at its middle.
fn stepping_pose(from: Plant, to: Plant, s: f32, height: f32) -> Plant {
    let eased = s * s * (3.0 - 2.0 * s);
    Plant {
        at: from.at.lerp(to.at, eased) + Vec3::Y * height * (s * core::f32::consts::PI).sin(),
        rotation: from.rotation.slerp(to.rotation, eased).normalize(),
    }
}

/// The speed under which the body counts as standing, metres a second.
const STANDING: f32 = 0.05;

/// The share of the step length a foot may be off where the body wants it once the body
/// stands: beyond it, the foot steps back under the body.
const SETTLE: f32 = 0.2;

/// The foot that should step, if one should: the one farther from where the body wants
/// it, once it is more than the step length away or turned more than the turn (or, the
/// body standing, a fifth of the step length away); before it, a foot that holds the
/// hips down.
fn due(
    drops: [f32; 2],
    planted: &[Plant; 2],
    wanted: &[Plant; 2],
    stepping: &IkHumanoidStepping,
    standing: bool,
) -> Option<usize> {
    // A foot that holds the body down steps first.
    if let Some(foot) = (0..2).find(|foot| drops[*foot] > MAX_DROP * 0.5) {
        return Some(foot);
    }
    let off = |foot: usize| {
        let d = planted[foot].at - wanted[foot].at;
        Vec3::new(d.x, 0.0, d.z).length()
    };
    let foot = if off(0) >= off(1) { 0 } else { 1 };
    let turned = planted[foot].rotation.angle_between(wanted[foot].rotation);
    let length = if standing {
        stepping.length * SETTLE
    } else {
        stepping.length
    };
    (off(foot) > length || turned > stepping.turn).then_some(foot)
}

/// Keeps each stepping humanoid's feet planted, and steps them (one at a time) after the
/// body: writes the targets its legs reach for.
pub(crate) fn plant_feet(
    time: Option<Res<Time>>,
    mut humanoids: Query<(Entity, &IkHumanoid, &mut IkHumanoidState)>,
    mut transforms: ParamSet<(IkHierarchy, Query<&mut Transform>)>,
    mut probes: Query<&mut GroundProbes>,
) {
    // Without Bevy's time, a step takes as many frames as it would at 60 a second.
    let dt = time.map_or(1.0 / 60.0, |time| time.delta_secs());
    for (root, humanoid, mut state) in &mut humanoids {
        let (Some(stepping), Some(rig)) = (humanoid.stepping, &state.rig) else {
            continue;
        };
        let Some(plants) = rig.plants else {
            continue;
        };
        let hierarchy = transforms.p0();
        let root_frame = hierarchy.world(root).unwrap_or(Affine3A::IDENTITY);
        let Some(hips) = hierarchy.world(rig.bones.bone(B::Hips)) else {
            continue;
        };
        let wanted = wanted(&rig.rest, root_frame, hips, rig.forward);
        if !wanted
            .iter()
            .all(|plant| plant.at.is_finite() && plant.rotation.is_finite())
        {
            continue;
        }
        let (soles, feet_rotation) = (rig.rest.soles, rig.rest.feet_rotation);
        let feet = &mut state.bypass_change_detection().feet;
        // A step lands ahead of the body by half a step's travel at its speed (at most
        // half a step length), as a walker's foot does.
        let hips_at = Vec3::from(hips.translation);
        let speed = feet
            .hips
            .map_or(Vec3::ZERO, |last| (hips_at - last) / dt.max(1e-4));
        feet.hips = Some(hips_at);
        let lead = (Vec3::new(speed.x, 0.0, speed.z) * stepping.time * 0.5)
            .clamp_length_max(stepping.length * 0.5);
        // With grounding, the ground the caster found under the landing points and the
        // planted feet in the last frame (see `GroundProbes`): the feet land on it and
        // stand on it.
        // (As heights above the root's plane now.)
        let plane = root_frame.translation.y;
        let heights: [Option<f32>; 4] = probes
            .get(root)
            .map_or([None; 4], GroundProbes::heights)
            .map(|height| height.map(|height| height - plane));
        // The ground is found under where each foot stands (see `RestPose::soles`).
        let (_, root_rotation, _) = root_frame.to_scale_rotation_translation();
        let sole = |plant: &Plant, foot: usize| {
            let turn = plant.rotation * (root_rotation * feet_rotation[foot]).inverse();
            turn * root_frame.transform_vector3(soles[foot])
        };
        let on_plane = wanted.map(|plant| plant.at + lead);
        let landing: [Plant; 2] = core::array::from_fn(|foot| Plant {
            at: on_plane[foot] + Vec3::Y * heights[foot].unwrap_or(0.0),
            ..wanted[foot]
        });
        let standing = speed.length() < STANDING;
        let poses = feet.advance(
            &wanted,
            &landing,
            [heights[2], heights[3]],
            standing,
            dt,
            &stepping,
        );
        if let Ok(mut probes) = probes.get_mut(root) {
            // (Where the feet are planted after this frame's step.)
            let planted = feet.planted.unwrap_or(wanted);
            let landing = (0..2).map(|foot| on_plane[foot] + sole(&wanted[foot], foot));
            let planted = (0..2).map(|foot| {
                planted[foot].at.with_y(wanted[foot].at.y) + sole(&planted[foot], foot)
            });
            probes
                .bypass_change_detection()
                .set_points(landing.chain(planted));
        }
        let mut query = transforms.p1();
        for (entity, pose) in plants.into_iter().zip(poses) {
            if let Ok(mut transform) = query.get_mut(entity)
                && (transform.translation, transform.rotation) != (pose.at, pose.rotation)
            {
                transform.translation = pose.at;
                transform.rotation = pose.rotation;
            }
        }
    }
}
