//! One sequence ready to render: its trajectory, the world laid out around
//! it with its agents, the sensor rig, and everything a frame needs.

use fusenav_core::Pose;
use fusenav_kitti::sidecar::{BevGrid, ExpertRecord, FrameRecord};
use fusenav_kitti::{Calibration, Scan};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::agents::{expert_agents, spawn_agents, without_collisions, EgoTimeline, FIRST_AGENT_ID};
use crate::bev::{bev_grid, object_boxes};
use crate::bvh::Bvh;
use crate::calib::{kitti_calibration, scaled_size};
use crate::camera::{render, world_from_ego, CameraModel, Render};
use crate::config::{Driver, SequenceConfig, SynthConfig, TrajectorySource};
use crate::error::{Result, SynthError};
use crate::expert::{self, DriverStyle, ExpertKnowledge, FRAME_DT_S};
use crate::layout::{lay_out, obstacle_box, Streets};
use crate::lidar::scan;
use crate::light::{EgoAxes, Environment};
use crate::noise::hash;
use crate::scene::{FrameScene, World};
use crate::traffic::{self, LightOnsets, TrafficPlan};
use crate::trajectory::{Swerve, Trajectory, EXPERT_ROAD_AHEAD_FRAMES, ROAD_MARGIN_FRAMES};

/// Ids of the expert world's agents (above the other agents').
const FIRST_EXPERT_AGENT_ID: u32 = FIRST_AGENT_ID + 500_000;

/// Streams of randomness drawn from a frame's seed.
const CAMERA_STREAM: u64 = 1;
const LIDAR_STREAM: u64 = 2;
/// The swerves' own stream of a sequence's seed: a sequence with swerves
/// has the same world and traffic as without.
const SWERVE_STREAM: u64 = 3;
/// The onset lights' own stream, for the same reason.
const ONSET_STREAM: u64 = 4;

/// Everything generated for one frame.
pub struct FrameOutput {
    pub render: Render,
    pub scan: Scan,
    pub bev: BevGrid,
    pub record: FrameRecord,
}

pub struct SequenceRenderer<'c> {
    pub config: &'c SynthConfig,
    pub sequence: &'c SequenceConfig,
    pub calibration: Calibration,
    pub camera: CameraModel,
    pub trajectory: Trajectory,
    pub world: World,
    /// The expert's labels of each frame, when it drove.
    pub expert: Option<Vec<ExpertRecord>>,
    /// What the expert knew when it drove, when it drove: a closed-loop
    /// drive judges another driver by its lights, and asks the expert what
    /// it would do from where that driver went.
    pub expert_knowledge: Option<ExpertKnowledge>,
    /// Where the ego swerves off its line (the recovery data).
    pub swerves: Vec<Swerve>,
    seed: u64,
    sun_azimuth: f32,
}

/// A sequence's seed: the config's seed mixed with the sequence id, so that
/// adding or reordering sequences changes none of the others.
pub fn sequence_seed(config_seed: u64, id: &str) -> u64 {
    id.bytes().fold(hash(config_seed, 0x5EED, 0), |h, b| {
        hash(h, u64::from(b), 1)
    })
}

