//! Instancing: the second level of a two-level BVH. Each instance places a prototype mesh (its own
//! `Accel`, built once in the prototype's frame) with an affine transform; a top-level BVH over
//! the instances' boxes finds the instances a ray may hit, and the ray, carried into each one's
//! frame, walks the prototype's BVH: one ray at a time near-first (`closest`, `occluded`), or a
//! stream at a time grouped by instance (`closest_stream`, `occluded_stream`), with the same
//! answers (ties go to the lower instance). Reads rays in the scene frame; writes hits whose `inst` names
//! the instance (`NO_INSTANCE` for the scene's own primitives) and whose `prim` is the prototype
//! triangle's scene-wide id.
//!
//! The transform is affine and the direction is carried unnormalised, so a hit's ray parameter
//! is the same in both frames and one closest-so-far distance serves every level.

use super::stream::{ClosestSingle, OccludedSingle, SingleQuery, StreamRay};
use super::{Accel, ClosestSoFar, Hit};
use crate::geometry::SurfacePoint;
use crate::math::gamma;
use glam::{Affine3A, DMat4, Mat3A, Vec3A};
use obvhs::aabb::Aabb;

/// One placed copy of a prototype.
#[derive(Clone, Copy, Debug)]
pub struct Instance {
    pub scene_from_object: Affine3A,
    pub object_from_scene: Affine3A,
    /// Inverse transpose of `scene_from_object`'s linear part: carries normals.
    normal_to_scene: Mat3A,
    /// Absolute values of `scene_from_object`'s linear part (error bounds).
    abs_linear: Mat3A,
    pub proto: u32,
}

impl Instance {
    /// The instance `scene_from_object` (f64, invertible) places; None when it does not
    /// survive rounding to f32 (non-finite, or singular once rounded).
    pub fn new(scene_from_object: DMat4, proto: u32) -> Option<Instance> {
        let inverse = scene_from_object.inverse();
        let to_f32 = |m: DMat4| Affine3A::from_mat4(m.as_mat4());
        let (fwd, inv) = (to_f32(scene_from_object), to_f32(inverse));
        let ok = |a: &Affine3A| a.is_finite() && a.matrix3.determinant() != 0.0;
        if !(ok(&fwd) && ok(&inv)) {
            return None;
        }
        // The inverse transpose of the linear part is the inverse's linear part, transposed.
        let normal = Mat3A::from(glam::DMat3::from_mat4(inverse).transpose().as_mat3());
        let m = fwd.matrix3;
        Some(Instance {
            scene_from_object: fwd,
            object_from_scene: inv,
            normal_to_scene: normal,
            abs_linear: Mat3A::from_cols(m.x_axis.abs(), m.y_axis.abs(), m.z_axis.abs()),
            proto,
        })
    }

    /// A surface point of the prototype, in the scene frame. The position's error bound grows
    /// by the transform's rounding, counted twice: once here and once more for the spawned
    /// ray's origin, which goes back through `object_from_scene` (pbrt-v4's bounds for
    /// transformed points).
    #[inline(always)]
    pub fn place(&self, sp: SurfacePoint) -> SurfacePoint {
        let p = self.scene_from_object.transform_point3a(sp.p);
        let spread = self.abs_linear * sp.p.abs() + self.scene_from_object.translation.abs();
        let p_error = (1.0 + gamma(3)) * (self.abs_linear * sp.p_error) + 2.0 * gamma(3) * spread;
        let n_geom = (self.normal_to_scene * sp.n_geom).normalize_or(Vec3A::Z);
        let n_shading = (self.normal_to_scene * sp.n_shading).normalize_or(n_geom);
        SurfacePoint {
            p,
            p_error,
            n_geom,
            n_shading,
        }
    }

    #[inline(always)]
    fn carry(&self, origin: Vec3A, dir: Vec3A, tmax: f32) -> StreamRay {
        StreamRay::new(
            self.object_from_scene.transform_point3a(origin),
            self.object_from_scene.transform_vector3a(dir),
            tmax,
        )
    }
}

/// The instances of a scene and the prototypes they place.
pub struct Instances {
    /// The top level: a BVH whose "primitives" are the instances' boxes (`slot_prim` = instance).
    top: Accel,
    list: Vec<Instance>,
    protos: Vec<Accel>,
    /// Triangles all instances place together.
    pub instanced_triangles: u64,
    build_time: std::time::Duration,
}

