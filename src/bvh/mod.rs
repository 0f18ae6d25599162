//! The acceleration structure: an obvhs 8-wide compressed BVH (CWBVH) over every primitive, with the
//! primitive data reordered into BVH leaf order once after the build (obvhs hands the intersection
//! closure an index into `primitive_indices`, not into our arrays). Reads the scene's primitives at
//! build; closest-hit and occlusion queries read rays and write hits: one ray at a time here (obvhs's
//! traversal; the megakernel's queries), a whole queue at a time in `stream` (the wavefront's), with
//! the same answers. A scene with instances adds a second level (`instances`): the scene's own
//! primitives stay in this BVH, and each query goes on into the instances' top-level BVH.

mod instances;
mod lanes;
mod stream;

use crate::geometry::{
    intersect_sphere, intersect_triangle, intersect_triangle_within, ShearedRay,
};
use glam::Vec3A;
pub use instances::{Instance, Instances};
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

/// obvhs's build presets: slower builds make trees that are cheaper to traverse.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BuildQuality {
    Fastest,
    VeryFast,
    Fast,
    /// The renderer's (chosen by measurement: docs/performance.md, "BVH presets").
    #[default]
    Medium,
    Slow,
    VerySlow,
}

impl BuildQuality {
    pub const ALL: [BuildQuality; 6] = [
        BuildQuality::Fastest,
        BuildQuality::VeryFast,
        BuildQuality::Fast,
        BuildQuality::Medium,
        BuildQuality::Slow,
        BuildQuality::VerySlow,
    ];

    pub fn name(self) -> &'static str {
        match self {
            BuildQuality::Fastest => "fastest",
            BuildQuality::VeryFast => "very_fast",
            BuildQuality::Fast => "fast",
            BuildQuality::Medium => "medium",
            BuildQuality::Slow => "slow",
            BuildQuality::VerySlow => "very_slow",
        }
    }

    /// The preset named `name`; the error lists the names.
    pub fn parse(name: &str) -> Result<BuildQuality, String> {
        BuildQuality::ALL
            .into_iter()
            .find(|q| q.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = BuildQuality::ALL.iter().map(|q| q.name()).collect();
                format!(
                    "unknown BVH build quality '{name}' (one of {})",
                    names.join(", ")
                )
            })
    }

    fn params(self) -> BvhBuildParams {
        match self {
            BuildQuality::Fastest => BvhBuildParams::fastest_build(),
            BuildQuality::VeryFast => BvhBuildParams::very_fast_build(),
            BuildQuality::Fast => BvhBuildParams::fast_build(),
            BuildQuality::Medium => BvhBuildParams::medium_build(),
            BuildQuality::Slow => BvhBuildParams::slow_build(),
            BuildQuality::VerySlow => BvhBuildParams::very_slow_build(),
        }
    }
}

/// A primitive as the BVH sees it.
#[derive(Clone, Copy, Debug)]
pub enum BvhPrimitive {
    Triangle([Vec3A; 3]),
    Sphere { center: Vec3A, radius: f32 },
}

/// Closest hit: ray parameter, primitive id (the scene's), barycentrics (triangles only), and
/// the instance the primitive was hit in (`NO_INSTANCE`: the scene's own primitive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub b1: f32,
    pub b2: f32,
    pub inst: u32,
}

pub const NO_INSTANCE: u32 = u32::MAX;

/// A ray's closest hit so far.
#[derive(Clone, Copy)]
pub(crate) struct ClosestSoFar {
    t: f32,
    /// BVH slot, `u32::MAX` for none yet.
    slot: u32,
    b1: f32,
    b2: f32,
}

