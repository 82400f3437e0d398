//! The road network: polylines on the ground with one cross-section, a grid
//! of their segments for "which road is here" queries, and a height raster of
//! the ground the driven road defines, intersected by rays with Newton steps
//! (a march where they fail).

use kiddo::{ImmutableKdTree, SquaredEuclidean};

use crate::geometry::{Ray, V3};

/// Road polylines are resampled to vertices this far apart.
pub const VERTEX_SPACING_M: f32 = 2.0;
/// Cells of the nearest-road grid: small, so that few segments can win in each.
const GRID_CELL_M: f32 = 2.0;
/// Slack on the distance bounds that prune a cell's candidates, far above
/// the rounding of the distances the query computes.
const BOUND_MARGIN_M: f32 = 0.01;
const HEIGHT_CELL_M: f32 = 2.0;
const NEWTON_STEPS: usize = 5;
/// The march that backs up Newton's method: its first step and its growth
/// with distance.
const MARCH_STEP_M: f32 = 0.5;
const MARCH_GROWTH: f32 = 0.05;
/// At most this many steps narrow a crossing the march found.
const REFINE_STEPS: usize = 24;
/// A refined crossing is this close to the ground.
const REFINE_TOLERANCE_M: f32 = 1e-3;
/// How close to the ground a ray's hit must come.
pub const GROUND_TOLERANCE_M: f32 = 0.01;
/// How far beyond the roads the ground extends (the camera's far field).
const WORLD_MARGIN_M: f32 = 200.0;
pub const CURB_WIDTH_M: f32 = 0.15;
pub const CURB_HEIGHT_M: f32 = 0.12;

/// The cross-section of every road, as lateral offsets from its reference
/// line (positive to the left): for the ego road that line is the driven path,
/// so the ego keeps right, with a parking lane to its right.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Profile {
    pub right_edge: f32,
    pub left_edge: f32,
    /// The dashed line between the two directions.
    pub centre_line: f32,
    /// The solid line between the ego lane and the parking lane.
    pub parking_line: f32,
    pub sidewalk: f32,
}

pub const PROFILE: Profile = Profile {
    right_edge: -4.2,
    left_edge: 5.4,
    centre_line: 1.75,
    parking_line: -1.95,
    sidewalk: 2.6,
};

impl Profile {
    pub fn zone(&self, d: f32) -> Zone {
        if (self.right_edge..=self.left_edge).contains(&d) {
            Zone::Asphalt
        } else if (self.right_edge - CURB_WIDTH_M..=self.left_edge + CURB_WIDTH_M).contains(&d) {
            Zone::Curb
        } else if (self.right_edge - CURB_WIDTH_M - self.sidewalk
            ..=self.left_edge + CURB_WIDTH_M + self.sidewalk)
            .contains(&d)
        {
            Zone::Sidewalk
        } else {
            Zone::Verge
        }
    }

    /// [`zone`](Self::zone) from the squared distance to the reference line
    /// and the side it is on.
    pub fn zone_squared(&self, dist2: f32, left: bool) -> Zone {
        let edge = if left {
            self.left_edge
        } else {
            -self.right_edge
        };
        if dist2 <= edge * edge {
            Zone::Asphalt
        } else if dist2 <= (edge + CURB_WIDTH_M).powi(2) {
            Zone::Curb
        } else if dist2 <= (edge + CURB_WIDTH_M + self.sidewalk).powi(2) {
            Zone::Sidewalk
        } else {
            Zone::Verge
        }
    }

    /// Lateral offset of a sidewalk's outer edge on the left (+1) or right (-1) side.
    pub fn outer_edge(&self, side: f32) -> f32 {
        if side > 0.0 {
            self.left_edge + CURB_WIDTH_M + self.sidewalk
        } else {
            self.right_edge - CURB_WIDTH_M - self.sidewalk
        }
    }
}

/// What the ground is; the order is the priority where roads overlap.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Zone {
    Asphalt,
    Curb,
    Sidewalk,
    Verge,
}

#[derive(Clone, Debug)]
pub struct Road {
    /// Vertices on the ground (z is the ground height).
    pub points: Vec<V3>,
    /// Arc length at each vertex.
    pub s: Vec<f32>,
}

impl Road {
    /// Resamples a polyline (at least two distinct points) every [`VERTEX_SPACING_M`].
    pub fn from_polyline(points: &[V3]) -> Self {
        let mut cumulative = vec![0.0f32];
        for w in points.windows(2) {
            let last = cumulative[cumulative.len() - 1];
            cumulative.push(last + (w[1] - w[0]).xy().norm());
        }
        let length = cumulative[cumulative.len() - 1];
        let n = ((length / VERTEX_SPACING_M).ceil() as usize).max(1);
        let mut out = Vec::with_capacity(n + 1);
        let mut k = 0;
        for i in 0..=n {
            let s = length * i as f32 / n as f32;
            while k + 2 < cumulative.len() && cumulative[k + 1] < s {
                k += 1;
            }
            let span = (cumulative[k + 1] - cumulative[k]).max(1e-6);
            let f = ((s - cumulative[k]) / span).clamp(0.0, 1.0);
            out.push(points[k] + (points[k + 1] - points[k]) * f);
        }
        let s = (0..=n).map(|i| length * i as f32 / n as f32).collect();
        Self { points: out, s }
    }

