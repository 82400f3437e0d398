//! The route to a goal point as a circular arc: the path a vehicle at the
//! origin heading along +x follows to reach `(x, y)` with constant steering.
//! With the speed of the last motion it extrapolates waypoints the way the
//! route bends, where constant velocity extrapolates the current turn rate.

/// Curvatures are clamped to a 4 m turning radius: a goal beside or behind
/// the vehicle (a U-turn) still gives a drivable arc.
const MAX_CURVATURE: f64 = 0.25;
/// Below this curvature (1/m) the arc is a straight line, in closed form.
const STRAIGHT_CURVATURE: f64 = 1e-9;

/// The signed curvature (1/m, positive to the left) of the arc tangent to
/// +x at the origin that passes through `goal`.
pub fn curvature_to(goal: [f32; 2]) -> f64 {
    let (x, y) = (f64::from(goal[0]), f64::from(goal[1]));
    let squared = x * x + y * y;
    if squared < 1e-6 {
        return 0.0;
    }
    (2.0 * y / squared).clamp(-MAX_CURVATURE, MAX_CURVATURE)
}

/// The point at arc length `s` (m) along an arc of curvature `kappa` from
/// the origin, heading +x.
pub fn point_on_arc(kappa: f64, s: f64) -> [f32; 2] {
    if kappa.abs() < STRAIGHT_CURVATURE {
        return [s as f32, 0.0];
    }
    let angle = kappa * s;
    [
        (angle.sin() / kappa) as f32,
        ((1.0 - angle.cos()) / kappa) as f32,
    ]
}

/// `count` points `spacing_m` apart in arc length along the arc to `goal`.
pub fn arc_positions(goal: [f32; 2], spacing_m: f64, count: usize) -> Vec<[f32; 2]> {
    let kappa = curvature_to(goal);
    (1..=count)
        .map(|k| point_on_arc(kappa, spacing_m * k as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f32; 2], b: [f32; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-4 && (a[1] - b[1]).abs() < 1e-4
    }

    #[test]
    fn a_goal_ahead_gives_a_straight_line() {
        assert_eq!(
            arc_positions([30.0, 0.0], 2.0, 3),
            vec![[2.0, 0.0], [4.0, 0.0], [6.0, 0.0]]
        );
    }

    #[test]
    fn the_arc_passes_through_the_goal() {
        // A quarter circle of radius 20 m to the left ends at (20, 20).
        let goal = [20.0, 20.0];
        assert!((curvature_to(goal) - 0.05).abs() < 1e-12);
        let quarter = std::f64::consts::FRAC_PI_2 * 20.0;
        assert!(close(point_on_arc(curvature_to(goal), quarter), goal));
        // Mirrored goal, mirrored arc.
        let right = point_on_arc(curvature_to([20.0, -20.0]), quarter);
        assert!(close(right, [20.0, -20.0]));
    }

    #[test]
    fn a_goal_behind_is_clamped_to_a_tight_turn() {
        assert_eq!(curvature_to([-1.0, 0.5]), MAX_CURVATURE);
        assert_eq!(curvature_to([0.0, 0.0]), 0.0);
    }
}
