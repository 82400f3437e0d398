//! The shapes worlds are made of: boxes turned about the vertical (buildings,
//! car bodies, curbs), vertical cylinders (trunks, poles, people) and spheres
//! (tree crowns, heads), with exact ray intersections.

use nalgebra::Vector3;

pub type V3 = Vector3<f32>;

#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub origin: V3,
    /// Unit length.
    pub dir: V3,
}

impl Ray {
    pub fn new(origin: V3, dir: V3) -> Self {
        Self {
            origin,
            dir: dir.normalize(),
        }
    }

    pub fn at(&self, t: f32) -> V3 {
        self.origin + self.dir * t
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: V3,
    pub max: V3,
}

impl Aabb {
    pub fn empty() -> Self {
        Self {
            min: V3::repeat(f32::INFINITY),
            max: V3::repeat(f32::NEG_INFINITY),
        }
    }

    pub fn union(&self, other: &Aabb) -> Aabb {
        Aabb {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }

    pub fn center(&self) -> V3 {
        (self.min + self.max) * 0.5
    }

    /// Distance from `p` to the nearest point of the box (0 inside).
    pub fn distance_to(&self, p: &V3) -> f32 {
        self.distance_squared_to(p).sqrt()
    }

    pub fn distance_squared_to(&self, p: &V3) -> f32 {
        (self.min - p)
            .sup(&(p - self.max))
            .sup(&V3::zeros())
            .norm_squared()
    }

    /// Entry distance of a ray into the box if it enters before `t_max`.
    pub fn hit(&self, origin: &V3, inv_dir: &V3, t_max: f32) -> Option<f32> {
        let mut t0 = 0.0f32;
        let mut t1 = t_max;
        // Comparisons rather than f32::min and max, whose NaN handling costs
        // several instructions each: a NaN slab (a ray parallel to a face,
        // starting in its plane) leaves the interval as it is.
        for k in 0..3 {
            let ta = (self.min[k] - origin[k]) * inv_dir[k];
            let tb = (self.max[k] - origin[k]) * inv_dir[k];
            let (near, far) = if ta < tb { (ta, tb) } else { (tb, ta) };
            t0 = if near > t0 { near } else { t0 };
            t1 = if far < t1 { far } else { t1 };
        }
        (t0 <= t1).then_some(t0)
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A box centred at `center` with half extents along its own axes, turned
    /// by `yaw` about z (cos and sin kept).
    Box {
        center: V3,
        half: V3,
        cos_yaw: f32,
        sin_yaw: f32,
    },
    /// A vertical cylinder from `z0` to `z1`.
    Cylinder {
        x: f32,
        y: f32,
        radius: f32,
        z0: f32,
        z1: f32,
    },
    Sphere {
        center: V3,
        radius: f32,
    },
}

/// Where a ray meets a shape: distance, outward unit normal, and the hit point
/// in the shape's own frame (for textures).
#[derive(Clone, Copy, Debug)]
pub struct ShapeHit {
    pub t: f32,
    pub normal: V3,
    pub local: V3,
}

impl Shape {
    pub fn yaw_box(center: V3, half: V3, yaw: f32) -> Self {
        Shape::Box {
            center,
            half,
            cos_yaw: yaw.cos(),
            sin_yaw: yaw.sin(),
        }
    }

    pub fn aabb(&self) -> Aabb {
        match *self {
            Shape::Box {
                center,
                half,
                cos_yaw,
                sin_yaw,
            } => {
                let ex = cos_yaw.abs() * half.x + sin_yaw.abs() * half.y;
                let ey = sin_yaw.abs() * half.x + cos_yaw.abs() * half.y;
                let e = V3::new(ex, ey, half.z);
                Aabb {
                    min: center - e,
                    max: center + e,
                }
            }
            Shape::Cylinder {
                x,
                y,
                radius,
                z0,
                z1,
            } => Aabb {
                min: V3::new(x - radius, y - radius, z0),
                max: V3::new(x + radius, y + radius, z1),
            },
            Shape::Sphere { center, radius } => Aabb {
                min: center - V3::repeat(radius),
                max: center + V3::repeat(radius),
            },
        }
    }

    /// The nearest intersection in `(0, t_max)`. A ray starting inside a
    /// shape hits it at `t = 0` with the normal facing the ray.
    pub fn intersect(&self, ray: &Ray, t_max: f32) -> Option<ShapeHit> {
        match *self {
            Shape::Box {
                center,
                half,
                cos_yaw,
                sin_yaw,
            } => {
                let rel = ray.origin - center;
                let to_local = |v: V3| {
                    V3::new(
                        cos_yaw * v.x + sin_yaw * v.y,
                        -sin_yaw * v.x + cos_yaw * v.y,
                        v.z,
                    )
                };
                let o = to_local(rel);
                let d = to_local(ray.dir);
                let (mut t0, mut t1, mut axis) = (f32::NEG_INFINITY, f32::INFINITY, 0);
                for k in 0..3 {
                    let inv = 1.0 / d[k];
                    let ta = (-half[k] - o[k]) * inv;
                    let tb = (half[k] - o[k]) * inv;
                    let (near, far) = if ta < tb { (ta, tb) } else { (tb, ta) };
                    if near > t0 {
                        t0 = near;
                        axis = k;
                    }
                    t1 = if far < t1 { far } else { t1 };
                }
                if t0 > t1 || t1 < 0.0 || t0 >= t_max || t0.is_nan() {
                    return None;
                }
                if t0 < 0.0 {
                    return Some(ShapeHit {
                        t: 0.0,
                        normal: -ray.dir,
                        local: o,
                    });
                }
                let mut n_local = V3::zeros();
                n_local[axis] = -d[axis].signum();
                let normal = V3::new(
                    cos_yaw * n_local.x - sin_yaw * n_local.y,
                    sin_yaw * n_local.x + cos_yaw * n_local.y,
                    n_local.z,
                );
                Some(ShapeHit {
                    t: t0,
                    normal,
                    local: o + d * t0,
                })
            }
            Shape::Cylinder {
                x,
                y,
                radius,
                z0,
                z1,
            } => {
                let (ox, oy) = (ray.origin.x - x, ray.origin.y - y);
                let (dx, dy) = (ray.dir.x, ray.dir.y);
                let a = dx * dx + dy * dy;
                let b = ox * dx + oy * dy;
                let c = ox * ox + oy * oy - radius * radius;
                // Interval of the infinite cylinder, then of the slab z0..z1.
                let (mut side0, mut side1) = if a < 1e-12 {
                    if c > 0.0 {
                        return None;
                    }
                    (f32::NEG_INFINITY, f32::INFINITY)
                } else {
                    let disc = b * b - a * c;
                    if disc < 0.0 {
                        return None;
                    }
                    let s = disc.sqrt();
                    ((-b - s) / a, (-b + s) / a)
                };
                let inv = 1.0 / ray.dir.z;
                let (za, zb) = ((z0 - ray.origin.z) * inv, (z1 - ray.origin.z) * inv);
                let (slab0, slab1) = if za < zb { (za, zb) } else { (zb, za) };
                let enters_side = side0 >= slab0;
                side0 = side0.max(slab0);
                side1 = side1.min(slab1);
                if side0 > side1 || side1 < 0.0 || side0 >= t_max || side0.is_nan() {
                    return None;
                }
                if side0 < 0.0 {
                    return Some(ShapeHit {
                        t: 0.0,
                        normal: -ray.dir,
                        local: ray.origin - V3::new(x, y, z0),
                    });
                }
                let p = ray.at(side0);
                let normal = if enters_side {
                    V3::new(p.x - x, p.y - y, 0.0) / radius
                } else {
                    V3::new(0.0, 0.0, -ray.dir.z.signum())
                };
                Some(ShapeHit {
                    t: side0,
                    normal,
                    local: p - V3::new(x, y, z0),
                })
            }
            Shape::Sphere { center, radius } => {
                let oc = ray.origin - center;
                let b = oc.dot(&ray.dir);
                let c = oc.norm_squared() - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let s = disc.sqrt();
                let (t0, t1) = (-b - s, -b + s);
                if t1 < 0.0 || t0 >= t_max {
                    return None;
                }
                if t0 < 0.0 {
                    return Some(ShapeHit {
                        t: 0.0,
                        normal: -ray.dir,
                        local: oc,
                    });
                }
                let local = oc + ray.dir * t0;
                Some(ShapeHit {
                    t: t0,
                    normal: local / radius,
                    local,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ray(o: [f32; 3], d: [f32; 3]) -> Ray {
        Ray::new(V3::from(o), V3::from(d))
    }

    #[test]
    fn a_turned_box_is_hit_on_its_turned_face() {
        let yaw = std::f32::consts::FRAC_PI_4;
        let shape = Shape::yaw_box(V3::new(10.0, 0.0, 0.0), V3::new(1.0, 1.0, 1.0), yaw);
        let hit = shape
            .intersect(&ray([0.0, 0.0, 0.0], [1.0, 0.0, 0.0]), 100.0)
            .unwrap();
        // The corner of the turned square points at the ray: sqrt(2) before the centre.
        assert!((hit.t - (10.0 - 2f32.sqrt())).abs() < 1e-4, "{}", hit.t);
        assert!(hit.normal.x < 0.0 && (hit.normal.norm() - 1.0).abs() < 1e-5);
        assert!(shape
            .intersect(&ray([0.0, 3.0, 0.0], [1.0, 0.0, 0.0]), 100.0)
            .is_none());
        let aabb = shape.aabb();
        assert!((aabb.max.x - (10.0 + 2f32.sqrt())).abs() < 1e-4);
    }

    #[test]
    fn cylinders_are_hit_on_sides_and_caps() {
        let shape = Shape::Cylinder {
            x: 5.0,
            y: 0.0,
            radius: 0.5,
            z0: 0.0,
            z1: 2.0,
        };
        let side = shape
            .intersect(&ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 100.0)
            .unwrap();
        assert!((side.t - 4.5).abs() < 1e-5 && (side.normal.x + 1.0).abs() < 1e-5);
        let cap = shape
            .intersect(&ray([5.0, 0.1, 10.0], [0.0, 0.0, -1.0]), 100.0)
            .unwrap();
        assert!((cap.t - 8.0).abs() < 1e-5 && (cap.normal.z - 1.0).abs() < 1e-5);
        assert!(shape
            .intersect(&ray([0.0, 0.0, 3.0], [1.0, 0.0, 0.0]), 100.0)
            .is_none());
        assert!(shape
            .intersect(&ray([0.0, 0.0, 1.0], [1.0, 0.0, 0.0]), 4.0)
            .is_none());
    }

    #[test]
    fn spheres_and_rays_from_inside() {
        let shape = Shape::Sphere {
            center: V3::new(0.0, 0.0, 5.0),
            radius: 1.0,
        };
        let hit = shape
            .intersect(&ray([0.0, 0.0, 0.0], [0.0, 0.0, 1.0]), 100.0)
            .unwrap();
        assert!((hit.t - 4.0).abs() < 1e-5 && (hit.normal.z + 1.0).abs() < 1e-5);
        let inside = shape
            .intersect(&ray([0.0, 0.0, 5.0], [1.0, 0.0, 0.0]), 100.0)
            .unwrap();
        assert_eq!(inside.t, 0.0);
    }
}