    pub fn length(&self) -> f32 {
        self.s[self.s.len() - 1]
    }

    /// Position on the reference line and heading (radians) at arc length `s`
    /// (clamped to the road).
    pub fn sample(&self, s: f32) -> (V3, f32) {
        let s = s.clamp(0.0, self.length());
        let k = self
            .s
            .partition_point(|&x| x <= s)
            .clamp(1, self.s.len() - 1)
            - 1;
        let (a, b) = (self.points[k], self.points[k + 1]);
        let f = (s - self.s[k]) / (self.s[k + 1] - self.s[k]).max(1e-6);
        let dir = b - a;
        (a + dir * f, dir.y.atan2(dir.x))
    }

    /// The point at arc length `s` and lateral offset `d` (positive left).
    pub fn offset_point(&self, s: f32, d: f32) -> (V3, f32) {
        let (p, heading) = self.sample(s);
        (p + V3::new(-heading.sin(), heading.cos(), 0.0) * d, heading)
    }
}

/// A ground point's relation to the nearest road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoadSample {
    pub zone: Zone,
    pub road: usize,
    /// Lateral offset from the road's reference line, positive left.
    pub d: f32,
    /// Arc length along that road.
    pub s: f32,
    pub height: f32,
    /// Under a stop line or a zebra stripe.
    pub painted: bool,
}

#[derive(Clone, Debug)]
struct Grid {
    origin: [f32; 2],
    cell: f32,
    /// `1 / cell`: cells are powers of two, so multiplying by it rounds as
    /// dividing by the cell does.
    per_metre: f32,
    nx: usize,
    ny: usize,
}

/// `x` clamped to [0, `hi`] by comparisons (`f32::clamp` checks its bounds
/// on every call); NaN stays NaN.
fn clamp_to(x: f32, hi: f32) -> f32 {
    if x < 0.0 {
        0.0
    } else if x > hi {
        hi
    } else {
        x
    }
}

impl Grid {
    /// Square cells of side `cell` (a power of two) from `origin` over
    /// `size`, with `extra` nodes beyond it on each axis.
    fn new(origin: [f32; 2], cell: f32, size: [f32; 2], extra: usize) -> Self {
        debug_assert_eq!(cell.log2().fract(), 0.0, "cells are powers of two");
        Self {
            origin,
            cell,
            per_metre: 1.0 / cell,
            nx: (size[0] / cell).ceil() as usize + extra,
            ny: (size[1] / cell).ceil() as usize + extra,
        }
    }

    fn cell_of(&self, x: f32, y: f32) -> (usize, usize) {
        // Truncation is the floor of the clamped, non-negative cell
        // coordinate, without a libm call.
        let cx = clamp_to((x - self.origin[0]) * self.per_metre, (self.nx - 1) as f32) as usize;
        let cy = clamp_to((y - self.origin[1]) * self.per_metre, (self.ny - 1) as f32) as usize;
        (cx, cy)
    }

    /// The value at (x, y) of `values` given at the nodes, and its
    /// gradient, bilinear in each cell (clamped to the raster).
    fn bilinear(&self, values: &[f32], x: f32, y: f32) -> (f32, [f32; 2]) {
        let (fx, fy) = self.raster_xy(x, y);
        let (ix, iy) = (fx as usize, fy as usize);
        let (tx, ty) = (fx - ix as f32, fy - iy as f32);
        let first = iy * self.nx + ix;
        let (low, high) = (
            &values[first..first + 2],
            &values[first + self.nx..first + self.nx + 2],
        );
        let (h00, h10, h01, h11) = (low[0], low[1], high[0], high[1]);
        let bottom = h00 + (h10 - h00) * tx;
        let top = h01 + (h11 - h01) * tx;
        let gx = ((h10 - h00) * (1.0 - ty) + (h11 - h01) * ty) * self.per_metre;
        let gy = (top - bottom) * self.per_metre;
        (bottom + (top - bottom) * ty, [gx, gy])
    }

    /// (x, y) in cells from the first node, clamped to the cells between
    /// nodes: its whole part is the cell [`bilinear`](Self::bilinear) uses.
    fn raster_xy(&self, x: f32, y: f32) -> (f32, f32) {
        (
            clamp_to((x - self.origin[0]) * self.per_metre, (self.nx - 2) as f32),
            clamp_to((y - self.origin[1]) * self.per_metre, (self.ny - 2) as f32),
        )
    }

    fn node_xy(&self, ix: usize, iy: usize) -> (f32, f32) {
        (
            self.origin[0] + ix as f32 * self.cell,
            self.origin[1] + iy as f32 * self.cell,
        )
    }
}

