//! Getting unstuck, as TransFuser's agent does: a network that has stood
//! still for long with the way ahead clear in its own scan is made to creep
//! forward for a moment. This is imitation learning's inertia problem: in
//! the expert's data a car at rest mostly stays at rest, so a model that
//! stopped (too slow out of a curve, behind a queue that has since left)
//! may never ask to start again. The report counts the creeps, so that a
//! score carried by them shows.

use fusenav_core::nav::SENSOR_HEIGHT_M;
use fusenav_kitti::VeloPoint;
use fusenav_synth::expert::EGO_FRONT_M;

/// Standing this long makes a creep: longer than any red phase of the
/// generated world (8-18 s), shorter than the 30 s that end a route as
/// blocked.
pub const CREEP_AFTER_S: f32 = 20.0;
/// A creep lasts this long, at this speed.
pub const CREEP_FOR_S: f32 = 1.5;
pub const CREEP_SPEED_M_S: f32 = 2.0;
/// Under this speed the car stands.
const STANDING_M_S: f32 = 0.1;

/// The box in front of the car that must hold no return: this far beyond
/// its front, this wide each side of its axis, from this high above the
/// ground (above the rise of a slope) to above its roof (Velodyne frame).
const CLEAR_AHEAD_M: f32 = 4.0;
const CLEAR_HALF_WIDTH_M: f32 = 1.2;
const CLEAR_ABOVE_GROUND_M: f32 = 0.5;
const CLEAR_TOP_M: f32 = 0.5;
/// Something stands in the box where this many cells of its ground grid
/// hold this many returns each: a car or a pedestrian fills cells densely,
/// the false returns of rain, fog or snow fall one here and there.
const CELL_M: f32 = 0.2;
const RETURNS_PER_CELL: u16 = 3;
const OCCUPIED_CELLS: usize = 3;

/// When to creep: the time stood and the creep under way.
#[derive(Clone, Debug, Default)]
pub struct Creep {
    standing_s: f32,
    creep_left_s: f32,
}

impl Creep {
    /// Whether the car creeps this step, at `speed` with the way ahead
    /// `clear` or not. Something appearing ahead ends a creep at once.
    pub fn update(&mut self, speed_m_s: f32, clear: bool, dt: f32) -> bool {
        if self.creep_left_s > 0.0 {
            self.creep_left_s -= dt;
            if !clear {
                self.creep_left_s = 0.0;
            }
            return clear;
        }
        self.standing_s = if speed_m_s < STANDING_M_S {
            self.standing_s + dt
        } else {
            0.0
        };
        if self.standing_s + 1e-4 >= CREEP_AFTER_S && clear {
            self.standing_s = 0.0;
            self.creep_left_s = CREEP_FOR_S - dt;
            return true;
        }
        false
    }
}

/// Whether the scan (Velodyne frame) shows nothing standing in the box the
/// car would creep into.
pub fn clear_ahead(points: &[VeloPoint]) -> bool {
    let (x0, x1) = (EGO_FRONT_M, EGO_FRONT_M + CLEAR_AHEAD_M);
    let (z0, z1) = (CLEAR_ABOVE_GROUND_M - SENSOR_HEIGHT_M, CLEAR_TOP_M);
    let (columns, rows) = (
        (CLEAR_AHEAD_M / CELL_M).ceil() as usize,
        (2.0 * CLEAR_HALF_WIDTH_M / CELL_M).ceil() as usize,
    );
    let mut cells = vec![0u16; columns * rows];
    for p in points {
        if (x0..x1).contains(&p.x)
            && (-CLEAR_HALF_WIDTH_M..CLEAR_HALF_WIDTH_M).contains(&p.y)
            && (z0..=z1).contains(&p.z)
        {
            let column = (((p.x - x0) / CELL_M) as usize).min(columns - 1);
            let row = (((p.y + CLEAR_HALF_WIDTH_M) / CELL_M) as usize).min(rows - 1);
            let cell = &mut cells[row * columns + column];
            *cell = cell.saturating_add(1);
        }
    }
    cells.iter().filter(|&&n| n >= RETURNS_PER_CELL).count() < OCCUPIED_CELLS
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f32 = 0.1;

    fn point(x: f32, y: f32, z: f32) -> VeloPoint {
        VeloPoint {
            x,
            y,
            z,
            reflectance: 0.5,
        }
    }

    #[test]
    fn it_creeps_after_standing_long_with_the_way_clear() {
        let mut creep = Creep::default();
        let steps_to_creep = (0..400).position(|_| creep.update(0.0, true, DT)).unwrap();
        assert_eq!(steps_to_creep + 1, (CREEP_AFTER_S / DT).round() as usize);
        // The creep lasts its time, then standing counts from zero again.
        let creeping = (0..100).take_while(|_| creep.update(0.0, true, DT)).count();
        assert_eq!(creeping + 1, (CREEP_FOR_S / DT).round() as usize);
        assert!(!creep.update(0.0, true, DT));

        // Moving resets the count; a blocked way never creeps.
        let mut creep = Creep::default();
        for k in 0..600 {
            assert!(
                !creep.update(if k == 150 { 1.0 } else { 0.0 }, k < 250, DT),
                "{k}"
            );
        }
        // Something appearing ahead ends a creep.
        let mut creep = Creep::default();
        while !creep.update(0.0, true, DT) {}
        assert!(!creep.update(0.5, false, DT));
        assert!(!creep.update(0.5, true, DT));
    }

    #[test]
    fn the_way_ahead_is_blocked_by_what_stands_in_it_not_by_the_ground() {
        let ground: Vec<VeloPoint> = (0..200)
            .map(|k| point(3.0 + 0.02 * k as f32, 0.0, -SENSOR_HEIGHT_M + 0.2))
            .collect();
        assert!(clear_ahead(&ground));
        let mut with_car = ground.clone();
        with_car.extend((0..20).map(|k| point(4.5, -0.5 + 0.05 * k as f32, -0.5)));
        assert!(!clear_ahead(&with_car));
        // The same car in the next lane, or behind, leaves the way clear.
        let beside: Vec<VeloPoint> = with_car
            .iter()
            .map(|p| point(p.x, p.y + 3.5, p.z))
            .collect();
        assert!(clear_ahead(&beside));
        let behind: Vec<VeloPoint> = with_car.iter().map(|p| point(-p.x, p.y, p.z)).collect();
        assert!(clear_ahead(&behind));
        // Rain's false returns, scattered over the box, are not a car.
        let mut rain = ground;
        rain.extend((0..60).map(|k| {
            let (u, v, w) = (
                (k * 7 % 60) as f32 / 60.0,
                (k * 13 % 60) as f32 / 60.0,
                (k % 5) as f32 / 5.0,
            );
            point(EGO_FRONT_M + 4.0 * u, -1.2 + 2.4 * v, -1.0 + w)
        }));
        assert!(clear_ahead(&rain));
    }
}
