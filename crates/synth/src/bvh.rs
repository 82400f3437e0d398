//! A bounding-volume hierarchy over shapes: nodes in one flat array, built by
//! splitting at the centroid median of the longest axis, traversed nearest
//! child first with an explicit stack.

use crate::geometry::{Aabb, Ray, Shape, ShapeHit, V3};

/// Anything made of one shape that the hierarchy can hold.
pub trait HasShape {
    fn shape(&self) -> &Shape;
}

const LEAF_SIZE: usize = 4;
const SAH_BINS: usize = 12;
/// Deep enough for any tree built by halving (2^64 leaves).
const STACK_DEPTH: usize = 64;

#[derive(Clone, Copy, Debug)]
struct Node {
    bounds: Aabb,
    /// Interior: index of the first child (the second follows it).
    /// Leaf: index of the first item.
    first: u32,
    /// Items in a leaf; 0 for an interior node.
    count: u32,
}

#[derive(Clone, Debug)]
pub struct Bvh<T> {
    nodes: Vec<Node>,
    items: Vec<T>,
}

impl<T: HasShape> Bvh<T> {
    pub fn build(items: Vec<T>) -> Self {
        let bounds: Vec<Aabb> = items.iter().map(|i| i.shape().aabb()).collect();
        let mut order: Vec<usize> = (0..items.len()).collect();
        let mut nodes = Vec::with_capacity(2 * items.len().max(1));
        nodes.push(Node {
            bounds: Aabb::empty(),
            first: 0,
            count: 0,
        });
        build_node(&mut nodes, 0, &bounds, &mut order, 0);
        let mut slots: Vec<Option<T>> = items.into_iter().map(Some).collect();
        let items = order.iter().filter_map(|&i| slots[i].take()).collect();
        Self { nodes, items }
    }

    pub fn items(&self) -> &[T] {
        &self.items
    }

    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The nearest item hit before `t_max`, with where it was hit.
    pub fn closest(&self, ray: &Ray, t_max: f32) -> Option<(&T, ShapeHit)> {
        let mut best: Option<(usize, ShapeHit)> = None;
        let mut limit = t_max;
        self.traverse(ray, &mut limit, |index, ray, limit| {
            if let Some(hit) = self.items[index].shape().intersect(ray, *limit) {
                *limit = hit.t;
                best = Some((index, hit));
            }
            false
        });
        best.map(|(i, hit)| (&self.items[i], hit))
    }

    /// Whether anything is hit before `t_max` (shadow and occupancy rays).
    pub fn any(&self, ray: &Ray, t_max: f32) -> bool {
        let mut limit = t_max;
        let mut found = false;
        self.traverse(ray, &mut limit, |index, ray, limit| {
            found = self.items[index].shape().intersect(ray, *limit).is_some();
            found
        });
        found
    }

    /// The items whose bounds may meet `cone` (rays from one origin): its
    /// candidates, nearest bound first, in `out`; false (and `out` cut
    /// short) where more than `max` are, so that a tile looking down a
    /// long street is traced through the hierarchy instead.
    pub fn cone_candidates(&self, cone: &Cone, max: usize, out: &mut Vec<Candidate>) -> bool {
        out.clear();
        let whole = self.select(
            |bounds| cone.may_meet(bounds),
            |index, bounds| {
                out.push(Candidate {
                    distance: bounds.distance_to(&cone.origin),
                    index: index as u32,
                });
                out.len() <= max
            },
        );
        out.sort_unstable_by(|a, b| a.distance.total_cmp(&b.distance));
        whole
    }

    /// [`closest`](Self::closest) for a ray of the cone that gave
    /// `candidates`: the same nearest hit, without the hierarchy.
    pub fn closest_among(
        &self,
        candidates: &[Candidate],
        ray: &Ray,
        t_max: f32,
    ) -> Option<(&T, ShapeHit)> {
        let mut best: Option<(usize, ShapeHit)> = None;
        let mut limit = t_max;
        for c in candidates {
            if c.distance >= limit {
                break;
            }
            if let Some(hit) = self.items[c.index as usize].shape().intersect(ray, limit) {
                limit = hit.t;
                best = Some((c.index as usize, hit));
            }
        }
        best.map(|(i, hit)| (&self.items[i], hit))
    }