/// One segment of a road, laid out for the nearest-road search.
#[derive(Clone, Debug)]
struct Segment {
    a: V3,
    ab: [f32; 2],
    inv_len2: f32,
    length: f32,
    dz: f32,
    s0: f32,
    road: u32,
}

/// Paint on the ego road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Paint {
    /// Across the ego lane at arc length `s`.
    StopLine { s: f32 },
    /// Stripes across the whole carriageway, centred at arc length `s`.
    Zebra { s: f32 },
}

pub const STOP_LINE_HALF_WIDTH_M: f32 = 0.2;
const ZEBRA_STRIPE_M: f32 = 0.5;

impl Paint {
    /// Arc length of its centre on the ego road.
    fn s(&self) -> f32 {
        match *self {
            Paint::StopLine { s } | Paint::Zebra { s } => s,
        }
    }

    /// Whether ground at arc length `s`, lateral offset `d` of the ego road
    /// is painted.
    pub fn covers(&self, s: f32, d: f32) -> bool {
        match *self {
            Paint::StopLine { s: at } => {
                (s - at).abs() < STOP_LINE_HALF_WIDTH_M
                    && (PROFILE.parking_line..=PROFILE.centre_line).contains(&d)
            }
            Paint::Zebra { s: at } => {
                (s - at).abs() < crate::expert::CROSSING_HALF_M
                    && (PROFILE.right_edge..=PROFILE.left_edge).contains(&d)
                    && (d / ZEBRA_STRIPE_M).floor().rem_euclid(2.0) < 1.0
            }
        }
    }
}

#[derive(Clone, Debug)]
pub struct RoadNetwork {
    pub roads: Vec<Road>,
    /// Stop lines and zebras on the ego road (road 0), by arc length.
    paint: Vec<Paint>,
    segments: Vec<Segment>,
    grid: Grid,
    /// The segments that can give a road zone somewhere in each grid cell.
    near: CellLists,
    /// Of those, the ones that can be the nearest road somewhere in the cell.
    nearest: CellLists,
    heights: Grid,
    height_values: Vec<f32>,
    max_height: f32,
    /// The highest node of each block of [`CEILING_BLOCK`]^2 height cells:
    /// no bilinear height in the block is above it.
    ceilings: Vec<f32>,
    ceiling_nx: usize,
}

/// Height cells per side of a block of the ground's ceiling raster.
const CEILING_BLOCK: usize = 8;
/// Above a block's ceiling by this much, a point is above the ground there,
/// whatever the rounding of the bilinear blend.
const CEILING_MARGIN_M: f32 = 1e-3;

/// The ground as the driven road shapes it. Near the road, a Shepard blend
/// of the heights of the road vertices around: it passes through each
/// vertex, so the road lies on the ground. Farther out, a smoother
/// inverse-square blend of all of them: the far field, between the roads.
struct Terrain {
    tree: ImmutableKdTree<f32, 2>,
    heights: Vec<f32>,
    far: Grid,
    far_values: Vec<f32>,
}

/// Up to this distance from the road the ground is the road's own; from
/// [`FAR_FIELD_M`] on, the wide blend's.
const NEAR_FIELD_M: f32 = 8.0;
const FAR_FIELD_M: f32 = 20.0;
const FAR_CELL_M: f32 = 16.0;
/// Road vertices this near shape the ground near the road.
const LOCAL_REACH_M: f32 = 2.0 * FAR_FIELD_M;

impl Terrain {
    fn new(road: &Road) -> Self {
        let xy: Vec<[f32; 2]> = road.points.iter().map(|p| [p.x, p.y]).collect();
        let heights: Vec<f32> = road.points.iter().map(|p| p.z).collect();
        let (mut min, mut max) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in &xy {
            min = [min[0].min(p[0]), min[1].min(p[1])];
            max = [max[0].max(p[0]), max[1].max(p[1])];
        }
        let far = Grid::new(
            [min[0] - WORLD_MARGIN_M, min[1] - WORLD_MARGIN_M],
            FAR_CELL_M,
            [
                max[0] - min[0] + 2.0 * WORLD_MARGIN_M,
                max[1] - min[1] + 2.0 * WORLD_MARGIN_M,
            ],
            2,
        );
        let far_values = (0..far.ny)
            .flat_map(|iy| (0..far.nx).map(move |ix| (ix, iy)))
            .map(|(ix, iy)| {
                let (x, y) = far.node_xy(ix, iy);
                let (mut sum, mut weights) = (0.0, 0.0);
                for (p, z) in xy.iter().zip(&heights) {
                    let w =
                        1.0 / ((p[0] - x).powi(2) + (p[1] - y).powi(2) + FAR_CELL_M * FAR_CELL_M);
                    sum += w * z;
                    weights += w;
                }
                sum / weights
            })
            .collect();
        Self {
            tree: ImmutableKdTree::new_from_slice(&xy),
            heights,
            far,
            far_values,
        }
    }

