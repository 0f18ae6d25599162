//! The acceleration structure: an obvhs 8-wide compressed BVH (CWBVH) over every primitive, with the
//! primitive data reordered into BVH leaf order once after the build (obvhs hands the intersection
//! closure an index into `primitive_indices`, not into our arrays). Reads the scene's primitives at
//! build; closest-hit and occlusion queries read rays and write hits.

use crate::geometry::{intersect_sphere, intersect_triangle, ShearedRay};
use glam::Vec3A;
use obvhs::{
    aabb::Aabb,
    cwbvh::{builder::build_cwbvh, CwBvh},
    ray::{Ray, RayHit},
    BvhBuildParams,
};
use std::time::Duration;

/// Relative padding of primitive bounds (about 32 ulps).
const BOX_PADDING: f32 = 4.0e-6;

/// A primitive as the BVH sees it.
#[derive(Clone, Copy, Debug)]
pub enum BvhPrimitive {
    Triangle([Vec3A; 3]),
    Sphere { center: Vec3A, radius: f32 },
}

/// Closest hit: ray parameter, primitive id (the scene's), barycentrics (triangles only).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub b1: f32,
    pub b2: f32,
}

pub struct Accel {
    bvh: CwBvh,
    /// Per BVH slot: triangle vertices, or (centre, (radius, 0, 0), _) for a sphere.
    slot_data: Vec<[Vec3A; 3]>,
    /// Per BVH slot: the scene's primitive id.
    slot_prim: Vec<u32>,
    /// Primitive ids below this are triangles, the rest spheres.
    first_sphere: u32,
    has_spheres: bool,
    pub build_time: Duration,
}

impl Accel {
    /// Builds over `prims`; ids in hits are indices into `prims`. Triangles must come before spheres.
    pub fn build(prims: &[BvhPrimitive]) -> Accel {
        let start = std::time::Instant::now();
        let first_sphere = prims
            .iter()
            .position(|p| matches!(p, BvhPrimitive::Sphere { .. }))
            .unwrap_or(prims.len()) as u32;
        debug_assert!(prims[first_sphere as usize..]
            .iter()
            .all(|p| matches!(p, BvhPrimitive::Sphere { .. })));
        // obvhs's slab tests are not conservative: a ray aimed exactly at a vertex or edge can
        // graze the boxes of all the triangles sharing it and miss them. Padding every primitive
        // box by a few ulps of its magnitude keeps such rays inside (see tests/ray_robustness.rs).
        let aabbs: Vec<Aabb> = prims
            .iter()
            .map(|p| {
                let b = match *p {
                    BvhPrimitive::Triangle(v) => Aabb::from_points(&v),
                    BvhPrimitive::Sphere { center, radius } => {
                        Aabb::new(center - Vec3A::splat(radius), center + Vec3A::splat(radius))
                    }
                };
                let magnitude = b.min.abs().max(b.max.abs()).max_element();
                let pad = Vec3A::splat(magnitude * BOX_PADDING + f32::MIN_POSITIVE);
                Aabb::new(b.min - pad, b.max + pad)
            })
            .collect();
        let mut core = Duration::ZERO;
        let bvh = if aabbs.is_empty() {
            CwBvh::default()
        } else {
            build_cwbvh(&aabbs, BvhBuildParams::medium_build(), &mut core)
        };
        let slot_prim: Vec<u32> = bvh.primitive_indices.clone();
        let slot_data = slot_prim
            .iter()
            .map(|&id| match prims[id as usize] {
                BvhPrimitive::Triangle(v) => v,
                BvhPrimitive::Sphere { center, radius } => {
                    [center, Vec3A::new(radius, 0.0, 0.0), Vec3A::ZERO]
                }
            })
            .collect();
        Accel {
            bvh,
            slot_data,
            slot_prim,
            first_sphere,
            has_spheres: (first_sphere as usize) < prims.len(),
            build_time: start.elapsed(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.slot_prim.is_empty()
    }

    pub fn node_count(&self) -> usize {
        self.bvh.nodes.len()
    }

    /// Closest hit of the ray origin + t dir, t in (0, tmax). `dir` need not be unit length.
    #[inline]
    pub fn closest(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> Option<Hit> {
        if self.is_empty() {
            return None;
        }
        let sheared = ShearedRay::new(origin, dir);
        let ray = Ray::new(origin, dir, 0.0, tmax);
        let mut hit = RayHit::none();
        let (mut b1, mut b2) = (0.0, 0.0);
        let found = if self.has_spheres {
            self.bvh.ray_traverse(ray, &mut hit, |r, slot| {
                self.slot_test(&sheared, r.tmax, slot, &mut b1, &mut b2)
            })
        } else {
            self.bvh.ray_traverse(ray, &mut hit, |r, slot| {
                match intersect_triangle(&sheared, &self.slot_data[slot], 0.0, r.tmax) {
                    Some(h) => {
                        b1 = h.b1;
                        b2 = h.b2;
                        h.t
                    }
                    None => f32::INFINITY,
                }
            })
        };
        found.then(|| Hit {
            t: hit.t,
            prim: self.slot_prim[hit.primitive_id as usize],
            b1,
            b2,
        })
    }

    /// True when something lies on origin + t dir for t in (0, tmax).
    #[inline]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> bool {
        if self.is_empty() {
            return false;
        }
        let sheared = ShearedRay::new(origin, dir);
        let ray = Ray::new(origin, dir, 0.0, tmax);
        let (mut b1, mut b2) = (0.0, 0.0);
        // obvhs returns true on a miss.
        let missed = if self.has_spheres {
            self.bvh.ray_traverse_miss(ray, |r, slot| {
                self.slot_test(&sheared, r.tmax, slot, &mut b1, &mut b2)
            })
        } else {
            self.bvh.ray_traverse_miss(ray, |r, slot| {
                intersect_triangle(&sheared, &self.slot_data[slot], 0.0, r.tmax)
                    .map_or(f32::INFINITY, |h| h.t)
            })
        };
        !missed
    }

    #[inline(always)]
    fn slot_test(
        &self,
        ray: &ShearedRay,
        tmax: f32,
        slot: usize,
        b1: &mut f32,
        b2: &mut f32,
    ) -> f32 {
        let data = &self.slot_data[slot];
        if self.slot_prim[slot] >= self.first_sphere {
            intersect_sphere(ray.origin, ray.dir, data[0], data[1].x, 0.0, tmax)
                .unwrap_or(f32::INFINITY)
        } else {
            match intersect_triangle(ray, data, 0.0, tmax) {
                Some(h) => {
                    *b1 = h.b1;
                    *b2 = h.b2;
                    h.t
                }
                None => f32::INFINITY,
            }
        }
    }
}
