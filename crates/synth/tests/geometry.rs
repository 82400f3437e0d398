//! The generated world holds together, checked on the test part's drives of
//! the default dataset (KITTI 09 and 10 slices with junctions and slopes):
//! no holes in the ground, roads and terrain one smooth surface, every object
//! resting on it, no two objects inside each other, and pedestrians on the
//! carriageway only while they cross it.

use fusenav_synth::agents::Motion;
use fusenav_synth::camera::world_from_ego;
use fusenav_synth::geometry::{Shape, V3};
use fusenav_synth::materials::Material;
use fusenav_synth::objects::{ego_box, UprightBox};
use fusenav_synth::road::Zone;
use fusenav_synth::scene::ParkedCar;
use fusenav_synth::{SequenceRenderer, SynthConfig};

/// The default dataset's config at a quarter of the resolution.
fn config() -> SynthConfig {
    let mut config = SynthConfig {
        kitti_odometry: Some(
            fusenav_kitti::fixtures::kitti_fixtures()
                .expect("KITTI fixtures")
                .join("odometry"),
        ),
        ..SynthConfig::default_dataset()
    };
    config.camera.scale = 0.25;
    config.sequences.retain(|s| s.id == "09" || s.id == "10");
    assert_eq!(config.sequences.len(), 2);
    config
}

fn renderers(config: &SynthConfig) -> Vec<SequenceRenderer<'_>> {
    config
        .sequences
        .iter()
        .map(|s| SequenceRenderer::new(config, s).unwrap())
        .collect()
}

/// Every pixel whose ray points below the horizon meets the ground or an
/// object (the ground used to tear open at junctions, showing sky).
#[test]
fn camera_rays_below_the_horizon_meet_something() {
    let config = config();
    for renderer in renderers(&config) {
        let (width, height) = (
            renderer.camera.size.width as usize,
            renderer.camera.size.height as usize,
        );
        for frame in (0..renderer.len())
            .step_by(15)
            .chain([3, 115, 120, 125, 165])
        {
            let output = renderer.frame(frame);
            let (rotation, _) = world_from_ego(renderer.pose(frame));
            let mut holes = Vec::new();
            for v in 0..height {
                for u in 0..width {
                    let dir = rotation * renderer.camera.ray(u as f32, v as f32).dir.normalize();
                    if dir.z < -0.03 && !output.render.depth_m[v * width + u].is_finite() {
                        holes.push((u, v));
                    }
                }
            }
            assert!(
                holes.is_empty(),
                "sequence {} frame {frame}: {} pixels below the horizon see the sky, e.g. {:?}",
                renderer.sequence.id,
                holes.len(),
                &holes[..holes.len().min(5)]
            );
        }
    }
}

/// Roads and terrain are one surface without steps: within 60 m of the
/// drive the ground is nowhere steeper than a steep hillside (the steps of
/// an earlier ground showed as slopes of 280 %), and every road's surface
/// lies on it (within the 2 m height raster's interpolation).
#[test]
fn roads_and_terrain_form_one_smooth_ground() {
    let config = config();
    for renderer in renderers(&config) {
        let roads = &renderer.world.roads;
        for (i, pose) in renderer
            .trajectory
            .velo_poses
            .iter()
            .enumerate()
            .step_by(10)
        {
            let p = pose.translation.vector.cast::<f32>();
            for dx in (-60..=60).step_by(3) {
                for dy in (-60..=60).step_by(3) {
                    let (x, y) = (p.x + dx as f32, p.y + dy as f32);
                    let (_, g) = roads.height(x, y);
                    let slope = g[0].hypot(g[1]);
                    assert!(
                        slope < 0.5,
                        "sequence {} frame {i}: the ground at ({x:.1}, {y:.1}) is a {:.0} % slope",
                        renderer.sequence.id,
                        slope * 100.0
                    );
                }
            }
        }
        for (r, road) in roads.roads.iter().enumerate() {
            for p in &road.points {
                let (ground, _) = roads.height(p.x, p.y);
                assert!(
                    (ground - p.z).abs() < 0.1,
                    "sequence {}: road {r} runs {:.2} m off the ground at ({:.1}, {:.1})",
                    renderer.sequence.id,
                    p.z - ground,
                    p.x,
                    p.y
                );
            }
        }
    }
}