impl<'c> SequenceRenderer<'c> {
    pub fn new(config: &'c SynthConfig, sequence: &'c SequenceConfig) -> Result<Self> {
        let size = scaled_size(config.camera.scale);
        let calibration = kitti_calibration(size)?;
        let camera = CameraModel::new(&calibration, size).ok_or_else(|| {
            SynthError::sequence(&sequence.id, "the calibration's projection is singular")
        })?;
        let seed = sequence_seed(config.seed, &sequence.id);
        let mut trajectory = match sequence.source {
            TrajectorySource::Kitti => {
                let root = config.kitti_odometry.as_deref().ok_or_else(|| {
                    SynthError::sequence(
                        &sequence.id,
                        "drives a KITTI trajectory, but no kitti_odometry folder is set",
                    )
                })?;
                let ahead = match config.driver {
                    Driver::Expert => EXPERT_ROAD_AHEAD_FRAMES,
                    Driver::Replay => ROAD_MARGIN_FRAMES,
                };
                Trajectory::kitti(
                    root,
                    sequence.kitti_sequence(),
                    (sequence.start_frame, sequence.frames),
                    ahead,
                    &calibration.cam0_from_velo(),
                )?
            }
            TrajectorySource::Procedural => Trajectory::procedural(seed, sequence.frames),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sun_azimuth = rng.random_range(0.0..std::f32::consts::TAU);
        let streets = Streets::new(&trajectory.road_line);
        let frame_traffic = |frame: usize| sequence.scenario_at(frame).traffic;
        let plan = (config.driver == Driver::Expert).then(|| {
            let traffic_at = |t: f32| frame_traffic((t / FRAME_DT_S) as usize);
            let mut onset_rng = ChaCha8Rng::seed_from_u64(hash(seed, ONSET_STREAM, 0));
            traffic::plan(
                &mut rng,
                &streets.ego,
                &streets.junctions,
                trajectory.ego_s[0],
                trajectory.len() as f32 * FRAME_DT_S,
                &traffic_at,
                LightOnsets {
                    config: &config.lights,
                    rng: &mut onset_rng,
                },
            )
        });
        let keep_clear = plan.as_ref().map_or_else(Vec::new, TrafficPlan::keep_clear);
        let obstacles = plan.as_ref().map_or_else(Vec::new, |p| p.obstacles.clone());
        let mut layout = lay_out(streets, &keep_clear, &obstacles, &mut rng);
        let mut signals = Vec::new();
        let mut speed_signs = Vec::new();
        let mut expert = None;
        let mut expert_knowledge = None;
        let mut agents = Vec::new();
        let mut swerves = Vec::new();
        if let Some(plan) = plan {
            let road = &layout.roads.roads[0];
            let drive = expert::drive(
                &plan.profile,
                &plan.world,
                &DriverStyle::default(),
                trajectory.ego_s[0],
                true,
                trajectory.len(),
            );
            if sequence.swerves {
                let mut swerve_rng = ChaCha8Rng::seed_from_u64(hash(seed, SWERVE_STREAM, 0));
                let (first, last) = (drive.s[0], drive.s[drive.s.len() - 1]);
                swerves = Swerve::along(&mut swerve_rng, first, last);
            }
            trajectory = trajectory.driven(road, &drive.s, &swerves);
            agents = expert_agents(
                &mut rng,
                &plan.world,
                &drive.vehicle_tracks,
                FIRST_EXPERT_AGENT_ID,
            );
            for signal in &plan.signals {
                layout.primitives.extend(signal.fixture());
            }
            for sign in &plan.speed_signs {
                layout.primitives.extend(sign.fixture());
            }
            speed_signs = plan.speed_signs;
            layout.roads.set_paint(plan.paint);
            signals = plan.signals;
            expert = Some(drive.records);
            expert_knowledge = Some(ExpertKnowledge {
                profile: plan.profile,
                world: plan.world,
                style: DriverStyle::default(),
                vehicle_tracks: drive.vehicle_tracks,
            });
        }
        let times: Vec<f32> = trajectory.times.iter().map(|&t| t as f32).collect();
        let ego = EgoTimeline {
            times: &times,
            s: &trajectory.ego_s,
        };
        let traffic_at =
            |t: f32| frame_traffic(times.partition_point(|&x| x <= t).saturating_sub(1));
        let others = spawn_agents(&mut rng, &ego, &traffic_at, expert.is_some());
        let standing: Vec<_> = obstacles.iter().map(|&s| obstacle_box(s)).collect();
        let agents = without_collisions(agents, others, &standing);
        let world = World {
            roads: layout.roads,
            statics: Bvh::build(layout.primitives),
            lamps: layout.lamps,
            parked: layout.parked,
            agents,
            signals,
            speed_signs,
        };
        Ok(Self {
            config,
            sequence,
            calibration,
            camera,
            trajectory,
            world,
            expert,
            expert_knowledge,
            swerves,
            seed,
            sun_azimuth,
        })
    }

    pub fn len(&self) -> usize {
        self.trajectory.len()
    }

    pub fn is_empty(&self) -> bool {
        self.trajectory.is_empty()
    }

    pub fn pose(&self, index: usize) -> &Pose {
        &self.trajectory.velo_poses[index]
    }

    pub fn scene(&self, index: usize) -> FrameScene<'_> {
        FrameScene::at(&self.world, self.trajectory.times[index] as f32)
    }

