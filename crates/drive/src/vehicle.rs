//! The ego's motion: a kinematic bicycle on the ground plane, with bounded
//! steering, acceleration and braking.

use serde::Serialize;

/// Between the axles (a mid-size car, as the generator's).
pub const WHEELBASE_M: f32 = 2.7;
/// The largest road-wheel angle.
pub const MAX_STEER_RAD: f32 = 0.55;
/// Steering rate limit (a driver's hands, not a step change).
pub const MAX_STEER_RATE_RAD_S: f32 = 1.2;
pub const MAX_ACCEL_M_S2: f32 = 3.0;
pub const MAX_BRAKE_M_S2: f32 = 8.0;

/// What the controller asks of the car.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Controls {
    /// Road-wheel angle, radians, positive left.
    pub steer_rad: f32,
    /// Longitudinal acceleration, m/s², negative to brake.
    pub accel_m_s2: f32,
}

/// The state of a kinematic bicycle, its reference point the Velodyne's
/// ground projection (the generator's ego arc length is taken there).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Bicycle {
    pub x: f32,
    pub y: f32,
    pub yaw: f32,
    pub speed_m_s: f32,
    pub steer_rad: f32,
}

impl Bicycle {
    pub fn new(x: f32, y: f32, yaw: f32, speed_m_s: f32) -> Self {
        Self {
            x,
            y,
            yaw,
            speed_m_s: speed_m_s.max(0.0),
            steer_rad: 0.0,
        }
    }

    /// Advances by `dt` under `controls`, each clamped to the car's limits;
    /// the car does not reverse.
    pub fn step(&mut self, controls: Controls, dt: f32) {
        let target = controls.steer_rad.clamp(-MAX_STEER_RAD, MAX_STEER_RAD);
        let rate = MAX_STEER_RATE_RAD_S * dt;
        self.steer_rad += (target - self.steer_rad).clamp(-rate, rate);
        let accel = controls.accel_m_s2.clamp(-MAX_BRAKE_M_S2, MAX_ACCEL_M_S2);
        let v0 = self.speed_m_s;
        let v1 = (v0 + accel * dt).max(0.0);
        // The distance of the step at the mean speed: a car that stops
        // within the step stops where it stops.
        let distance = 0.5 * (v0 + v1) * dt;
        let yaw_rate_per_m = self.steer_rad.tan() / WHEELBASE_M;
        let mid_yaw = self.yaw + 0.5 * distance * yaw_rate_per_m;
        self.x += distance * mid_yaw.cos();
        self.y += distance * mid_yaw.sin();
        self.yaw += distance * yaw_rate_per_m;
        self.speed_m_s = v1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_full_lock_and_braking_move_as_a_bicycle_does() {
        let mut car = Bicycle::new(0.0, 0.0, 0.0, 10.0);
        for _ in 0..10 {
            car.step(Controls::default(), 0.1);
        }
        assert!((car.x - 10.0).abs() < 1e-4 && car.y.abs() < 1e-6);

        // At full lock the car turns on a circle of radius L / tan(max).
        let mut car = Bicycle::new(0.0, 0.0, 0.0, 5.0);
        car.steer_rad = MAX_STEER_RAD;
        let turn = Controls {
            steer_rad: 1.0,
            accel_m_s2: 0.0,
        };
        for _ in 0..1000 {
            car.step(turn, 0.01);
        }
        let radius = WHEELBASE_M / MAX_STEER_RAD.tan();
        let centre = (0.0, radius);
        let r = ((car.x - centre.0).powi(2) + (car.y - centre.1).powi(2)).sqrt();
        assert!((r - radius).abs() < 0.05, "{r} vs {radius}");

        // Braking stops the car, which then stays put.
        let brake = Controls {
            steer_rad: 0.0,
            accel_m_s2: -100.0,
        };
        let mut car = Bicycle::new(0.0, 0.0, 0.0, 8.0);
        for _ in 0..30 {
            car.step(brake, 0.1);
        }
        assert_eq!(car.speed_m_s, 0.0);
        assert!(
            (car.x - 4.0).abs() < 1e-3,
            "stopping distance v²/2a = 4 m, {}",
            car.x
        );
    }
}