    /// The items whose bounds parallel rays along `dir` from any point of
    /// `origins` may meet before `t_max` (shadow rays of a tile towards the
    /// sun), in `out`; false (and `out` cut short) where more than `max` are.
    pub fn sweep_candidates(
        &self,
        origins: &Aabb,
        dir: &V3,
        t_max: f32,
        max: usize,
        out: &mut Vec<u32>,
    ) -> bool {
        out.clear();
        // A ray from the centre meets a box grown by the half extent of the
        // origins wherever a ray from any of them meets the box itself.
        let (centre, half) = (origins.center(), (origins.max - origins.min) * 0.5);
        let inv_dir = V3::new(1.0 / dir.x, 1.0 / dir.y, 1.0 / dir.z);
        let swept = |b: &Aabb| {
            let grown = Aabb {
                min: b.min - half,
                max: b.max + half,
            };
            grown.hit(&centre, &inv_dir, t_max).is_some()
        };
        self.select(swept, |index, _| {
            out.push(index as u32);
            out.len() <= max
        })
    }

    /// Visits each item whose bounds pass `test` (as do those of every node
    /// above it), with its bounds, until `visit` returns false; false then.
    fn select(
        &self,
        test: impl Fn(&Aabb) -> bool,
        mut visit: impl FnMut(usize, &Aabb) -> bool,
    ) -> bool {
        if self.items.is_empty() {
            return true;
        }
        let mut stack = [0u32; STACK_DEPTH];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = self.nodes[stack[top] as usize];
            if !test(&node.bounds) {
                continue;
            }
            if node.count == 0 {
                stack[top] = node.first;
                stack[top + 1] = node.first + 1;
                top += 2;
                continue;
            }
            let first = node.first as usize;
            for index in first..first + node.count as usize {
                let bounds = self.items[index].shape().aabb();
                if test(&bounds) && !visit(index, &bounds) {
                    return false;
                }
            }
        }
        true
    }

    /// [`any`](Self::any) for a ray of the sweep that gave `candidates`.
    pub fn any_among(&self, candidates: &[u32], ray: &Ray, t_max: f32) -> bool {
        candidates.iter().any(|&i| {
            self.items[i as usize]
                .shape()
                .intersect(ray, t_max)
                .is_some()
        })
    }

    /// Visits the items of every leaf the ray reaches before `limit`, nearer
    /// leaves first; `visit` may lower the limit and returns true to stop.
    fn traverse(
        &self,
        ray: &Ray,
        limit: &mut f32,
        mut visit: impl FnMut(usize, &Ray, &mut f32) -> bool,
    ) {
        if self.items.is_empty() {
            return;
        }
        let inv_dir = V3::new(1.0 / ray.dir.x, 1.0 / ray.dir.y, 1.0 / ray.dir.z);
        if self.nodes[0]
            .bounds
            .hit(&ray.origin, &inv_dir, *limit)
            .is_none()
        {
            return;
        }
        let mut stack = [0u32; STACK_DEPTH];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let node = self.nodes[stack[top] as usize];
            if node.count > 0 {
                let first = node.first as usize;
                for index in first..first + node.count as usize {
                    if visit(index, ray, limit) {
                        return;
                    }
                }
                continue;
            }
            let (a, b) = (node.first as usize, node.first as usize + 1);
            let ta = self.nodes[a].bounds.hit(&ray.origin, &inv_dir, *limit);
            let tb = self.nodes[b].bounds.hit(&ray.origin, &inv_dir, *limit);
            match (ta, tb) {
                (Some(ta), Some(tb)) => {
                    let (near, far) = if ta <= tb { (a, b) } else { (b, a) };
                    stack[top] = far as u32;
                    stack[top + 1] = near as u32;
                    top += 2;
                }
                (Some(_), None) => {
                    stack[top] = a as u32;
                    top += 1;
                }
                (None, Some(_)) => {
                    stack[top] = b as u32;
                    top += 1;
                }
                (None, None) => {}
            }
        }
    }
}

/// An item a cone of rays may meet, and a lower bound on how far along any
/// of its rays that is.
#[derive(Clone, Copy, Debug)]
pub struct Candidate {
    distance: f32,
    index: u32,
}

/// Rays from one origin inside four planes through it (a tile of camera
/// pixels or of LiDAR firings), ending at `far`.
#[derive(Clone, Copy, Debug)]
pub struct Cone {
    origin: V3,
    /// Inward normals of the side planes.
    normals: [V3; 4],
    /// How far outside a side plane a ray may be, in metres at one metre
    /// from the origin.
    slack: f32,
    far: f32,
}

impl Cone {
    /// The cone of the rays between four corner directions in order around
    /// it (any direction, unit length), widened by `slack`, ending at `far`.
    pub fn new(origin: V3, corners: [V3; 4], slack: f32, far: f32) -> Self {
        let centre = corners.iter().sum::<V3>();
        let normals = std::array::from_fn(|i| {
            let n = corners[i].cross(&corners[(i + 1) % 4]).normalize();
            if n.dot(&centre) < 0.0 {
                -n
            } else {
                n
            }
        });
        Self {
            origin,
            normals,
            slack,
            far,
        }
    }