impl Instances {
    /// Builds the top level over `list`; `protos[i]` is prototype i's BVH and `bounds[i]` its
    /// box in its own frame. Instances of an empty prototype are dropped.
    pub fn build(list: Vec<Instance>, protos: Vec<Accel>, bounds: &[Aabb]) -> Instances {
        let start = std::time::Instant::now();
        let list: Vec<Instance> = list
            .into_iter()
            .filter(|i| !protos[i.proto as usize].is_empty())
            .collect();
        let boxes: Vec<Aabb> = list
            .iter()
            .map(|i| {
                let b = bounds[i.proto as usize];
                let mut out = Aabb::empty();
                for k in 0..8 {
                    let corner = Vec3A::new(
                        if k & 1 == 0 { b.min.x } else { b.max.x },
                        if k & 2 == 0 { b.min.y } else { b.max.y },
                        if k & 4 == 0 { b.min.z } else { b.max.z },
                    );
                    out.extend(i.scene_from_object.transform_point3a(corner));
                }
                // The corners' own rounding: a few ulps of their magnitude.
                let pad = out.min.abs().max(out.max.abs()).max_element() * 1.0e-5;
                Aabb::new(out.min - Vec3A::splat(pad), out.max + Vec3A::splat(pad))
            })
            .collect();
        let instanced_triangles = list
            .iter()
            .map(|i| protos[i.proto as usize].slot_prim.len() as u64)
            .sum();
        let top = Accel::build_boxes(&boxes);
        let build_time = start.elapsed() + protos.iter().map(|p| p.build_time).sum();
        Instances {
            top,
            list,
            protos,
            instanced_triangles,
            build_time,
        }
    }

    /// The prototypes' builds and the top level's.
    pub fn build_time(&self) -> std::time::Duration {
        self.build_time
    }

    /// Distinct triangles over all prototypes.
    pub fn prototype_triangles(&self) -> usize {
        self.protos.iter().map(|p| p.slot_prim.len()).sum()
    }

