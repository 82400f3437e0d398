//! From planned waypoints to controls, as TransFuser's agent does it: a
//! lateral PID towards an aim point among the first waypoints, a
//! longitudinal PID on the speed the waypoints ask for, a brake when they
//! ask to stop. The lateral PID acts on the pure-pursuit angle of the aim
//! point (the wheel angle of the circle through it) rather than on its bare
//! heading as TransFuser's does: on a curve the bare heading under-steers
//! and the car runs off the lane's centre by a quarter of a metre, into
//! cyclists beside it.

use fusenav_core::nav::{Waypoints, WAYPOINT_STRIDE};
use serde::Serialize;

use crate::vehicle::{Controls, MAX_BRAKE_M_S2, WHEELBASE_M};

/// Time between two waypoints.
pub const WAYPOINT_DT_S: f32 = WAYPOINT_STRIDE as f32 * 0.1;
/// Under this planned speed the plan is a stop.
pub const STOP_SPEED_M_S: f32 = 0.5;
/// The aim point is the first waypoint at least this far ahead...
const MIN_AIM_M: f32 = 2.0;
/// ...or this far in time at the current speed, if more.
const AIM_TIME_S: f32 = 0.45;

#[derive(Clone, Copy, Debug, Serialize)]
pub struct PidGains {
    pub p: f32,
    pub i: f32,
    pub d: f32,
    /// The integral runs over this many last steps (TransFuser's window).
    pub window: usize,
}

/// A PID on a windowed integral, as TransFuser's `PIDController`.
#[derive(Clone, Debug)]
pub struct Pid {
    gains: PidGains,
    errors: std::collections::VecDeque<f32>,
}

impl Pid {
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            errors: std::collections::VecDeque::with_capacity(gains.window),
        }
    }

    pub fn step(&mut self, error: f32, dt: f32) -> f32 {
        let last = self.errors.back().copied().unwrap_or(error);
        if self.errors.len() == self.gains.window.max(1) {
            self.errors.pop_front();
        }
        self.errors.push_back(error);
        let integral = self.errors.iter().sum::<f32>() * dt;
        let derivative = (error - last) / dt;
        self.gains.p * error + self.gains.i * integral + self.gains.d * derivative
    }
}

/// The lateral and longitudinal controllers.
#[derive(Clone, Debug)]
pub struct Controller {
    turn: Pid,
    speed: Pid,
}

/// What the controller read of a plan, for the logs.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct PlanReading {
    pub desired_speed_m_s: f32,
    pub aim: [f32; 2],
    pub heading_error_rad: f32,
    /// The wheel angle of the circle through the aim point.
    pub pursuit_rad: f32,
}

impl Default for Controller {
    fn default() -> Self {
        Self {
            turn: Pid::new(PidGains {
                p: 1.0,
                i: 0.1,
                d: 0.02,
                window: 20,
            }),
            speed: Pid::new(PidGains {
                p: 1.5,
                i: 0.3,
                d: 0.0,
                window: 20,
            }),
        }
    }
}

/// The speed the plan asks for: its mean over the first four waypoints.
pub fn planned_speed(waypoints: &Waypoints) -> f32 {
    let [x, y] = waypoints[3];
    (x * x + y * y).sqrt() / (4.0 * WAYPOINT_DT_S)
}

impl Controller {
    /// Controls for the plan `waypoints` (ego frame: x forward, y left) at
    /// `speed`.
    pub fn step(&mut self, waypoints: &Waypoints, speed: f32, dt: f32) -> (Controls, PlanReading) {
        let desired = planned_speed(waypoints);
        let reach = MIN_AIM_M.max(AIM_TIME_S * speed);
        let aim = *waypoints
            .iter()
            .find(|[x, y]| x * x + y * y >= reach * reach)
            .unwrap_or(&waypoints[waypoints.len() - 1]);
        let heading_error = if aim[0] > 0.1 {
            aim[1].atan2(aim[0])
        } else {
            0.0
        };
        let distance = (aim[0] * aim[0] + aim[1] * aim[1]).sqrt().max(1e-3);
        let pursuit = (2.0 * WHEELBASE_M * heading_error.sin() / distance).atan();
        let steer = self.turn.step(pursuit, dt);
        let accel = if desired < STOP_SPEED_M_S {
            // A stop: brake to rest, firmly once slow.
            self.speed.step(0.0, dt);
            -(speed * 2.0).clamp(2.0, MAX_BRAKE_M_S2)
        } else {
            self.speed.step(desired - speed, dt)
        };
        (
            Controls {
                steer_rad: steer,
                accel_m_s2: accel,
            },
            PlanReading {
                desired_speed_m_s: desired,
                aim,
                heading_error_rad: heading_error,
                pursuit_rad: pursuit,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Bicycle;

    fn straight(speed: f32) -> Waypoints {
        std::array::from_fn(|k| [speed * WAYPOINT_DT_S * (k + 1) as f32, 0.0])
    }

    #[test]
    fn it_reaches_the_planned_speed_and_stops_when_told() {
        let mut car = Bicycle::new(0.0, 0.0, 0.0, 0.0);
        let mut controller = Controller::default();
        for _ in 0..150 {
            let (controls, _) = controller.step(&straight(8.0), car.speed_m_s, 0.1);
            car.step(controls, 0.1);
        }
        assert!((car.speed_m_s - 8.0).abs() < 0.3, "{}", car.speed_m_s);
        for _ in 0..60 {
            let (controls, _) = controller.step(&straight(0.0), car.speed_m_s, 0.1);
            car.step(controls, 0.1);
        }
        assert_eq!(car.speed_m_s, 0.0);
    }

    #[test]
    fn it_steers_onto_a_lane_offset_to_the_left() {
        // The plan: a lane 2 m to the left. The car ends up in it, heading along it.
        let mut car = Bicycle::new(0.0, -2.0, 0.0, 8.0);
        let mut controller = Controller::default();
        for _ in 0..100 {
            let (c, s) = (car.yaw.cos(), car.yaw.sin());
            let plan: Waypoints = std::array::from_fn(|k| {
                let (wx, wy) = (car.x + 1.6 * (k + 1) as f32 - car.x, 0.0 - car.y);
                [c * wx + s * wy, -s * wx + c * wy]
            });
            let (controls, _) = controller.step(&plan, car.speed_m_s, 0.1);
            car.step(controls, 0.1);
        }
        assert!(car.y.abs() < 0.2 && car.yaw.abs() < 0.05, "{car:?}");
    }
}
