//! The static world laid out around the driven road: side roads at the
//! junctions where the drive turns, curbs, buildings set back behind the
//! sidewalks, trees, street lamps, signs and parked cars, each placed only
//! where it keeps clear of every road and of what was placed before.

use rand::{Rng, RngCore};

use crate::agents::{car_primitives, RoadBox, CAR_COLOURS, CAR_SIZE};
use crate::geometry::{Shape, V3};
use crate::materials::{Material, Rgb, BURIED_M};
use crate::objects::Primitive;
use crate::road::{Road, RoadNetwork, Zone, CURB_HEIGHT_M, CURB_WIDTH_M, PROFILE};
use crate::scene::ParkedCar;

/// A turn sharper than this over [`TURN_WINDOW_M`] either side is a junction.
const JUNCTION_TURN_RAD: f32 = 0.9;
const TURN_WINDOW_M: f32 = 16.0;
const SIDE_ROAD_M: f32 = 60.0;
const LAMP_SPACING_M: f32 = 32.0;
const PARKING_SLOT_M: f32 = 6.2;
/// Where a parked car that sticks out into the lane stands: half in the
/// parking lane, nose turned towards the traffic as if pulling out.
const OBSTACLE_D_M: f32 = PROFILE.parking_line - 0.55;
const OBSTACLE_TURN_RAD: f32 = 0.15;

/// The road box of the parked car that sticks out into the lane at arc
/// length `s`.
pub fn obstacle_box(s: f32) -> RoadBox {
    let (sin, cos) = OBSTACLE_TURN_RAD.sin_cos();
    RoadBox {
        center: [s, OBSTACLE_D_M],
        extent: [
            CAR_SIZE.x * cos + CAR_SIZE.y * sin,
            CAR_SIZE.y * cos + CAR_SIZE.x * sin,
        ],
    }
}
/// How far from a place kept clear parked cars and lamps stay.
const KEEP_CLEAR_PARKING_M: f32 = 8.0;
const KEEP_CLEAR_LAMP_M: f32 = 2.5;

const FACADE_COLOURS: [Rgb; 7] = [
    [0.45, 0.4, 0.32],
    [0.5, 0.48, 0.45],
    [0.32, 0.14, 0.09],
    [0.6, 0.58, 0.52],
    [0.26, 0.27, 0.28],
    [0.5, 0.36, 0.22],
    [0.38, 0.4, 0.36],
];
/// Other signs than the speed limits: none in the colours of those.
const SIGN_COLOURS: [Rgb; 3] = [[0.02, 0.08, 0.4], [0.5, 0.02, 0.02], [0.6, 0.45, 0.02]];

/// The static scenery of a world.
pub struct Layout {
    pub roads: RoadNetwork,
    /// Arc lengths along the ego road of the junctions where it turns.
    pub junctions: Vec<f32>,
    pub primitives: Vec<Primitive>,
    pub lamps: Vec<V3>,
    pub parked: Vec<ParkedCar>,
}

/// A footprint on the ground: centre, half extents, heading.
#[derive(Clone, Copy)]
struct Footprint {
    x: f32,
    y: f32,
    half: [f32; 2],
    yaw: f32,
}

impl Footprint {
    fn axes(&self) -> [[f32; 2]; 2] {
        let (c, s) = (self.yaw.cos(), self.yaw.sin());
        [[c, s], [-s, c]]
    }

    /// Points spread over the footprint, to test for roads under it.
    fn samples(&self) -> impl Iterator<Item = (f32, f32)> + '_ {
        let [ax, ay] = self.axes();
        (0..5).flat_map(move |i| {
            (0..5).map(move |j| {
                let (u, v) = (
                    (i as f32 / 2.0 - 1.0) * self.half[0],
                    (j as f32 / 2.0 - 1.0) * self.half[1],
                );
                (
                    self.x + ax[0] * u + ay[0] * v,
                    self.y + ax[1] * u + ay[1] * v,
                )
            })
        })
    }

    /// Separating-axis test of two turned rectangles.
    fn overlaps(&self, other: &Footprint) -> bool {
        let d = [other.x - self.x, other.y - self.y];
        let (a, b) = (self.axes(), other.axes());
        a.iter().chain(b.iter()).all(|axis| {
            let project = |f: &Footprint, axes: &[[f32; 2]; 2]| {
                f.half[0] * (axes[0][0] * axis[0] + axes[0][1] * axis[1]).abs()
                    + f.half[1] * (axes[1][0] * axis[0] + axes[1][1] * axis[1]).abs()
            };
            (d[0] * axis[0] + d[1] * axis[1]).abs() <= project(self, &a) + project(other, &b)
        })
    }
}

