//! Sampler edge inputs: every sampling routine at u = 0, u = 1 - 2^-24 and the corners gives finite
//! directions, weights and pdfs (warps are covered in src/sampling/warps.rs, the metallic-roughness
//! BSDF in tests/rendering/materials.rs); and a failed sample ends the path and is counted.

use crate::common;

use glam::{Vec2, Vec3A};
use std::path::Path;
use wavepath::lights::{Emitter, EmitterShape};
use wavepath::materials::specular::{sample_dielectric, sample_mirror};
use wavepath::materials::{Bsdf, DiffuseBsdf};
use wavepath::scene::{EnvSampling, Environment};
use wavepath::{load_scene, parse_scene, render, Overrides, RenderOptions};

const ONE: f32 = 1.0 - 1.0 / (1u32 << 24) as f32;
const EDGES: [f32; 3] = [0.0, 0.5, ONE];

fn edge_pairs() -> Vec<Vec2> {
    EDGES
        .iter()
        .flat_map(|&a| EDGES.iter().map(move |&b| Vec2::new(a, b)))
        .collect()
}

#[test]
fn bsdfs_lights_and_environments_are_finite_at_edge_inputs() {
    let wos = [
        Vec3A::Z,
        Vec3A::new(0.999_999, 0.0, 0.001).normalize(),
        Vec3A::new(0.3, 0.4, 0.866).normalize(),
    ];
    for wo in wos {
        for u in edge_pairs() {
            for lobe in EDGES {
                if let Some(s) = (DiffuseBsdf { albedo: Vec3A::ONE }).sample(wo, lobe, u) {
                    assert!(
                        s.wi.is_finite()
                            && s.weight.is_finite()
                            && s.pdf.is_finite()
                            && s.pdf > 0.0
                    );
                }
                for eta in [1.5, 1.0 / 1.5] {
                    let s = sample_dielectric(eta, wo, lobe).unwrap();
                    assert!(
                        s.wi.is_finite()
                            && s.weight.is_finite()
                            && (s.wi.length() - 1.0).abs() < 1e-4
                    );
                }
            }
        }
        assert!(sample_mirror(Vec3A::ONE, wo).unwrap().wi.is_finite());
    }
    let tri = Emitter::new(
        EmitterShape::Triangle([Vec3A::ZERO, Vec3A::X, Vec3A::Y]),
        Vec3A::ONE,
        false,
    );
    let sphere = Emitter::new(
        EmitterShape::Sphere {
            center: Vec3A::ONE,
            radius: 0.5,
        },
        Vec3A::ONE,
        false,
    );
    for u in edge_pairs() {
        for e in [&tri, &sphere] {
            let p = e.sample_point(u);
            assert!(
                p.p.is_finite() && p.p_error.is_finite() && (p.n_geom.length() - 1.0).abs() < 1e-5
            );
        }
    }
    let scene = load_scene(
        Path::new("scenes/sun-sky.toml"),
        &Overrides {
            width: Some(8),
            height: Some(8),
            ..Default::default()
        },
    )
    .unwrap();
    let env = scene.environment.as_ref().unwrap();
    for mode in [EnvSampling::Alias, EnvSampling::Uniform] {
        for u in edge_pairs() {
            for (a, b) in [(0.0, 0.0), (ONE, ONE), (0.0, ONE), (ONE, 0.0)] {
                if let Some((w, l, pdf)) = env.sample(a, b, u, mode) {
                    assert!(
                        w.is_finite() && l.is_finite() && pdf.is_finite() && pdf > 0.0,
                        "{mode:?} {u} -> {w} {pdf}"
                    );
                    assert!(env.pdf(w, mode).is_finite());
                }
            }
        }
    }
    assert!(
        matches!(Environment::Constant(Vec3A::ONE).sample(0.0, 0.0, Vec2::ZERO, EnvSampling::Alias), Some((_, _, p)) if p > 0.0)
    );
}

#[test]
fn failed_samples_end_the_path_and_are_counted() {
    // Vertex normals leaning 85 degrees: many cosine samples around the shading normal fall under
    // the geometric surface; each ends its path and is counted, none yields NaN.
    let dir = common::scratch_dir("fail");
    let (s, c) = (85f32.to_radians().sin(), 85f32.to_radians().cos());
    std::fs::write(dir.join("q.obj"), format!("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvn {s} 0 -{c}\nvn {s} 0 -{c}\nvn {s} 0 -{c}\nvn {s} 0 -{c}\nf 1//1 2//2 3//3 4//4\n")).unwrap();
    let src = "[camera]\nposition = [0, 0, -3]\nlook_at = [0, 0, 0]\nfov = 20\nresolution = [8, 8]\n[render]\nspp = 16\n[background]\nradiance = [1, 1, 1]\n[[shapes]]\ntype = \"obj\"\nfile = \"q.obj\"\n";
    let scene = parse_scene(src, "fail.toml", &dir, &Overrides::default()).unwrap();
    let out = render(&scene, &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    println!(
        "failed samples: {} of {} camera rays",
        out.stats.failed_samples, out.stats.camera_rays
    );
    assert!(out.stats.failed_samples > out.stats.camera_rays / 10);
    std::fs::remove_dir_all(&dir).ok();
}
