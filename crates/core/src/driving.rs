//! How a rule-based driver picks its acceleration: the intelligent driver
//! model (IDM) towards a desired speed behind an obstacle, with bounded
//! jerk. The generator's expert drives by it; the oracle baseline of the
//! evaluation predicts with it from the expert's labelled state.

/// How the expert (and every simulated vehicle) drives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DriverStyle {
    /// IDM's time headway, seconds.
    pub headway_s: f32,
    /// IDM's standstill gap, metres.
    pub min_gap_m: f32,
    pub max_accel: f32,
    /// IDM's comfortable deceleration, also the bound for stopping at amber.
    pub comfort_decel: f32,
    pub max_decel: f32,
    /// Bound on the change of acceleration while speeding up, m/s^3.
    pub max_jerk: f32,
    /// Bound on the lateral acceleration in curves, m/s^2.
    pub lateral_accel: f32,
    /// A driver aims for the road's speed this far ahead of it, seconds.
    pub anticipation_s: f32,
}

impl Default for DriverStyle {
    fn default() -> Self {
        Self {
            headway_s: 1.3,
            min_gap_m: 2.5,
            max_accel: 1.5,
            comfort_decel: 2.0,
            max_decel: 6.0,
            max_jerk: 3.0,
            lateral_accel: 2.5,
            anticipation_s: 1.0,
        }
    }
}

/// Something ahead a driver keeps its distance to (a vehicle, or a stop
/// line as a standing one): the gap from the driver's front to it, and its
/// speed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ahead {
    pub gap_m: f32,
    pub speed: f32,
}

impl DriverStyle {
    /// IDM's acceleration at speed `v` towards `desired` behind `ahead`,
    /// and the obstacle's share of it (IDM's interaction term, 0 for none).
    pub fn idm(&self, v: f32, desired: f32, ahead: Option<Ahead>) -> (f32, f32) {
        let free = 1.0 - (v / desired.max(0.1)).powi(4);
        let interaction = ahead.map_or(0.0, |o| {
            let closing = v - o.speed;
            let wanted = self.min_gap_m
                + (v * self.headway_s
                    + v * closing / (2.0 * (self.max_accel * self.comfort_decel).sqrt()))
                .max(0.0);
            (wanted / o.gap_m.max(0.1)).powi(2)
        });
        (self.max_accel * (free - interaction), interaction)
    }

    /// The acceleration after the jerk bound (braking may set in at once).
    pub fn bounded(&self, previous: f32, wanted: f32, dt: f32) -> f32 {
        wanted
            .min(previous + self.max_jerk * dt)
            .clamp(-self.max_decel, self.max_accel)
    }
}