    fn height(&self, x: f32, y: f32) -> f32 {
        let nearest = self.tree.nearest_one::<SquaredEuclidean>(&[x, y]);
        let blend = (nearest.distance.sqrt() - NEAR_FIELD_M) / (FAR_FIELD_M - NEAR_FIELD_M);
        let blend = blend.clamp(0.0, 1.0);
        let blend = blend * blend * (3.0 - 2.0 * blend);
        if blend >= 1.0 {
            return self.far_height(x, y);
        }
        // Inverse fourth powers, tapered to zero at the reach: the road's own
        // height on it, and where two stretches of road come near each other
        // a slope between them instead of a step where either is nearer.
        let reach2 = LOCAL_REACH_M * LOCAL_REACH_M;
        let (mut sum, mut weights) = (0.0, 0.0);
        for n in self
            .tree
            .within_unsorted::<SquaredEuclidean>(&[x, y], reach2)
        {
            let z = self.heights[n.item as usize];
            if n.distance < 1e-8 {
                return z;
            }
            let taper = 1.0 - n.distance / reach2;
            let w = taper * taper / (n.distance * n.distance);
            sum += w * z;
            weights += w;
        }
        let local = if weights > 0.0 {
            sum / weights
        } else {
            self.heights[nearest.item as usize]
        };
        local + (self.far_height(x, y) - local) * blend
    }

    /// The wide blend, bilinear between the nodes of its coarse raster.
    fn far_height(&self, x: f32, y: f32) -> f32 {
        self.far.bilinear(&self.far_values, x, y).0
    }
}

/// A list of segment indices per grid cell, in one array.
#[derive(Clone, Debug)]
struct CellLists {
    start: Vec<u32>,
    items: Vec<u32>,
}

impl CellLists {
    fn new(per_cell: &[Vec<u32>]) -> Self {
        let mut start = Vec::with_capacity(per_cell.len() + 1);
        let mut items = Vec::new();
        for list in per_cell {
            start.push(items.len() as u32);
            items.extend_from_slice(list);
        }
        start.push(items.len() as u32);
        Self { start, items }
    }

    fn get(&self, cell: usize) -> &[u32] {
        &self.items[self.start[cell] as usize..self.start[cell + 1] as usize]
    }
}

/// Distance from (x, y) to a segment.
fn segment_distance(seg: &Segment, x: f32, y: f32) -> f32 {
    let (px, py) = (x - seg.a.x, y - seg.a.y);
    let f = ((px * seg.ab[0] + py * seg.ab[1]) * seg.inv_len2).clamp(0.0, 1.0);
    (px - seg.ab[0] * f).hypot(py - seg.ab[1] * f)
}

/// Least and greatest distance from the points of the square cell with
/// corner `lo` and side `side` to a segment. Distance to a segment is
/// convex, so the greatest is at a corner; the least is 0 where the
/// segment crosses the cell, else at a corner or an end of the segment.
fn cell_distance_range(seg: &Segment, lo: [f32; 2], side: f32) -> (f32, f32) {
    let hi = [lo[0] + side, lo[1] + side];
    let corners = [
        (lo[0], lo[1]),
        (hi[0], lo[1]),
        (lo[0], hi[1]),
        (hi[0], hi[1]),
    ];
    let to_corners = corners.map(|(x, y)| segment_distance(seg, x, y));
    let greatest = to_corners.iter().fold(0.0f32, |m, &d| m.max(d));
    let b = [seg.a.x + seg.ab[0], seg.a.y + seg.ab[1]];
    let to_cell = |p: [f32; 2]| {
        let dx = (lo[0] - p[0]).max(p[0] - hi[0]).max(0.0);
        let dy = (lo[1] - p[1]).max(p[1] - hi[1]).max(0.0);
        dx.hypot(dy)
    };
    // Slab test of the segment a + f ab, f in [0, 1], against the cell.
    let (mut f0, mut f1) = (0.0f32, 1.0f32);
    for k in 0..2 {
        let (a, d) = ([seg.a.x, seg.a.y][k], seg.ab[k]);
        if d.abs() < 1e-12 {
            if a < lo[k] || a > hi[k] {
                f1 = -1.0;
            }
        } else {
            let (t0, t1) = ((lo[k] - a) / d, (hi[k] - a) / d);
            f0 = f0.max(t0.min(t1));
            f1 = f1.min(t0.max(t1));
        }
    }
    let least = if f0 <= f1 {
        0.0
    } else {
        to_corners
            .iter()
            .fold(to_cell([seg.a.x, seg.a.y]).min(to_cell(b)), |m, &d| {
                m.min(d)
            })
    };
    (least, greatest)
}