impl ClosestSoFar {
    /// Keeps the closer of the two answers (equal distances: the lower slot), as `closer_hit`
    /// would have kept had it tested `other`'s primitive too.
    #[inline(always)]
    pub(crate) fn keep_closer(&mut self, other: ClosestSoFar) {
        if other.t < self.t || (other.t == self.t && other.slot < self.slot) {
            *self = other;
        }
    }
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
    /// Per BVH slot: a triangle's vertices as nine f32 (x, y, z of each, unpadded: 36 bytes, not
    /// the 48 of three `Vec3A`), or a sphere's centre and radius; then one entry of zeros, so
    /// that a 16-byte load of any vertex (`vertex_ptr`) stays inside the allocation.
    slot_data: Vec<[f32; 9]>,
    /// Per BVH slot: the scene's primitive id.
    slot_prim: Vec<u32>,
    /// Primitive ids below this are triangles, the rest spheres.
    first_sphere: u32,
    has_spheres: bool,
    /// The second level, when the scene places instances.
    instances: Option<Box<Instances>>,
    pub build_time: Duration,
}

impl Accel {
    /// Builds over `prims`; ids in hits are indices into `prims`. Triangles must come before spheres.
    pub fn build(prims: &[BvhPrimitive]) -> Accel {
        let ids: Vec<u32> = (0..prims.len() as u32).collect();
        Accel::build_with_ids(prims, &ids)
    }

    /// Builds over `prims`; hits report `ids[i]` for `prims[i]`. Triangles must come before
    /// spheres, and every sphere's id must be above every triangle's.
    pub fn build_with_ids(prims: &[BvhPrimitive], ids: &[u32]) -> Accel {
        Accel::build_with(prims, ids, BuildQuality::default())
    }

    /// [`Accel::build_with_ids`] with obvhs's build preset `quality`.
    pub fn build_with(prims: &[BvhPrimitive], ids: &[u32], quality: BuildQuality) -> Accel {
        assert_eq!(prims.len(), ids.len());
        let start = std::time::Instant::now();
        let first_sphere = prims
            .iter()
            .position(|p| matches!(p, BvhPrimitive::Sphere { .. }))
            .map_or(u32::MAX, |i| ids[i]);
        debug_assert!(prims
            .iter()
            .zip(ids)
            .all(|(p, &id)| matches!(p, BvhPrimitive::Sphere { .. }) == (id >= first_sphere)));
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
        let mut bvh = build_over(&aabbs, quality);
        bvh.nodes = crate::memory::on_huge_pages(std::mem::take(&mut bvh.nodes));
        let slot_prim: Vec<u32> = bvh
            .primitive_indices
            .iter()
            .map(|&i| ids[i as usize])
            .collect();
        let slot_data: Vec<[f32; 9]> = bvh
            .primitive_indices
            .iter()
            .map(|&i| match prims[i as usize] {
                BvhPrimitive::Triangle([a, b, c]) => [a.x, a.y, a.z, b.x, b.y, b.z, c.x, c.y, c.z],
                BvhPrimitive::Sphere { center: c, radius } => {
                    [c.x, c.y, c.z, radius, 0.0, 0.0, 0.0, 0.0, 0.0]
                }
            })
            .chain(std::iter::once([0.0; 9]))
            .collect();
        Accel {
            bvh,
            slot_data: crate::memory::on_huge_pages(slot_data),
            slot_prim,
            first_sphere,
            has_spheres: first_sphere != u32::MAX,
            instances: None,
            build_time: start.elapsed(),
        }
    }

    /// A BVH over boxes (the instances' top level): `slot_prim` holds the box index, and no
    /// primitive test is defined on it.
    fn build_boxes(boxes: &[Aabb]) -> Accel {
        let bvh = build_over(boxes, BuildQuality::default());
        Accel {
            slot_prim: bvh.primitive_indices.clone(),
            bvh,
            slot_data: Vec::new(),
            first_sphere: u32::MAX,
            has_spheres: false,
            instances: None,
            build_time: Duration::ZERO,
        }
    }

    /// Adds the second level: `instances` are searched after this BVH's own primitives.
    pub fn with_instances(mut self, instances: Instances) -> Accel {
        self.build_time += instances.build_time();
        self.instances = (!instances.is_empty()).then(|| Box::new(instances));
        self
    }

