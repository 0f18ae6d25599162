//! Self-intersection and watertightness of the ray/triangle machinery the renderer uses:
//! offset spawned origins never re-hit their own triangle, and no ray escapes a closed mesh through
//! its vertices or edges.

use crate::common;

use crate::common::Rng;
use glam::Vec3A;
use wavepath::bvh::{Accel, BvhPrimitive};
use wavepath::geometry::{intersect_triangle, triangle_surface, ShearedRay};
use wavepath::math::offset_ray_origin;
use wavepath::sampling::warps::{sample_uniform_sphere, sample_uniform_triangle};

trait RngExt {
    fn log_uniform(&mut self, lo: f32, hi: f32) -> f32;
}

impl RngExt for Rng {
    /// Log-uniform magnitude in [10^lo, 10^hi] with a random sign.
    fn log_uniform(&mut self, lo: f32, hi: f32) -> f32 {
        let m = 10f32.powf(lo + (hi - lo) * self.f());
        if self.f() < 0.5 {
            -m
        } else {
            m
        }
    }
}

/// Spawns `n` rays off random triangles with coordinates log-uniform in 10^lo..10^hi and counts
/// how many hit the triangle they left.
pub fn self_hits(n: usize, lo: f32, hi: f32, seed: u64) -> usize {
    let mut rng = Rng(seed);
    let mut hits = 0;
    let mut tested = 0;
    while tested < n {
        let v: [Vec3A; 3] = std::array::from_fn(|_| {
            Vec3A::new(
                rng.log_uniform(lo, hi),
                rng.log_uniform(lo, hi),
                rng.log_uniform(lo, hi),
            )
        });
        let ng = (v[1] - v[0]).cross(v[2] - v[0]);
        if !(ng.length() > 0.0) || !ng.is_finite() {
            continue;
        }
        let b = sample_uniform_triangle(rng.u2());
        let sp = triangle_surface(&v, Some(&[ng.normalize(); 3]), b[1], b[2]);
        for _ in 0..10 {
            let w = sample_uniform_sphere(rng.u2());
            let o = offset_ray_origin(sp.p, sp.p_error, sp.n_geom, w);
            if intersect_triangle(&ShearedRay::new(o, w), &v, 0.0, f32::INFINITY).is_some() {
                hits += 1;
            }
            tested += 1;
        }
    }
    hits
}

#[test]
fn spawned_rays_never_rehit_their_triangle() {
    assert_eq!(self_hits(100_000, -4.0, 4.0, 1), 0);
}

#[test]
fn spawned_rays_never_rehit_their_triangle_from_1e_minus_8_to_1e8() {
    // pbrt-v4's Triangle.Reintersect range, 10^6 rays, zero allowed.
    assert_eq!(self_hits(1_000_000, -8.0, 8.0, 2), 0);
}

#[test]
fn grazing_rays_hit_a_plane_and_leave_it_cleanly() {
    // A 2-triangle plane at y = 0 spanning [-1e3, 1e3]; rays at 1e-4 rad from it.
    let q = [
        Vec3A::new(-1e3, 0.0, -1e3),
        Vec3A::new(1e3, 0.0, -1e3),
        Vec3A::new(1e3, 0.0, 1e3),
        Vec3A::new(-1e3, 0.0, 1e3),
    ];
    let prims = vec![
        BvhPrimitive::Triangle([q[0], q[1], q[2]]),
        BvhPrimitive::Triangle([q[0], q[2], q[3]]),
    ];
    let accel = Accel::build(&prims);
    let mut rng = Rng(5);
    let angle = 1e-4f32;
    let (mut missed, mut rehit) = (0, 0);
    for _ in 0..100_000 {
        let phi = rng.f() * std::f32::consts::TAU;
        let horizontal = Vec3A::new(phi.cos(), 0.0, phi.sin());
        // Incoming: from 0.01 above, descending at 1e-4 rad: must hit at distance 100.
        let down = (horizontal * angle.cos() - Vec3A::Y * angle.sin()).normalize();
        let o = Vec3A::new(rng.f() * 200.0 - 100.0, 0.01, rng.f() * 200.0 - 100.0);
        match accel.closest(o, down, f32::INFINITY) {
            Some(h) => {
                // Spawn off the hit, leaving at 1e-4 rad: must not re-hit the plane.
                let sp = triangle_surface(&[q[0], q[1], q[2]], Some(&[Vec3A::Y; 3]), h.b1, h.b2);
                let p = o + down * h.t;
                let up = (horizontal * angle.cos() + Vec3A::Y * angle.sin()).normalize();
                let origin = offset_ray_origin(
                    p,
                    sp.p_error.max(p.abs() * 4.0 * f32::EPSILON),
                    Vec3A::Y,
                    up,
                );
                if accel.closest(origin, up, f32::INFINITY).is_some() {
                    rehit += 1;
                }
            }
            None => missed += 1,
        }
    }
    assert_eq!((missed, rehit), (0, 0));
}

/// An icosphere of radius 1 subdivided `levels` times (closed, shared vertices).
pub fn icosphere(levels: u32) -> (Vec<Vec3A>, Vec<[u32; 3]>) {
    let (v0, f0) = common::icosahedron();
    let mut v: Vec<Vec3A> = v0
        .iter()
        .map(|p| Vec3A::new(p[0] as f32, p[1] as f32, p[2] as f32).normalize())
        .collect();
    let mut f = f0;
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut midpoint = |a: u32, b: u32, v: &mut Vec<Vec3A>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (
                midpoint(a, b, &mut v),
                midpoint(b, c, &mut v),
                midpoint(c, a, &mut v),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v, f)
}

/// Fires `n` rays from random interior points at vertices and edge points; returns escapes.
pub fn escapes(levels: u32, n: usize, seed: u64) -> usize {
    let (v, f) = icosphere(levels);
    let prims: Vec<BvhPrimitive> = f
        .iter()
        .map(|t| BvhPrimitive::Triangle(t.map(|i| v[i as usize])))
        .collect();
    let accel = Accel::build(&prims);
    let mut rng = Rng(seed);
    let mut escaped = 0;
    for i in 0..n {
        let tri = &f[(rng.f() * f.len() as f32) as usize % f.len()];
        let (a, b) = (v[tri[0] as usize], v[tri[1] as usize]);
        // Even rays aim at a vertex, odd rays at a point on an edge.
        let target = if i % 2 == 0 { a } else { a + (b - a) * rng.f() };
        let origin = if i % 4 < 2 {
            Vec3A::ZERO
        } else {
            Vec3A::new(rng.f() - 0.5, rng.f() - 0.5, rng.f() - 0.5) * 0.8
        };
        let dir = (target - origin).normalize();
        if accel.closest(origin, dir, f32::INFINITY).is_none() {
            escaped += 1;
        }
    }
    escaped
}

#[test]
fn no_ray_escapes_a_closed_mesh_through_vertices_or_edges() {
    assert_eq!(escapes(4, 1_000_000, 2), 0);
}

#[test]
fn no_ray_escapes_in_ten_million() {
    // The robustness suite's count (Embree's verify fails above 0.002% escapes; we allow none).
    assert_eq!(escapes(3, 10_000_000, 3), 0);
}