    pub fn len(&self) -> usize {
        self.list.len()
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    pub fn get(&self, inst: u32) -> &Instance {
        &self.list[inst as usize]
    }

    /// Bytes of the top level, the instances and every prototype's BVH and triangles.
    pub fn bytes(&self) -> usize {
        self.top.bytes()
            + self.list.len() * std::mem::size_of::<Instance>()
            + self.protos.iter().map(Accel::bytes).sum::<usize>()
    }

    /// Replaces `hit` by a closer instance hit of the ray, if there is one. Of hits at equal
    /// distances the lowest instance wins (the scene's own primitives count as instance
    /// `NO_INSTANCE`, the highest), so the answer does not depend on the order instances are
    /// visited in, and `closest_stream` gives the same.
    #[inline]
    pub fn closest(&self, ray: &StreamRay, hit: &mut Option<Hit>) {
        if self.list.is_empty() {
            return;
        }
        let mut q = ClosestInstance {
            set: self,
            t: hit.map_or(ray.tmax, |h| h.t),
            inst: hit.map_or(None, |h| Some(h.inst)),
            hit: None,
        };
        self.top.walk_single::<4>(0, ray, &mut q);
        if q.hit.is_some() {
            *hit = q.hit;
        }
    }

    /// The rays' candidate instances (those whose box a ray enters before its distance so far)
    /// as (instance, ray) pairs sorted by instance, then ray: by counting when there are no
    /// more instances than pairs, else by comparison (so the work follows the pairs, never the
    /// instance count alone).
    fn candidates<'b>(
        &self,
        rays: &[StreamRay],
        tmax: impl Fn(usize) -> f32,
        skip: impl Fn(usize) -> bool,
        scratch: &'b bumpalo::Bump,
    ) -> &'b [(u32, u32)] {
        let mut pairs = bumpalo::collections::Vec::new_in(scratch);
        for (r, ray) in rays.iter().enumerate() {
            if skip(r) {
                continue;
            }
            let mut q = Collect {
                tmax: tmax(r),
                ray: r as u32,
                out: &mut pairs,
            };
            self.top.walk_single::<4>(0, ray, &mut q);
        }
        let n = self.list.len();
        if n > pairs.len() {
            pairs.sort_unstable();
            return pairs.into_bump_slice();
        }
        // Pairs come in ray order and each (instance, ray) once, so the counting sort's stable
        // order is the comparison sort's.
        let start = scratch.alloc_slice_fill_copy(n + 1, 0u32);
        for &(i, _) in pairs.iter() {
            start[i as usize + 1] += 1;
        }
        for i in 0..n {
            start[i + 1] += start[i];
        }
        let sorted = scratch.alloc_slice_fill_copy(pairs.len(), (0u32, 0u32));
        for &(i, r) in pairs.iter() {
            sorted[start[i as usize] as usize] = (i, r);
            start[i as usize] += 1;
        }
        sorted
    }

    /// [`Instances::closest`] for a stream of rays: the candidate instances of every ray are
    /// collected, and each instance's rays go through its prototype's BVH together (stream
    /// traversal), instance after instance.
    pub fn closest_stream(
        &self,
        isa: crate::simd::Isa,
        rays: &[StreamRay],
        hits: &mut [Option<Hit>],
        scratch: &bumpalo::Bump,
    ) {
        if self.list.is_empty() || rays.is_empty() {
            return;
        }
        let pairs = self.candidates(
            rays,
            |r| hits[r].map_or(rays[r].tmax, |h| h.t),
            |_| false,
            scratch,
        );
        for group in pairs.chunk_by(|a, b| a.0 == b.0) {
            let k = group[0].0 as usize;
            let inst = &self.list[k];
            let proto = &self.protos[inst.proto as usize];
            let best = scratch.alloc_slice_fill_iter(group.iter().map(|&(_, r)| {
                let h = hits[r as usize];
                ClosestSoFar {
                    t: h.map_or(rays[r as usize].tmax, |h| h.t),
                    slot: tie_rule(k as u32, h.map(|h| h.inst)),
                    b1: 0.0,
                    b2: 0.0,
                }
            }));
            let local =
                scratch.alloc_slice_fill_iter(group.iter().zip(best.iter()).map(|(&(_, r), b)| {
                    let ray = &rays[r as usize];
                    inst.carry(ray.sheared.origin, ray.sheared.dir, b.t)
                }));
            proto.closest_stream_from(isa, local, best, scratch);
            for (b, &(_, r)) in best.iter().zip(group) {
                if b.slot < TIES_WIN {
                    hits[r as usize] = Some(Hit {
                        t: b.t,
                        prim: proto.slot_prim[b.slot as usize],
                        b1: b.b1,
                        b2: b.b2,
                        inst: k as u32,
                    });
                }
            }
        }
    }

    /// [`Instances::occluded`] for a stream of rays (those not `occluded` already), each
    /// instance's rays through its prototype together.
    pub fn occluded_stream(
        &self,
        isa: crate::simd::Isa,
        rays: &[StreamRay],
        occluded: &mut [bool],
        scratch: &bumpalo::Bump,
    ) {
        if self.list.is_empty() || rays.is_empty() {
            return;
        }
        let pairs = self.candidates(rays, |r| rays[r].tmax, |r| occluded[r], scratch);
        for group in pairs.chunk_by(|a, b| a.0 == b.0) {
            let k = group[0].0 as usize;
            let list = bumpalo::collections::Vec::from_iter_in(
                group.iter().map(|p| p.1).filter(|&r| !occluded[r as usize]),
                scratch,
            );
            if list.is_empty() {
                continue;
            }
            let inst = &self.list[k];
            let proto = &self.protos[inst.proto as usize];
            let local = scratch.alloc_slice_fill_iter(list.iter().map(|&r| {
                let ray = &rays[r as usize];
                inst.carry(ray.sheared.origin, ray.sheared.dir, ray.tmax)
            }));
            let blocked = scratch.alloc_slice_fill_copy(list.len(), false);
            proto.occluded_stream_own(isa, local, blocked, scratch);
            for (&b, &r) in blocked.iter().zip(list.iter()) {
                occluded[r as usize] |= b;
            }
        }
    }

    /// True when some instance blocks the ray within its tmax.
    #[inline]
    pub fn occluded(&self, ray: &StreamRay) -> bool {
        if self.list.is_empty() {
            return false;
        }
        let mut q = OccludedInstance {
            set: self,
            tmax: ray.tmax,
            blocked: false,
        };
        self.top.walk_single::<4>(0, ray, &mut q);
        q.blocked
    }
}