/// Cars and people stand on the ground under each corner of their boxes,
/// and no building floats above any part of its footprint.
#[test]
fn objects_rest_on_the_ground() {
    let config = config();
    for renderer in renderers(&config) {
        let world = &renderer.world;
        let ground = |x: f32, y: f32| world.roads.height(x, y).0;
        let mut boxes: Vec<UprightBox> = world.parked.iter().map(ParkedCar::upright_box).collect();
        for frame in (0..renderer.len()).step_by(10) {
            boxes.extend(renderer.scene(frame).agents.iter().map(UprightBox::agent));
        }
        // Boxes stay level: on a slope one end touches down, the other lifts.
        for b in &boxes {
            let bottom = b.center.z - b.half.z;
            let corners = b.corners().map(|(x, y)| ground(x, y));
            let lowest = corners.iter().copied().fold(f32::INFINITY, f32::min);
            let highest = corners.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let under_centre = ground(b.center.x, b.center.y);
            assert!(
                (bottom - under_centre).abs() < 0.05
                    && (lowest - 0.05..=highest + 0.05).contains(&bottom),
                "sequence {}: object {} stands at {bottom:.2} m on ground at {lowest:.2}..{highest:.2} m",
                renderer.sequence.id,
                b.id
            );
        }
        for prim in world.statics.items() {
            let (
                Material::Facade { .. },
                Shape::Box {
                    center,
                    half,
                    cos_yaw,
                    sin_yaw,
                },
            ) = (&prim.material, &prim.shape)
            else {
                continue;
            };
            let building = UprightBox {
                id: prim.object,
                center: *center,
                half: *half,
                yaw: sin_yaw.atan2(*cos_yaw),
            };
            for (x, y) in building.corners() {
                let floating = center.z - half.z - ground(x, y);
                assert!(
                    floating < 0.0,
                    "sequence {}: building {} floats {floating:.2} m above a corner",
                    renderer.sequence.id,
                    prim.object
                );
            }
        }
    }
}

/// At every tenth of a second of the drives, no two cars or people (parked,
/// moving, or the ego itself) are inside each other.
#[test]
fn no_two_objects_overlap() {
    let config = config();
    for renderer in renderers(&config) {
        let world = &renderer.world;
        let parked: Vec<_> = world.parked.iter().map(ParkedCar::upright_box).collect();
        for frame in 0..renderer.len() {
            let scene = renderer.scene(frame);
            let ego = ego_box(renderer.pose(frame));
            // A centimetre of slack: people passing close are not inside each other.
            let moving = scene.agents.iter().map(|a| UprightBox {
                half: a.size / 2.0 - V3::new(0.01, 0.01, 0.01),
                ..UprightBox::agent(a)
            });
            let boxes: Vec<_> = parked.iter().copied().chain([ego]).chain(moving).collect();
            for (i, a) in boxes.iter().enumerate() {
                for b in &boxes[i + 1..] {
                    assert!(
                        !a.overlaps(b),
                        "sequence {} frame {frame}: objects {} and {} overlap ({a:?}, {b:?})",
                        renderer.sequence.id,
                        a.id,
                        b.id
                    );
                }
            }
        }
    }
}

