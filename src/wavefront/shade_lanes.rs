//! Stage `shade_hits`, the diffuse group W paths at a time: the same arithmetic as
//! `transport::shade_surface::<DiffuseBsdf>`, operation for operation, in `simd::F32s` lanes, so
//! every path leaves with the bits the scalar shading would give it. Reads the group's entries of
//! `PathQueue` and `HitQueue` and the scene; writes the wave radiance buffer (emission), each
//! path's next ray, beta, prev_pdf and alive flag, and appends light samples to `ShadowQueue`
//! in the group's order.
//!
//! Per chunk of W paths, three passes:
//! 1. one path at a time: the surface point, emission seen (`add_emission`), the albedo, the
//!    sampler's numbers and the light pick; a picked triangle emitter's vertices and radiance are
//!    gathered into lanes, every other light (spheres, delta lights, the environment) is sampled
//!    on the spot by the scalar code;
//! 2. in lanes: the shading frame, the point on a triangle emitter and its solid-angle density,
//!    both rays' offset origins, the BSDF value and density, the MIS weight, the cosine-weighted
//!    next direction;
//! 3. one path at a time: stores and shadow-queue appends.

use super::queues::{HitView, PathColumns, ShadowItem, ShadowWriter};
use super::shade::prefetch_env_samples;
use crate::lights::{EmitterShape, LightRef, Receiver};
use crate::materials::{DiffuseBsdf, Material};
use crate::math::gamma;
use crate::sampling::{rng::bounce_stream, samples, Dim};
use crate::scene::{LightStrategy, Scene};
use crate::simd::{F32s, Kernel, Mask};
use crate::transport::{
    add_emission, sample_picked_light, FromHit, PathState, RenderPlan, SHADOW_TMAX,
};
use glam::{Vec2, Vec3A};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_4};

/// Three lanes of coordinates: W vectors. Each operation is glam's `Vec3A` operation with the
/// same rounding (dot products sum x, y, then z).
#[derive(Clone, Copy)]
struct V3<const W: usize> {
    x: F32s<W>,
    y: F32s<W>,
    z: F32s<W>,
}

impl<const W: usize> V3<W> {
    #[inline(always)]
    fn zero() -> Self {
        let z = F32s::splat(0.0);
        V3 { x: z, y: z, z }
    }

    #[inline(always)]
    fn set(&mut self, l: usize, v: Vec3A) {
        self.x.0[l] = v.x;
        self.y.0[l] = v.y;
        self.z.0[l] = v.z;
    }

