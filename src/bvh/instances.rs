//! Instancing: the second level of a two-level BVH. Each instance places a prototype mesh (its own
//! `Accel`, built once in the prototype's frame) with an affine transform; a top-level BVH over
//! the instances' boxes finds the instances a ray may hit, and the ray, carried into each one's
//! frame, walks the prototype's BVH. Reads rays in the scene frame; writes hits whose `inst` names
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
        let normal = Mat3A::from(
            glam::DMat3::from_mat4(scene_from_object)
                .inverse()
                .transpose()
                .as_mat3(),
        );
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

    /// Replaces `hit` by a strictly closer instance hit of the ray, if there is one (so of
    /// equal distances the scene's own primitives win, then the instance the walk met first).
    #[inline]
    pub fn closest(&self, ray: &StreamRay, hit: &mut Option<Hit>) {
        if self.list.is_empty() {
            return;
        }
        let mut q = ClosestInstance {
            set: self,
            t: hit.map_or(ray.tmax, |h| h.t),
            hit: None,
        };
        self.top.walk_single(0, ray, &mut q);
        if q.hit.is_some() {
            *hit = q.hit;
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
        self.top.walk_single(0, ray, &mut q);
        q.blocked
    }
}

struct ClosestInstance<'a> {
    set: &'a Instances,
    t: f32,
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
        let mut so_far = ClosestSoFar {
            t: self.t,
            slot: u32::MAX,
            b1: 0.0,
            b2: 0.0,
        };
        proto.walk_single(0, &local, &mut ClosestSingle(&mut so_far));
        if so_far.slot != u32::MAX {
            self.t = so_far.t;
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
        proto.walk_single(0, &local, &mut q);
        self.blocked = q.0;
        self.blocked
    }
}