/// `ClosestSoFar::slot` values for a ray entering an instance: below `TIES_WIN` a slot of the
/// prototype holds the hit; `TIES_WIN` lets a hit at exactly the distance so far win (the
/// instance is lower than the one holding the ray's hit); `u32::MAX` wants a strictly closer one.
const TIES_WIN: u32 = u32::MAX - 1;

/// The starting `ClosestSoFar::slot` for instance `k` when the ray's hit so far is in `holder`
/// (None: no hit yet, so only hits strictly inside its tmax count).
#[inline(always)]
fn tie_rule(k: u32, holder: Option<u32>) -> u32 {
    match holder {
        Some(i) if k < i => TIES_WIN,
        _ => u32::MAX,
    }
}

/// Collects (instance, ray) for every instance box the ray enters within `tmax`.
struct Collect<'a, 'b> {
    tmax: f32,
    ray: u32,
    out: &'a mut bumpalo::collections::Vec<'b, (u32, u32)>,
}

impl SingleQuery for Collect<'_, '_> {
    #[inline(always)]
    fn tmax(&self) -> f32 {
        self.tmax
    }

    #[inline(always)]
    fn test(&mut self, top: &Accel, _ray: &StreamRay, slot: usize) -> bool {
        self.out.push((top.slot_prim[slot], self.ray));
        false
    }
}

struct ClosestInstance<'a> {
    set: &'a Instances,
    t: f32,
    /// The instance holding the hit so far (`NO_INSTANCE`: the scene's own primitive; None:
    /// no hit).
    inst: Option<u32>,
    hit: Option<Hit>,
}

impl SingleQuery for ClosestInstance<'_> {
    #[inline(always)]
    fn tmax(&self) -> f32 {
        self.t
    }

    #[inline(always)]
    fn test(&mut self, top: &Accel, ray: &StreamRay, slot: usize) -> bool {
        let inst_id = top.slot_prim[slot];
        let inst = &self.set.list[inst_id as usize];
        let proto = &self.set.protos[inst.proto as usize];
        let local = inst.carry(ray.sheared.origin, ray.sheared.dir, self.t);
        let so_far = ClosestSoFar {
            t: self.t,
            slot: tie_rule(inst_id, self.inst),
            b1: 0.0,
            b2: 0.0,
        };
        let mut query = ClosestSingle(so_far);
        proto.walk_single::<4>(0, &local, &mut query);
        let so_far = query.0;
        if so_far.slot < TIES_WIN {
            self.t = so_far.t;
            self.inst = Some(inst_id);
            self.hit = Some(Hit {
                t: so_far.t,
                prim: proto.slot_prim[so_far.slot as usize],
                b1: so_far.b1,
                b2: so_far.b2,
                inst: inst_id,
            });
        }
        false
    }
}

struct OccludedInstance<'a> {
    set: &'a Instances,
    tmax: f32,
    blocked: bool,
}

