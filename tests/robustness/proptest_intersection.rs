//! Property tests of the intersection routines: a ray aimed at a point strictly inside a triangle
//! hits it at that point; reported hits lie on the ray and inside the triangle; sphere hits lie
//! on the sphere.

use glam::Vec3A;
use proptest::prelude::*;
use wavepath::geometry::{intersect_sphere, intersect_triangle, ShearedRay};

fn coord() -> impl Strategy<Value = f32> {
    prop_oneof![
        -10.0f32..10.0,
        -1e4f32..1e4,
        (-3.0f32..3.0).prop_map(|e| 10f32.powf(e))
    ]
}

fn point() -> impl Strategy<Value = Vec3A> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3A::new(x, y, z))
}

proptest! {
    // A fixed seed (the same cases every run) and room for rejected draws (the default cap of
    // 1,024 made the intersection properties, which reject a third of theirs, fail one run in ten).
    #![proptest_config(ProptestConfig {
        cases: 2000,
        max_global_rejects: 1 << 20,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed),
        ..ProptestConfig::default()
    })]

    #[test]
    fn rays_at_interior_points_hit_there(v0 in point(), v1 in point(), v2 in point(), origin in point(),
                                        b1 in 0.05f32..0.9, b2f in 0.05f32..0.9) {
        let v = [v0, v1, v2];
        let n = (v1 - v0).cross(v2 - v0);
        let longest = (v1 - v0).length().max((v2 - v1).length()).max((v0 - v2).length());
        prop_assume!(n.length() > 1e-3 * longest * longest);
        let b2 = (1.0 - b1) * b2f * 0.9;
        let target = v0 * (1.0 - b1 - b2) + v1 * b1 + v2 * b2;
        let d = target - origin;
        // Keep clear of grazing rays, where the interior point is ill-conditioned.
        prop_assume!(d.length() > 1e-3 && (n.normalize().dot(d.normalize())).abs() > 1e-2);
        let hit = intersect_triangle(&ShearedRay::new(origin, d), &v, 0.0, f32::INFINITY);
        prop_assert!(hit.is_some(), "missed an interior point");
        let h = hit.unwrap();
        prop_assert!((h.t - 1.0).abs() < 1e-3, "t = {}", h.t);
        prop_assert!(h.b1 >= 0.0 && h.b2 >= 0.0 && h.b1 + h.b2 <= 1.0 + 1e-6);
        prop_assert!((h.b1 - b1).abs() < 1e-2 && (h.b2 - b2).abs() < 1e-2, "barycentrics {} {} vs {b1} {b2}", h.b1, h.b2);
    }

    #[test]
    fn reported_hits_are_on_the_ray_and_the_triangle(v0 in point(), v1 in point(), v2 in point(), origin in point(), dir in point()) {
        prop_assume!(dir.length() > 1e-3);
        let v = [v0, v1, v2];
        if let Some(h) = intersect_triangle(&ShearedRay::new(origin, dir), &v, 0.0, f32::INFINITY) {
            prop_assert!(h.t > 0.0 && h.t.is_finite());
            prop_assert!(h.b1 >= 0.0 && h.b2 >= 0.0 && h.b1 + h.b2 <= 1.0 + 1e-5);
            let on_ray = origin + dir * h.t;
            let on_tri = v0 * (1.0 - h.b1 - h.b2) + v1 * h.b1 + v2 * h.b2;
            let scale = v0.abs().max(v1.abs()).max(v2.abs()).max(origin.abs()).max_element().max(1.0);
            prop_assert!((on_ray - on_tri).length() < 1e-3 * scale, "{on_ray} vs {on_tri}");
        }
    }

    #[test]
    fn sphere_hits_lie_on_the_sphere(center in point(), radius in 0.01f32..100.0, origin in point(), dir in point()) {
        prop_assume!(dir.length() > 1e-3);
        if let Some(t) = intersect_sphere(origin, dir, center, radius, 0.0, f32::INFINITY) {
            let p = origin + dir * t;
            let scale = center.abs().max(origin.abs()).max_element().max(radius);
            prop_assert!(t > 0.0 && ((p - center).length() - radius).abs() < 1e-3 * scale);
        }
    }
}