    /// False only where no ray of the cone can meet `bounds`: the box lies
    /// beyond one side plane or beyond `far`.
    fn may_meet(&self, bounds: &Aabb) -> bool {
        if bounds.distance_squared_to(&self.origin) > self.far * self.far {
            return false;
        }
        self.normals.iter().all(|n| {
            // The corner of the box farthest along the normal; the slack
            // scales with a bound on its distance that needs no root.
            let corner = V3::new(
                if n.x >= 0.0 {
                    bounds.max.x
                } else {
                    bounds.min.x
                },
                if n.y >= 0.0 {
                    bounds.max.y
                } else {
                    bounds.min.y
                },
                if n.z >= 0.0 {
                    bounds.max.z
                } else {
                    bounds.min.z
                },
            );
            let rel = corner - self.origin;
            n.dot(&rel) >= -self.slack * (rel.x.abs() + rel.y.abs() + rel.z.abs())
        })
    }
}

fn area(b: &Aabb) -> f32 {
    let e = (b.max - b.min).sup(&V3::zeros());
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// The split (axis, count on the left) of least surface-area cost over
/// [`SAH_BINS`] bins of the centroids; `None` when the centroids coincide.
fn sah_split(bounds: &[Aabb], order: &[usize], centroids: &Aabb) -> Option<(usize, usize)> {
    let mut best: Option<(f32, usize, usize)> = None;
    for axis in 0..3 {
        let (lo, hi) = (centroids.min[axis], centroids.max[axis]);
        if hi - lo < 1e-6 {
            continue;
        }
        let mut bins = [(Aabb::empty(), 0usize); SAH_BINS];
        for &i in order {
            let b = (((bounds[i].center()[axis] - lo) / (hi - lo)) * SAH_BINS as f32) as usize;
            let bin = &mut bins[b.min(SAH_BINS - 1)];
            bin.0 = bin.0.union(&bounds[i]);
            bin.1 += 1;
        }
        // Costs of every split between bins, from both sides.
        let mut right_cost = [0.0f32; SAH_BINS];
        let (mut acc, mut count) = (Aabb::empty(), 0);
        for k in (1..SAH_BINS).rev() {
            acc = acc.union(&bins[k].0);
            count += bins[k].1;
            right_cost[k] = if count > 0 {
                area(&acc) * count as f32
            } else {
                0.0
            };
        }
        let (mut acc, mut count) = (Aabb::empty(), 0);
        for k in 0..SAH_BINS - 1 {
            acc = acc.union(&bins[k].0);
            count += bins[k].1;
            if count == 0 || count == order.len() {
                continue;
            }
            let cost = area(&acc) * count as f32 + right_cost[k + 1];
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, count));
            }
        }
    }
    best.map(|(_, axis, count)| (axis, count))
}

