//! `W` rays of a stream against one triangle or sphere, one ray per lane, or one ray against W
//! triangles, one triangle per lane (`simd::F32s`, compiled
//! 4, 8 or 16 wide per `simd::Isa`): the watertight test of `geometry::intersect_triangle_within`
//! and the sphere test of `geometry::intersect_sphere` with the same IEEE operations in the same
//! order (glam's, where the scalar code calls glam), so every lane's answer is the scalar test's
//! bit for bit at every width. Lanes where the triangle test would take its rare paths (an edge
//! function exactly 0, decided in f64; NaN anywhere, where `f32::max` and `maxps` differ) are
//! reported as `fallback` for the caller to run the scalar test on; the sphere test has no such
//! path (it uses no min/max, and comparisons with NaN fail alike).
//! Reads gathered rays (`Lanes`) and a primitive (triangle vertices or sphere); writes nothing.

use super::stream::StreamRay;
use crate::geometry::ShearedRay;
use crate::math::gamma;
use crate::simd::lanes::transpose_xyz;
use crate::simd::{F32s, Mask};
use glam::Vec3A;

/// `W` rays in lanes: origins, shear matrices (`col[j][r]` = row r of column j) and, for the
/// sphere test, directions.
pub struct Lanes<const W: usize> {
    origin: [F32s<W>; 3],
    col: [[F32s<W>; 3]; 3],
    dir: [F32s<W>; 3],
}

/// The lanes' answers for one primitive.
pub struct LaneHits<const W: usize> {
    /// Bit l: lane l hits inside its (0, tmax) (or (0, tmax] where its tie flag is set).
    pub hit: u32,
    /// `hit` as lane flags.
    pub hit_lanes: Mask<W>,
    /// Bit l: lane l needs the scalar test (its `hit` bit is clear).
    pub fallback: u32,
    pub t: [f32; W],
    pub b1: [f32; W],
    pub b2: [f32; W],
}

/// The distance range of each lane: (0, tmax[l]), or (0, tmax[l]] where `tie[l]`.
struct Range<const W: usize> {
    tmax: F32s<W>,
    tie: Mask<W>,
}

impl<const W: usize> Range<W> {
    #[inline(always)]
    fn new(tmax: F32s<W>, tie: Mask<W>) -> Range<W> {
        Range { tmax, tie }
    }

    /// The lanes whose `t` lies in the range.
    #[inline(always)]
    fn holds(&self, t: F32s<W>) -> Mask<W> {
        let inside = t.lt(self.tmax) | (self.tie & t.eq(self.tmax));
        t.gt(F32s::splat(0.0)) & inside
    }
}

/// `p` in every lane.
#[inline(always)]
fn splat3<const W: usize>(p: Vec3A) -> [F32s<W>; 3] {
    [F32s::splat(p.x), F32s::splat(p.y), F32s::splat(p.z)]
}