struct Builder<'a> {
    rng: &'a mut dyn RngCore,
    roads: &'a RoadNetwork,
    keep_clear: &'a [f32],
    primitives: Vec<Primitive>,
    footprints: Vec<Footprint>,
    next_id: u32,
}

impl Builder<'_> {
    fn id(&mut self) -> u32 {
        self.next_id += 1;
        self.next_id
    }

    fn ground(&self, x: f32, y: f32) -> f32 {
        self.roads.height(x, y).0
    }

    /// Whether arc length `s` of the driven road is within `margin` of a
    /// place to keep clear.
    fn near_kept_clear(&self, s: f32, margin: f32) -> bool {
        self.keep_clear.iter().any(|k| (k - s).abs() < margin)
    }

    /// Claims a footprint if it lies off every road and clear of the others.
    fn claim(&mut self, footprint: Footprint, allowed: &[Zone]) -> bool {
        let clear = footprint.samples().all(|(x, y)| {
            self.roads
                .query(x, y)
                .is_none_or(|s| allowed.contains(&s.zone))
        }) && !self.footprints.iter().any(|f| f.overlaps(&footprint));
        if clear {
            self.footprints.push(footprint);
        }
        clear
    }

    fn push(&mut self, shape: Shape, material: Material, object: u32) {
        self.primitives.push(Primitive {
            shape,
            material,
            object,
        });
    }

    fn buildings_along(&mut self, road: usize, side: f32) {
        let length = self.roads.roads[road].length();
        let mut s = self.rng.random_range(0.0..10.0f32);
        while s < length {
            let width = self.rng.random_range(10.0..24.0f32);
            if self.rng.random_bool(0.85) {
                let mut setback = self.rng.random_range(1.0..5.0f32);
                for _row in 0..2 {
                    let depth = self.rng.random_range(8.0..16.0f32);
                    let floors = self.rng.random_range(1..7) as f32;
                    let height = floors * 3.0 + self.rng.random_range(0.5..2.0f32);
                    let d = side * (PROFILE.outer_edge(side).abs() + setback + depth / 2.0);
                    let (p, yaw) = self.roads.roads[road].offset_point(s + width / 2.0, d);
                    let footprint = Footprint {
                        x: p.x,
                        y: p.y,
                        half: [width / 2.0, depth / 2.0],
                        yaw,
                    };
                    if self.claim(footprint, &[]) {
                        let colour = FACADE_COLOURS[self.rng.random_range(0..FACADE_COLOURS.len())];
                        // Buried below the lowest ground under it, so no corner floats on a slope.
                        let lowest = footprint
                            .samples()
                            .map(|(x, y)| self.ground(x, y))
                            .fold(f32::INFINITY, f32::min);
                        let (base, top) = (lowest - BURIED_M, self.ground(p.x, p.y) + height);
                        let id = self.id();
                        let shape = Shape::yaw_box(
                            V3::new(p.x, p.y, (base + top) / 2.0),
                            V3::new(width / 2.0, depth / 2.0, (top - base) / 2.0),
                            yaw,
                        );
                        self.push(shape, Material::Facade { colour, seed: id }, id);
                    }
                    // Sometimes a second, taller row behind the first.
                    if !self.rng.random_bool(0.5) {
                        break;
                    }
                    setback += depth + self.rng.random_range(3.0..10.0f32);
                }
            }
            s += width + self.rng.random_range(1.0..6.0f32);
        }
    }

    fn tree(&mut self, x: f32, y: f32) {
        let trunk_r = self.rng.random_range(0.15..0.28f32);
        if !self.claim(
            Footprint {
                x,
                y,
                half: [trunk_r + 0.3; 2],
                yaw: 0.0,
            },
            &[],
        ) {
            return;
        }
        let ground = self.ground(x, y);
        let trunk_h = self.rng.random_range(2.2..3.6f32);
        let crown = self.rng.random_range(1.6..3.2f32);
        let tint = self.rng.random_range(0.0..1.0f32);
        let id = self.id();
        self.push(
            Shape::Cylinder {
                x,
                y,
                radius: trunk_r,
                z0: ground - 0.2,
                z1: ground + trunk_h + crown * 0.5,
            },
            Material::Bark,
            id,
        );
        self.push(
            Shape::Sphere {
                center: V3::new(x, y, ground + trunk_h + crown * 0.8),
                radius: crown,
            },
            Material::Leaves { tint },
            id,
        );
        if self.rng.random_bool(0.5) {
            let off = crown * 0.6;
            let c = V3::new(
                x + self.rng.random_range(-off..off),
                y + self.rng.random_range(-off..off),
                ground + trunk_h + crown * 1.4,
            );
            self.push(
                Shape::Sphere {
                    center: c,
                    radius: crown * 0.7,
                },
                Material::Leaves { tint },
                id,
            );
        }
    }

    fn trees_along(&mut self, road: usize, side: f32) {
        let length = self.roads.roads[road].length();
        let mut s = self.rng.random_range(0.0..8.0f32);
        while s < length {
            if self.rng.random_bool(0.6) {
                let d =
                    side * (PROFILE.outer_edge(side).abs() + self.rng.random_range(1.0..3.0f32));
                let (p, _) = self.roads.roads[road].offset_point(s, d);
                self.tree(p.x, p.y);
            }
            // A tree further back where no building stands.
            let d = side * (PROFILE.outer_edge(side).abs() + self.rng.random_range(6.0..35.0f32));
            let (p, _) =
                self.roads.roads[road].offset_point(s + self.rng.random_range(-5.0..5.0f32), d);
            self.tree(p.x, p.y);
            s += self.rng.random_range(8.0..16.0f32);
        }
    }

    /// Street lamps along the right sidewalk; returns the lamp heads.
    fn lamps_along(&mut self, road: usize) -> Vec<V3> {
        let mut heads = Vec::new();
        let length = self.roads.roads[road].length();
        let mut s = self.rng.random_range(0.0..LAMP_SPACING_M);
        while s < length {
            let (p, heading) =
                self.roads.roads[road].offset_point(s, PROFILE.right_edge - CURB_WIDTH_M - 0.5);
            let lamp_s = s;
            s += LAMP_SPACING_M;
            if self.near_kept_clear(lamp_s, KEEP_CLEAR_LAMP_M) {
                continue;
            }
            let on_sidewalk = self
                .roads
                .query(p.x, p.y)
                .is_some_and(|q| q.zone == Zone::Sidewalk);
            let footprint = Footprint {
                x: p.x,
                y: p.y,
                half: [0.3; 2],
                yaw: 0.0,
            };
            if !(on_sidewalk && self.claim(footprint, &[Zone::Sidewalk])) {
                continue;
            }
            let ground = self.ground(p.x, p.y);
            let id = self.id();
            self.push(
                Shape::Cylinder {
                    x: p.x,
                    y: p.y,
                    radius: 0.08,
                    z0: ground - 0.2,
                    z1: ground + 6.6,
                },
                Material::Metal,
                id,
            );
            let left = V3::new(-heading.sin(), heading.cos(), 0.0);
            let head = V3::new(p.x, p.y, ground + 6.45) + left * 1.3;
            self.push(
                Shape::yaw_box(
                    (V3::new(p.x, p.y, ground + 6.55) + head) / 2.0,
                    V3::new(0.05, 0.65, 0.04),
                    heading,
                ),
                Material::Metal,
                id,
            );
            self.push(
                Shape::yaw_box(head, V3::new(0.3, 0.15, 0.07), heading),
                Material::LampHead,
                id,
            );
            heads.push(head - V3::new(0.0, 0.0, 0.2));
            if self.rng.random_bool(0.35)
                && !self.near_kept_clear(s - LAMP_SPACING_M / 2.0, KEEP_CLEAR_LAMP_M)
            {
                let (q, heading) = self.roads.roads[road].offset_point(
                    s - LAMP_SPACING_M / 2.0,
                    PROFILE.right_edge - CURB_WIDTH_M - 0.4,
                );
                let g = self.ground(q.x, q.y);
                let sign = self.id();
                let colour = SIGN_COLOURS[self.rng.random_range(0..SIGN_COLOURS.len())];
                self.push(
                    Shape::Cylinder {
                        x: q.x,
                        y: q.y,
                        radius: 0.04,
                        z0: g - 0.2,
                        z1: g + 2.3,
                    },
                    Material::Metal,
                    sign,
                );
                self.push(
                    Shape::yaw_box(
                        V3::new(q.x, q.y, g + 2.55),
                        V3::new(0.03, 0.32, 0.32),
                        heading,
                    ),
                    Material::SignFace { colour },
                    sign,
                );
            }
        }
        heads
    }

    fn curbs_along(&mut self, road: usize) {
        let r = &self.roads.roads[road];
        for i in 0..r.points.len() - 1 {
            let s = (r.s[i] + r.s[i + 1]) / 2.0;
            let length = r.s[i + 1] - r.s[i];
            for d in [
                PROFILE.right_edge - CURB_WIDTH_M / 2.0,
                PROFILE.left_edge + CURB_WIDTH_M / 2.0,
            ] {
                let (p, yaw) = r.offset_point(s, d);
                if self
                    .roads
                    .query_excluding(p.x, p.y, Some(road))
                    .is_some_and(|q| q.zone == Zone::Asphalt)
                {
                    continue;
                }
                let ground = self.ground(p.x, p.y);
                let shape = Shape::yaw_box(
                    V3::new(p.x, p.y, ground + CURB_HEIGHT_M / 2.0 - 0.05),
                    V3::new(
                        length / 2.0 + 0.05,
                        CURB_WIDTH_M / 2.0,
                        CURB_HEIGHT_M / 2.0 + 0.05,
                    ),
                    yaw,
                );
                self.push(shape, Material::Curb, 0);
            }
        }
    }

    /// A parked car centred at arc length `s`, offset `d` on the driven
    /// road, turned `turn` from the road's heading, unless it would stand on
    /// another road or on something placed before.
    fn park(&mut self, s: f32, d: f32, turn: f32) -> Option<ParkedCar> {
        let (p, yaw) = self.roads.roads[0].offset_point(s, d);
        let yaw = yaw + turn;
        let footprint = Footprint {
            x: p.x,
            y: p.y,
            half: [CAR_SIZE.x / 2.0, CAR_SIZE.y / 2.0],
            yaw,
        };
        let on_other_road = footprint.samples().any(|(x, y)| {
            self.roads
                .query_excluding(x, y, Some(0))
                .is_some_and(|q| q.zone == Zone::Asphalt)
        });
        if on_other_road || self.footprints.iter().any(|f| f.overlaps(&footprint)) {
            return None;
        }
        self.footprints.push(footprint);
        let id = self.id();
        let center = V3::new(p.x, p.y, self.ground(p.x, p.y) + CAR_SIZE.z / 2.0);
        let colour = CAR_COLOURS[self.rng.random_range(0..CAR_COLOURS.len())];
        self.primitives
            .extend(car_primitives(id, center, CAR_SIZE, yaw, colour));
        Some(ParkedCar {
            id,
            center,
            size: CAR_SIZE,
            yaw,
        })
    }

    /// The parked cars along the driven road: those that stick out into
    /// the lane at `obstacles` (arc lengths), then runs of them in the
    /// parking lane away from junctions and places kept clear.
    fn parked_cars(&mut self, junctions: &[f32], obstacles: &[f32]) -> Vec<ParkedCar> {
        let mut parked: Vec<ParkedCar> = obstacles
            .iter()
            .filter_map(|&s| self.park(s, OBSTACLE_D_M, OBSTACLE_TURN_RAD))
            .collect();
        let length = self.roads.roads[0].length();
        let d = (PROFILE.right_edge + PROFILE.parking_line) / 2.0;
        let mut s = 0.0;
        let mut occupied = false;
        while s < length {
            s += PARKING_SLOT_M;
            // Parked cars come in runs: keep the last slot's state most of the time.
            if self.rng.random_bool(0.3) {
                occupied = !occupied;
            }
            if !occupied
                || junctions.iter().any(|j| (j - s).abs() < 25.0)
                || self.near_kept_clear(s, KEEP_CLEAR_PARKING_M)
            {
                continue;
            }
            let turn = self.rng.random_range(-0.04..0.04f32);
            parked.extend(self.park(s, d, turn));
        }
        parked
    }
}

