//! Four rays of a stream against one triangle or sphere, one ray per SSE lane: the watertight test
//! of `geometry::intersect_triangle_within` and the sphere test of `geometry::intersect_sphere`
//! with the same IEEE operations in the same order (glam's, where the scalar code calls glam), so
//! every lane's answer is the scalar test's bit for bit. Lanes where the triangle test would take
//! its rare paths (an edge function exactly 0, decided in f64; NaN anywhere, where `f32::max` and
//! `maxps` differ) are reported as `fallback` for the caller to run the scalar test on; the
//! sphere test has no such path (it uses no min/max, and comparisons with NaN fail alike).
//! Reads gathered rays (`Lanes`) and a primitive (triangle vertices or sphere); writes nothing.

#![cfg(target_arch = "x86_64")]

use super::stream::StreamRay;
use crate::math::gamma;
use glam::Vec3A;
use std::arch::x86_64::*;

/// Four rays in lanes: origins, shear matrices (`col[j][r]` = row r of column j) and, for the
/// sphere test, directions.
pub struct Lanes {
    origin: [__m128; 3],
    col: [[__m128; 3]; 3],
    dir: [__m128; 3],
}

/// The lanes' answers for one primitive.
pub struct LaneHits {
    /// Bit l: lane l hits inside its (0, tmax) (or (0, tmax] where its tie flag is set).
    pub hit: u32,
    /// Bit l: lane l needs the scalar test (its `hit` bit is clear).
    pub fallback: u32,
    pub t: [f32; 4],
    pub b1: [f32; 4],
    pub b2: [f32; 4],
}

/// Four lane-per-ray registers (x, y, z) of four vectors.
#[inline(always)]
unsafe fn transpose(v: [Vec3A; 4]) -> [__m128; 3] {
    let r = v.map(__m128::from);
    let (t0, t1) = (_mm_unpacklo_ps(r[0], r[1]), _mm_unpacklo_ps(r[2], r[3]));
    let (t2, t3) = (_mm_unpackhi_ps(r[0], r[1]), _mm_unpackhi_ps(r[2], r[3]));
    [
        _mm_movelh_ps(t0, t1),
        _mm_movehl_ps(t1, t0),
        _mm_movelh_ps(t2, t3),
    ]
}

/// The distance range of each lane: (0, tmax[l]), or (0, tmax[l]] where `tie[l]`.
struct Range {
    tmax: __m128,
    tie: __m128,
}

impl Range {
    #[inline(always)]
    unsafe fn new(tmax: [f32; 4], tie: [bool; 4]) -> Range {
        let m = |b: bool| -(b as i32);
        Range {
            tmax: _mm_loadu_ps(tmax.as_ptr()),
            tie: _mm_castsi128_ps(_mm_set_epi32(m(tie[3]), m(tie[2]), m(tie[1]), m(tie[0]))),
        }
    }

    /// The lanes whose `t` lies in the range.
    #[inline(always)]
    unsafe fn holds(&self, t: __m128) -> __m128 {
        let inside = _mm_or_ps(
            _mm_cmplt_ps(t, self.tmax),
            _mm_and_ps(self.tie, _mm_cmpeq_ps(t, self.tmax)),
        );
        _mm_and_ps(_mm_cmpgt_ps(t, _mm_setzero_ps()), inside)
    }
}

#[inline(always)]
unsafe fn to_array(x: __m128) -> [f32; 4] {
    let mut a = [0.0f32; 4];
    _mm_storeu_ps(a.as_mut_ptr(), x);
    a
}

impl Lanes {
    /// Rays `idx` of `rays` in lanes 0..4; their directions too where `with_directions` (the
    /// sphere test needs them, the triangle test does not).
    #[inline(always)]
    pub fn gather(rays: &[StreamRay], idx: [usize; 4], with_directions: bool) -> Lanes {
        let r = idx.map(|i| &rays[i].sheared);
        let m = r.map(|r| r.shear());
        // SAFETY: SSE is part of x86_64's baseline.
        unsafe {
            Lanes {
                origin: transpose(r.map(|r| r.origin)),
                col: [
                    transpose(m.map(|m| m.x_axis)),
                    transpose(m.map(|m| m.y_axis)),
                    transpose(m.map(|m| m.z_axis)),
                ],
                dir: if with_directions {
                    transpose(r.map(|r| r.dir))
                } else {
                    [_mm_setzero_ps(); 3]
                },
            }
        }
    }