/// glam's `Vec3A::dot`: (x x' + y y') + z z'.
#[inline(always)]
fn dot<const W: usize>(a: [F32s<W>; 3], b: [F32s<W>; 3]) -> F32s<W> {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

impl<const W: usize> Lanes<W> {
    /// Rays `idx` of `rays` in lanes 0..W; their directions too where `with_directions` (the
    /// sphere test needs them, the triangle test does not).
    #[inline(always)]
    pub fn gather(rays: &[StreamRay], idx: [usize; W], with_directions: bool) -> Lanes<W> {
        let first = &rays[idx[0]].sheared;
        let (mut origin, mut dir) = ([&first.origin; W], [&first.dir; W]);
        let mut axes = [[&first.shear().x_axis; W]; 3];
        for (l, &i) in idx.iter().enumerate() {
            let r = &rays[i].sheared;
            let m = r.shear();
            origin[l] = &r.origin;
            dir[l] = &r.dir;
            axes[0][l] = &m.x_axis;
            axes[1][l] = &m.y_axis;
            axes[2][l] = &m.z_axis;
        }
        Lanes {
            origin: transpose_xyz(origin),
            col: [
                transpose_xyz(axes[0]),
                transpose_xyz(axes[1]),
                transpose_xyz(axes[2]),
            ],
            dir: if with_directions {
                transpose_xyz(dir)
            } else {
                [F32s::splat(0.0); 3]
            },
        }
    }

    /// One ray in every lane (for its tests against W primitives at once).
    #[inline(always)]
    pub fn splat(ray: &ShearedRay) -> Lanes<W> {
        let m = ray.shear();
        Lanes {
            origin: splat3(ray.origin),
            col: [splat3(m.x_axis), splat3(m.y_axis), splat3(m.z_axis)],
            dir: splat3(ray.dir),
        }
    }

    /// `geometry::intersect_sphere` of the sphere (center, radius) in every lane (gathered with
    /// directions), inside (0, tmax[l]) — (0, tmax[l]] where `tie[l]`, which
    /// the caller sets only with a finite tmax (the scalar side tests below `tmax.next_up()`).
    /// b1 and b2 of a hit are 0, as `Accel::slot_test` reports them for spheres.
    #[inline(always)]
    pub fn sphere(&self, center: Vec3A, radius: f32, tmax: F32s<W>, tie: Mask<W>) -> LaneHits<W> {
        let splat = F32s::<W>::splat;
        let zero = splat(0.0);
        let len = dot(self.dir, self.dir).sqrt();
        let d = [self.dir[0] / len, self.dir[1] / len, self.dir[2] / len];
        let f = [
            self.origin[0] - splat(center[0]),
            self.origin[1] - splat(center[1]),
            self.origin[2] - splat(center[2]),
        ];
        let b = dot(f, d);
        let perp = [f[0] - d[0] * b, f[1] - d[1] * b, f[2] - d[2] * b];
        let r2 = splat(radius * radius);
        let disc = r2 - dot(perp, perp);
        let not_negative = disc.not_lt(zero);
        let c = dot(f, f) - r2;
        let root = disc.sqrt();
        let q = -b - root.with_sign_of(b);
        let t0 = q.ne(zero).select(c / q, zero);
        let swap = t0.gt(q);
        let (near, far) = (swap.select(q, t0), swap.select(t0, q));
        let guard = splat(1e-5 * radius);
        let range = Range::new(tmax, tie);
        let (tp_near, tp_far) = (near / len, far / len);
        let hit_near = near.gt(guard) & range.holds(tp_near);
        let hit_far = far.gt(guard) & range.holds(tp_far);
        let hit = not_negative & (hit_near | hit_far);
        LaneHits {
            hit: hit.bitmask(),
            hit_lanes: hit,
            fallback: 0,
            t: hit_near.select(tp_near, tp_far).to_array(),
            b1: [0.0; W],
            b2: [0.0; W],
        }
    }

    /// `ShearedRay::to_sheared` of `p` in every lane: shear * (p - origin), glam's column order
    /// of sums.
    #[inline(always)]
    fn sheared(&self, p: &[F32s<W>; 3]) -> [F32s<W>; 3] {
        let splat = F32s::<W>::splat;
        let d = [
            p[0] - self.origin[0],
            p[1] - self.origin[1],
            p[2] - self.origin[2],
        ];
        let mut out = [splat(0.0); 3];
        for (r, o) in out.iter_mut().enumerate() {
            *o = self.col[0][r] * d[0] + self.col[1][r] * d[1] + self.col[2][r] * d[2];
        }
        out
    }

    /// The watertight test of triangle `v` in every lane, inside (0, tmax[l]) — (0, tmax[l]]
    /// where `tie[l]`.
    #[cfg(test)]
    pub fn triangle(&self, v: &[Vec3A; 3], tmax: F32s<W>, tie: Mask<W>) -> LaneHits<W> {
        self.triangles(&[splat3(v[0]), splat3(v[1]), splat3(v[2])], tmax, tie)
    }

    /// The W rays (often one ray in every lane, `Lanes::splat`) against the W triangles of
    /// `v` (`v[k][axis]`: vertex k of lane l's triangle in lane l), lane by lane, as `triangle`.
    #[inline(always)]
    pub fn triangles(&self, v: &[[F32s<W>; 3]; 3], tmax: F32s<W>, tie: Mask<W>) -> LaneHits<W> {
        let splat = F32s::<W>::splat;
        let zero = splat(0.0);
        let [ax, ay, az] = self.sheared(&v[0]);
        let [bx, by, bz] = self.sheared(&v[1]);
        let [cx, cy, cz] = self.sheared(&v[2]);
        let u = cx * by - cy * bx;
        let vv = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let any_zero = u.eq(zero) | vv.eq(zero) | w.eq(zero);
        let any_nan = ax.unordered(ay)
            | az.unordered(bx)
            | by.unordered(bz)
            | cx.unordered(cy)
            | cz.unordered(u)
            | vv.unordered(w);
        let fallback = any_zero | any_nan;
        let any_neg = u.lt(zero) | vv.lt(zero) | w.lt(zero);
        let any_pos = u.gt(zero) | vv.gt(zero) | w.gt(zero);
        let det = u + vv + w;
        let t_scaled = u * az + vv * bz + w * cz;
        let inv_det = splat(1.0) / det;
        let t = t_scaled * inv_det;
        let range = Range::new(tmax, tie);
        let in_range = range.holds(t);
        // The conservative bound on t's error, as in the scalar test (no NaN here: those
        // lanes fell back).
        let max_zt = az.abs().max(bz.abs()).max(cz.abs());
        let max_xt = ax.abs().max(bx.abs()).max(cx.abs());
        let max_yt = ay.abs().max(by.abs()).max(cy.abs());
        let delta_z = splat(gamma(3)) * max_zt;
        let delta_x = splat(gamma(5)) * (max_xt + max_zt);
        let delta_y = splat(gamma(5)) * (max_yt + max_zt);
        let delta_e =
            splat(2.0) * (splat(gamma(2)) * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
        let max_e = u.abs().max(vv.abs()).max(w.abs());
        let delta_t = splat(3.0)
            * (splat(gamma(3)) * max_e * max_zt + delta_e * max_zt + delta_z * max_e)
            * inv_det.abs();
        let accept = (in_range & t.gt(delta_t)).and_not((any_neg & any_pos) | det.eq(zero));
        let hit_lanes = accept.and_not(fallback);
        LaneHits {
            hit: hit_lanes.bitmask(),
            hit_lanes,
            fallback: fallback.bitmask(),
            t: t.to_array(),
            b1: (vv * inv_det).to_array(),
            b2: (w * inv_det).to_array(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{intersect_sphere, intersect_triangle_within};

    /// The lanes' ranges for case `k`, from the scalar hit distances `exact`: infinity, the hit
    /// distance itself without and with the tie flag, or half of it (0.5 without a hit).
    fn ranges<const W: usize>(k: usize, exact: [Option<f32>; W]) -> ([f32; W], [bool; W]) {
        let (mut tmax, mut tie) = ([f32::INFINITY; W], [false; W]);
        for l in 0..W {
            match (k % 4, exact[l]) {
                (1, Some(t)) => tmax[l] = t,
                (2, Some(t)) => (tmax[l], tie[l]) = (t, true),
                (3, t) => tmax[l] = t.map_or(0.5, |t| t * 0.5),
                _ => {}
            }
        }
        (tmax, tie)
    }

    /// Every lane agrees with the scalar sphere test, bit for bit, at every width: rays through the
    /// centre, grazing the silhouette, from inside, from far away, short and long directions, tie
    /// tmax.
    #[test]
    fn lanes_match_the_scalar_sphere_test() {
        crate::simd::at_widths!(sphere_lanes; 4);
    }

    fn sphere_lanes<const W: usize>() {
        let mut next = crate::bvh::test_numbers(1);
        let (mut hits, mut checked) = (0, 0);
        for k in 0..16000 / W {
            let scale = [1.0, 1e-3, 1e4][k % 3];
            let center = Vec3A::new(next(), next(), next()) * scale;
            let radius = (0.05 + next().abs()) * scale;
            let rays: Vec<StreamRay> = (0..W)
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
            let exact: [_; W] = std::array::from_fn(|l| scalar(l, f32::INFINITY));
            let (tmax, tie) = ranges(k, exact);
            let lanes = Lanes::<W>::gather(&rays, std::array::from_fn(|l| l), true);
            let got = lanes.sphere(center, radius, F32s(tmax), Mask::from_bools(tie));
            assert_eq!(got.fallback, 0);
            for l in 0..W {
                let bound = if tie[l] { tmax[l].next_up() } else { tmax[l] };
                let want = scalar(l, bound);
                checked += 1;
                let hit = got.hit >> l & 1 != 0;
                assert_eq!(
                    hit,
                    want.is_some(),
                    "width {W} case {k} lane {l}: {want:?} {:?}",
                    rays[l]
                );
                if let Some(t) = want {
                    hits += 1;
                    assert_eq!(
                        got.t[l].to_bits(),
                        t.to_bits(),
                        "width {W} case {k} lane {l}"
                    );
                }
            }
        }
        assert!(
            hits > 4000 && hits < checked - 2000,
            "{hits} hits of {checked}"
        );
    }

    /// Every lane agrees with the scalar test, bit for bit, at every width, on rays aimed at
    /// vertices, edges and interiors, grazing and parallel rays, tiny and huge triangles, finite
    /// and tie tmax.
    #[test]
    fn lanes_match_the_scalar_triangle_test() {
        crate::simd::at_widths!(triangle_lanes; 4);
    }

    fn triangle_lanes<const W: usize>() {
        let mut next = crate::bvh::test_numbers(2);
        let (mut hits, mut fallbacks, mut checked) = (0, 0, 0);
        for k in 0..16000 / W {
            let scale = [1.0, 1e-3, 1e4][k % 3];
            let v = [0, 1, 2].map(|_| Vec3A::new(next(), next(), next()) * scale);
            let rays: Vec<StreamRay> = (0..W)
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
            let lanes = Lanes::<W>::gather(&rays, std::array::from_fn(|l| l), false);
            let scalar = |l: usize, tmax: f32, tie: bool| {
                intersect_triangle_within(&rays[l].sheared, &v, 0.0, tmax, tie)
            };
            let exact: [Option<f32>; W] =
                std::array::from_fn(|l| scalar(l, f32::INFINITY, false).map(|h| h.t));
            let (tmax, tie) = ranges(k, exact);
            let got = lanes.triangle(&v, F32s(tmax), Mask::from_bools(tie));
            for l in 0..W {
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
                    "width {W} case {k} lane {l}: {want:?} {:?}",
                    rays[l]
                );
                if let Some(w) = want {
                    hits += 1;
                    let g = (got.t[l].to_bits(), got.b1[l].to_bits(), got.b2[l].to_bits());
                    assert_eq!(
                        g,
                        (w.t.to_bits(), w.b1.to_bits(), w.b2.to_bits()),
                        "width {W} case {k} lane {l}"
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
