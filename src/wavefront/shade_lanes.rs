//! Stage `shade_hits`, the diffuse and the metallic-roughness groups W paths at a time: the
//! same arithmetic as `transport::shade_surface::<B>`, operation for operation, in `simd::F32s`
//! lanes, so every path leaves with the bits the scalar shading would give it. Reads the group's
//! entries of `PathQueue` and `HitQueue` and the scene; writes the wave radiance buffer
//! (emission), each path's next ray, beta, prev_pdf and alive flag, and appends light samples to
//! `ShadowQueue` in the group's order.
//!
//! Per chunk of W paths, four passes:
//! 0. in lanes: the surface point of every hit on one of the scene's own triangles (vertices,
//!    normals and barycentrics gathered; spheres and instances by the scalar `Scene::surface`)
//!    and the side the path arrives on;
//! 1. one path at a time: emission seen (`add_emission`), the material's
//!    parameters (`LaneBsdf::set`), the sampler's numbers and the light pick; a picked triangle
//!    emitter's vertices and radiance are gathered into lanes, every other light (spheres, delta
//!    lights, the environment) is sampled on the spot by the scalar code;
//! 2. in lanes: the shading frame, the point on a triangle emitter and its solid-angle density,
//!    both rays' offset origins, the BSDF's value and density toward the light, the MIS weight,
//!    the BSDF sample (`LaneBsdf`: for metallic-roughness both lobes are computed, each lane
//!    keeping the one its number picks);
//! 3. one path at a time: stores and shadow-queue appends.

use super::queues::ShadowLanes;
use super::shade::{span, EnvPipeline, Group};
use crate::bvh::NO_INSTANCE;
use crate::lights::{Emitter, EmitterShape, LightRef, Receiver};
use crate::materials::microfacet::Distribution;
use crate::materials::{DiffuseBsdf, Material, MetallicRoughness};
use crate::math::gamma;
use crate::sampling::warps::{sin_cos_quarter_lanes, ROUND_MAGIC, UNIFORM_SPHERE_PDF};
use crate::sampling::{rng::bounce_stream, rng::samples_lanes, Dim};
use crate::scene::{EnvSampling, Environment, LightStrategy, Scene};
use crate::simd::lanes::transpose_xyz;
use crate::simd::{F32s, Kernel, Mask};
use crate::transport::{add_emission, sample_picked_light, FromHit, PathState, SHADOW_TMAX};
use glam::{Vec2, Vec3A};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, PI};
use std::marker::PhantomData;

/// What a lane without a vector to gather reads.
static ZERO3: Vec3A = Vec3A::ZERO;

