//! Primitive geometry: triangles and analytic spheres, the watertight ray/triangle test (Woop,
//! Benthin & Wald, JCGT 2013) with pbrt-style conservative t bounds, a robust ray/sphere test, and
//! the reconstruction of a hit into a surface point with its floating-point error bound.
//! Reads primitive arrays; writes nothing.

use crate::math::gamma;
use glam::{DVec3, Mat3A, Vec3A};

/// A ray prepared for the watertight triangle test: the axis permutation and shear that make the
/// direction +z, as one matrix. Computed once per ray, reused for every candidate triangle.
#[derive(Clone, Copy, Debug)]
pub struct ShearedRay {
    pub origin: Vec3A,
    pub dir: Vec3A,
    /// Maps p - origin to (p[kx] - sx p[kz], p[ky] - sy p[kz], sz p[kz]). Every entry is 0, 1,
    /// -sx, -sy or sz, so the product rounds exactly like the permute-then-shear formula (the
    /// extra terms are exact zeros); it just needs no indexing by kx, ky, kz per vertex.
    shear: Mat3A,
}

/// The axes (kx, ky, kz) of the watertight test: kz the direction's dominant axis, kx and ky the
/// other two in an order that keeps the winding (swapped when the direction points down kz).
#[inline(always)]
fn permutation(dir: Vec3A) -> (usize, usize, usize) {
    let a = dir.abs();
    let kz = if a.x > a.y {
        if a.x > a.z {
            0
        } else {
            2
        }
    } else if a.y > a.z {
        1
    } else {
        2
    };
    let (kx, ky) = ((kz + 1) % 3, (kz + 2) % 3);
    if dir[kz] < 0.0 {
        (ky, kx, kz)
    } else {
        (kx, ky, kz)
    }
}

impl ShearedRay {
    #[inline(always)]
    pub fn new(origin: Vec3A, dir: Vec3A) -> Self {
        let (kx, ky, kz) = permutation(dir);
        let sz = 1.0 / dir[kz];
        let (sx, sy) = (dir[kx] * sz, dir[ky] * sz);
        // Row r of the matrix, as arrays indexed by the source axis.
        let (mut rx, mut ry, mut rz) = ([0.0f32; 3], [0.0f32; 3], [0.0f32; 3]);
        rx[kx] = 1.0;
        rx[kz] = -sx;
        ry[ky] = 1.0;
        ry[kz] = -sy;
        rz[kz] = sz;
        let col = |j: usize| Vec3A::new(rx[j], ry[j], rz[j]);
        ShearedRay {
            origin,
            dir,
            shear: Mat3A::from_cols(col(0), col(1), col(2)),
        }
    }

    /// A ray whose shear matrix was computed elsewhere (several rays at a time, exactly as `new`
    /// computes it: `stream::build_rays` checks it).
    #[inline(always)]
    pub(crate) fn from_parts(origin: Vec3A, dir: Vec3A, shear: Mat3A) -> Self {
        ShearedRay { origin, dir, shear }
    }

    /// Borrowed: gathers into lanes load its columns in place.
    #[inline(always)]
    pub(crate) fn shear(&self) -> &Mat3A {
        &self.shear
    }

    /// The vertex `p` in the ray's sheared frame (origin at 0, direction +z).
    #[inline(always)]
    fn to_sheared(&self, p: Vec3A) -> Vec3A {
        self.shear * (p - self.origin)
    }
}

/// Hit on a triangle: ray parameter and barycentrics of v1 and v2.
#[derive(Clone, Copy, Debug, Default)]
pub struct TriangleHit {
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
}

/// Watertight intersection of `ray` with triangle (v0, v1, v2) inside (tmin, tmax).
#[inline(always)]
pub fn intersect_triangle(
    ray: &ShearedRay,
    v: &[Vec3A; 3],
    tmin: f32,
    tmax: f32,
) -> Option<TriangleHit> {
    intersect_triangle_within(ray, v, tmin, tmax, false)
}