    pub fn environment(&self, index: usize) -> Environment {
        self.environment_at(index, self.pose(index))
    }

    /// The light and weather of frame `index` seen from `pose`.
    pub fn environment_at(&self, index: usize, pose: &Pose) -> Environment {
        let (rotation, translation) = world_from_ego(pose);
        let ego = EgoAxes {
            position: translation,
            forward: rotation.column(0).into_owned(),
            left: rotation.column(1).into_owned(),
        };
        Environment::new(
            &self.sequence.scenario_at(index),
            self.sun_azimuth,
            &ego,
            &self.world.lamps,
        )
    }

    /// The sidecar record of a frame (cheap: no rendering).
    pub fn record(&self, index: usize, scene: &FrameScene) -> FrameRecord {
        FrameRecord {
            expert: self.expert.as_ref().map(|records| records[index].clone()),
            swerving: self.swerving(index),
            ..self.scene_record(index, self.pose(index), scene)
        }
    }

    /// The scenario and the objects of frame `index` seen from `pose` (a
    /// closed-loop driver's own, say): a sidecar record without the
    /// expert's labels.
    pub fn scene_record(&self, index: usize, pose: &Pose, scene: &FrameScene) -> FrameRecord {
        let scenario = self.sequence.scenario_at(index);
        let (objects, dynamic_nearby) = object_boxes(scene, pose);
        FrameRecord {
            index,
            light: scenario.light,
            weather: scenario.weather,
            severity: scenario.severity,
            traffic: scenario.traffic,
            dynamic_nearby,
            objects,
            expert: None,
            swerving: false,
        }
    }

    /// Whether the ego swerves off its line at frame `index` (a swerve's
    /// onset: the recovery data's frames that no sensor explains).
    pub fn swerving(&self, index: usize) -> bool {
        let s = self.trajectory.ego_s[index];
        self.swerves.iter().any(|w| w.in_onset(s))
    }

    /// The ego's offset from its line at frame `index` by its swerves, metres
    /// (positive to the left).
    pub fn swerve_offset_m(&self, index: usize) -> f32 {
        Swerve::total_offset_at(&self.swerves, self.trajectory.ego_s[index]).0
    }

    pub fn frame(&self, index: usize) -> FrameOutput {
        let scene = self.scene(index);
        let pose = self.pose(index);
        let (render, scan) = self.sensors_at(index, pose, &scene);
        FrameOutput {
            render,
            scan,
            bev: bev_grid(&scene, pose),
            record: self.record(index, &scene),
        }
    }

    /// The camera image and the scan of frame `index`'s scene, taken from
    /// `pose` (the trajectory's, or a closed-loop driver's own).
    pub fn sensors_at(&self, index: usize, pose: &Pose, scene: &FrameScene) -> (Render, Scan) {
        let env = self.environment_at(index, pose);
        let frame_seed = hash(self.seed, index as u64, 0);
        let render = render(
            &self.camera,
            scene,
            &env,
            pose,
            self.config.camera.noise,
            hash(frame_seed, CAMERA_STREAM, 0),
        );
        let scan = scan(
            &self.config.lidar,
            scene,
            &env,
            pose,
            hash(frame_seed, LIDAR_STREAM, 0),
        );
        (render, scan)
    }

    /// The KITTI sequence id of the source, for the sidecar.
    pub fn source_description(&self) -> String {
        match self.sequence.source {
            TrajectorySource::Kitti => format!(
                "KITTI odometry {} frames {}..{}",
                self.sequence.kitti_sequence(),
                self.sequence.start_frame,
                self.sequence.start_frame + self.sequence.frames
            ),
            TrajectorySource::Procedural => "procedural".into(),
        }
    }
}