/// The roads of a world: the driven one, the arc lengths along it of the
/// junctions where it turns, and the side roads there (the incoming
/// direction continued and the outgoing one extended backwards).
pub struct Streets {
    pub ego: Road,
    pub junctions: Vec<f32>,
    side_roads: Vec<Road>,
}

impl Streets {
    /// The streets around the ground line of the drive.
    pub fn new(road_line: &[V3]) -> Self {
        let road = Road::from_polyline(road_line);
        let window = (TURN_WINDOW_M / crate::road::VERTEX_SPACING_M) as usize;
        let n = road.points.len();
        let heading = |i: usize| {
            let (a, b) = (road.points[i.min(n - 2)], road.points[i.min(n - 2) + 1]);
            (b.y - a.y).atan2(b.x - a.x)
        };
        let turn = |i: usize| {
            let d = heading(i + window) - heading(i - window);
            d.sin().atan2(d.cos())
        };
        let (mut junctions, mut side_roads) = (Vec::new(), Vec::new());
        let mut i = window;
        while i + window < n - 1 {
            if turn(i).abs() > JUNCTION_TURN_RAD
                && (i - window..=i + window)
                    .all(|j| j < window || j + window >= n - 1 || turn(j).abs() <= turn(i).abs())
            {
                junctions.push(road.s[i]);
                let (before, after) = (road.points[i - window], road.points[i + window]);
                let (h_in, h_out) = (heading(i - window), heading(i + window));
                let ahead = V3::new(h_in.cos(), h_in.sin(), 0.0) * SIDE_ROAD_M;
                let behind = V3::new(h_out.cos(), h_out.sin(), 0.0) * SIDE_ROAD_M;
                side_roads.push(Road::from_polyline(&[before, before + ahead]));
                side_roads.push(Road::from_polyline(&[after - behind, after]));
                i += 2 * window;
            } else {
                i += 1;
            }
        }
        Self {
            ego: road,
            junctions,
            side_roads,
        }
    }
}