    #[inline(always)]
    fn get(&self, l: usize) -> Vec3A {
        Vec3A::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }

    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }

    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }

    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        V3 {
            x: self.x * o.x,
            y: self.y * o.y,
            z: self.z * o.z,
        }
    }

    #[inline(always)]
    fn scale(self, s: F32s<W>) -> Self {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }

    #[inline(always)]
    fn div(self, s: F32s<W>) -> Self {
        V3 {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }

    #[inline(always)]
    fn neg(self) -> Self {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }

    #[inline(always)]
    fn abs(self) -> Self {
        V3 {
            x: self.x.abs(),
            y: self.y.abs(),
            z: self.z.abs(),
        }
    }

    #[inline(always)]
    fn dot(self, o: Self) -> F32s<W> {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline(always)]
    fn cross(self, o: Self) -> Self {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    /// `Vec3A::normalize`: each coordinate divided by the length.
    #[inline(always)]
    fn normalize(self) -> Self {
        self.div(self.dot(self).sqrt())
    }

    #[inline(always)]
    fn select(m: Mask<W>, a: Self, b: Self) -> Self {
        V3 {
            x: m.select(a.x, b.x),
            y: m.select(a.y, b.y),
            z: m.select(a.z, b.z),
        }
    }

    /// `v != Vec3A::ZERO`: some coordinate is not zero (NaN counts).
    #[inline(always)]
    fn nonzero(self) -> Mask<W> {
        let z = F32s::splat(0.0);
        self.x.ne(z) | self.y.ne(z) | self.z.ne(z)
    }

    #[inline(always)]
    fn finite(self) -> Mask<W> {
        self.x.finite() & self.y.finite() & self.z.finite()
    }
}

/// `Frame::to_local` for the frame (s, t, n). (A function, not a closure: see
/// ARCHITECTURE.md, "Adding a vector width".)
#[inline(always)]
fn to_local<const W: usize>(v: V3<W>, s: V3<W>, t: V3<W>, n: V3<W>) -> V3<W> {
    V3 {
        x: v.dot(s),
        y: v.dot(t),
        z: v.dot(n),
    }
}

/// `math::offset_ray_origin` in lanes.
#[inline(always)]
fn offset_ray_origin<const W: usize>(p: V3<W>, p_error: V3<W>, n: V3<W>, w: V3<W>) -> V3<W> {
    let d = n.abs().dot(p_error);
    let offset = n.scale(d);
    let offset = V3::select(w.dot(n).lt(F32s::splat(0.0)), offset.neg(), offset);
    let po = p.add(offset);
    V3 {
        x: step_off(po.x, offset.x),
        y: step_off(po.y, offset.y),
        z: step_off(po.z, offset.z),
    }
}

/// One coordinate of the offset origin: a float further in the offset's direction.
#[inline(always)]
fn step_off<const W: usize>(po: F32s<W>, off: F32s<W>) -> F32s<W> {
    let zero = F32s::splat(0.0);
    off.gt(zero)
        .select(po.next_up(), off.lt(zero).select(po.next_down(), po))
}

/// `warps::sin_cos_quarter` in lanes.
#[inline(always)]
fn sin_cos_quarter<const W: usize>(x: F32s<W>) -> (F32s<W>, F32s<W>) {
    let c = F32s::<W>::splat;
    let x2 = x * x;
    let s = x
        * (c(1.0)
            + x2 * (c(-1.0 / 6.0)
                + x2 * (c(1.0 / 120.0) + x2 * (c(-1.0 / 5040.0) + x2 * c(1.0 / 362880.0)))));
    let co = c(1.0)
        + x2 * (c(-0.5)
            + x2 * (c(1.0 / 24.0)
                + x2 * (c(-1.0 / 720.0) + x2 * (c(1.0 / 40320.0) + x2 * c(-1.0 / 3628800.0)))));
    (s, co)
}

/// `warps::sample_cosine_hemisphere` in lanes (the concentric disk's two sectors both computed,
/// each lane keeping its own).
#[inline(always)]
fn sample_cosine_hemisphere<const W: usize>(u: F32s<W>, v: F32s<W>) -> V3<W> {
    let (one, two, zero) = (F32s::splat(1.0), F32s::splat(2.0), F32s::splat(0.0));
    let ox = u * two - one;
    let oy = v * two - one;
    let first = ox.abs().gt(oy.abs());
    let ratio = first.select(oy / ox, ox / oy);
    let (s, c) = sin_cos_quarter(F32s::splat(FRAC_PI_4) * ratio);
    let centre = ox.eq(zero) & oy.eq(zero);
    let dx = centre.select(zero, first.select(ox * c, oy * s));
    let dy = centre.select(zero, first.select(ox * s, oy * c));
    let z = (one - dx * dx - dy * dy).max(zero).sqrt();
    V3 { x: dx, y: dy, z }
}

/// `math::power_heuristic` in lanes.
#[inline(always)]
fn power_heuristic<const W: usize>(pdf_a: F32s<W>, pdf_b: F32s<W>) -> F32s<W> {
    let a2 = pdf_a * pdf_a;
    let b2 = pdf_b * pdf_b;
    let sum = a2 + b2;
    let w = sum.eq(F32s::splat(0.0)).select(F32s::splat(0.0), a2 / sum);
    a2.eq(F32s::splat(f32::INFINITY))
        .select(F32s::splat(1.0), w)
}

/// The light sample of each lane, as `LightLi` holds it; `has`: there is one.
struct LightLanes<const W: usize> {
    wi: V3<W>,
    radiance: V3<W>,
    pdf: F32s<W>,
    delta: Mask<W>,
    origin: V3<W>,
    dir: V3<W>,
    tmax: F32s<W>,
    has: Mask<W>,
}

/// A picked triangle emitter of each lane (`Emitter::sample_li`'s inputs).
struct TriangleLights<const W: usize> {
    v: [V3<W>; 3],
    radiance: V3<W>,
    two_sided: Mask<W>,
    area: F32s<W>,
    pick_pmf: F32s<W>,
    u: F32s<W>,
    v_: F32s<W>,
    /// The lane picked a triangle emitter.
    picked: Mask<W>,
}

/// `Emitter::sample_li` on triangles, in lanes, for receivers at `p` (error bound `p_error`,
/// normal `n`).
#[inline(always)]
fn sample_triangles<const W: usize>(
    t: &TriangleLights<W>,
    p: V3<W>,
    p_error: V3<W>,
    n: V3<W>,
) -> LightLanes<W> {
    let (one, zero) = (F32s::splat(1.0), F32s::splat(0.0));
    // `warps::sample_uniform_triangle`.
    let su = t.u.sqrt();
    let b0 = one - su;
    let b1 = t.v_ * su;
    let b2 = (one - b0 - b1).max(zero);
    let [v0, v1, v2] = t.v;
    let (w0, w1, w2) = (v0.scale(b0), v1.scale(b1), v2.scale(b2));
    let lp = w0.add(w1).add(w2);
    let lp_error = w0
        .abs()
        .add(w1.abs())
        .add(w2.abs())
        .scale(F32s::splat(gamma(6)));
    let ln = v1.sub(v0).cross(v2.sub(v0)).normalize();
    let to_light = lp.sub(p);
    let dist2 = to_light.dot(to_light);
    let wi = to_light.div(dist2.sqrt());
    let cos_light = ln.dot(wi).abs();
    let pdf = t.pick_pmf * dist2 / (cos_light * t.area);
    let valid = cos_light.gt(zero) & dist2.gt(zero) & pdf.finite();
    let origin = offset_ray_origin(p, p_error, n, wi);
    let target = offset_ray_origin(lp, lp_error, ln, origin.sub(lp));
    let faces = t.two_sided | ln.dot(wi.neg()).gt(zero);
    LightLanes {
        wi,
        radiance: V3::select(faces, t.radiance, V3::zero()),
        pdf,
        delta: Mask([0; W]),
        origin,
        dir: target.sub(origin),
        tmax: F32s::splat(SHADOW_TMAX),
        has: t.picked & valid,
    }
}

/// The diffuse group's kernel (see the module header).
pub struct DiffuseLanes<'a, 'w> {
    pub scene: &'a Scene,
    pub plan: &'a RenderPlan,
    pub depth: u32,
    pub idx: &'a [u32],
    pub paths: PathColumns<'a>,
    pub hits: HitView<'a>,
    pub radiance: &'a mut [[f32; 3]],
    pub shadows: &'a mut ShadowWriter<'w>,
    pub failed: &'a mut u64,
}

impl Kernel for DiffuseLanes<'_, '_> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(mut self) {
        debug_assert!(self.depth < self.plan.max_depth);
        let idx = self.idx;
        for chunk in idx.chunks(W) {
            self.chunk::<W>(chunk);
        }
    }
}

