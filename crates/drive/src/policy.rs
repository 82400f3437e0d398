//! Who drives: the privileged expert (its own plan in time), constant
//! velocity and goal arc (the floors), or a network that sees only the rendered camera
//! image and scan, streamed with its temporal state and motion prior exactly
//! as `fusenav run` streams a sequence.

use std::cell::OnceCell;

use burn::prelude::Device;
use fusenav_core::nav::{Decision, Waypoints, WAYPOINTS, WAYPOINT_STRIDE};
use fusenav_core::se3::relative;
use fusenav_core::Pose;
use fusenav_data::FrameData;
use fusenav_kitti::calib::LEFT_COLOUR_CAMERA;
use fusenav_kitti::Observation;
use fusenav_model::Network;
use fusenav_runtime::{NetworkInput, Policy, Preprocess, StreamingNetwork};
use fusenav_synth::scene::FrameScene;
use fusenav_synth::SequenceRenderer;

use crate::controller::WAYPOINT_DT_S;
use crate::creep::{clear_ahead, Creep, CREEP_SPEED_M_S};
use crate::DriveError;

/// What a policy is told at a step besides the sensors.
pub struct StepContext<'a> {
    pub step: usize,
    pub time_s: f32,
    /// The ego's Velodyne pose in the world.
    pub pose: Pose,
    pub speed_m_s: f32,
    /// The change of speed over the last step.
    pub accel_m_s2: f32,
    pub yaw_rate_rad_s: f32,
    /// Where the ego is on the route: its arc length along the road, and
    /// its offset from the route's line (left positive).
    pub route_s: f32,
    pub route_d: f32,
    /// The route [`fusenav_core::nav::GOAL_DISTANCE_M`] ahead, ego frame: what a global planner gives.
    pub goal: [f32; 2],
    pub world: &'a SequenceRenderer<'a>,
    pub scene: &'a FrameScene<'a>,
    /// The sensors from `pose`, rendered when first asked for.
    pub sensors: OnceCell<FrameData>,
}

impl StepContext<'_> {
    /// The camera image and the scan from the ego's pose at this step.
    pub fn sensors(&self) -> &FrameData {
        self.sensors
            .get_or_init(|| sensor_frame(self.world, self.step, &self.pose, self.scene))
    }
}

/// A plan, and what the network said of its sensors.
#[derive(Clone, Debug)]
pub struct Plan {
    pub waypoints: Waypoints,
    pub fusion_weights: Option<[f32; 2]>,
    /// The plan is a creep ([`crate::creep`]), not the policy's own.
    pub creeping: bool,
}

pub trait DrivingPolicy {
    fn name(&self) -> String;
    fn plan(&mut self, context: &StepContext) -> Result<Plan, DriveError>;
}

/// The expert: its own drive of this route, time by time (privileged: it
/// knows the future of every light and agent, which it planned around).
pub struct Expert;

impl DrivingPolicy for Expert {
    fn name(&self) -> String {
        "expert".into()
    }

    fn plan(&mut self, context: &StepContext) -> Result<Plan, DriveError> {
        let poses = &context.world.trajectory.velo_poses;
        let last = poses.len() - 1;
        let waypoints = std::array::from_fn(|k| {
            let target = &poses[(context.step + WAYPOINT_STRIDE * (k + 1)).min(last)];
            let p = relative(&context.pose, target).translation.vector;
            [p.x as f32, p.y as f32]
        });
        Ok(Plan {
            waypoints,
            fusion_weights: None,
            creeping: false,
        })
    }
}

/// Constant velocity: the ego's current speed and yaw rate, held.
pub struct ConstantVelocity;

impl DrivingPolicy for ConstantVelocity {
    fn name(&self) -> String {
        "cv".into()
    }

    fn plan(&mut self, context: &StepContext) -> Result<Plan, DriveError> {
        Ok(Plan {
            waypoints: arc(context.speed_m_s, context.yaw_rate_rad_s),
            fusion_weights: None,
            creeping: false,
        })
    }
}