/// For every cell of `grid`: the segments that come within a sidewalk's
/// reach of it (any other is verge everywhere in the cell, and a query
/// never answers verge), and of those the ones that can win the query's
/// comparison (lowest zone, then nearest) somewhere in the cell: a segment
/// whose best case there, the lowest zone of its least distance, is worse
/// than another's worst case, the highest zone of its greatest distance,
/// loses at every point of the cell. Zones are bounded over both sides.
fn candidate_lists(segments: &[Segment], grid: &Grid) -> (CellLists, CellLists) {
    let reach = PROFILE.outer_edge(1.0).max(-PROFILE.outer_edge(-1.0)) + BOUND_MARGIN_M;
    let mut per_cell: Vec<Vec<(u32, f32, f32)>> = vec![Vec::new(); grid.nx * grid.ny];
    for (k, seg) in segments.iter().enumerate() {
        let (a, b) = (seg.a, seg.a + V3::new(seg.ab[0], seg.ab[1], seg.dz));
        let (x0, y0) = grid.cell_of(a.x.min(b.x) - reach, a.y.min(b.y) - reach);
        let (x1, y1) = grid.cell_of(a.x.max(b.x) + reach, a.y.max(b.y) + reach);
        for cy in y0..=y1 {
            for cx in x0..=x1 {
                let (x, y) = grid.node_xy(cx, cy);
                let (least, greatest) = cell_distance_range(seg, [x, y], grid.cell);
                if least <= reach {
                    per_cell[cy * grid.nx + cx].push((k as u32, least, greatest));
                }
            }
        }
    }
    let best_case = |least: f32| {
        (
            PROFILE.zone((least - BOUND_MARGIN_M).max(0.0)),
            least - BOUND_MARGIN_M,
        )
    };
    let worst_case = |greatest: f32| {
        (
            PROFILE.zone(-(greatest + BOUND_MARGIN_M)),
            greatest + BOUND_MARGIN_M,
        )
    };
    let near: Vec<Vec<u32>> = per_cell
        .iter()
        .map(|list| list.iter().map(|c| c.0).collect())
        .collect();
    let nearest: Vec<Vec<u32>> = per_cell
        .iter()
        .map(|list| {
            let bound = list
                .iter()
                .map(|c| worst_case(c.2))
                .min_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
            list.iter()
                .filter(|c| bound.is_none_or(|w| best_case(c.1) <= w))
                .map(|c| c.0)
                .collect()
        })
        .collect();
    (CellLists::new(&near), CellLists::new(&nearest))
}

impl RoadNetwork {
    /// Needs at least one road. The first road, the driven one, shapes the
    /// ground; the others are laid onto it, so that every road surface and
    /// the terrain between them is one smooth height field.
    pub fn new(mut roads: Vec<Road>) -> Self {
        let terrain = Terrain::new(&roads[0]);
        for road in &mut roads[1..] {
            for p in &mut road.points {
                p.z = terrain.height(p.x, p.y);
            }
        }
        let segments: Vec<Segment> = roads
            .iter()
            .enumerate()
            .flat_map(|(r, road)| {
                (0..road.points.len() - 1).map(move |i| {
                    let (a, b) = (road.points[i], road.points[i + 1]);
                    let ab = [b.x - a.x, b.y - a.y];
                    let len2 = (ab[0] * ab[0] + ab[1] * ab[1]).max(1e-9);
                    Segment {
                        a,
                        ab,
                        inv_len2: 1.0 / len2,
                        length: len2.sqrt(),
                        dz: b.z - a.z,
                        s0: road.s[i],
                        road: r as u32,
                    }
                })
            })
            .collect();
        let (mut min, mut max) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in roads.iter().flat_map(|r| &r.points) {
            min = [min[0].min(p.x), min[1].min(p.y)];
            max = [max[0].max(p.x), max[1].max(p.y)];
        }
        let origin = [min[0] - WORLD_MARGIN_M, min[1] - WORLD_MARGIN_M];
        let size = [
            max[0] - min[0] + 2.0 * WORLD_MARGIN_M,
            max[1] - min[1] + 2.0 * WORLD_MARGIN_M,
        ];
        let grid = Grid::new(origin, GRID_CELL_M, size, 1);
        let (near, nearest) = candidate_lists(&segments, &grid);
        let heights = Grid::new(origin, HEIGHT_CELL_M, size, 2);
        let mut network = Self {
            roads,
            paint: Vec::new(),
            segments,
            grid,
            near,
            nearest,
            heights,
            height_values: Vec::new(),
            max_height: f32::NEG_INFINITY,
            ceilings: Vec::new(),
            ceiling_nx: 0,
        };
        let h = &network.heights;
        network.height_values = (0..h.ny)
            .flat_map(|iy| (0..h.nx).map(move |ix| h.node_xy(ix, iy)))
            .map(|(x, y)| terrain.height(x, y))
            .collect();
        network.max_height = network
            .height_values
            .iter()
            .fold(f32::NEG_INFINITY, |hi, &z| hi.max(z));
        let (cells_x, cells_y) = (network.heights.nx - 1, network.heights.ny - 1);
        network.ceiling_nx = cells_x.div_ceil(CEILING_BLOCK);
        network.ceilings =
            vec![f32::NEG_INFINITY; network.ceiling_nx * cells_y.div_ceil(CEILING_BLOCK)];
        for iy in 0..cells_y {
            for ix in 0..cells_x {
                let at = |dx: usize, dy: usize| {
                    network.height_values[(iy + dy) * network.heights.nx + ix + dx]
                };
                let top = at(0, 0).max(at(1, 0)).max(at(0, 1)).max(at(1, 1));
                let block = (iy / CEILING_BLOCK) * network.ceiling_nx + ix / CEILING_BLOCK;
                network.ceilings[block] = network.ceilings[block].max(top);
            }
        }
        network
    }

