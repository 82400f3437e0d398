//! Checks of what the sensors see: the camera and the LiDAR agree on the
//! same surfaces, objects are drawn where their sidecar boxes project,
//! fog and night cost image contrast and fog costs LiDAR returns, and the
//! BEV ground truth marks moving and parked objects.

use fusenav_kitti::calib::LEFT_COLOUR_CAMERA;
use fusenav_kitti::sidecar::{BevClass, BevGrid, Light, Traffic, Weather};
use fusenav_synth::{
    Driver, FrameOutput, LidarConfig, ScenarioChange, SequenceConfig, SequenceRenderer, SynthConfig,
};

/// Sequence 00 from this frame: a street with a junction ahead.
const START: usize = 3300;
const FRAME: usize = 20;

fn config(light: Light, weather: Weather, severity: u8) -> SynthConfig {
    let root = fusenav_kitti::fixtures::kitti_fixtures().expect("KITTI fixtures");
    // The human's timing: the same place at the same frame under every
    // light and weather (the expert's drive differs with the traffic), and
    // no signal lamps, the brightest things in a night image.
    let mut config = SynthConfig {
        kitti_odometry: Some(root.join("odometry")),
        driver: Driver::Replay,
        ..SynthConfig::default()
    };
    config.camera.scale = 0.5;
    config.camera.noise = 0.0;
    config.lidar = LidarConfig {
        beams: 32,
        azimuth_steps: 720,
        range_noise_m: 0.0,
        ..LidarConfig::default()
    };
    let scenario = ScenarioChange {
        from_frame: 0,
        light,
        weather,
        severity,
        traffic: Traffic::Dense,
    };
    config.sequences = vec![SequenceConfig {
        id: "00".into(),
        start_frame: START,
        frames: FRAME + 1,
        scenarios: vec![scenario],
        ..SequenceConfig::default()
    }];
    config
}

fn frame(config: &SynthConfig) -> (SequenceRenderer<'_>, FrameOutput) {
    let renderer = SequenceRenderer::new(config, &config.sequences[0]).unwrap();
    let output = renderer.frame(FRAME);
    (renderer, output)
}

/// Edge contrast: the mean luminance difference between neighbouring
/// pixels (8-bit levels), what detail an image shows.
fn luminance_contrast(output: &FrameOutput) -> f64 {
    let image = &output.render.image;
    let lum = |x: u32, y: u32| {
        let p = image.get_pixel(x, y);
        0.299 * f64::from(p[0]) + 0.587 * f64::from(p[1]) + 0.114 * f64::from(p[2])
    };
    let (w, h) = image.dimensions();
    let mut total = 0.0;
    for y in 0..h - 1 {
        for x in 0..w - 1 {
            total += (lum(x + 1, y) - lum(x, y)).abs() + (lum(x, y + 1) - lum(x, y)).abs();
        }
    }
    total / f64::from((w - 1) * (h - 1))
}

/// The camera casts a tile's rays together (the scenery of the tile's cone
/// gathered once): what each pixel sees must be what its ray cast alone
/// meets, but for ties at silhouettes.
#[test]
fn tiled_rendering_sees_what_single_rays_see() {
    let config = config(Light::Day, Weather::Clear, 0);
    let (renderer, output) = frame(&config);
    let scene = renderer.scene(FRAME);
    let (rotation, translation) = fusenav_synth::camera::world_from_ego(renderer.pose(FRAME));
    let camera = &renderer.camera;
    let (width, height) = (camera.size.width as usize, camera.size.height as usize);
    let origin = rotation * camera.ray(0.0, 0.0).origin + translation;
    let (mut objects, mut mismatches) = (0, 0);
    for v in 0..height {
        for u in 0..width {
            let ego_ray = camera.ray(u as f32, v as f32);
            let ray = fusenav_synth::geometry::Ray {
                origin,
                dir: rotation * ego_ray.dir,
            };
            let (depth, id) = scene.cast(&ray, 600.0).map_or((f32::INFINITY, 0), |hit| {
                (camera.depth_of(&ego_ray.at(hit.t)), hit.object())
            });
            let at = v * width + u;
            let rendered = (output.render.depth_m[at], output.render.object_ids[at]);
            objects += usize::from(id != 0);
            let same_depth =
                (rendered.0 - depth).abs() <= 1e-4 * depth.max(1.0) || rendered.0 == depth;
            mismatches += usize::from(rendered.1 != id || !same_depth);
        }
    }
    assert!(
        objects > width * height / 10,
        "only {objects} pixels see an object"
    );
    assert!(
        mismatches * 2000 < width * height,
        "{mismatches} of {} pixels differ",
        width * height
    );
}

