//! `fusenav drive --video`: a picture of each step of a driven route, made
//! after the drive from its records (the world is a function of time, so
//! the step is rendered again from the ego's pose): the camera with the
//! plan, and a bird's-eye view with the scan, the plan, the controller's
//! aim point (blue), the other agents, the parked cars, the lights at their stop
//! lines, the speed limit signs in their faces' colours and the ego's box. A
//! step with an infraction has a red border.

use fusenav_core::Pose;
use fusenav_eval::draw::{bird_view, bird_view_mark, bird_view_outline, border, camera_view, tile};
use fusenav_kitti::sidecar::{BevGrid, LightState, ObjectClass};
use fusenav_synth::objects::{ego_box, UprightBox};
use fusenav_synth::scene::FrameScene;
use fusenav_synth::traffic::SpeedSign;
use fusenav_synth::SequenceRenderer;
use image::{Rgb, RgbImage};

use crate::policy::sensor_frame;
use crate::RouteResult;

const EGO: Rgb<u8> = Rgb([250, 250, 250]);
const PARKED: Rgb<u8> = Rgb([150, 150, 165]);
const VEHICLE: Rgb<u8> = Rgb([235, 150, 30]);
const PERSON: Rgb<u8> = Rgb([230, 60, 230]);
const EVENT: Rgb<u8> = Rgb([255, 30, 30]);

fn light_colour(state: LightState) -> Rgb<u8> {
    match state {
        LightState::Green => Rgb([40, 230, 70]),
        LightState::Amber => Rgb([250, 190, 20]),
        LightState::Red => Rgb([250, 40, 40]),
    }
}

/// Ego-frame (x, y) of a world point.
fn to_ego(pose: &Pose, x: f32, y: f32, z: f64) -> [f32; 2] {
    let p = pose.inverse_transform_point(&nalgebra::Point3::new(f64::from(x), f64::from(y), z));
    [p.x as f32, p.y as f32]
}

fn outline(image: &mut RgbImage, pose: &Pose, b: &UprightBox, colour: Rgb<u8>) {
    let z = f64::from(b.center.z);
    let corners: Vec<[f32; 2]> = b
        .corners()
        .iter()
        .map(|&(x, y)| to_ego(pose, x, y, z))
        .collect();
    bird_view_outline(image, &corners, colour);
}

/// The picture of step `k` of `result`, a drive of `world`'s route.
pub fn step_picture(world: &SequenceRenderer, result: &RouteResult, k: usize) -> Option<RgbImage> {
    let (record, pose) = (result.records.get(k)?, result.poses.get(k)?);
    let scene = FrameScene::at(&world.world, record.time_s);
    let frame = sensor_frame(world, record.step, pose, &scene);
    let camera = camera_view(&frame, &[], &record.waypoints)?;
    let mut bev = bird_view(
        &frame,
        &BevGrid::default(),
        &[],
        &record.waypoints,
        record.plan.aim,
    );
    for parked in &world.world.parked {
        outline(&mut bev, pose, &parked.upright_box(), PARKED);
    }
    for agent in &scene.agents {
        let colour = match agent.class {
            ObjectClass::Car => VEHICLE,
            ObjectClass::Cyclist | ObjectClass::Pedestrian => PERSON,
        };
        outline(&mut bev, pose, &UprightBox::agent(agent), colour);
    }
    if let (Some(expert), Some(road)) = (&world.expert_knowledge, world.world.roads.roads.first()) {
        for light in &expert.world.lights {
            let (at, _) = road.sample(light.s);
            let state = light.cycle.state(record.time_s);
            bird_view_mark(
                &mut bev,
                to_ego(pose, at.x, at.y, pose.translation.z),
                5.0,
                light_colour(state),
            );
        }
    }
    for sign in &world.world.speed_signs {
        let face = SpeedSign::face(sign.limit_mps).map(|c| (c * 255.0).round() as u8);
        bird_view_mark(
            &mut bev,
            to_ego(pose, sign.pole.x, sign.pole.y, pose.translation.z),
            3.0,
            Rgb(face),
        );
    }
    outline(&mut bev, pose, &ego_box(pose), EGO);
    let mut picture = tile(&[&camera, &bev], true);
    if result.events.iter().any(|e| e.step == record.step) {
        border(&mut picture, 6, EVENT);
    }
    Some(picture)
}