    /// How far along `ray` from `ray.at(t)` the ray is surely above the
    /// ground: while it stays in the block of height cells under that point
    /// and above the block's ceiling. `None` where the point is not above it.
    fn clear_until(&self, ray: &Ray, t: f32) -> Option<f32> {
        let p = ray.at(t);
        let (fx, fy) = self.heights.raster_xy(p.x, p.y);
        let (bx, by) = (fx as usize / CEILING_BLOCK, fy as usize / CEILING_BLOCK);
        let ceiling = self.ceilings[by * self.ceiling_nx + bx] + CEILING_MARGIN_M;
        if p.z <= ceiling {
            return None;
        }
        let side = CEILING_BLOCK as f32 * self.heights.cell;
        let low = [
            self.heights.origin[0] + bx as f32 * side,
            self.heights.origin[1] + by as f32 * side,
        ];
        let mut leaves = (p.z - ceiling) / -ray.dir.z;
        for (k, (at, dir)) in [(p.x, ray.dir.x), (p.y, ray.dir.y)].into_iter().enumerate() {
            // Outside its block (clamped to the raster's edge): no skip.
            if at < low[k] || at > low[k] + side {
                return Some(t);
            }
            let exit = if dir > 0.0 {
                (low[k] + side - at) / dir
            } else if dir < 0.0 {
                (low[k] - at) / dir
            } else {
                f32::INFINITY
            };
            leaves = leaves.min(exit);
        }
        Some(t + leaves - CEILING_MARGIN_M)
    }

    /// The best sample over `segments`: lowest zone first, then nearest.
    /// Candidates are compared by squared distance; only the winner's
    /// offset and arc length are worked out.
    fn nearest(
        &self,
        x: f32,
        y: f32,
        exclude_road: Option<usize>,
        segments: impl Iterator<Item = u32>,
    ) -> Option<RoadSample> {
        let mut best: Option<(Zone, f32, &Segment, f32, bool)> = None;
        for k in segments {
            let seg = &self.segments[k as usize];
            if exclude_road == Some(seg.road as usize) {
                continue;
            }
            let (px, py) = (x - seg.a.x, y - seg.a.y);
            let f = ((px * seg.ab[0] + py * seg.ab[1]) * seg.inv_len2).clamp(0.0, 1.0);
            let (ex, ey) = (px - seg.ab[0] * f, py - seg.ab[1] * f);
            let dist2 = ex * ex + ey * ey;
            let left = seg.ab[0] * py - seg.ab[1] * px >= 0.0;
            let zone = PROFILE.zone_squared(dist2, left);
            if best.is_none_or(|(z, d2, ..)| (zone, dist2) < (z, d2)) {
                best = Some((zone, dist2, seg, f, left));
            }
        }
        best.map(|(zone, dist2, seg, f, left)| {
            let dist = dist2.sqrt();
            let (d, s) = (if left { dist } else { -dist }, seg.s0 + f * seg.length);
            RoadSample {
                zone,
                road: seg.road as usize,
                d,
                s,
                height: seg.a.z + seg.dz * f,
                painted: seg.road == 0 && self.painted(s, d),
            }
        })
    }

    /// Paints the ego road with `paint`.
    pub fn set_paint(&mut self, mut paint: Vec<Paint>) {
        paint.sort_by(|a, b| a.s().total_cmp(&b.s()));
        self.paint = paint;
    }

    /// Whether the ego road is painted at (`s`, `d`): only paint within the
    /// widest paint's reach of `s` can cover it.
    fn painted(&self, s: f32, d: f32) -> bool {
        let reach = crate::expert::CROSSING_HALF_M.max(STOP_LINE_HALF_WIDTH_M) + BOUND_MARGIN_M;
        let first = self.paint.partition_point(|p| p.s() < s - reach);
        self.paint[first..]
            .iter()
            .take_while(|p| p.s() <= s + reach)
            .any(|p| p.covers(s, d))
    }

    /// The road zone at (x, y): `None` where no road reaches (verge).
    pub fn query(&self, x: f32, y: f32) -> Option<RoadSample> {
        self.query_excluding(x, y, None)
    }

