//! The acceleration structure: an obvhs 8-wide compressed BVH (CWBVH) over every primitive, with the
//! primitive data reordered into BVH leaf order once after the build (obvhs hands the intersection
//! closure an index into `primitive_indices`, not into our arrays). Reads the scene's primitives at
//! build; closest-hit and occlusion queries read rays and write hits: one ray at a time here (obvhs's
//! traversal; the megakernel's queries), a whole queue at a time in `stream` (the wavefront's), with
//! the same answers.

mod lanes;
mod stream;

use crate::geometry::{
    intersect_sphere, intersect_triangle, intersect_triangle_within, ShearedRay,
};
use glam::Vec3A;
use obvhs::{
    aabb::Aabb,
    cwbvh::{builder::build_cwbvh, CwBvh},
    ray::{Ray, RayHit},
    BvhBuildParams,
};
use std::time::Duration;
pub use stream::{build_rays, build_rays_at, StreamRay};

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

/// A ray's closest hit so far.
#[derive(Clone, Copy)]
pub(crate) struct ClosestSoFar {
    t: f32,
    /// BVH slot, `u32::MAX` for none yet.
    slot: u32,
    b1: f32,
    b2: f32,
}

/// The ray obvhs's box tests see. A direction component of -0.0 is made +0.0: obvhs takes the
/// reciprocal's sign from `signum` (-0.0 gives -1/eps) but picks the near plane by `d < 0.0`
/// (false for -0.0), so with -0.0 the slabs are swapped and the ray misses every box it lies in
/// (`tests::negative_zero_direction_components_hit`).
#[inline(always)]
fn box_ray(origin: Vec3A, dir: Vec3A, tmax: f32) -> Ray {
    Ray::new(origin, dir + Vec3A::ZERO, 0.0, tmax)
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
        // box by a few ulps of its magnitude keeps such rays inside (see tests/robustness/ray_robustness.rs).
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

    /// The triangles the BVH holds (in the scene's normalised frame, BVH slot order), or None
    /// when it holds spheres too.
    pub fn triangles(&self) -> Option<&[[Vec3A; 3]]> {
        (!self.has_spheres).then_some(&self.slot_data[..])
    }

    /// Bytes of the BVH nodes, the per-slot primitive data and ids.
    pub fn bytes(&self) -> usize {
        self.bvh.nodes.len() * std::mem::size_of::<obvhs::cwbvh::node::CwBvhNode>()
            + self.slot_data.len() * std::mem::size_of::<[Vec3A; 3]>()
            + self.slot_prim.len() * 4
    }

    /// Closest hit of the ray origin + t dir, t in (0, tmax). `dir` need not be unit length. Of
    /// primitives at exactly the same distance the one in the lower BVH slot wins, so stream
    /// traversal (`closest_stream`), which visits leaves in another order, finds the same hit.
    #[inline]
    pub fn closest(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> Option<Hit> {
        if self.is_empty() {
            return None;
        }
        let sheared = ShearedRay::new(origin, dir);
        let ray = box_ray(origin, dir, tmax);
        let mut hit = RayHit::none();
        let (mut b1, mut b2) = (0.0, 0.0);
        // obvhs keeps strictly closer hits; a tie won by a lower slot is recorded here only (its
        // distance is the one obvhs already holds). Slot 0 until the first hit: no tie to win.
        let mut best_slot = 0u32;
        let test = |r: &Ray, slot: usize| {
            let tie_wins = (slot as u32) < best_slot;
            let t = self.slot_test(&sheared, r.tmax, tie_wins, slot, &mut b1, &mut b2);
            if t < r.tmax || (tie_wins && t == r.tmax) {
                best_slot = slot as u32;
            }
            t
        };
        let found = if self.has_spheres {
            self.bvh.ray_traverse(ray, &mut hit, test)
        } else {
            self.bvh.ray_traverse(ray, &mut hit, |r, slot| {
                let tie_wins = (slot as u32) < best_slot;
                match intersect_triangle_within(
                    &sheared,
                    &self.slot_data[slot],
                    0.0,
                    r.tmax,
                    tie_wins,
                ) {
                    Some(h) => {
                        b1 = h.b1;
                        b2 = h.b2;
                        best_slot = slot as u32;
                        h.t
                    }
                    None => f32::INFINITY,
                }
            })
        };
        found.then(|| Hit {
            t: hit.t,
            prim: self.slot_prim[best_slot as usize],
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
        let ray = box_ray(origin, dir, tmax);
        let (mut b1, mut b2) = (0.0, 0.0);
        // obvhs returns true on a miss.
        let missed = if self.has_spheres {
            self.bvh.ray_traverse_miss(ray, |r, slot| {
                self.slot_test(&sheared, r.tmax, false, slot, &mut b1, &mut b2)
            })
        } else {
            self.bvh.ray_traverse_miss(ray, |r, slot| {
                intersect_triangle(&sheared, &self.slot_data[slot], 0.0, r.tmax)
                    .map_or(f32::INFINITY, |h| h.t)
            })
        };
        !missed
    }

    /// Tests BVH slot `slot` and keeps it if it is closer than what `so_far` holds (equal
    /// distances: the lower slot, so the answer does not depend on the order leaves are visited in).
    #[inline(always)]
    fn closer_hit(&self, ray: &ShearedRay, slot: usize, so_far: &mut ClosestSoFar) {
        let (mut b1, mut b2) = (0.0, 0.0);
        // Only a lower slot may take a hit at exactly the distance found so far.
        let tie_wins = (slot as u32) < so_far.slot && so_far.slot != u32::MAX;
        let t = if self.has_spheres {
            self.slot_test(ray, so_far.t, tie_wins, slot, &mut b1, &mut b2)
        } else {
            match intersect_triangle_within(ray, &self.slot_data[slot], 0.0, so_far.t, tie_wins) {
                Some(h) => {
                    b1 = h.b1;
                    b2 = h.b2;
                    h.t
                }
                None => f32::INFINITY,
            }
        };
        if t < so_far.t || (tie_wins && t == so_far.t) {
            *so_far = ClosestSoFar {
                t,
                slot: slot as u32,
                b1,
                b2,
            };
        }
    }

    /// The hit distance of BVH slot `slot` inside (0, tmax) — (0, tmax] when `tmax_inclusive` —
    /// or infinity; on a hit writes the barycentrics (0, 0 for a sphere).
    #[inline(always)]
    fn slot_test(
        &self,
        ray: &ShearedRay,
        tmax: f32,
        tmax_inclusive: bool,
        slot: usize,
        b1: &mut f32,
        b2: &mut f32,
    ) -> f32 {
        let data = &self.slot_data[slot];
        if self.slot_prim[slot] >= self.first_sphere {
            let tmax = if tmax_inclusive { tmax.next_up() } else { tmax };
            match intersect_sphere(ray.origin, ray.dir, data[0], data[1].x, 0.0, tmax) {
                Some(t) => {
                    (*b1, *b2) = (0.0, 0.0);
                    t
                }
                None => f32::INFINITY,
            }
        } else {
            match intersect_triangle_within(ray, data, 0.0, tmax, tmax_inclusive) {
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

/// Deterministic numbers in [-1, 1) for the BVH tests: the project's `mix64` over a counter.
#[cfg(test)]
pub(crate) fn test_numbers(seed: u64) -> impl FnMut() -> f32 {
    let mut k = seed << 32;
    move || {
        k += 1;
        (crate::sampling::rng::mix64(k) >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_zero_direction_components_hit() {
        // A unit square in z = 0 split into four triangles; rays straight down with -0.0 in x, y.
        let corners = [Vec3A::X, Vec3A::Y, -Vec3A::X, -Vec3A::Y];
        let prims: Vec<BvhPrimitive> = (0..4)
            .map(|k| BvhPrimitive::Triangle([Vec3A::ZERO, corners[k], corners[(k + 1) % 4]]))
            .collect();
        let accel = Accel::build(&prims);
        let down = -Vec3A::Z;
        assert!(down.x.is_sign_negative() && down.y.is_sign_negative());
        for (x, y) in [(0.2, 0.2), (-0.3, 0.1), (0.1, -0.6), (-0.2, -0.2)] {
            let o = Vec3A::new(x, y, 1.0);
            let hit = accel.closest(o, down, f32::INFINITY);
            assert_eq!(hit.map(|h| h.t), Some(1.0), "from {o}");
            assert!(accel.occluded(o, down, 2.0), "from {o}");
        }
    }
}