    /// `geometry::intersect_sphere` of the sphere (center, radius) in every lane (gathered with
    /// directions), inside (0, tmax[l]) — (0, tmax[l]] where `tie[l]`, which
    /// the caller sets only with a finite tmax (the scalar side tests below `tmax.next_up()`).
    /// b1 and b2 of a hit are 0, as `Accel::slot_test` reports them for spheres.
    #[inline(always)]
    pub fn sphere(&self, center: Vec3A, radius: f32, tmax: [f32; 4], tie: [bool; 4]) -> LaneHits {
        // SAFETY: SSE is part of x86_64's baseline.
        unsafe {
            let zero = _mm_setzero_ps();
            let sign = _mm_set1_ps(-0.0);
            let (add, sub, mul, div) = (
                |a, b| _mm_add_ps(a, b),
                |a, b| _mm_sub_ps(a, b),
                |a, b| _mm_mul_ps(a, b),
                |a, b| _mm_div_ps(a, b),
            );
            let select = |m, a, b| _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b));
            let splat = _mm_set1_ps;
            // glam's `Vec3A::dot`: (x x' + y y') + z z'.
            let dot = |a: [__m128; 3], b: [__m128; 3]| {
                add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
            };
            let len = _mm_sqrt_ps(dot(self.dir, self.dir));
            let d = self.dir.map(|x| div(x, len));
            let f = [0, 1, 2].map(|j| sub(self.origin[j], splat(center[j])));
            let b = dot(f, d);
            let perp = [0, 1, 2].map(|j| sub(f[j], mul(d[j], b)));
            let r2 = splat(radius * radius);
            let disc = sub(r2, dot(perp, perp));
            let not_negative = _mm_cmpnlt_ps(disc, zero);
            let c = sub(dot(f, f), r2);
            let root = _mm_sqrt_ps(disc);
            let root_with_b_sign = _mm_or_ps(_mm_andnot_ps(sign, root), _mm_and_ps(sign, b));
            let q = sub(_mm_xor_ps(b, sign), root_with_b_sign);
            let t0 = select(_mm_cmpneq_ps(q, zero), div(c, q), zero);
            let swap = _mm_cmpgt_ps(t0, q);
            let (near, far) = (select(swap, q, t0), select(swap, t0, q));
            let guard = splat(1e-5 * radius);
            let range = Range::new(tmax, tie);
            let accept = |t, tp| _mm_and_ps(_mm_cmpgt_ps(t, guard), range.holds(tp));
            let (tp_near, tp_far) = (div(near, len), div(far, len));
            let (hit_near, hit_far) = (accept(near, tp_near), accept(far, tp_far));
            let hit = _mm_and_ps(not_negative, _mm_or_ps(hit_near, hit_far));
            LaneHits {
                hit: _mm_movemask_ps(hit) as u32,
                fallback: 0,
                t: to_array(select(hit_near, tp_near, tp_far)),
                b1: [0.0; 4],
                b2: [0.0; 4],
            }
        }
    }

    /// The watertight test of triangle `v` in every lane, inside (0, tmax[l]) — (0, tmax[l]]
    /// where `tie[l]`.
    #[inline(always)]
    pub fn triangle(&self, v: &[Vec3A; 3], tmax: [f32; 4], tie: [bool; 4]) -> LaneHits {
        // SAFETY: SSE is part of x86_64's baseline.
        unsafe {
            let zero = _mm_setzero_ps();
            let sign = _mm_set1_ps(-0.0);
            let abs = |x| _mm_andnot_ps(sign, x);
            let max = |a, b| _mm_max_ps(a, b);
            let (add, sub, mul) = (
                |a, b| _mm_add_ps(a, b),
                |a, b| _mm_sub_ps(a, b),
                |a, b| _mm_mul_ps(a, b),
            );
            let splat = _mm_set1_ps;
            // `ShearedRay::to_sheared`: shear * (p - origin), glam's column order of sums.
            let sheared = |p: Vec3A| {
                let d = [0, 1, 2].map(|j| sub(splat(p[j]), self.origin[j]));
                [0, 1, 2].map(|r| {
                    add(
                        add(mul(self.col[0][r], d[0]), mul(self.col[1][r], d[1])),
                        mul(self.col[2][r], d[2]),
                    )
                })
            };
            let [ax, ay, az] = sheared(v[0]);
            let [bx, by, bz] = sheared(v[1]);
            let [cx, cy, cz] = sheared(v[2]);
            let u = sub(mul(cx, by), mul(cy, bx));
            let vv = sub(mul(ax, cy), mul(ay, cx));
            let w = sub(mul(bx, ay), mul(by, ax));
            let or = |a, b| _mm_or_ps(a, b);
            let any_zero = or(
                or(_mm_cmpeq_ps(u, zero), _mm_cmpeq_ps(vv, zero)),
                _mm_cmpeq_ps(w, zero),
            );
            let nan = |a, b| _mm_cmpunord_ps(a, b);
            let any_nan = or(
                or(or(nan(ax, ay), nan(az, bx)), or(nan(by, bz), nan(cx, cy))),
                or(nan(cz, u), nan(vv, w)),
            );
            let fallback = or(any_zero, any_nan);
            let any_neg = or(
                or(_mm_cmplt_ps(u, zero), _mm_cmplt_ps(vv, zero)),
                _mm_cmplt_ps(w, zero),
            );
            let any_pos = or(
                or(_mm_cmpgt_ps(u, zero), _mm_cmpgt_ps(vv, zero)),
                _mm_cmpgt_ps(w, zero),
            );
            let det = add(add(u, vv), w);
            let t_scaled = add(add(mul(u, az), mul(vv, bz)), mul(w, cz));
            let inv_det = _mm_div_ps(splat(1.0), det);
            let t = mul(t_scaled, inv_det);
            let range = Range::new(tmax, tie);
            let in_range = range.holds(t);
            // The conservative bound on t's error, as in the scalar test (no NaN here: those
            // lanes fell back).
            let max_zt = max(max(abs(az), abs(bz)), abs(cz));
            let max_xt = max(max(abs(ax), abs(bx)), abs(cx));
            let max_yt = max(max(abs(ay), abs(by)), abs(cy));
            let delta_z = mul(splat(gamma(3)), max_zt);
            let delta_x = mul(splat(gamma(5)), add(max_xt, max_zt));
            let delta_y = mul(splat(gamma(5)), add(max_yt, max_zt));
            let delta_e = mul(
                splat(2.0),
                add(
                    add(
                        mul(mul(splat(gamma(2)), max_xt), max_yt),
                        mul(delta_y, max_xt),
                    ),
                    mul(delta_x, max_yt),
                ),
            );
            let max_e = max(max(abs(u), abs(vv)), abs(w));
            let delta_t = mul(
                mul(
                    splat(3.0),
                    add(
                        add(
                            mul(mul(splat(gamma(3)), max_e), max_zt),
                            mul(delta_e, max_zt),
                        ),
                        mul(delta_z, max_e),
                    ),
                ),
                abs(inv_det),
            );
            let accept = _mm_andnot_ps(
                or(_mm_and_ps(any_neg, any_pos), _mm_cmpeq_ps(det, zero)),
                _mm_and_ps(in_range, _mm_cmpgt_ps(t, delta_t)),
            );
            let fallback_bits = _mm_movemask_ps(fallback) as u32;
            LaneHits {
                hit: _mm_movemask_ps(accept) as u32 & !fallback_bits,
                fallback: fallback_bits,
                t: to_array(t),
                b1: to_array(mul(vv, inv_det)),
                b2: to_array(mul(w, inv_det)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{intersect_sphere, intersect_triangle_within};

    /// The lanes' ranges for case `k`, from the scalar hit distances `exact`: infinity, the hit
    /// distance itself without and with the tie flag, or half of it (0.5 without a hit).
    fn ranges(k: usize, exact: [Option<f32>; 4]) -> ([f32; 4], [bool; 4]) {
        let (mut tmax, mut tie) = ([f32::INFINITY; 4], [false; 4]);
        for l in 0..4 {
            match (k % 4, exact[l]) {
                (1, Some(t)) => tmax[l] = t,
                (2, Some(t)) => (tmax[l], tie[l]) = (t, true),
                (3, t) => tmax[l] = t.map_or(0.5, |t| t * 0.5),
                _ => {}
            }
        }
        (tmax, tie)
    }

    /// Every lane agrees with the scalar sphere test, bit for bit: rays through the centre, grazing
    /// the silhouette, from inside, from far away, short and long directions, tie tmax.
    #[test]
    fn lanes_match_the_scalar_sphere_test() {
        let mut next = crate::bvh::test_numbers(1);
        let (mut hits, mut checked) = (0, 0);
        for k in 0..4000 {
            let scale = [1.0, 1e-3, 1e4][k % 3];
            let center = Vec3A::new(next(), next(), next()) * scale;
            let radius = (0.05 + next().abs()) * scale;
            let rays: Vec<StreamRay> = (0..4)
                .map(|l| {
                    let o = match (k + l) % 7 {
                        0 => center + Vec3A::new(next(), next(), next()) * 0.3 * radius,
                        _ => Vec3A::new(next(), next(), next()) * 5.0 * scale,
                    };
                    let u = Vec3A::new(next(), next(), next()).normalize_or(Vec3A::X);
                    let target = match (k + l) % 4 {
                        0 => center,
                        1 => center + u * radius, // the silhouette and around it
                        2 => center + u * radius * 1.0001,
                        _ => center + u * radius * 0.5,
                    };
                    let d = (target - o) * [1.0, 1e-3, 7.0][(k + l) % 3];
                    StreamRay::new(o, d, f32::INFINITY)
                })
                .collect();
            let scalar = |l: usize, tmax: f32| {
                let r = &rays[l].sheared;
                intersect_sphere(r.origin, r.dir, center, radius, 0.0, tmax)
            };
            let exact = [0, 1, 2, 3].map(|l| scalar(l, f32::INFINITY));
            let (tmax, tie) = ranges(k, exact);
            let lanes = Lanes::gather(&rays, [0, 1, 2, 3], true);
            let got = lanes.sphere(center, radius, tmax, tie);
            assert_eq!(got.fallback, 0);
            for l in 0..4 {
                let bound = if tie[l] { tmax[l].next_up() } else { tmax[l] };
                let want = scalar(l, bound);
                checked += 1;
                let hit = got.hit >> l & 1 != 0;
                assert_eq!(
                    hit,
                    want.is_some(),
                    "case {k} lane {l}: {want:?} {:?}",
                    rays[l]
                );
                if let Some(t) = want {
                    hits += 1;
                    assert_eq!(got.t[l].to_bits(), t.to_bits(), "case {k} lane {l}");
                }
            }
        }
        assert!(
            hits > 4000 && hits < checked - 2000,
            "{hits} hits of {checked}"
        );
    }

    /// Every lane agrees with the scalar test, bit for bit, on rays aimed at vertices, edges and
    /// interiors, grazing and parallel rays, tiny and huge triangles, finite and tie tmax.
    #[test]
    fn lanes_match_the_scalar_triangle_test() {
        let mut next = crate::bvh::test_numbers(2);
        let (mut hits, mut fallbacks, mut checked) = (0, 0, 0);
        for k in 0..4000 {
            let scale = [1.0, 1e-3, 1e4][k % 3];
            let v = [0, 1, 2].map(|_| Vec3A::new(next(), next(), next()) * scale);
            let rays: Vec<StreamRay> = (0..4)
                .map(|l| {
                    let o = Vec3A::new(next(), next(), next()) * 3.0 * scale;
                    let target = match (k + l) % 5 {
                        0 => v[l % 3],
                        1 => (v[0] + v[1]) * 0.5,
                        2 => v[2] + (v[1] - v[2]) * 0.25,
                        3 => (v[0] + v[1] + v[2]) / 3.0,
                        _ => Vec3A::new(next(), next(), next()) * scale,
                    };
                    let mut d = target - o;
                    if (k + l) % 17 == 0 {
                        d = (v[1] - v[0]) * 2.0; // parallel to the triangle's plane
                    }
                    StreamRay::new(o, d, f32::INFINITY)
                })
                .collect();
            let lanes = Lanes::gather(&rays, [0, 1, 2, 3], false);
            let scalar = |l: usize, tmax: f32, tie: bool| {
                intersect_triangle_within(&rays[l].sheared, &v, 0.0, tmax, tie)
            };
            let exact: [Option<f32>; 4] =
                [0, 1, 2, 3].map(|l| scalar(l, f32::INFINITY, false).map(|h| h.t));
            let (tmax, tie) = ranges(k, exact);
            let got = lanes.triangle(&v, tmax, tie);
            for l in 0..4 {
                let want = scalar(l, tmax[l], tie[l]);
                checked += 1;
                if got.fallback >> l & 1 != 0 {
                    fallbacks += 1;
                    continue;
                }
                let hit = got.hit >> l & 1 != 0;
                assert_eq!(
                    hit,
                    want.is_some(),
                    "case {k} lane {l}: {want:?} {:?}",
                    rays[l]
                );
                if let Some(w) = want {
                    hits += 1;
                    let g = (got.t[l].to_bits(), got.b1[l].to_bits(), got.b2[l].to_bits());
                    assert_eq!(
                        g,
                        (w.t.to_bits(), w.b1.to_bits(), w.b2.to_bits()),
                        "case {k} lane {l}"
                    );
                }
            }
        }
        assert!(hits > 3000, "{hits} hits of {checked}");
        // Vertex-aimed rays make exact-zero edge functions: the fallback is exercised too.
        assert!(
            fallbacks > 100 && fallbacks < checked / 4,
            "{fallbacks} fallbacks"
        );
    }
}