    /// As [`query`](Self::query), ignoring one road.
    pub fn query_excluding(
        &self,
        x: f32,
        y: f32,
        exclude_road: Option<usize>,
    ) -> Option<RoadSample> {
        // Pruned by which segment is nearest, a list holds only with every
        // road in play.
        let lists = match exclude_road {
            None => &self.nearest,
            Some(_) => &self.near,
        };
        let (cx, cy) = self.grid.cell_of(x, y);
        let near = lists.get(cy * self.grid.nx + cx).iter().copied();
        self.nearest(x, y, exclude_road, near)
            .filter(|s| s.zone != Zone::Verge)
    }

    /// Ground height at (x, y) and its gradient, bilinear in the raster.
    pub fn height(&self, x: f32, y: f32) -> (f32, [f32; 2]) {
        self.heights.bilinear(&self.height_values, x, y)
    }

    /// Where a ray meets the ground before `t_max`, and the ground's
    /// gradient there: Newton steps on the height raster from the plane under
    /// the ray's origin, until within [`GROUND_TOLERANCE_M`]; where they do
    /// not converge (a crest, a kink of the raster), a march along the ray
    /// and a refinement of the first crossing.
    pub fn intersect_ground(&self, ray: &Ray, t_max: f32) -> Option<(f32, [f32; 2])> {
        let ground_under_origin = self.height(ray.origin.x, ray.origin.y).0;
        self.intersect_ground_from(ray, t_max, ground_under_origin)
    }

    /// [`intersect_ground`](Self::intersect_ground) with the ground height
    /// under the ray's origin given: rays from one origin share it.
    pub fn intersect_ground_from(
        &self,
        ray: &Ray,
        t_max: f32,
        ground_under_origin: f32,
    ) -> Option<(f32, [f32; 2])> {
        if ray.dir.z > -1e-4 {
            return None;
        }
        let above = |t: f32| {
            let p = ray.at(t);
            p.z - self.height(p.x, p.y).0
        };
        let mut t = (ground_under_origin - ray.origin.z) / ray.dir.z;
        for _ in 0..NEWTON_STEPS {
            if !(0.0..t_max * 1.5).contains(&t) {
                break;
            }
            let p = ray.at(t);
            let (h, g) = self.height(p.x, p.y);
            let f = p.z - h;
            if f.abs() < GROUND_TOLERANCE_M {
                // A root, but maybe not the first one along the ray.
                if t < 2.0 || above(t * 0.5) > 0.0 {
                    return (t < t_max).then_some((t, g));
                }
                break;
            }
            let slope = ray.dir.z - (g[0] * ray.dir.x + g[1] * ray.dir.y);
            if slope > -1e-4 {
                break;
            }
            t -= f / slope;
        }
        self.march_ground(ray, t_max, above)
    }

    fn march_ground(
        &self,
        ray: &Ray,
        t_max: f32,
        above: impl Fn(f32) -> f32,
    ) -> Option<(f32, [f32; 2])> {
        if above(0.0) <= 0.0 {
            return Some((0.0, self.height(ray.origin.x, ray.origin.y).1));
        }
        // No crossing before the ray comes down to the highest ground.
        let mut lo = if ray.origin.z > self.max_height {
            (self.max_height - ray.origin.z) / ray.dir.z
        } else {
            0.0
        };
        let step = |lo: f32| (lo + MARCH_STEP_M + MARCH_GROWTH * lo).min(t_max);
        while lo < t_max {
            let mut hi = step(lo);
            // Most steps of a grazing ray are high above the ground there:
            // the steps that are surely above it are taken without a look.
            if let Some(clear) = self.clear_until(ray, hi) {
                while hi < t_max && step(hi) < clear {
                    hi = step(hi);
                }
                lo = hi;
                continue;
            }
            let below = above(hi);
            if below <= 0.0 {
                let t = refine_crossing(&above, (lo, above(lo)), (hi, below));
                let p = ray.at(t);
                return Some((t, self.height(p.x, p.y).1));
            }
            lo = hi;
        }
        None
    }
}