impl DiffuseLanes<'_, '_> {
    #[inline(always)]
    fn chunk<const W: usize>(&mut self, chunk: &[u32]) {
        let (scene, plan) = (self.scene, self.plan);
        let stream = bounce_stream(self.depth);
        let nee = plan.nee && (plan.light_strategy != LightStrategy::BsdfOnly || plan.delta_lights);
        let zero3 = V3::<W>::zero();
        let (mut p, mut p_error, mut n_geom, mut n_shading) = (zero3, zero3, zero3, zero3);
        let (mut wo, mut beta, mut albedo) = (zero3, zero3, zero3);
        let (mut bu, mut bv) = (F32s::<W>::splat(0.0), F32s::<W>::splat(0.0));
        let mut tri = TriangleLights {
            v: [zero3; 3],
            radiance: zero3,
            two_sided: Mask([0; W]),
            area: F32s::splat(0.0),
            pick_pmf: F32s::splat(0.0),
            u: F32s::splat(0.0),
            v_: F32s::splat(0.0),
            picked: Mask([0; W]),
        };
        // Lanes whose light the scalar code sampled, and what it gave.
        let mut other = [None; W];
        let mut other_lanes = 0u32;

        prefetch_env_samples(scene, plan, stream, chunk, self.paths.key);

        // Pass 1, one path at a time.
        for (l, &i) in chunk.iter().enumerate() {
            let i = i as usize;
            let path = PathState {
                key: self.paths.key[i],
                origin: Vec3A::new(
                    self.paths.origin_x[i],
                    self.paths.origin_y[i],
                    self.paths.origin_z[i],
                ),
                dir: Vec3A::new(
                    self.paths.dir_x[i],
                    self.paths.dir_y[i],
                    self.paths.dir_z[i],
                ),
                beta: Vec3A::new(
                    self.paths.beta_r[i],
                    self.paths.beta_g[i],
                    self.paths.beta_b[i],
                ),
                eta_scale: self.paths.eta_scale[i],
                prev_pdf: self.paths.prev_pdf[i],
            };
            let hit = self.hits.at(i);
            let sp = scene.surface(&hit, path.origin, path.dir);
            let slot = self.paths.slot[i] as usize;
            add_emission(
                scene,
                plan,
                &path,
                &hit,
                sp.n_geom,
                &mut self.radiance[slot],
            );
            let w = -path.dir;
            let front = sp.n_geom.dot(w) >= 0.0;
            let flip = if front { 1.0 } else { -1.0 };
            let ng = sp.n_geom * flip;
            p.set(l, sp.p);
            p_error.set(l, sp.p_error);
            n_geom.set(l, ng);
            n_shading.set(l, sp.n_shading * flip);
            wo.set(l, w);
            beta.set(l, path.beta);
            let material = &scene.materials[scene.prim_material[hit.prim as usize] as usize];
            debug_assert!(matches!(material, Material::Diffuse { .. }));
            albedo.set(
                l,
                DiffuseBsdf::from_hit(scene, material, &hit, front).albedo,
            );
            let key = path.key;
            if nee {
                let [u_pick, u_keep, lu, lv] = samples::<4>(key, stream, Dim::LIGHT_PICK);
                if let Some((li, pick_pmf)) = scene.lights.pick(u_pick, u_keep) {
                    let triangle = match scene.light(li) {
                        LightRef::Area(e) if plan.light_strategy != LightStrategy::BsdfOnly => {
                            match e.shape {
                                EmitterShape::Triangle(v) => Some((e, v)),
                                EmitterShape::Sphere { .. } => None,
                            }
                        }
                        _ => None,
                    };
                    match triangle {
                        Some((e, v)) => {
                            for (lanes, &x) in tri.v.iter_mut().zip(&v) {
                                lanes.set(l, x);
                            }
                            tri.radiance.set(l, e.radiance);
                            tri.two_sided.0[l] = (e.two_sided as u32).wrapping_neg();
                            tri.area.0[l] = e.area;
                            tri.pick_pmf.0[l] = pick_pmf;
                            tri.u.0[l] = lu;
                            tri.v_.0[l] = lv;
                            tri.picked.0[l] = u32::MAX;
                        }
                        None => {
                            let at = Receiver {
                                p: sp.p,
                                p_error: sp.p_error,
                                n: ng,
                            };
                            other[l] = sample_picked_light(
                                scene,
                                plan,
                                li,
                                pick_pmf,
                                &at,
                                Vec2::new(lu, lv),
                                key,
                                stream,
                            );
                            other_lanes |= 1 << l;
                        }
                    }
                }
            }
            let [_, u, v] = samples::<3>(key, stream, Dim::BSDF_LOBE);
            bu.0[l] = u;
            bv.0[l] = v;
        }

        // Pass 2, in lanes.
        let (zero, one) = (F32s::<W>::splat(0.0), F32s::<W>::splat(1.0));
        // `Frame::from_normal`.
        let n = n_shading;
        let sign = one.with_sign_of(n.z);
        let a = -one / (sign + n.z);
        let b = n.x * n.y * a;
        let fs = V3 {
            x: one + sign * n.x * n.x * a,
            y: sign * b,
            z: -sign * n.x,
        };
        let ft = V3 {
            x: b,
            y: sign + n.y * n.y * a,
            z: -n.y,
        };
        let wo_local = to_local(wo, fs, ft, n);

        let mut light = sample_triangles(&tri, p, p_error, n_geom);
        while other_lanes != 0 {
            let l = other_lanes.trailing_zeros() as usize;
            other_lanes &= other_lanes - 1;
            if let Some(ls) = other[l] {
                light.wi.set(l, ls.wi);
                light.radiance.set(l, ls.radiance);
                light.pdf.0[l] = ls.pdf;
                light.delta.0[l] = (ls.delta as u32).wrapping_neg();
                light.origin.set(l, ls.origin);
                light.dir.set(l, ls.dir);
                light.tmax.0[l] = ls.tmax;
                light.has.0[l] = u32::MAX;
            }
        }
        let wi_local = to_local(light.wi, fs, ft, n);
        let above = light.wi.dot(n_geom).gt(zero);
        let receivable = above & above.same_as(wi_local.z.gt(zero));
        // `diffuse::eval` x |cos|.
        let lit_side = wo_local.z.gt(zero) & wi_local.z.gt(zero);
        let f = V3::select(lit_side, albedo.scale(F32s::splat(FRAC_1_PI)), zero3)
            .scale(wi_local.z.abs());
        let weight = if plan.light_strategy == LightStrategy::Mis {
            // `diffuse::pdf`.
            let bsdf_pdf = wo_local
                .z
                .gt(zero)
                .select(wi_local.z.max(zero) * F32s::splat(FRAC_1_PI), zero);
            (!light.delta).select(power_heuristic(light.pdf, bsdf_pdf), one)
        } else {
            one
        };
        let contribution = beta.mul(f).mul(light.radiance).scale(weight / light.pdf);
        let shadow =
            light.has & light.radiance.nonzero() & receivable & light.pdf.gt(zero) & f.nonzero();

        // `diffuse::sample`, then `shade_surface`'s checks on the sampled direction.
        let wl = sample_cosine_hemisphere(bu, bv);
        let pdf = wl.z.max(zero) * F32s::splat(FRAC_1_PI);
        let wi = fs.scale(wl.x).add(ft.scale(wl.y)).add(n.scale(wl.z));
        let same_side = wi.dot(n_geom).gt(zero).same_as(wl.z.gt(zero));
        let next = !wo_local.z.le(zero)
            & pdf.gt(zero)
            & same_side
            & wl.z.ne(zero)
            & albedo.finite()
            & wi.finite();
        let new_beta = beta.mul(albedo);
        let origin = offset_ray_origin(p, p_error, n_geom, wi);
        let alive = next & new_beta.x.max(new_beta.y).max(new_beta.z).gt(zero);

        // Pass 3, one path at a time.
        let paths = &mut self.paths;
        for (l, &i) in chunk.iter().enumerate() {
            let i = i as usize;
            if shadow.lane(l) {
                self.shadows.push(ShadowItem {
                    origin: light.origin.get(l).into(),
                    dir: light.dir.get(l).into(),
                    contribution: contribution.get(l).into(),
                    tmax: light.tmax.0[l],
                    slot: paths.slot[i],
                });
            }
            *self.failed += !next.lane(l) as u64;
            let alive = alive.lane(l);
            paths.alive[i] = alive;
            if alive {
                paths.origin_x[i] = origin.x.0[l];
                paths.origin_y[i] = origin.y.0[l];
                paths.origin_z[i] = origin.z.0[l];
                paths.dir_x[i] = wi.x.0[l];
                paths.dir_y[i] = wi.y.0[l];
                paths.dir_z[i] = wi.z.0[l];
                paths.beta_r[i] = new_beta.x.0[l];
                paths.beta_g[i] = new_beta.y.0[l];
                paths.beta_b[i] = new_beta.z.0[l];
                // A diffuse bounce's eta is 1 (`shade_surface` multiplies by eta^2).
                paths.eta_scale[i] *= 1.0;
                paths.prev_pdf[i] = pdf.0[l];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::mix64;
    use crate::sampling::warps;

    fn unit(k: &mut u64) -> f32 {
        *k = mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15));
        (*k >> 40) as f32 / (1u64 << 24) as f32
    }

    fn v3<const W: usize>(mut f: impl FnMut(usize) -> Vec3A) -> V3<W> {
        let mut v = V3::zero();
        for l in 0..W {
            v.set(l, f(l));
        }
        v
    }

    /// The lane versions of the warps and helpers give the scalar ones' bits, the square's
    /// centre, edges and corners included.
    fn lanes_match_scalar<const W: usize>() {
        let mut k = 7u64;
        let edges = [0.0, 0.5, 1.0 - 1.0 / (1u32 << 24) as f32, 0.25, 0.75];
        for round in 0..400 {
            let u: [f32; W] = std::array::from_fn(|l| {
                if round < 25 {
                    edges[(round + l) % 5]
                } else {
                    unit(&mut k)
                }
            });
            let v: [f32; W] = std::array::from_fn(|l| {
                if round < 25 {
                    edges[(round / 5 + 2 * l) % 5]
                } else {
                    unit(&mut k)
                }
            });
            let d = sample_cosine_hemisphere(F32s(u), F32s(v));
            for l in 0..W {
                let want = warps::sample_cosine_hemisphere(Vec2::new(u[l], v[l]));
                assert_eq!(
                    d.get(l).to_array().map(f32::to_bits),
                    want.to_array().map(f32::to_bits)
                );
            }
            let pa = F32s::<W>(u) * F32s::splat(3.0);
            let pb = F32s::<W>(v);
            let ph = power_heuristic(pa, pb);
            for l in 0..W {
                assert_eq!(ph.0[l], crate::math::power_heuristic(pa.0[l], pb.0[l]));
            }
            let r = |k: &mut u64| Vec3A::new(unit(k) - 0.5, unit(k) - 0.5, unit(k) - 0.5);
            let (p, e, n, w) = (
                v3::<W>(|_| r(&mut k) * 10.0),
                v3::<W>(|_| r(&mut k).abs() * 1e-5),
                v3::<W>(|_| r(&mut k).normalize()),
                v3::<W>(|l| if l == 0 { Vec3A::ZERO } else { r(&mut k) }),
            );
            let o = offset_ray_origin(p, e, n, w);
            for l in 0..W {
                let want = crate::math::offset_ray_origin(p.get(l), e.get(l), n.get(l), w.get(l));
                assert_eq!(o.get(l), want);
            }
        }
        assert!(power_heuristic(F32s::<W>::splat(f32::INFINITY), F32s::splat(1.0)).0[0] == 1.0);
        assert!(power_heuristic(F32s::<W>::splat(0.0), F32s::splat(0.0)).0[0] == 0.0);
    }

    #[test]
    fn lane_warps_match_the_scalar_ones() {
        lanes_match_scalar::<4>();
        lanes_match_scalar::<5>();
        if crate::simd::Isa::Avx2.supported() {
            lanes_match_scalar::<8>();
            lanes_match_scalar::<16>();
        }
    }
}