/// A pedestrian on the driven road's carriageway is one crossing it.
#[test]
fn pedestrians_are_on_the_carriageway_only_while_crossing() {
    let config = config();
    for renderer in renderers(&config) {
        let world = &renderer.world;
        for frame in 0..renderer.len() {
            for state in renderer.scene(frame).agents {
                let agent = world.agents.iter().find(|a| a.id == state.id).unwrap();
                if agent.class != fusenav_kitti::sidecar::ObjectClass::Pedestrian {
                    continue;
                }
                let on_carriageway = world
                    .roads
                    .query(state.center.x, state.center.y)
                    .is_some_and(|q| q.road == 0 && q.zone == Zone::Asphalt);
                assert!(
                    !on_carriageway || matches!(agent.motion, Motion::Crossing { .. }),
                    "sequence {} frame {frame}: pedestrian {} stands in the road",
                    renderer.sequence.id,
                    state.id
                );
            }
        }
    }
}

/// The expert's speed limit changes only where a sign on the right sidewalk
/// posts the new limit in the colour of its face: on a straight road that
/// sign is the only cause of its speed change, and only the camera reads it.
#[test]
fn every_change_of_the_speed_limit_is_posted_on_a_sign() {
    use fusenav_synth::traffic::SpeedSign;
    let config = config();
    let mut changes = 0;
    for renderer in renderers(&config) {
        let world = &renderer.world;
        let profile = &renderer.expert_knowledge.as_ref().unwrap().profile;
        let (first, last) = (
            renderer.trajectory.ego_s[0],
            renderer.trajectory.ego_s[renderer.len() - 1] + 60.0,
        );
        let step = 0.5;
        let mut s = first;
        while s < last {
            let limit = profile.limit(s + step);
            if limit != profile.limit(s) {
                changes += 1;
                let sign = world
                    .speed_signs
                    .iter()
                    .find(|sign| (sign.s - s).abs() <= step);
                assert!(
                    sign.is_some_and(|sign| sign.limit_mps == limit),
                    "sequence {}: the limit changes to {limit} m/s at {s:.1} m with no sign posting it",
                    renderer.sequence.id
                );
            }
            s += step;
        }
        for sign in &world.speed_signs {
            let zone = world.roads.query(sign.pole.x, sign.pole.y).map(|q| q.zone);
            assert_eq!(
                zone,
                Some(Zone::Sidewalk),
                "sequence {}: the sign at {:.1} m stands off the sidewalk",
                renderer.sequence.id,
                sign.s
            );
            let faces = world.statics.items().iter().filter(|p| {
                p.object == sign.id
                    && p.material
                        == Material::SignFace {
                            colour: SpeedSign::face(sign.limit_mps),
                        }
            });
            assert_eq!(faces.count(), 1, "sign {} has its face", sign.id);
        }
    }
    assert!(
        changes >= 2,
        "the test drives change their limit ({changes} times)"
    );
}

/// Every speed limit sign the ego drives up to is in the camera's image,
/// unhidden, while it is still 12-25 m ahead: the camera sees the cause
/// before the expert acts on it (a sign just past a junction stood out of
/// view until the ego had turned).
#[test]
fn every_speed_limit_sign_is_seen_before_the_ego_reaches_it() {
    use fusenav_synth::expert::EGO_FRONT_M;
    let config = config();
    let mut seen = 0;
    for renderer in renderers(&config) {
        let records = renderer.expert.as_ref().unwrap();
        for sign in &renderer.world.speed_signs {
            // The frame nearest the sign with it 12-25 m ahead.
            let frame = (0..renderer.len()).rev().find(|&f| {
                records[f].speed_sign.is_some_and(|(_, gap)| {
                    let at = renderer.trajectory.ego_s[f] + EGO_FRONT_M + gap;
                    (at - sign.s).abs() < 0.5 && (12.0..25.0).contains(&gap)
                })
            });
            let Some(frame) = frame else {
                continue;
            };
            let render = renderer.frame(frame).render;
            let pixels = render
                .object_ids
                .iter()
                .filter(|&&id| id == sign.id)
                .count();
            assert!(
                pixels >= 4,
                "sequence {} frame {frame}: the sign at {:.1} m shows on {pixels} pixels",
                renderer.sequence.id,
                sign.s
            );
            seen += 1;
        }
    }
    assert!(seen >= 2, "the test drives pass {seen} signs");
}