/// Three lanes of coordinates: W vectors. Each operation is glam's `Vec3A` operation with the
/// same rounding (dot products sum x, y, then z).
#[derive(Clone, Copy)]
pub struct V3<const W: usize> {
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
    fn from_lanes([x, y, z]: [F32s<W>; 3]) -> Self {
        V3 { x, y, z }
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

    #[inline(always)]
    fn splat(v: f32) -> Self {
        let v = F32s::splat(v);
        V3 { x: v, y: v, z: v }
    }

    /// `Vec3A::normalize`: each coordinate divided by the length.
    #[inline(always)]
    fn normalize(self) -> Self {
        self.div(self.dot(self).sqrt())
    }

    /// `Vec3A::normalize_or_zero`: times the reciprocal length where that is finite and
    /// positive, else zero.
    #[inline(always)]
    fn normalize_or_zero(self) -> Self {
        let rcp = F32s::splat(1.0) / self.dot(self).sqrt();
        let ok = rcp.finite() & rcp.gt(F32s::splat(0.0));
        V3::select(ok, self.scale(rcp), V3::zero())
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

/// Column entries `i0..i0 + W` become `v`'s lanes where `alive`, and keep theirs elsewhere.
#[inline(always)]
fn store_alive<const W: usize>(column: &mut [f32], i0: usize, alive: Mask<W>, v: F32s<W>) {
    let column = &mut column[i0..i0 + W];
    let kept = alive.select(v, F32s::from_slice(column));
    column.copy_from_slice(&kept.0);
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

/// `warps::sin_cos_turn` in lanes.
#[inline(always)]
fn sin_cos_turn<const W: usize>(u: F32s<W>) -> (F32s<W>, F32s<W>) {
    let c = F32s::<W>::splat;
    let x = u * c(4.0);
    let q = (x + c(ROUND_MAGIC)) - c(ROUND_MAGIC);
    let (s, co) = sin_cos_quarter_lanes((x - q) * c(FRAC_PI_2));
    let swap = q.eq(c(1.0)) | q.eq(c(3.0));
    let (s, co) = (swap.select(co, s), swap.select(s, co));
    let s = (q.eq(c(2.0)) | q.eq(c(3.0))).select(-s, s);
    let co = (q.eq(c(1.0)) | q.eq(c(2.0))).select(-co, co);
    (s, co)
}

/// `x.clamp(0.0, 1.0)`, NaN kept as `f32::clamp` keeps it.
#[inline(always)]
fn clamp01<const W: usize>(x: F32s<W>) -> F32s<W> {
    let (zero, one) = (F32s::splat(0.0), F32s::splat(1.0));
    let x = x.lt(zero).select(zero, x);
    x.gt(one).select(one, x)
}

/// `math::luminance` in lanes.
#[inline(always)]
fn luminance<const W: usize>(c: V3<W>) -> F32s<W> {
    F32s::splat(0.2126) * c.x + F32s::splat(0.7152) * c.y + F32s::splat(0.0722) * c.z
}

/// `microfacet::schlick` in lanes.
#[inline(always)]
fn schlick<const W: usize>(f0: V3<W>, cos_theta: F32s<W>) -> V3<W> {
    let m = clamp01(F32s::splat(1.0) - cos_theta);
    let m5 = m * m * m * m * m;
    f0.add(V3::splat(1.0).sub(f0).scale(m5))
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
    let (s, c) = sin_cos_quarter_lanes(F32s::splat(FRAC_PI_4) * ratio);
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

/// The point with barycentrics (b0, b1, b2) on triangle `v`, and its error bound: the sum of
/// the weighted vertices' magnitudes times `gamma_n` (the scalar code's `gamma(n) * (..)`).
#[inline(always)]
fn barycentric_point<const W: usize>(
    v: &[V3<W>; 3],
    b0: F32s<W>,
    b1: F32s<W>,
    b2: F32s<W>,
    gamma_n: f32,
) -> (V3<W>, V3<W>) {
    let (w0, w1, w2) = (v[0].scale(b0), v[1].scale(b1), v[2].scale(b2));
    let p = w0.add(w1).add(w2);
    let error = w0
        .abs()
        .add(w1.abs())
        .add(w2.abs())
        .scale(F32s::splat(gamma_n));
    (p, error)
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
    let (lp, lp_error) = barycentric_point(&t.v, b0, b1, b2, gamma(6));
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

/// Puts lanes `take` of environment samples into `light`: direction `wi`, `radiance`, density
/// `pdf` (the pick's probability included), not delta, the shadow ray from `origin` along `wi`
/// without end (`Environment::sample_li`).
#[inline(always)]
fn take_environment<const W: usize>(
    light: &mut LightLanes<W>,
    take: Mask<W>,
    wi: V3<W>,
    radiance: V3<W>,
    pdf: F32s<W>,
    origin: V3<W>,
) {
    light.wi = V3::select(take, wi, light.wi);
    light.radiance = V3::select(take, radiance, light.radiance);
    light.pdf = take.select(pdf, light.pdf);
    light.delta = light.delta.and_not(take);
    light.origin = V3::select(take, origin, light.origin);
    light.dir = V3::select(take, wi, light.dir);
    light.tmax = take.select(F32s::splat(f32::INFINITY), light.tmax);
    light.has = light.has | take;
}

/// The surface point of each lane, as `geometry::SurfacePoint` holds it.
struct SurfaceLanes3<const W: usize> {
    p: V3<W>,
    p_error: V3<W>,
    n_geom: V3<W>,
    n_shading: V3<W>,
}

/// `geometry::triangle_surface` in lanes.
#[inline(always)]
fn triangle_surface<const W: usize>(
    v: &[V3<W>; 3],
    n: Option<&[V3<W>; 3]>,
    b1: F32s<W>,
    b2: F32s<W>,
) -> SurfaceLanes3<W> {
    let b0 = F32s::splat(1.0) - b1 - b2;
    let (p, p_error) = barycentric_point(v, b0, b1, b2, gamma(7));
    let n_geom = v[1].sub(v[0]).cross(v[2].sub(v[0])).normalize_or_zero();
    let Some(n) = n else {
        return SurfaceLanes3 {
            p,
            p_error,
            n_geom,
            n_shading: n_geom,
        };
    };
    let n_shading = n[0]
        .scale(b0)
        .add(n[1].scale(b1))
        .add(n[2].scale(b2))
        .normalize_or_zero();
    let degenerate = !n_shading.nonzero();
    let against = n_shading.dot(n_geom).lt(F32s::splat(0.0));
    let n_shading = V3::select(
        degenerate,
        n_geom,
        V3::select(against, n_shading.neg(), n_shading),
    );
    SurfaceLanes3 {
        p,
        p_error,
        n_geom,
        n_shading,
    }
}

/// The material parameters of W lanes: `albedo` for both lane BSDFs, the rest for
/// metallic-roughness (alphas already clamped, as `Microfacet` stores them).
#[derive(Clone, Copy)]
pub struct MaterialLanes<const W: usize> {
    albedo: V3<W>,
    metalness: F32s<W>,
    alpha_x: F32s<W>,
    alpha_y: F32s<W>,
}

/// A BSDF sample of each lane, as `BsdfSample` holds it; `ok`: the scalar `sample` gave one.
pub struct SampleLanes<const W: usize> {
    wi: V3<W>,
    weight: V3<W>,
    pdf: F32s<W>,
    ok: Mask<W>,
}

/// A material kind the lanes can shade: its scalar BSDF's `eval`, `pdf` and `sample` written in
/// lanes with the same operations (reflection only, no delta lobes, eta 1).
pub trait LaneBsdf: FromHit {
    /// Whether `sample_lanes` reads its lobe number (a kind with one lobe does not, and the
    /// number's pair is then not computed).
    const PICKS_LOBE: bool;
    /// Whether every material of this kind in `scene` can be shaded in lanes.
    fn in_lanes(scene: &Scene) -> bool;
    /// Lane `l` takes the parameters of `bsdf`.
    fn set<const W: usize>(m: &mut MaterialLanes<W>, l: usize, bsdf: &Self);
    /// `Bsdf::eval` (without the cosine).
    fn eval_lanes<const W: usize>(m: &MaterialLanes<W>, wo: V3<W>, wi: V3<W>) -> V3<W>;
    /// `Bsdf::pdf`.
    fn pdf_lanes<const W: usize>(m: &MaterialLanes<W>, wo: V3<W>, wi: V3<W>) -> F32s<W>;
    /// `Bsdf::sample`, numbers `u_lobe`, (u, v).
    fn sample_lanes<const W: usize>(
        m: &MaterialLanes<W>,
        wo: V3<W>,
        u_lobe: F32s<W>,
        u: F32s<W>,
        v: F32s<W>,
    ) -> SampleLanes<W>;
}

impl LaneBsdf for DiffuseBsdf {
    const PICKS_LOBE: bool = false;

    fn in_lanes(_: &Scene) -> bool {
        true
    }

    #[inline(always)]
    fn set<const W: usize>(m: &mut MaterialLanes<W>, l: usize, bsdf: &Self) {
        m.albedo.set(l, bsdf.albedo);
    }

    #[inline(always)]
    fn eval_lanes<const W: usize>(m: &MaterialLanes<W>, wo: V3<W>, wi: V3<W>) -> V3<W> {
        let zero = F32s::splat(0.0);
        let lit_side = wo.z.gt(zero) & wi.z.gt(zero);
        V3::select(lit_side, m.albedo.scale(F32s::splat(FRAC_1_PI)), V3::zero())
    }

    #[inline(always)]
    fn pdf_lanes<const W: usize>(_: &MaterialLanes<W>, wo: V3<W>, wi: V3<W>) -> F32s<W> {
        let zero = F32s::splat(0.0);
        wo.z.gt(zero)
            .select(wi.z.max(zero) * F32s::splat(FRAC_1_PI), zero)
    }

    #[inline(always)]
    fn sample_lanes<const W: usize>(
        m: &MaterialLanes<W>,
        wo: V3<W>,
        _: F32s<W>,
        u: F32s<W>,
        v: F32s<W>,
    ) -> SampleLanes<W> {
        let zero = F32s::splat(0.0);
        let wi = sample_cosine_hemisphere(u, v);
        let pdf = wi.z.max(zero) * F32s::splat(FRAC_1_PI);
        SampleLanes {
            wi,
            weight: m.albedo,
            pdf,
            ok: !wo.z.le(zero) & pdf.gt(zero),
        }
    }
}

/// The GGX half of `Microfacet` in lanes.
impl<const W: usize> MaterialLanes<W> {
    /// `Microfacet::d` (GGX).
    #[inline(always)]
    fn d(&self, h: V3<W>) -> F32s<W> {
        let (zero, one) = (F32s::splat(0.0), F32s::splat(1.0));
        let (sx, sy) = (h.x / self.alpha_x, h.y / self.alpha_y);
        let norm = F32s::splat(PI) * self.alpha_x * self.alpha_y;
        let d = sx * sx + sy * sy + h.z * h.z;
        h.z.le(zero).select(zero, one / (norm * d * d))
    }

    /// `Microfacet::lambda` (GGX).
    #[inline(always)]
    fn lambda(&self, w: V3<W>) -> F32s<W> {
        let one = F32s::splat(1.0);
        let c2 = w.z * w.z;
        let (x, y) = (w.x * self.alpha_x, w.y * self.alpha_y);
        let t2 = (x * x + y * y) / c2;
        let l = ((one + t2).sqrt() - one) * F32s::splat(0.5);
        c2.le(F32s::splat(0.0))
            .select(F32s::splat(f32::INFINITY), l)
    }

    /// `MetallicRoughness::f0`.
    #[inline(always)]
    fn f0(&self) -> V3<W> {
        let s = self.metalness;
        V3::splat(0.04)
            .scale(F32s::splat(1.0) - s)
            .add(self.albedo.scale(s))
    }

    /// `MetallicRoughness::specular_probability`.
    #[inline(always)]
    fn specular_probability(&self, wo: V3<W>) -> F32s<W> {
        let one = F32s::splat(1.0);
        let f = schlick(self.f0(), wo.z);
        let ws = luminance(f);
        let wd = luminance(V3::splat(1.0).sub(f).mul(self.albedo)) * (one - self.metalness);
        let sum = ws + wd;
        sum.gt(F32s::splat(0.0)).select(ws / sum, one)
    }

    /// `Microfacet::reflection_half_vector`, and where it is Some.
    #[inline(always)]
    fn half_vector(wo: V3<W>, wi: V3<W>) -> (V3<W>, Mask<W>) {
        let zero = F32s::splat(0.0);
        let below = wo.z.le(zero) | wi.z.le(zero);
        let h = wo.add(wi).normalize_or_zero();
        (h, !below & h.nonzero())
    }
}

impl LaneBsdf for MetallicRoughness {
    const PICKS_LOBE: bool = true;

    /// GGX only: the Beckmann alternative stays with the scalar code.
    fn in_lanes(scene: &Scene) -> bool {
        scene.materials.iter().all(|m| match m {
            Material::MetallicRoughness(mr) => mr.microfacet.distribution == Distribution::Ggx,
            _ => true,
        })
    }

    #[inline(always)]
    fn set<const W: usize>(m: &mut MaterialLanes<W>, l: usize, bsdf: &Self) {
        m.albedo.set(l, bsdf.albedo);
        m.metalness.0[l] = bsdf.metalness;
        m.alpha_x.0[l] = bsdf.microfacet.alpha_x;
        m.alpha_y.0[l] = bsdf.microfacet.alpha_y;
    }

    #[inline(always)]
    fn eval_lanes<const W: usize>(m: &MaterialLanes<W>, wo: V3<W>, wi: V3<W>) -> V3<W> {
        let one = F32s::splat(1.0);
        let (h, valid) = MaterialLanes::half_vector(wo, wi);
        let f0 = m.f0();
        let f = schlick(f0, wo.dot(h));
        // `Microfacet::reflection`.
        let g2 = one / (one + m.lambda(wo) + m.lambda(wi));
        let lobe = m.d(h) * g2 / (F32s::splat(4.0) * wo.z * wi.z);
        let spec = f.scale(lobe);
        let diffuse_fresnel = V3::splat(1.0)
            .sub(schlick(f0, wo.z))
            .mul(V3::splat(1.0).sub(schlick(f0, wi.z)));
        let diff = diffuse_fresnel
            .mul(m.albedo)
            .scale((one - m.metalness) * F32s::splat(FRAC_1_PI));
        V3::select(valid, spec.add(diff), V3::zero())
    }

    #[inline(always)]
    fn pdf_lanes<const W: usize>(m: &MaterialLanes<W>, wo: V3<W>, wi: V3<W>) -> F32s<W> {
        let (zero, one) = (F32s::splat(0.0), F32s::splat(1.0));
        let (h, valid) = MaterialLanes::half_vector(wo, wi);
        let p_spec = m.specular_probability(wo);
        // `Microfacet::reflection_pdf`.
        let g1 = one / (one + m.lambda(wo));
        let spec = g1 * m.d(h) / (F32s::splat(4.0) * wo.z);
        let cosine = wi.z.max(zero) * F32s::splat(FRAC_1_PI);
        valid.select(p_spec * spec + (one - p_spec) * cosine, zero)
    }

    #[inline(always)]
    fn sample_lanes<const W: usize>(
        m: &MaterialLanes<W>,
        wo: V3<W>,
        u_lobe: F32s<W>,
        u: F32s<W>,
        v: F32s<W>,
    ) -> SampleLanes<W> {
        let (zero, one) = (F32s::splat(0.0), F32s::splat(1.0));
        let specular = u_lobe.lt(m.specular_probability(wo));
        // `Microfacet::sample_visible_normal` (GGX), then `reflect`.
        let wo_std = V3 {
            x: wo.x * m.alpha_x,
            y: wo.y * m.alpha_y,
            z: wo.z,
        }
        .normalize();
        let (s, c) = sin_cos_turn(u);
        let z = (one - v) * (one + wo_std.z) - wo_std.z;
        let sin_theta = clamp01(one - z * z).sqrt();
        let h_std = V3 {
            x: sin_theta * c,
            y: sin_theta * s,
            z,
        }
        .add(wo_std);
        let h = V3 {
            x: h_std.x * m.alpha_x,
            y: h_std.y * m.alpha_y,
            z: h_std.z.max(zero),
        }
        .normalize_or_zero();
        let reflected = h.scale(F32s::splat(2.0) * wo.dot(h)).sub(wo);
        let wi = V3::select(specular, reflected, sample_cosine_hemisphere(u, v));
        let sampled = !wo.z.le(zero) & (!specular | h.nonzero());
        // `materials::reflection_sample`.
        let pdf = Self::pdf_lanes(m, wo, wi);
        let weight = Self::eval_lanes(m, wo, wi).scale(wi.z / pdf);
        SampleLanes {
            wi,
            weight,
            pdf,
            ok: sampled & !wi.z.le(zero) & pdf.gt(zero) & pdf.finite(),
        }
    }
}

/// The kernel of the group of kind `B` (see the module header).
pub struct SurfaceLanes<'a, 'w, B> {
    pub g: Group<'a, 'w>,
    pub kind: PhantomData<B>,
}

impl<B: LaneBsdf> Kernel for SurfaceLanes<'_, '_, B> {
    type Output = ();

    #[inline(always)]
    fn run<const W: usize>(mut self) {
        debug_assert!(self.g.depth < self.g.plan.max_depth);
        let (scene, plan, idx) = (self.g.scene, self.g.plan, self.g.idx);
        let stream = bounce_stream(self.g.depth);
        // Shading reads the keys and never writes them.
        let keys: &[u64] = std::mem::take::<&mut [u64]>(&mut self.g.paths.key);
        // The environment samples are fetched chunk by chunk ahead of the shading.
        let (first, second) = (span(idx, 0, W), span(idx, W, W));
        let mut ahead = EnvPipeline::start(scene, plan, stream, first, second, keys);
        for k in 0..idx.len().div_ceil(W) {
            ahead.advance(scene, plan, stream, span(idx, (k + 2) * W, W), keys);
            self.prefetch_triangles(span(idx, (k + 1) * W, W));
            self.chunk::<W>(span(idx, k * W, W), keys);
        }
    }
}

impl<B: LaneBsdf> SurfaceLanes<'_, '_, B> {
    /// The vertices, vertex normals (none in a flat scene) and barycentrics of each lane's hit
    /// where it is one of the scene's own triangles (zero elsewhere), every lane's direction
    /// toward the ray's origin, and
    /// the mask of lanes whose surface point the triangle lanes do not give (spheres, instances).
    #[inline(always)]
    #[allow(clippy::type_complexity)]
    fn gather_triangles<const W: usize>(
        &self,
        chunk: &[u32],
        wo: &mut V3<W>,
    ) -> ([V3<W>; 3], Option<[V3<W>; 3]>, F32s<W>, F32s<W>, u32) {
        let scene = self.g.scene;
        let instanced = scene.accel.instances().is_some();
        let mut elsewhere = 0;
        let (paths, hits) = (&self.g.paths, &self.g.hits);
        // Lanes without one of the scene's triangles (and past the chunk) read zeros.
        let (mut pv, mut pn) = ([[&ZERO3; W]; 3], [[&ZERO3; W]; 3]);
        let (mut b1, mut b2) = (F32s::splat(0.0), F32s::splat(0.0));
        for (l, &i) in chunk.iter().enumerate() {
            let i = i as usize;
            wo.set(
                l,
                -Vec3A::new(paths.dir_x[i], paths.dir_y[i], paths.dir_z[i]),
            );
            let prim = hits.prim[i] as usize;
            if let Some(v) = scene.tri_verts.get(prim) {
                for k in 0..3 {
                    pv[k][l] = &v[k];
                }
                if let Some(n) = scene.tri_normals.get(prim) {
                    for k in 0..3 {
                        pn[k][l] = &n[k];
                    }
                }
                b1.0[l] = hits.b1[i];
                b2.0[l] = hits.b2[i];
            }
            let own_triangle =
                prim < scene.tri_verts.len() && (!instanced || hits.inst[i] == NO_INSTANCE);
            elsewhere |= (!own_triangle as u32) << l;
        }
        let tv = [
            V3::from_lanes(transpose_xyz(pv[0])),
            V3::from_lanes(transpose_xyz(pv[1])),
            V3::from_lanes(transpose_xyz(pv[2])),
        ];
        let tn = (!scene.tri_normals.is_empty()).then(|| {
            [
                V3::from_lanes(transpose_xyz(pn[0])),
                V3::from_lanes(transpose_xyz(pn[1])),
                V3::from_lanes(transpose_xyz(pn[2])),
            ]
        });
        (tv, tn, b1, b2, elsewhere)
    }

    /// Asks for the vertices, normals, emitter and material indices the next chunk's passes 0
    /// and 1 read (a big mesh's do not fit in the caches), a chunk ahead of their use.
    #[inline(always)]
    fn prefetch_triangles(&self, chunk: &[u32]) {
        let scene = self.g.scene;
        for &i in chunk {
            let prim = self.g.hits.prim[i as usize] as usize;
            if let Some(v) = scene.tri_verts.get(prim) {
                // 48 bytes each: the first and last vertex cover the lines they span.
                crate::simd::prefetch(&v[0]);
                crate::simd::prefetch(&v[2]);
            }
            if let Some(n) = scene.tri_normals.get(prim) {
                crate::simd::prefetch(&n[0]);
                crate::simd::prefetch(&n[2]);
            }
            // Pass 1 reads the primitive's emitter and material (4 bytes each per primitive:
            // a big mesh's miss the caches too).
            if let (Some(e), Some(m)) =
                (scene.prim_emitter.get(prim), scene.prim_material.get(prim))
            {
                crate::simd::prefetch(e);
                crate::simd::prefetch(m);
            }
        }
    }

    #[inline(always)]
    fn chunk<const W: usize>(&mut self, chunk: &[u32], keys: &[u64]) {
        let (scene, plan) = (self.g.scene, self.g.plan);
        let stream = bounce_stream(self.g.depth);
        let nee = plan.nee && (plan.light_strategy != LightStrategy::BsdfOnly || plan.delta_lights);
        let zero3 = V3::<W>::zero();
        let (mut wo, mut beta) = (zero3, zero3);
        let zero = F32s::<W>::splat(0.0);
        let mut material = MaterialLanes {
            albedo: zero3,
            metalness: zero,
            alpha_x: zero,
            alpha_y: zero,
        };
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
        // Lanes that picked the environment map, sampled in lanes after pass 1.
        let mut env_map = None;
        let mut env_lanes = 0u32;
        let mut env_pick_pmf = F32s::<W>::splat(0.0);
        let env_in_lanes = plan.env_sampling == EnvSampling::Alias
            && plan.light_strategy != LightStrategy::BsdfOnly;
        // Lanes that picked a constant environment (uniform directions), sampled in lanes
        // after pass 1.
        let mut constant_env = Vec3A::ZERO;
        let mut constant_lanes = 0u32;
        let mut constant_pick_pmf = F32s::<W>::splat(0.0);

        // Pass 0: the surface points (`Scene::surface`), in lanes where the hit is one of the
        // scene's own triangles, and the side each path arrives on.
        let (tv, tn, b1, b2, mut elsewhere) = self.gather_triangles::<W>(chunk, &mut wo);
        let sp = triangle_surface(&tv, tn.as_ref(), b1, b2);
        let (mut p_raw, mut p_err_raw, mut ng_raw, mut ns_raw) =
            (sp.p, sp.p_error, sp.n_geom, sp.n_shading);
        while elsewhere != 0 {
            let l = elsewhere.trailing_zeros() as usize;
            elsewhere &= elsewhere - 1;
            let i = chunk[l] as usize;
            let paths = &self.g.paths;
            let origin = Vec3A::new(paths.origin_x[i], paths.origin_y[i], paths.origin_z[i]);
            let s = scene.surface(&self.g.hits.at(i), origin, -wo.get(l));
            p_raw.set(l, s.p);
            p_err_raw.set(l, s.p_error);
            ng_raw.set(l, s.n_geom);
            ns_raw.set(l, s.n_shading);
        }
        let front = F32s::splat(0.0).le(ng_raw.dot(wo));
        let flip = front.select(F32s::splat(1.0), F32s::splat(-1.0));
        let (p, p_error) = (p_raw, p_err_raw);
        let n_geom = ng_raw.scale(flip);
        let n_shading = ns_raw.scale(flip);

        // The light and BSDF numbers of the chunk's paths, W at a time (a short chunk repeats
        // its last key).
        let chunk_keys: [u64; W] =
            std::array::from_fn(|l| keys[chunk[l.min(chunk.len() - 1)] as usize]);
        let light_numbers = if nee {
            samples_lanes::<4, W>(&chunk_keys, stream, Dim::LIGHT_PICK)
        } else {
            [[0.0; W]; 4]
        };
        let picks = if nee {
            scene
                .lights
                .pick_lanes(F32s(light_numbers[0]), F32s(light_numbers[1]))
        } else {
            None
        };
        let (u_lobe, bu, bv) = if B::PICKS_LOBE {
            let [lobes, us, vs] = samples_lanes::<3, W>(&chunk_keys, stream, Dim::BSDF_LOBE);
            (F32s(lobes), F32s(us), F32s(vs))
        } else {
            let [us, vs] = samples_lanes::<2, W>(&chunk_keys, stream, Dim::BSDF_U);
            (F32s::splat(0.0), F32s(us), F32s(vs))
        };

        // Pass 1, one path at a time.
        for (l, &i) in chunk.iter().enumerate() {
            let i = i as usize;
            let path = PathState {
                key: keys[i],
                origin: Vec3A::new(
                    self.g.paths.origin_x[i],
                    self.g.paths.origin_y[i],
                    self.g.paths.origin_z[i],
                ),
                dir: -wo.get(l),
                beta: Vec3A::new(
                    self.g.paths.beta_r[i],
                    self.g.paths.beta_g[i],
                    self.g.paths.beta_b[i],
                ),
                eta_scale: self.g.paths.eta_scale[i],
                prev_pdf: self.g.paths.prev_pdf[i],
            };
            let hit = self.g.hits.at(i);
            let slot = self.g.paths.slot[i] as usize;
            add_emission(
                scene,
                plan,
                &path,
                &hit,
                ng_raw.get(l),
                &mut self.g.radiance[slot],
            );
            let front = front.lane(l);
            beta.set(l, path.beta);
            let m = &scene.materials[scene.prim_material[hit.prim as usize] as usize];
            B::set(&mut material, l, &B::from_hit(scene, m, &hit, front));
            let key = path.key;
            if nee {
                let [lu, lv] = [light_numbers[2][l], light_numbers[3][l]];
                if let Some((li, pick_pmf)) = picks.map(|(li, pmf)| (li[l] as usize, pmf.0[l])) {
                    match scene.light(li) {
                        LightRef::Area(
                            e @ Emitter {
                                shape: EmitterShape::Triangle(v),
                                ..
                            },
                        ) if plan.light_strategy != LightStrategy::BsdfOnly => {
                            for (lanes, &x) in tri.v.iter_mut().zip(v) {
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
                        LightRef::Environment(Environment::Constant(radiance))
                            if plan.light_strategy != LightStrategy::BsdfOnly =>
                        {
                            constant_env = *radiance;
                            constant_lanes |= 1 << l;
                            constant_pick_pmf.0[l] = pick_pmf;
                        }
                        LightRef::Environment(Environment::Map(m))
                            if env_in_lanes && m.samples_in_lanes() =>
                        {
                            env_map = Some(m);
                            env_lanes |= 1 << l;
                            env_pick_pmf.0[l] = pick_pmf;
                        }
                        _ => {
                            let at = Receiver {
                                p: p.get(l),
                                p_error: p_error.get(l),
                                n: n_geom.get(l),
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
        if let Some(map) = env_map {
            // `Environment::sample_li` in lanes.
            let [mut u_bin, mut u_keep] = samples_lanes::<2, W>(&chunk_keys, stream, Dim::ENV_BIN);
            let [mut lu, mut lv] = [light_numbers[2], light_numbers[3]];
            // The other lanes repeat the first environment lane's numbers: their own would read
            // bins and texels no prefetch asked for (a sky's table is too large for the caches).
            let first = env_lanes.trailing_zeros() as usize;
            for l in 0..W {
                if env_lanes >> l & 1 == 0 {
                    (u_bin[l], u_keep[l]) = (u_bin[first], u_keep[first]);
                    (lu[l], lv[l]) = (lu[first], lv[first]);
                }
            }
            let s = map.sample_lanes(F32s(u_bin), F32s(u_keep), F32s(lu), F32s(lv));
            let take = Mask::from_bitmask(env_lanes) & s.valid & s.pdf.gt(zero);
            let wi = V3::from_lanes(s.wi);
            let origin = offset_ray_origin(p, p_error, n_geom, wi);
            let radiance = V3::from_lanes(s.radiance);
            take_environment(&mut light, take, wi, radiance, env_pick_pmf * s.pdf, origin);
        }
        if constant_lanes != 0 {
            // `Environment::sample` of a constant: `warps::sample_uniform_sphere` in lanes.
            let (ux, uy) = (F32s(light_numbers[2]), F32s(light_numbers[3]));
            let z = one - F32s::splat(2.0) * ux;
            let r = (one - z * z).max(zero).sqrt();
            let (s, c) = sin_cos_turn(uy);
            let wi = V3 {
                x: r * c,
                y: r * s,
                z,
            };
            let take = Mask::from_bitmask(constant_lanes);
            let radiance = V3 {
                x: F32s::splat(constant_env.x),
                y: F32s::splat(constant_env.y),
                z: F32s::splat(constant_env.z),
            };
            let pdf = constant_pick_pmf * F32s::splat(UNIFORM_SPHERE_PDF);
            let origin = offset_ray_origin(p, p_error, n_geom, wi);
            take_environment(&mut light, take, wi, radiance, pdf, origin);
        }
        let wi_local = to_local(light.wi, fs, ft, n);
        let above = light.wi.dot(n_geom).gt(zero);
        let receivable = above & above.same_as(wi_local.z.gt(zero));
        let f = B::eval_lanes(&material, wo_local, wi_local).scale(wi_local.z.abs());
        let weight = if plan.light_strategy == LightStrategy::Mis {
            let bsdf_pdf = B::pdf_lanes(&material, wo_local, wi_local);
            (!light.delta).select(power_heuristic(light.pdf, bsdf_pdf), one)
        } else {
            one
        };
        let contribution = beta.mul(f).mul(light.radiance).scale(weight / light.pdf);
        let shadow =
            light.has & light.radiance.nonzero() & receivable & light.pdf.gt(zero) & f.nonzero();

        // `Bsdf::sample`, then `shade_surface`'s checks on the sampled direction.
        let s = B::sample_lanes(&material, wo_local, u_lobe, bu, bv);
        let wl = s.wi;
        let wi = fs.scale(wl.x).add(ft.scale(wl.y)).add(n.scale(wl.z));
        let same_side = wi.dot(n_geom).gt(zero).same_as(wl.z.gt(zero));
        let next =
            s.ok & same_side & wl.z.ne(zero) & s.weight.finite() & s.pdf.gt(zero) & wi.finite();
        let new_beta = beta.mul(s.weight);
        let pdf = s.pdf;
        let origin = offset_ray_origin(p, p_error, n_geom, wi);
        let alive = next & new_beta.x.max(new_beta.y).max(new_beta.z).gt(zero);

        // Pass 3, one path at a time; a chunk of W consecutive queue entries stores its
        // columns W at a time.
        let paths = &mut self.g.paths;
        let consecutive = chunk.len() == W && chunk[W - 1] as usize - chunk[0] as usize == W - 1;
        if consecutive {
            let i0 = chunk[0] as usize;
            store_alive(paths.origin_x, i0, alive, origin.x);
            store_alive(paths.origin_y, i0, alive, origin.y);
            store_alive(paths.origin_z, i0, alive, origin.z);
            store_alive(paths.dir_x, i0, alive, wi.x);
            store_alive(paths.dir_y, i0, alive, wi.y);
            store_alive(paths.dir_z, i0, alive, wi.z);
            store_alive(paths.beta_r, i0, alive, new_beta.x);
            store_alive(paths.beta_g, i0, alive, new_beta.y);
            store_alive(paths.beta_b, i0, alive, new_beta.z);
            store_alive(paths.prev_pdf, i0, alive, pdf);
            // (A reflection's eta is 1: eta_scale stays.)
        }
        let in_chunk = if chunk.len() >= 32 {
            u32::MAX
        } else {
            (1u32 << chunk.len()) - 1
        };
        let shadows = shadow.bitmask() & in_chunk;
        if shadows != 0 {
            let mut slot = [0u32; W];
            for (l, &i) in chunk.iter().enumerate() {
                slot[l] = paths.slot[i as usize];
            }
            let lanes = ShadowLanes {
                origin: [light.origin.x.0, light.origin.y.0, light.origin.z.0],
                dir: [light.dir.x.0, light.dir.y.0, light.dir.z.0],
                contribution: [contribution.x.0, contribution.y.0, contribution.z.0],
                tmax: light.tmax.0,
                slot,
            };
            self.g.shadows.push_lanes::<W>(shadows, &lanes);
        }
        for (l, &i) in chunk.iter().enumerate() {
            let i = i as usize;
            *self.g.failed += !next.lane(l) as u64;
            let alive = alive.lane(l);
            paths.alive[i] = alive;
            if alive && !consecutive {
                paths.origin_x[i] = origin.x.0[l];
                paths.origin_y[i] = origin.y.0[l];
                paths.origin_z[i] = origin.z.0[l];
                paths.dir_x[i] = wi.x.0[l];
                paths.dir_y[i] = wi.y.0[l];
                paths.dir_z[i] = wi.z.0[l];
                paths.beta_r[i] = new_beta.x.0[l];
                paths.beta_g[i] = new_beta.y.0[l];
                paths.beta_b[i] = new_beta.z.0[l];
                // A reflection's eta is 1 (`shade_surface` multiplies by eta^2).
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

    /// A lane BSDF's value, density and sample are the scalar one's bits, on directions above,
    /// below and along the surface, and on materials from black dielectric to white metal at
    /// alphas from the smallest to 1.
    fn lane_bsdf_matches_scalar<const W: usize>() {
        use crate::materials::microfacet::Microfacet;
        use crate::materials::Bsdf;
        let mut k = 11u64;
        let dir = |k: &mut u64| {
            let w = Vec3A::new(unit(k) - 0.5, unit(k) - 0.5, unit(k) - 0.3);
            match unit(k) {
                x if x < 0.05 => Vec3A::new(w.x, w.y, 0.0).normalize(),
                x if x < 0.1 => Vec3A::Z,
                _ => w.normalize(),
            }
        };
        for round in 0..2000 {
            let mr: [MetallicRoughness; W] = std::array::from_fn(|l| {
                let alpha = [1e-3, 0.01, 0.2, 0.5, 1.0][(round + l) % 5] * (0.5 + unit(&mut k));
                let mut m = MetallicRoughness::new(
                    Vec3A::new(unit(&mut k), unit(&mut k), unit(&mut k)),
                    0.0,
                    [0.0, 1.0, unit(&mut k)][(round / 5 + l) % 3],
                );
                m.microfacet = Microfacet::ggx(alpha);
                m.microfacet.alpha_y = (alpha * (0.5 + unit(&mut k))).max(1e-3);
                m
            });
            let zero3 = V3::<W>::zero();
            let zero = F32s::<W>::splat(0.0);
            let mut m = MaterialLanes {
                albedo: zero3,
                metalness: zero,
                alpha_x: zero,
                alpha_y: zero,
            };
            for (l, b) in mr.iter().enumerate() {
                <MetallicRoughness as LaneBsdf>::set(&mut m, l, b);
            }
            let wo_s: [Vec3A; W] = std::array::from_fn(|_| dir(&mut k));
            let wi_s: [Vec3A; W] = std::array::from_fn(|_| dir(&mut k));
            let (wo, wi) = (v3::<W>(|l| wo_s[l]), v3::<W>(|l| wi_s[l]));
            let u = F32s::<W>::from_fn(|_| unit(&mut k));
            let (uu, uv) = (
                F32s::<W>::from_fn(|_| unit(&mut k)),
                F32s::<W>::from_fn(|_| unit(&mut k)),
            );
            let f = MetallicRoughness::eval_lanes(&m, wo, wi);
            let pdf = MetallicRoughness::pdf_lanes(&m, wo, wi);
            let s = MetallicRoughness::sample_lanes(&m, wo, u, uu, uv);
            for l in 0..W {
                let b = &mr[l];
                let bits = |v: Vec3A| v.to_array().map(f32::to_bits);
                assert_eq!(
                    bits(f.get(l)),
                    bits(b.eval(wo_s[l], wi_s[l])),
                    "eval, {b:?}"
                );
                assert_eq!(pdf.0[l].to_bits(), b.pdf(wo_s[l], wi_s[l]).to_bits(), "pdf");
                let want = Bsdf::sample(b, wo_s[l], u.0[l], Vec2::new(uu.0[l], uv.0[l]));
                assert_eq!(s.ok.lane(l), want.is_some(), "sampled, {b:?} {}", wo_s[l]);
                if let Some(w) = want {
                    assert_eq!(bits(s.wi.get(l)), bits(w.wi), "wi");
                    assert_eq!(bits(s.weight.get(l)), bits(w.weight), "weight");
                    assert_eq!(s.pdf.0[l].to_bits(), w.pdf.to_bits(), "sample pdf");
                }
            }
            let t = F32s::<W>::from_fn(|_| unit(&mut k));
            let (ls, lc) = sin_cos_turn(t);
            for l in 0..W {
                let (ss, sc) = crate::sampling::warps::sin_cos_turn(t.0[l]);
                assert_eq!(
                    (ls.0[l].to_bits(), lc.0[l].to_bits()),
                    (ss.to_bits(), sc.to_bits())
                );
            }
        }
    }

    #[test]
    fn lane_metallic_roughness_matches_the_scalar_one() {
        crate::simd::at_widths!(lane_bsdf_matches_scalar; 4, 5);
    }

    #[test]
    fn lane_warps_match_the_scalar_ones() {
        crate::simd::at_widths!(lanes_match_scalar; 4, 5);
    }
}