    /// The scene's instances, if it has any.
    pub fn instances(&self) -> Option<&Instances> {
        self.instances.as_deref()
    }

    /// Neither own primitives nor instances.
    pub fn is_empty(&self) -> bool {
        self.slot_prim.is_empty() && self.instances.is_none()
    }

    /// No own primitives (instances may still be there).
    fn own_is_empty(&self) -> bool {
        self.slot_prim.is_empty()
    }

    pub fn node_count(&self) -> usize {
        self.bvh.nodes.len()
    }

    /// The triangles the BVH holds (in the scene's normalised frame, BVH slot order), or None
    /// when it holds spheres or instances too.
    pub fn triangles(&self) -> Option<Vec<[Vec3A; 3]>> {
        (!self.has_spheres && self.instances.is_none()).then(|| {
            (0..self.slot_prim.len())
                .map(|s| self.vertices(s))
                .collect()
        })
    }

    /// The three vertices of BVH slot `slot` (a sphere: its centre, (radius, 0, 0), 0).
    #[inline(always)]
    fn vertices(&self, slot: usize) -> [Vec3A; 3] {
        let d = &self.slot_data[slot];
        [
            Vec3A::new(d[0], d[1], d[2]),
            Vec3A::new(d[3], d[4], d[5]),
            Vec3A::new(d[6], d[7], d[8]),
        ]
    }

    /// Vertex `k` of slot `slot` as a pointer to its x, y, z, valid for reading 16 bytes (the
    /// fourth value, the next vertex's x or the trailing zeros, is not part of it).
    #[inline(always)]
    fn vertex_ptr(&self, slot: usize, k: usize) -> *const f32 {
        self.slot_data[slot][3 * k..].as_ptr()
    }

    /// Bytes of the BVH nodes, the per-slot primitive data and ids (and of the second level).
    pub fn bytes(&self) -> usize {
        self.bvh.nodes.len() * std::mem::size_of::<obvhs::cwbvh::node::CwBvhNode>()
            + self.slot_data.len() * std::mem::size_of::<[f32; 9]>()
            + self.slot_prim.len() * 4
            + self.instances.as_ref().map_or(0, |i| i.bytes())
    }

    /// Closest hit of the ray origin + t dir, t in (0, tmax). `dir` need not be unit length. Of
    /// primitives at exactly the same distance the one in the lower BVH slot wins, so stream
    /// traversal (`closest_stream`), which visits leaves in another order, finds the same hit.
    #[inline]
    pub fn closest(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> Option<Hit> {
        let mut hit = self.closest_own(origin, dir, tmax);
        if let Some(set) = &self.instances {
            set.closest(&StreamRay::new(origin, dir, tmax), &mut hit);
        }
        hit
    }

    /// [`Accel::closest`] among this BVH's own primitives.
    #[inline]
    fn closest_own(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> Option<Hit> {
        if self.own_is_empty() {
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
                    &self.vertices(slot),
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
            inst: NO_INSTANCE,
        })
    }

    /// True when something lies on origin + t dir for t in (0, tmax).
    #[inline]
    pub fn occluded(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> bool {
        self.occluded_own(origin, dir, tmax)
            || self
                .instances
                .as_ref()
                .is_some_and(|set| set.occluded(&StreamRay::new(origin, dir, tmax)))
    }

    #[inline]
    fn occluded_own(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> bool {
        if self.own_is_empty() {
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
                intersect_triangle(&sheared, &self.vertices(slot), 0.0, r.tmax)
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
            match intersect_triangle_within(ray, &self.vertices(slot), 0.0, so_far.t, tie_wins) {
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
        let data = &self.vertices(slot);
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

/// obvhs's compressed-wide BVH over `aabbs`.
fn build_over(aabbs: &[Aabb], quality: BuildQuality) -> CwBvh {
    let mut core = Duration::ZERO;
    if aabbs.is_empty() {
        CwBvh::default()
    } else {
        build_cwbvh(aabbs, quality.params(), &mut core)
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