/// `intersect_triangle` inside (tmin, tmax), or (tmin, tmax] when `tmax_inclusive`.
#[inline(always)]
pub fn intersect_triangle_within(
    ray: &ShearedRay,
    v: &[Vec3A; 3],
    tmin: f32,
    tmax: f32,
    tmax_inclusive: bool,
) -> Option<TriangleHit> {
    let a = ray.to_sheared(v[0]);
    let b = ray.to_sheared(v[1]);
    let c = ray.to_sheared(v[2]);
    let (ax, ay, bx, by, cx, cy) = (a.x, a.y, b.x, b.y, c.x, c.y);
    // Edge functions; u weighs v0, v weighs v1, w weighs v2.
    let mut u = cx * by - cy * bx;
    let mut vv = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || vv == 0.0 || w == 0.0 {
        // Exactly on an edge in f32: decide in f64 so neighbours agree.
        u = ((cx as f64) * (by as f64) - (cy as f64) * (bx as f64)) as f32;
        vv = ((ax as f64) * (cy as f64) - (ay as f64) * (cx as f64)) as f32;
        w = ((bx as f64) * (ay as f64) - (by as f64) * (ax as f64)) as f32;
    }
    if (u < 0.0 || vv < 0.0 || w < 0.0) && (u > 0.0 || vv > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + vv + w;
    if det == 0.0 {
        return None;
    }
    let (az, bz, cz) = (a.z, b.z, c.z);
    let t_scaled = u * az + vv * bz + w * cz;
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    if !(t > tmin && (t < tmax || (tmax_inclusive && t == tmax))) {
        return None;
    }
    // Conservative bound on the error of t: reject hits that might lie behind the origin.
    let max_zt = az.abs().max(bz.abs()).max(cz.abs());
    let max_xt = ax.abs().max(bx.abs()).max(cx.abs());
    let max_yt = ay.abs().max(by.abs()).max(cy.abs());
    let delta_z = gamma(3) * max_zt;
    let delta_x = gamma(5) * (max_xt + max_zt);
    let delta_y = gamma(5) * (max_yt + max_zt);
    let delta_e = 2.0 * (gamma(2) * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
    let max_e = u.abs().max(vv.abs()).max(w.abs());
    let delta_t =
        3.0 * (gamma(3) * max_e * max_zt + delta_e * max_zt + delta_z * max_e) * inv_det.abs();
    if t <= delta_t {
        return None;
    }
    Some(TriangleHit {
        t,
        b1: vv * inv_det,
        b2: w * inv_det,
    })
}

/// Intersection of a ray with a sphere (centre, radius) inside (tmin, tmax), in the ray's
/// parametrisation (the direction need not be unit length). Uses the discriminant form of
/// Ray Tracing Gems ch. 7, which stays accurate far from the sphere; roots closer to the origin than
/// 1e-5 radii are the surface the ray leaves and are skipped.
#[inline(always)]
pub fn intersect_sphere(
    origin: Vec3A,
    dir: Vec3A,
    center: Vec3A,
    radius: f32,
    tmin: f32,
    tmax: f32,
) -> Option<f32> {
    let len = dir.length();
    let d = dir / len;
    let f = origin - center;
    let b = f.dot(d);
    let perp = f - d * b;
    let disc = radius * radius - perp.length_squared();
    if disc < 0.0 {
        return None;
    }
    let c = f.length_squared() - radius * radius;
    let q = -b - disc.sqrt().copysign(b);
    let (mut t0, mut t1) = (if q != 0.0 { c / q } else { 0.0 }, q);
    if t0 > t1 {
        std::mem::swap(&mut t0, &mut t1);
    }
    let guard = 1e-5 * radius;
    for t in [t0, t1] {
        let tp = t / len;
        if t > guard && tp > tmin && tp < tmax {
            return Some(tp);
        }
    }
    None
}

/// A surface point with everything shading and ray spawning need.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub p: Vec3A,
    /// Absolute error bound of `p`, per axis.
    pub p_error: Vec3A,
    /// Unit geometric normal (triangle winding / sphere outward).
    pub n_geom: Vec3A,
    /// Unit shading normal, on the same side as `n_geom`.
    pub n_shading: Vec3A,
}

/// Reconstructs a triangle hit from barycentrics: more accurate than o + t d (pbrt-v4).
#[inline(always)]
pub fn triangle_surface(v: &[Vec3A; 3], n: Option<&[Vec3A; 3]>, b1: f32, b2: f32) -> SurfacePoint {
    let b0 = 1.0 - b1 - b2;
    let p = v[0] * b0 + v[1] * b1 + v[2] * b2;
    let p_error = gamma(7) * ((v[0] * b0).abs() + (v[1] * b1).abs() + (v[2] * b2).abs());
    let n_geom = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero();
    let Some(n) = n else {
        // A flat triangle: its shading normal is the geometric one.
        return SurfacePoint {
            p,
            p_error,
            n_geom,
            n_shading: n_geom,
        };
    };
    let mut n_shading = (n[0] * b0 + n[1] * b1 + n[2] * b2).normalize_or_zero();
    if n_shading == Vec3A::ZERO {
        n_shading = n_geom;
    } else if n_shading.dot(n_geom) < 0.0 {
        // Vertex normals wound against the triangle: the geometric side decides.
        n_shading = -n_shading;
    }
    SurfacePoint {
        p,
        p_error,
        n_geom,
        n_shading,
    }
}

/// Reconstructs a sphere hit: reprojects o + t d onto the sphere and bounds the error (pbrt-v4).
#[inline(always)]
pub fn sphere_surface(center: Vec3A, radius: f32, p_raw: Vec3A) -> SurfacePoint {
    let n = (p_raw - center).normalize_or_zero();
    let n = if n == Vec3A::ZERO { Vec3A::Z } else { n };
    let p = center + n * radius;
    let p_error = gamma(5) * p.abs() + gamma(5) * center.abs();
    SurfacePoint {
        p,
        p_error,
        n_geom: n,
        n_shading: n,
    }
}

/// Twice the area of a triangle computed in f64, used to reject degenerate input.
pub fn triangle_double_area(v: &[Vec3A; 3]) -> f64 {
    let p: Vec<DVec3> = v
        .iter()
        .map(|x| DVec3::new(x.x as f64, x.y as f64, x.z as f64))
        .collect();
    (p[1] - p[0]).cross(p[2] - p[0]).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shear matrix reproduces the indexed permute-then-shear formula exactly (`==`, so only
    /// the sign of a zero may differ) for directions of every octant, dominant axis and ties.
    #[test]
    fn shear_matrix_rounds_like_the_indexed_formula() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state = crate::sampling::rng::mix64(state.wrapping_add(0x9e37_79b9_7f4a_7c15));
            (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        };
        let mut dirs: Vec<Vec3A> = vec![
            Vec3A::X,
            -Vec3A::Y,
            Vec3A::new(1.0, 1.0, 1.0),
            Vec3A::new(0.5, -0.5, 0.0),
            Vec3A::new(-2.0, 2.0, 1.0),
        ];
        for _ in 0..2000 {
            dirs.push(Vec3A::new(next(), next(), next()) * 10f32.powi((next() * 3.0) as i32));
        }
        for d in dirs {
            let origin = Vec3A::new(next(), next(), next()) * 100.0;
            let ray = ShearedRay::new(origin, d);
            let a = d.abs();
            let (kx, ky, kz) = permutation(d);
            assert!(
                a[kz] >= a[kx] && a[kz] >= a[ky],
                "dir {d}: kz {kz} is not dominant"
            );
            let sz = 1.0 / d[kz];
            let (sx, sy) = (d[kx] * sz, d[ky] * sz);
            for _ in 0..8 {
                let p = Vec3A::new(next(), next(), next()) * 1000.0;
                let q = p - origin;
                let expect = [q[kx] - sx * q[kz], q[ky] - sy * q[kz], sz * q[kz]];
                let got = ray.to_sheared(p).to_array();
                assert_eq!(got, expect, "dir {d} point {p}");
            }
            // The sheared direction is +z.
            let dz = ray.shear * d;
            assert!(dz.x.abs() <= 1e-6 * a.max_element() && dz.y.abs() <= 1e-6 * a.max_element());
            assert!((dz.z - 1.0).abs() <= 1e-6, "dir {d}: sheared z {}", dz.z);
        }
    }

    #[test]
    fn triangle_hit_and_barycentrics() {
        let v = [
            Vec3A::new(0.0, 0.0, 1.0),
            Vec3A::new(1.0, 0.0, 1.0),
            Vec3A::new(0.0, 1.0, 1.0),
        ];
        let r = ShearedRay::new(Vec3A::new(0.25, 0.5, 0.0), Vec3A::Z);
        let h = intersect_triangle(&r, &v, 0.0, f32::INFINITY).unwrap();
        assert!(
            (h.t - 1.0).abs() < 1e-6 && (h.b1 - 0.25).abs() < 1e-6 && (h.b2 - 0.5).abs() < 1e-6
        );
        // Back side hits too (no culling), and tmax is respected.
        let r2 = ShearedRay::new(Vec3A::new(0.25, 0.5, 2.0), -Vec3A::Z);
        assert!(intersect_triangle(&r2, &v, 0.0, f32::INFINITY).is_some());
        assert!(intersect_triangle(&r2, &v, 0.0, 0.5).is_none());
        // Misses outside.
        let r3 = ShearedRay::new(Vec3A::new(0.8, 0.8, 0.0), Vec3A::Z);
        assert!(intersect_triangle(&r3, &v, 0.0, f32::INFINITY).is_none());
    }

    #[test]
    fn shared_edge_is_hit_exactly_once_or_twice_never_zero() {
        // Two triangles sharing the diagonal of a unit square; rays aimed exactly at the diagonal.
        let a = [
            Vec3A::new(0.0, 0.0, 0.0),
            Vec3A::new(1.0, 0.0, 0.0),
            Vec3A::new(1.0, 1.0, 0.0),
        ];
        let b = [
            Vec3A::new(0.0, 0.0, 0.0),
            Vec3A::new(1.0, 1.0, 0.0),
            Vec3A::new(0.0, 1.0, 0.0),
        ];
        for i in 0..=100 {
            let s = i as f32 / 100.0;
            let r = ShearedRay::new(Vec3A::new(s, s, -1.0), Vec3A::new(0.0, 0.0, 1.0));
            let hits = [&a, &b]
                .iter()
                .filter(|t| intersect_triangle(&r, t, 0.0, f32::INFINITY).is_some())
                .count();
            assert!(hits >= 1, "ray at {s} slipped through the shared edge");
        }
    }

    #[test]
    fn sphere_roots_from_outside_and_inside() {
        let c = Vec3A::new(0.0, 0.0, 5.0);
        let t = intersect_sphere(Vec3A::ZERO, Vec3A::Z, c, 1.0, 0.0, f32::INFINITY).unwrap();
        assert!((t - 4.0).abs() < 1e-5);
        let t = intersect_sphere(c, Vec3A::Z * 2.0, c, 1.0, 0.0, f32::INFINITY).unwrap();
        assert!((t - 0.5).abs() < 1e-5, "{t}");
        assert!(intersect_sphere(Vec3A::ZERO, -Vec3A::Z, c, 1.0, 0.0, f32::INFINITY).is_none());
        // Far away and tiny: the discriminant form keeps the hit.
        let t = intersect_sphere(
            Vec3A::ZERO,
            Vec3A::Z,
            Vec3A::new(0.0, 0.0, 1e4),
            1e-2,
            0.0,
            f32::INFINITY,
        );
        assert!(t.is_some());
    }
}