#[test]
fn rendered_depth_agrees_with_lidar_range() {
    let config = config(Light::Day, Weather::Clear, 0);
    let (renderer, out) = frame(&config);
    let size = renderer.camera.size;
    let projection = renderer.calibration.projection(LEFT_COLOUR_CAMERA, size);
    let depth_at = |u: i64, v: i64| out.render.depth_m[(v * i64::from(size.width) + u) as usize];
    let (mut compared, mut agreeing) = (0, 0);
    for p in &out.scan.points {
        let q = projection.project(p.xyz());
        let (u, v) = (q.u.round() as i64, q.v.round() as i64);
        if !q.inside
            || u < 1
            || v < 1
            || u + 1 >= i64::from(size.width)
            || v + 1 >= i64::from(size.height)
        {
            continue;
        }
        // Only where the surface is smooth around the pixel: at edges the
        // two sensors, 27 cm apart, see past different sides.
        let around: Vec<f32> = (-1..=1)
            .flat_map(|dv| (-1..=1).map(move |du| (du, dv)))
            .map(|(du, dv)| depth_at(u + du, v + dv))
            .collect();
        let (lo, hi) = around.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), &d| {
            (lo.min(d), hi.max(d))
        });
        if !hi.is_finite() || hi - lo > 0.05 * lo {
            continue;
        }
        compared += 1;
        if (depth_at(u, v) - q.depth_m).abs() < 0.02 * q.depth_m + 0.05 {
            agreeing += 1;
        }
    }
    assert!(compared > 2000, "{compared} points compared");
    let share = agreeing as f64 / compared as f64;
    assert!(
        share > 0.97,
        "{agreeing} of {compared} LiDAR points agree with the rendered depth"
    );
}

#[test]
fn objects_are_drawn_where_their_boxes_project() {
    let config = config(Light::Day, Weather::Clear, 0);
    let (renderer, out) = frame(&config);
    let size = renderer.camera.size;
    let projection = renderer.calibration.projection(LEFT_COLOUR_CAMERA, size);
    let (mut seen, mut hidden) = (0, 0);
    for object in &out.record.objects {
        let q = projection.project(object.center_m);
        if !q.inside {
            continue;
        }
        let index = (q.v.round() as usize) * size.width as usize + q.u.round() as usize;
        if out.render.object_ids[index] == object.id {
            seen += 1;
        } else {
            // Something else is drawn there: it must be nearer, hiding the object.
            assert!(
                out.render.depth_m[index] < q.depth_m - 0.5,
                "object {} ({:?}) is not drawn at its centre",
                object.id,
                object.class
            );
            hidden += 1;
        }
    }
    assert!(seen >= 3, "only {seen} objects seen ({hidden} hidden)");
}

#[test]
fn fog_and_night_lower_contrast_and_fog_lowers_lidar_returns() {
    let (day, fog, night, rain) = (
        config(Light::Day, Weather::Clear, 0),
        config(Light::Day, Weather::Fog, 3),
        config(Light::Night, Weather::Clear, 0),
        config(Light::Day, Weather::Rain, 4),
    );
    let (_, day) = frame(&day);
    let (_, fog) = frame(&fog);
    let (_, night) = frame(&night);
    let (_, rain) = frame(&rain);
    let (c_day, c_fog, c_night) = (
        luminance_contrast(&day),
        luminance_contrast(&fog),
        luminance_contrast(&night),
    );
    assert!(
        c_fog < 0.7 * c_day,
        "fog contrast {c_fog:.1} vs day {c_day:.1}"
    );
    // The street lamps keep a night street's edges: three quarters of the
    // day's contrast on this frame.
    assert!(
        c_night < 0.8 * c_day,
        "night contrast {c_night:.1} vs day {c_day:.1}"
    );
    let far = |o: &FrameOutput| o.scan.points.iter().filter(|p| p.range_m() > 30.0).count();
    assert!(
        fog.scan.points.len() < day.scan.points.len() * 19 / 20,
        "fog {} vs day {}",
        fog.scan.points.len(),
        day.scan.points.len()
    );
    assert!(
        far(&fog) < far(&day) / 3,
        "far returns: fog {} vs day {}",
        far(&fog),
        far(&day)
    );
    assert!(rain.scan.points.len() < day.scan.points.len());
    // The LiDAR brings its own light: night costs it nothing.
    assert_eq!(night.scan.points.len(), day.scan.points.len());
}

#[test]
fn bev_marks_moving_objects_dynamic_and_parked_cars_static() {
    let config = config(Light::Day, Weather::Clear, 0);
    let (_, out) = frame(&config);
    let mut checked = 0;
    for object in &out.record.objects {
        let Some((row, col)) = BevGrid::cell_of(object.center_m[0], object.center_m[1]) else {
            continue;
        };
        let expected = if object.moving {
            BevClass::Dynamic
        } else {
            BevClass::Static
        };
        assert_eq!(out.bev.get(row, col), expected, "{object:?}");
        checked += 1;
    }
    assert!(checked >= 2, "only {checked} objects in the grid");
    assert!(out.bev.count(BevClass::Free) > out.bev.cells.len() / 2);
    // Straight ahead on the road is free.
    let (row, col) = BevGrid::cell_of(4.0, 0.0).unwrap();
    assert_eq!(out.bev.get(row, col), BevClass::Free);
}
