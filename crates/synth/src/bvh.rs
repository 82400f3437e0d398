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
