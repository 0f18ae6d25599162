//! `subdivide = N` on a mesh: 4^N triangles covering the same surface, still watertight (the new
//! edge vertices are shared), and refused beyond its limits with a message naming the shape.

use crate::common;

use glam::Vec3A;
use wavepath::{load_scene, Overrides, Scene};

fn scene(subdivide: u32) -> Result<Scene, String> {
    let ply = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/xml/tetra-binary.ply");
    let src = format!(
        "[camera]\nposition = [0, 0, -5]\nlook_at = [0, 0, 0]\nfov = 40\nresolution = [8, 8]\n\
         [background]\nradiance = [1, 1, 1]\n\
         [[shapes]]\ntype = \"ply\"\nfile = \"{}\"\nsubdivide = {subdivide}\n\
         transform = {{ scale = 2, rotate_axis = [1, 2, 3], rotate_degrees = 40 }}\n",
        ply.display()
    );
    let p = common::scratch_dir("subdivision").join(format!("tetra-{subdivide}.toml"));
    std::fs::write(&p, src).unwrap();
    load_scene(&p, &Overrides::default()).map_err(|e| e.0)
}

#[test]
fn subdivided_meshes_cover_the_same_surface_without_cracks() {
    let base = scene(0).unwrap();
    let mut rng = common::Rng(5);
    for levels in [1, 3] {
        let s = scene(levels).unwrap();
        assert_eq!(
            s.primitive_count(),
            base.primitive_count() * 4usize.pow(levels)
        );
        assert_eq!(
            (s.world_center, s.world_scale),
            (base.world_center, base.world_scale)
        );
        // From random points around it toward random points inside its box: where the plain
        // tetrahedron is hit, the subdivided one is hit at the same distance, and the rays
        // aimed at the centroid (inside a closed mesh) all hit: no ray slips through a crack.
        let centroid: Vec3A = base.tri_verts.iter().flatten().copied().sum::<Vec3A>() / 12.0;
        let mut hits = 0;
        for k in 0..4000 {
            let o = Vec3A::new(rng.f() - 0.5, rng.f() - 0.5, rng.f() - 0.5).normalize() * 3.0;
            let target = if k % 2 == 0 {
                centroid
            } else {
                Vec3A::new(rng.f() - 0.5, rng.f() - 0.5, rng.f() - 0.5) * 2.0
            };
            let d = target - o;
            let (a, b) = (
                base.accel.closest(o, d, f32::INFINITY),
                s.accel.closest(o, d, f32::INFINITY),
            );
            if k % 2 == 0 {
                assert!(
                    b.is_some(),
                    "level {levels}: ray {k} at the centroid slipped through"
                );
            }
            match (a, b) {
                (Some(a), Some(b)) => {
                    hits += 1;
                    assert!(
                        (a.t - b.t).abs() <= 1e-5 * a.t,
                        "level {levels}: {} against {}",
                        a.t,
                        b.t
                    );
                }
                (None, None) => {}
                (a, b) => {
                    // Only a ray grazing the silhouette may differ.
                    let grazing = |h: Option<wavepath::bvh::Hit>, sc: &Scene| {
                        h.is_some_and(|h| {
                            sc.surface(&h, o, d.normalize())
                                .n_geom
                                .dot(d.normalize())
                                .abs()
                                < 1e-3
                        })
                    };
                    assert!(
                        grazing(a, &base) || grazing(b, &s),
                        "level {levels}: ray {k} {a:?} {b:?}"
                    );
                }
            }
        }
        assert!(hits > 2000, "{hits}");
    }
}

#[test]
fn impossible_subdivision_is_an_error_naming_the_shape() {
    let e = scene(7).err().expect("7 levels should be refused");
    assert!(e.contains("shapes[0] (ply, line 8)"), "{e}");
    assert!(
        e.contains("tetra-binary.ply': subdivide = 7 would make too many triangles"),
        "{e}"
    );
    assert!(e.contains("at most 6 levels"), "{e}");
}