/// Lays the world out along `streets`. `keep_clear` are arc lengths along
/// the driven road (crossings, signal poles) where nothing may park and no
/// lamp or sign may stand; at `obstacles` a parked car sticks out into the
/// lane.
pub fn lay_out(
    streets: Streets,
    keep_clear: &[f32],
    obstacles: &[f32],
    rng: &mut dyn RngCore,
) -> Layout {
    let mut roads = vec![streets.ego];
    roads.extend(streets.side_roads);
    let network = RoadNetwork::new(roads);
    let mut builder = Builder {
        rng,
        roads: &network,
        keep_clear,
        primitives: Vec::new(),
        footprints: Vec::new(),
        next_id: 0,
    };
    let road_count = network.roads.len();
    for road in 0..road_count {
        builder.curbs_along(road);
    }
    let lamps = builder.lamps_along(0);
    let parked = builder.parked_cars(&streets.junctions, obstacles);
    for road in 0..road_count {
        for side in [-1.0, 1.0] {
            builder.buildings_along(road, side);
        }
    }
    for side in [-1.0, 1.0] {
        builder.trees_along(0, side);
    }
    let primitives = builder.primitives;
    Layout {
        roads: network,
        junctions: streets.junctions,
        primitives,
        lamps,
        parked,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn footprints_overlap_only_when_they_touch() {
        let a = Footprint {
            x: 0.0,
            y: 0.0,
            half: [2.0, 1.0],
            yaw: 0.3,
        };
        let near = Footprint {
            x: 3.0,
            y: 0.5,
            half: [1.5, 1.0],
            yaw: -0.2,
        };
        let far = Footprint {
            x: 6.0,
            y: 0.0,
            half: [1.5, 1.0],
            yaw: 0.0,
        };
        assert!(a.overlaps(&near) && near.overlaps(&a));
        assert!(!a.overlaps(&far));
    }

    #[test]
    fn nothing_but_curbs_and_lamps_stands_on_a_road() {
        let line: Vec<V3> = (0..200)
            .map(|i| V3::new(i as f32 * 2.0, (i as f32 * 0.02).sin() * 20.0, 0.0))
            .collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let layout = lay_out(Streets::new(&line), &[], &[], &mut rng);
        assert!(layout.primitives.len() > 100);
        for p in &layout.primitives {
            if matches!(p.material, Material::Facade { .. } | Material::Bark) {
                let c = p.shape.aabb().center();
                assert!(layout.roads.query(c.x, c.y).is_none(), "{p:?} on a road");
            }
        }
    }
}