/// The crossing of `f` between `a` (above, f > 0) and `b` (at or below):
/// regula falsi with the Illinois rule (halving the weight of an end kept
/// twice), which needs a few steps where bisection needed two dozen, and a
/// bisection wherever two steps did not halve the bracket (a steep face),
/// until within [`REFINE_TOLERANCE_M`] of the ground; the end at or below
/// it where it does not get there.
fn refine_crossing(f: &impl Fn(f32) -> f32, a: (f32, f32), b: (f32, f32)) -> f32 {
    let ((mut a, mut fa), (mut b, mut fb)) = (a, b);
    let mut kept = 0i8;
    let mut widths = [f32::INFINITY; 2];
    for _ in 0..REFINE_STEPS {
        let secant = b - fb * (b - a) / (fb - fa);
        let slow = b - a > 0.5 * widths[1];
        let t = if !slow && secant > a && secant < b {
            secant
        } else {
            0.5 * (a + b)
        };
        widths = [b - a, widths[0]];
        let ft = f(t);
        if ft.abs() < REFINE_TOLERANCE_M {
            return t;
        }
        if ft > 0.0 {
            (a, fa) = (t, ft);
            if kept > 0 {
                fb *= 0.5;
            }
            kept = kept.max(0) + 1;
        } else {
            (b, fb) = (t, ft);
            if kept < 0 {
                fa *= 0.5;
            }
            kept = kept.min(0) - 1;
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refined_crossings_lie_on_the_ground() {
        // A bump, a steep face and a grazing approach.
        type Height = fn(f32) -> f32;
        let cases: [(Height, f32, f32); 3] = [
            (|t| 2.0 - 0.02 * t - 0.3 * (t * 0.2).sin(), 0.0, 150.0),
            (
                |t| {
                    if t < 40.0 {
                        1.0
                    } else {
                        1.0 - 50.0 * (t - 40.0)
                    }
                },
                0.0,
                60.0,
            ),
            (|t| 0.5 - 1e-3 * t, 10.0, 900.0),
        ];
        for (f, a, b) in cases {
            let t = refine_crossing(&f, (a, f(a)), (b, f(b)));
            assert!(
                f(t).abs() < REFINE_TOLERANCE_M || (f(t) <= 0.0 && f(t - 1e-3) > 0.0),
                "{t} {}",
                f(t)
            );
            assert!((a..=b).contains(&t));
        }
    }

    fn straight_climb() -> RoadNetwork {
        let pts: Vec<V3> = (0..=50)
            .map(|i| V3::new(i as f32 * 4.0, 0.0, i as f32 * 0.2))
            .collect();
        RoadNetwork::new(vec![Road::from_polyline(&pts)])
    }

    #[test]
    fn zones_follow_the_cross_section() {
        let net = straight_climb();
        let on_lane = net.query(50.0, 0.5).unwrap();
        assert_eq!(on_lane.zone, Zone::Asphalt);
        assert!((on_lane.d - 0.5).abs() < 1e-4 && (on_lane.s - 50.0).abs() < 1e-3);
        assert!((on_lane.height - 2.5).abs() < 1e-4);
        assert_eq!(
            net.query(50.0, PROFILE.right_edge - 1.0).unwrap().zone,
            Zone::Sidewalk
        );
        assert_eq!(net.query(50.0, -20.0), None);
        let (p, heading) = net.roads[0].offset_point(20.0, 2.0);
        assert!((p - V3::new(20.0, 2.0, 1.0)).norm() < 1e-4 && heading.abs() < 1e-6);
    }

    #[test]
    fn pruned_candidates_answer_as_every_segment_does() {
        // A curved road, a crossing and a parallel one close beside it:
        // cells where several roads compete.
        let curve: Vec<V3> = (0..=60)
            .map(|i| {
                let a = i as f32 * 0.03;
                V3::new(80.0 * a.sin(), 80.0 * (1.0 - a.cos()), 0.0)
            })
            .collect();
        let crossing: Vec<V3> = (0..=40)
            .map(|i| V3::new(30.0, -40.0 + i as f32 * 3.0, 0.0))
            .collect();
        let beside: Vec<V3> = (0..=40)
            .map(|i| V3::new(i as f32 * 3.0, -12.0, 0.0))
            .collect();
        let net = RoadNetwork::new(vec![
            Road::from_polyline(&curve),
            Road::from_polyline(&crossing),
            Road::from_polyline(&beside),
        ]);
        let every = 0..net.segments.len() as u32;
        let mut checked = 0;
        for i in 0..120 {
            for j in 0..120 {
                let (x, y) = (-20.0 + i as f32 * 0.83, -45.0 + j as f32 * 0.79);
                let brute = net
                    .nearest(x, y, None, every.clone())
                    .filter(|s| s.zone != Zone::Verge);
                assert_eq!(net.query(x, y), brute, "({x}, {y})");
                for road in 0..3 {
                    let brute = net
                        .nearest(x, y, Some(road), every.clone())
                        .filter(|s| s.zone != Zone::Verge);
                    assert_eq!(
                        net.query_excluding(x, y, Some(road)),
                        brute,
                        "({x}, {y}) without {road}"
                    );
                }
                checked += usize::from(net.query(x, y).is_some());
            }
        }
        assert!(checked > 2000, "only {checked} points on a road");
    }

    #[test]
    fn rays_meet_a_sloping_ground() {
        let net = straight_climb();
        // Ground rises 5 cm a metre; a ray from 1.73 m above x = 20 looks ahead and down.
        let ray = Ray::new(V3::new(20.0, 0.0, 1.0 + 1.73), V3::new(1.0, 0.0, -0.05));
        let (t, _) = net.intersect_ground(&ray, 200.0).unwrap();
        let p = ray.at(t);
        // z = 2.73 - 0.05 x' = 1 + 0.05 x'  ->  x' = 17.3 m ahead.
        assert!((p.x - 37.3).abs() < 0.05, "{p:?}");
        let up = Ray::new(V3::new(20.0, 0.0, 3.0), V3::new(1.0, 0.0, 0.2));
        assert!(net.intersect_ground(&up, 200.0).is_none());
    }
}