impl SingleQuery for OccludedInstance<'_> {
    #[inline(always)]
    fn tmax(&self) -> f32 {
        self.tmax
    }

    #[inline(always)]
    fn test(&mut self, top: &Accel, ray: &StreamRay, slot: usize) -> bool {
        let inst = &self.set.list[top.slot_prim[slot] as usize];
        let proto = &self.set.protos[inst.proto as usize];
        let local = inst.carry(ray.sheared.origin, ray.sheared.dir, ray.tmax);
        let mut q = OccludedSingle(false, ray.tmax);
        proto.walk_single::<4>(0, &local, &mut q);
        self.blocked = q.0;
        self.blocked
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bvh::{test_numbers, BvhPrimitive, NO_INSTANCE};
    use crate::geometry::triangle_surface;
    use crate::math::offset_ray_origin;
    use crate::simd::Isa;
    use bumpalo::Bump;
    use glam::{DQuat, DVec3};

    /// A random triangle soup in [-1, 1]^3.
    fn soup(n: usize, seed: u64) -> Vec<[Vec3A; 3]> {
        let mut next = test_numbers(seed);
        (0..n)
            .map(|_| {
                let c = Vec3A::new(next(), next(), next()) * 0.7;
                [0, 1, 2].map(|_| c + Vec3A::new(next(), next(), next()) * 0.3)
            })
            .collect()
    }

    /// Random placements (rotation, non-uniform scale, translation on a 10-unit grid so that no
    /// two copies overlap).
    fn placements(n: usize, seed: u64) -> Vec<DMat4> {
        let mut next = test_numbers(seed);
        (0..n)
            .map(|i| {
                let axis = DVec3::new(next() as f64, next() as f64, next() as f64 + 1.5);
                let scale = DVec3::new(
                    1.25 + 0.75 * next() as f64,
                    1.25 + 0.75 * next() as f64,
                    1.25 + 0.75 * next() as f64,
                );
                let at = DVec3::new((i % 4) as f64, (i / 4 % 4) as f64, (i / 16) as f64) * 10.0;
                DMat4::from_scale_rotation_translation(
                    scale,
                    DQuat::from_axis_angle(axis.normalize(), 3.0 * next() as f64),
                    at,
                )
            })
            .collect()
    }

    /// Prototype 0 = `tris` (ids from `first_id`), placed by each of `place`.
    fn instanced(own: &[BvhPrimitive], tris: &[[Vec3A; 3]], place: &[DMat4]) -> Accel {
        let first_id = own.len() as u32;
        let prims: Vec<BvhPrimitive> = tris.iter().map(|&t| BvhPrimitive::Triangle(t)).collect();
        let ids: Vec<u32> = (first_id..first_id + tris.len() as u32).collect();
        let proto = Accel::build_with_ids(&prims, &ids);
        let mut bounds = Aabb::empty();
        tris.iter().flatten().for_each(|&v| {
            bounds.extend(v);
        });
        let list = place
            .iter()
            .map(|&m| Instance::new(m, 0).unwrap())
            .collect();
        Accel::build(own).with_instances(Instances::build(list, vec![proto], &[bounds]))
    }

    fn rays_at_copies(n: usize, copies: usize, seed: u64) -> Vec<(Vec3A, Vec3A)> {
        let mut next = test_numbers(seed);
        (0..n)
            .map(|k| {
                let i = k % copies;
                let at = Vec3A::new((i % 4) as f32, (i / 4 % 4) as f32, (i / 16) as f32) * 10.0;
                let o = Vec3A::new(next(), next(), next()) * 30.0 + Vec3A::splat(15.0);
                let target = at + Vec3A::new(next(), next(), next()) * 2.0;
                (o, target - o)
            })
            .collect()
    }

    #[test]
    fn instances_hit_what_the_placed_triangles_hit() {
        let tris = soup(300, 11);
        let place = placements(24, 12);
        let accel = instanced(&[], &tris, &place);
        // The same triangles placed once and for all (in f64, then rounded).
        let flat: Vec<BvhPrimitive> = place
            .iter()
            .flat_map(|m| {
                tris.iter().map(move |t| {
                    BvhPrimitive::Triangle(t.map(|v| {
                        m.transform_point3(DVec3::from(v.to_array().map(f64::from)))
                            .as_vec3()
                            .into()
                    }))
                })
            })
            .collect();
        let flat = Accel::build(&flat);
        let (mut hits, mut mismatched) = (0, 0);
        for (o, d) in rays_at_copies(4000, place.len(), 13) {
            let (a, b) = (
                accel.closest(o, d, f32::INFINITY),
                flat.closest(o, d, f32::INFINITY),
            );
            assert_eq!(
                accel.occluded(o, d, f32::INFINITY),
                a.is_some(),
                "occlusion and closest hit disagree"
            );
            match (a, b) {
                (Some(a), Some(b)) => {
                    hits += 1;
                    assert!((a.t - b.t).abs() <= 1e-4 * b.t, "t {} against {}", a.t, b.t);
                    let same = a.inst != NO_INSTANCE
                        && a.inst as usize * tris.len() + a.prim as usize == b.prim as usize;
                    mismatched += !same as usize;
                }
                (None, None) => {}
                _ => mismatched += 1,
            }
        }
        // Rounding decides only for rays within ~1e-6 of an edge: a few in 10^5.
        assert!(hits > 1000, "{hits} hits: the rays miss the copies");
        assert!(mismatched <= 2, "{mismatched} rays hit another triangle");
    }

    #[test]
    fn stream_traversal_matches_single_ray_queries_with_instances() {
        // Own primitives (ids 0..n) between the copies, and the copies.
        let mut next = test_numbers(21);
        let own: Vec<BvhPrimitive> = (0..60)
            .map(|_| {
                let c = Vec3A::new(next(), next(), next()) * 20.0 + Vec3A::splat(15.0);
                BvhPrimitive::Triangle([0, 1, 2].map(|_| c + Vec3A::new(next(), next(), next())))
            })
            .collect();
        let accel = instanced(&own, &soup(200, 22), &placements(20, 23));
        let rays = rays_at_copies(3000, 20, 24);
        let scratch = Bump::new();
        for isa in Isa::ALL.into_iter().filter(|l| l.supported()) {
            let stream: Vec<StreamRay> = rays
                .iter()
                .map(|&(o, d)| StreamRay::new(o, d, f32::INFINITY))
                .collect();
            let mut found = vec![None; rays.len()];
            accel.closest_stream_at(isa, &stream, &mut found, &scratch);
            let mut blocked = vec![false; rays.len()];
            accel.occluded_stream_at(isa, &stream, &mut blocked, &scratch);
            let (mut own_hits, mut inst_hits) = (0, 0);
            for (i, &(o, d)) in rays.iter().enumerate() {
                let single = accel.closest(o, d, f32::INFINITY);
                assert_eq!(
                    found[i].map(|h| h.t.to_bits()),
                    single.map(|h| h.t.to_bits())
                );
                assert_eq!(found[i].map(|h| h.inst), single.map(|h| h.inst));
                assert_eq!(blocked[i], accel.occluded(o, d, f32::INFINITY));
                match single {
                    Some(h) if h.inst == NO_INSTANCE => own_hits += 1,
                    Some(_) => inst_hits += 1,
                    None => {}
                }
            }
            assert!(own_hits > 10 && inst_hits > 500, "{own_hits} / {inst_hits}");
        }
        // Here the candidates outnumber the 20 instances (the counting sort), sorted alike.
        let stream: Vec<StreamRay> = rays
            .iter()
            .map(|&(o, d)| StreamRay::new(o, d, f32::INFINITY))
            .collect();
        let c =
            accel
                .instances()
                .unwrap()
                .candidates(&stream, |_| f32::INFINITY, |_| false, &scratch);
        assert!(
            c.len() > 20 && c.windows(2).all(|w| w[0] < w[1]),
            "{}",
            c.len()
        );
    }

    #[test]
    fn many_instances_few_rays_stream_as_the_per_ray_queries_answer() {
        // 5000 copies in a 20 x 25 x 10 block and 60 rays through it: most copies see no ray,
        // and there are fewer (instance, ray) candidates than instances (the comparison sort).
        let mut next = test_numbers(51);
        let place: Vec<DMat4> = (0..5000)
            .map(|i| {
                let at = DVec3::new((i % 20) as f64, (i / 20 % 25) as f64, (i / 500) as f64) * 3.0;
                DMat4::from_scale_rotation_translation(
                    DVec3::splat(0.8 + 0.4 * next().abs() as f64),
                    DQuat::from_rotation_y(3.0 * next() as f64),
                    at,
                )
            })
            .collect();
        let accel = instanced(&[], &soup(40, 52), &place);
        let rays: Vec<(Vec3A, Vec3A)> = (0..60)
            .map(|_| {
                let o = Vec3A::new(next() * 40.0 + 30.0, next() * 40.0 + 36.0, -20.0);
                let target = Vec3A::new(
                    next().abs() * 57.0,
                    next().abs() * 72.0,
                    next().abs() * 27.0,
                );
                (o, target - o)
            })
            .collect();
        let stream: Vec<StreamRay> = rays
            .iter()
            .map(|&(o, d)| StreamRay::new(o, d, f32::INFINITY))
            .collect();
        let scratch = Bump::new();
        let mut found = vec![None; rays.len()];
        accel.closest_stream_at(Isa::active(), &stream, &mut found, &scratch);
        let mut blocked = vec![false; rays.len()];
        accel.occluded_stream_at(Isa::active(), &stream, &mut blocked, &scratch);
        let mut hits = 0;
        for (i, &(o, d)) in rays.iter().enumerate() {
            let single = accel.closest(o, d, f32::INFINITY);
            assert_eq!(found[i], single, "ray {i}");
            assert_eq!(blocked[i], single.is_some(), "ray {i}");
            hits += single.is_some() as usize;
        }
        assert!(hits > 30, "{hits} of 60 rays hit a copy");
        let candidates =
            accel
                .instances()
                .unwrap()
                .candidates(&stream, |_| f32::INFINITY, |_| false, &scratch);
        assert!(candidates.len() < 5000, "{} candidates", candidates.len());
        assert!(candidates.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn ties_between_coincident_instances_go_to_the_lower_instance_in_both_traversals() {
        // Copies 1 and 2 coincide exactly (the same transform), and so do 0 and 3 (first and
        // last): every hit on them is a tie, which the lower instance must win whether the
        // walk meets it first or not.
        let p = placements(2, 41);
        let accel = instanced(&[], &soup(100, 42), &[p[0], p[1], p[1], p[0]]);
        let rays = rays_at_copies(2000, 2, 43);
        let stream: Vec<StreamRay> = rays
            .iter()
            .map(|&(o, d)| StreamRay::new(o, d, f32::INFINITY))
            .collect();
        let mut found = vec![None; rays.len()];
        accel.closest_stream_at(Isa::active(), &stream, &mut found, &Bump::new());
        let mut seen = [0; 4];
        for (i, &(o, d)) in rays.iter().enumerate() {
            let single = accel.closest(o, d, f32::INFINITY);
            assert_eq!(found[i], single, "ray {i}");
            if let Some(h) = single {
                seen[h.inst as usize] += 1;
            }
        }
        assert_eq!(
            (seen[2], seen[3]),
            (0, 0),
            "a tie went to the higher copy: {seen:?}"
        );
        assert!(seen[0] > 100 && seen[1] > 100, "{seen:?}");
    }

    #[test]
    fn rays_leaving_an_instanced_convex_mesh_never_hit_it_again() {
        // An octahedron wound outward, placed at extreme scales, far away, and rotated.
        let tris: Vec<[Vec3A; 3]> = (0..8)
            .map(|k| {
                let s = |b: i32| if k & b == 0 { 1.0 } else { -1.0 };
                let (a, b, c) = (Vec3A::X * s(1), Vec3A::Y * s(2), Vec3A::Z * s(4));
                if s(1) * s(2) * s(4) > 0.0 {
                    [a, b, c]
                } else {
                    [a, c, b]
                }
            })
            .collect();
        for t in &tris {
            let n = (t[1] - t[0]).cross(t[2] - t[0]);
            assert!(n.dot(t[0]) > 0.0, "inward face");
        }
        let mut next = test_numbers(31);
        let mut spawned = 0;
        for &scale in &[1.0e-3, 0.37, 1.0, 3.3e3] {
            for &offset in &[0.0, 1.0, 1.0e3] {
                let m = DMat4::from_scale_rotation_translation(
                    DVec3::new(scale, scale * 0.6, scale * 1.7),
                    DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.7),
                    DVec3::new(offset, -0.5 * offset, 0.25 * offset),
                );
                let accel = instanced(&[], &tris, &[m]);
                let inst = *accel.instances().unwrap().get(0);
                for _ in 0..400 {
                    // A hit from outside, then a ray leaving outward from it.
                    let center: Vec3A = m.transform_point3(DVec3::ZERO).as_vec3().into();
                    let o: Vec3A = center
                        + Vec3A::new(next(), next(), next()).normalize_or(Vec3A::X)
                            * (5.0 * scale as f32 * 1.7);
                    let hit = accel
                        .closest(o, center - o, f32::INFINITY)
                        .expect("aimed at it");
                    let k = hit.prim as usize;
                    let sp = inst.place(triangle_surface(&tris[k], None, hit.b1, hit.b2));
                    let mut w = Vec3A::new(next(), next(), next()).normalize_or(Vec3A::Y);
                    if w.dot(sp.n_geom) < 0.0 {
                        w = -w;
                    }
                    let origin = offset_ray_origin(sp.p, sp.p_error, sp.n_geom, w);
                    assert!(
                        accel.closest(origin, w, f32::INFINITY).is_none(),
                        "self-hit at scale {scale}, offset {offset}"
                    );
                    assert!(!accel.occluded(origin, w, f32::INFINITY));
                    spawned += 1;
                }
            }
        }
        assert_eq!(spawned, 4800);
    }
}