fn build_node(
    nodes: &mut Vec<Node>,
    node: usize,
    bounds: &[Aabb],
    order: &mut [usize],
    offset: usize,
) {
    let node_bounds = order
        .iter()
        .fold(Aabb::empty(), |acc, &i| acc.union(&bounds[i]));
    nodes[node].bounds = node_bounds;
    if order.len() <= LEAF_SIZE {
        nodes[node].first = offset as u32;
        nodes[node].count = order.len() as u32;
        return;
    }
    let centroids = order.iter().fold(Aabb::empty(), |acc, &i| {
        let c = bounds[i].center();
        acc.union(&Aabb { min: c, max: c })
    });
    let Some((axis, mid)) = sah_split(bounds, order, &centroids) else {
        nodes[node].first = offset as u32;
        nodes[node].count = order.len() as u32;
        return;
    };
    order.sort_unstable_by(|&a, &b| bounds[a].center()[axis].total_cmp(&bounds[b].center()[axis]));
    let first_child = nodes.len();
    nodes[node].first = first_child as u32;
    nodes[node].count = 0;
    let empty = Node {
        bounds: Aabb::empty(),
        first: 0,
        count: 0,
    };
    nodes.push(empty);
    nodes.push(empty);
    let (left, right) = order.split_at_mut(mid);
    build_node(nodes, first_child, bounds, left, offset);
    build_node(nodes, first_child + 1, bounds, right, offset + mid);
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Item(Shape);

    impl HasShape for Item {
        fn shape(&self) -> &Shape {
            &self.0
        }
    }

    fn street() -> Bvh<Item> {
        let items = (0..400)
            .map(|i| {
                let (x, side) = ((i / 2) as f32 * 2.5, if i % 2 == 0 { 1.0 } else { -1.0 });
                match i % 5 {
                    0 => Item(Shape::Sphere {
                        center: V3::new(x, side * 6.0, 4.0),
                        radius: 1.5,
                    }),
                    1 => Item(Shape::Cylinder {
                        x,
                        y: side * 4.5,
                        radius: 0.2,
                        z0: 0.0,
                        z1: 3.0 + (i % 3) as f32,
                    }),
                    _ => Item(Shape::yaw_box(
                        V3::new(x, side * (9.0 + (i % 7) as f32), 5.0),
                        V3::new(1.2, 2.0, 5.0 + (i % 4) as f32),
                        i as f32 * 0.1,
                    )),
                }
            })
            .collect();
        Bvh::build(items)
    }

    #[test]
    fn a_cone_and_a_sweep_find_what_the_hierarchy_finds() {
        let bvh = street();
        let origin = V3::new(-3.0, 0.5, 1.6);
        let dir = |u: f32, v: f32| V3::new(1.0, u, v).normalize();
        let (mut cone_hits, mut shadowed) = (0, 0);
        let (mut candidates, mut swept) = (Vec::new(), Vec::new());
        for tile_u in -8..8 {
            for tile_v in -4..4 {
                let (u0, v0) = (tile_u as f32 * 0.1, tile_v as f32 * 0.06);
                let (u1, v1) = (u0 + 0.1, v0 + 0.06);
                let corners = [dir(u0, v0), dir(u1, v0), dir(u1, v1), dir(u0, v1)];
                let cone = Cone::new(origin, corners, 1e-4, 200.0);
                if !bvh.cone_candidates(&cone, usize::MAX, &mut candidates) {
                    unreachable!("no limit");
                }
                let mut hit_points = Vec::new();
                for a in 0..=5 {
                    for b in 0..=5 {
                        let d = dir(u0 + 0.02 * a as f32, v0 + 0.012 * b as f32);
                        let ray = Ray { origin, dir: d };
                        let full = bvh.closest(&ray, 200.0).map(|(_, h)| h.t);
                        let among = bvh
                            .closest_among(&candidates, &ray, 200.0)
                            .map(|(_, h)| h.t);
                        assert_eq!(full, among, "tile ({tile_u}, {tile_v}) ray ({a}, {b})");
                        if let Some(t) = full {
                            cone_hits += 1;
                            hit_points.push(ray.at(t * 0.999));
                        }
                    }
                }
                let Some(first) = hit_points.first() else {
                    continue;
                };
                let bounds = hit_points.iter().fold(
                    Aabb {
                        min: *first,
                        max: *first,
                    },
                    |b, p| b.union(&Aabb { min: *p, max: *p }),
                );
                let sun = V3::new(-0.3, 0.5, 0.8).normalize();
                assert!(bvh.sweep_candidates(&bounds, &sun, 300.0, usize::MAX, &mut swept));
                for p in &hit_points {
                    let ray = Ray {
                        origin: *p,
                        dir: sun,
                    };
                    let occluded = bvh.any(&ray, 300.0);
                    assert_eq!(occluded, bvh.any_among(&swept, &ray, 300.0), "{p:?}");
                    shadowed += usize::from(occluded);
                }
            }
        }
        assert!(
            cone_hits > 1000 && shadowed > 50,
            "{cone_hits} hits, {shadowed} shadowed"
        );
    }

    #[test]
    fn finds_the_same_nearest_hit_as_brute_force() {
        let items: Vec<Item> = (0..500)
            .map(|i| {
                let (x, y) = ((i % 25) as f32 * 4.0, (i / 25) as f32 * 4.0 - 40.0);
                if i % 3 == 0 {
                    Item(Shape::Sphere {
                        center: V3::new(x, y, 1.0),
                        radius: 1.2,
                    })
                } else {
                    Item(Shape::yaw_box(
                        V3::new(x, y, 1.0),
                        V3::new(1.0, 0.6, 1.0),
                        i as f32 * 0.3,
                    ))
                }
            })
            .collect();
        let shapes: Vec<Shape> = items.iter().map(|i| i.0).collect();
        let bvh = Bvh::build(items);
        for k in 0..400 {
            let angle = k as f32 * 0.0157 - 3.1;
            let ray = Ray::new(
                V3::new(-5.0, 0.3, 1.1),
                V3::new(angle.cos(), angle.sin(), -0.01),
            );
            let brute = shapes
                .iter()
                .filter_map(|s| s.intersect(&ray, 200.0))
                .map(|h| h.t)
                .fold(f32::INFINITY, f32::min);
            let found = bvh.closest(&ray, 200.0).map_or(f32::INFINITY, |(_, h)| h.t);
            assert_eq!(found, brute, "ray {k}");
            assert_eq!(bvh.any(&ray, 200.0), brute.is_finite());
        }
    }
}