/// Goal arc: the ego's current speed along the circular arc from its
/// heading through the goal point (the route [`fusenav_core::nav::GOAL_DISTANCE_M`] ahead), as `eval --model
/// arc` predicts: it follows the route's geometry, blind to everything on it.
pub struct GoalArc;

impl DrivingPolicy for GoalArc {
    fn name(&self) -> String {
        "arc".into()
    }

    fn plan(&mut self, context: &StepContext) -> Result<Plan, DriveError> {
        Ok(Plan {
            waypoints: goal_arc(context.goal, context.speed_m_s),
            fusion_weights: None,
            creeping: false,
        })
    }
}

/// The waypoints at `speed` along the arc from the ego's heading through
/// `goal`.
fn goal_arc(goal: [f32; 2], speed_m_s: f32) -> Waypoints {
    let spacing = f64::from(speed_m_s * WAYPOINT_DT_S);
    let points = fusenav_core::route::arc_positions(goal, spacing, WAYPOINTS);
    std::array::from_fn(|k| points[k])
}

/// The points of a constant-speed, constant-turn-rate drive.
pub fn arc(speed: f32, yaw_rate: f32) -> Waypoints {
    let mut waypoints = [[0.0; 2]; WAYPOINTS];
    let (mut x, mut y, mut yaw) = (0.0f32, 0.0f32, 0.0f32);
    let substeps = 10;
    let dt = WAYPOINT_DT_S / substeps as f32;
    for w in &mut waypoints {
        for _ in 0..substeps {
            let mid = yaw + 0.5 * yaw_rate * dt;
            x += speed * dt * mid.cos();
            y += speed * dt * mid.sin();
            yaw += yaw_rate * dt;
        }
        *w = [x, y];
    }
    waypoints
}

/// Frame `step` of the route as the sensors see it from `pose`: what a
/// dataset frame read from disk holds (the camera image, the scan, the
/// image's projection).
pub fn sensor_frame(
    world: &SequenceRenderer,
    step: usize,
    pose: &Pose,
    scene: &FrameScene,
) -> FrameData {
    let (render, scan) = world.sensors_at(step, pose, scene);
    let size = fusenav_core::ImageSize::new(render.image.width(), render.image.height());
    FrameData {
        index: step,
        stamp_secs: f64::from(step as f32 * fusenav_synth::expert::FRAME_DT_S),
        image: Observation::Present(render.image),
        scan: Observation::Present(scan),
        projection: Some(world.calibration.projection(LEFT_COLOUR_CAMERA, size)),
    }
}

/// A trained network on the rendered sensors, made to creep where it
/// stands still for long with the way clear ([`crate::creep`]).
pub struct NetworkDriver {
    name: String,
    input: NetworkInput,
    network: StreamingNetwork,
    creep: Creep,
}

impl NetworkDriver {
    pub fn new(name: String, network: &Network, device: &Device) -> Self {
        Self {
            name,
            input: NetworkInput::new(network, None),
            network: StreamingNetwork::new(network, device),
            creep: Creep::default(),
        }
    }
}

impl DrivingPolicy for NetworkDriver {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn plan(&mut self, context: &StepContext) -> Result<Plan, DriveError> {
        let frame = context.sensors();
        let clear = frame.scan.present().is_some_and(|s| clear_ahead(&s.points));
        let mut input = self.input.prepare(frame).map_err(DriveError::Policy)?;
        input.goal = context.goal;
        let decision: Decision = self.network.step(input).map_err(DriveError::Policy)?;
        let creeping =
            self.creep
                .update(context.speed_m_s, clear, fusenav_synth::expert::FRAME_DT_S);
        Ok(Plan {
            waypoints: if creeping {
                goal_arc(context.goal, CREEP_SPEED_M_S)
            } else {
                decision.waypoints
            },
            fusion_weights: decision.fusion_weights,
            creeping,
        })
    }
}
