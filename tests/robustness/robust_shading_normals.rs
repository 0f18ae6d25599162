//! Shading normals far from the geometric ones, and flipped ones: no NaN, no black speckles, no
//! energy gain (furnace), no light through a wall.

use crate::common;

use wavepath::{parse_scene, render, Overrides, RenderOptions};

/// An icosahedron (20 faces) with vertex normals = position (smooth, up to 37 degrees from the
/// faces), optionally flipped inward.
fn low_poly_sphere(flip: bool) -> String {
    let (v, f) = common::icosahedron();
    let s = if flip { -1.0 } else { 1.0 };
    let mut obj = String::new();
    for [x, y, z] in v {
        let n = (x * x + y * y + z * z as f64).sqrt();
        obj += &format!("v {} {} {}\n", x / n, y / n, z / n);
        obj += &format!("vn {} {} {}\n", s * x / n, s * y / n, s * z / n);
    }
    for [a, b, c] in f {
        obj += &format!("f {0}//{0} {1}//{1} {2}//{2}\n", a + 1, b + 1, c + 1);
    }
    obj
}

#[test]
fn smooth_and_flipped_normals_in_a_furnace() {
    let dir = common::scratch_dir("sn");
    for flip in [false, true] {
        std::fs::write(dir.join("ico.obj"), low_poly_sphere(flip)).unwrap();
        let src = r#"
[camera]
position = [0, 0, -4]
look_at = [0, 0, 0]
fov = 12
resolution = [24, 24]

[render]
spp = 64
max_depth = -1

[background]
radiance = [1, 1, 1]

[materials.white]
type = "diffuse"
albedo = [1, 1, 1]

[[shapes]]
type = "obj"
file = "ico.obj"
material = "white"
"#;
        let scene = parse_scene(src, "ico.toml", &dir, &Overrides::default()).unwrap();
        let out = render(&scene, &RenderOptions::default());
        assert_eq!(out.film.nonfinite(), 0);
        // Energy: a white object under a white sky returns at most the sky (1), per pixel within
        // 6 standard errors; and no pixel goes black (a speckle would be a mean below 0.5).
        for p in &out.film.pixels {
            let (m, v) = (p.mean()[1], p.variance_of_mean()[1]);
            assert!(
                m <= 1.0 + 6.0 * v.sqrt() + 1e-6,
                "flip {flip}: pixel {m} (se {})",
                v.sqrt()
            );
            assert!(m > 0.5, "flip {flip}: black speckle {m}");
        }
        println!(
            "flip {flip}: failed BSDF samples {} of {} camera rays",
            out.stats.failed_samples, out.stats.camera_rays
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn no_light_through_a_wall_with_tilted_normals() {
    // A wall (quad) whose vertex normals lean 80 degrees toward a light behind it. The camera side
    // must stay exactly black: light may only arrive through the wall if shading normals leak.
    let dir = common::scratch_dir("wall");
    let (s, c) = (80f32.to_radians().sin(), 80f32.to_radians().cos());
    // Face normal -z (toward the camera); vertex normals tilted toward +z (the light's side).
    std::fs::write(dir.join("wall.obj"), format!("v -5 -5 0\nv -5 5 0\nv 5 5 0\nv 5 -5 0\nvn 0 {s} {c}\nvn {s} 0 {c}\nvn 0 -{s} {c}\nvn -{s} 0 {c}\nf 1//1 2//2 3//3 4//4\n")).unwrap();
    let src = r#"
[camera]
position = [0, 0, -3]
look_at = [0, 0, 0]
fov = 40
resolution = [16, 16]

[render]
spp = 32
max_depth = 5

[materials.white]
type = "diffuse"
albedo = [0.9, 0.9, 0.9]

[[shapes]]
type = "obj"
file = "wall.obj"
material = "white"

[[shapes]]
type = "quad"
corner = [-1, -1, 1]
edge1 = [2, 0, 0]
edge2 = [0, 2, 0]
emission = [100, 100, 100]
two_sided = true
"#;
    let scene = parse_scene(src, "wall.toml", &dir, &Overrides::default()).unwrap();
    let out = render(&scene, &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    for p in &out.film.pixels {
        assert_eq!(p.mean(), [0.0; 3], "light leaked through the wall");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn flat_meshes_store_no_normals_and_shade_with_the_geometric_one() {
    let dir = common::scratch_dir("flat");
    let (v, f) = common::icosahedron();
    let mut flat = String::new();
    for [x, y, z] in &v {
        flat += &format!("v {x} {y} {z}\n");
    }
    for [a, b, c] in &f {
        flat += &format!("f {} {} {}\n", a + 1, b + 1, c + 1);
    }
    std::fs::write(dir.join("flat.obj"), flat).unwrap();
    std::fs::write(dir.join("smooth.obj"), low_poly_sphere(false)).unwrap();
    let scene_with = |files: &[&str]| {
        let mut src = String::from(
            "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\nfov = 30\nresolution = [8, 8]\n",
        );
        for file in files {
            src += &format!("\n[[shapes]]\ntype = \"obj\"\nfile = \"{file}\"\n");
        }
        parse_scene(&src, "s.toml", &dir, &Overrides::default()).unwrap()
    };
    let flat = scene_with(&["flat.obj"]);
    assert_eq!(flat.tri_verts.len(), 20);
    assert!(flat.tri_normals.is_empty(), "a flat scene keeps no normals");
    // Rays at the icosahedron from all around: every hit's shading normal is its geometric one.
    let mut hits = 0;
    for k in 0..200 {
        let a = k as f32 * 2.399_963; // golden angle
        let z = 1.0 - (k as f32 + 0.5) / 100.0;
        let r = (1.0 - z * z).sqrt();
        let d = glam::Vec3A::new(r * a.cos(), r * a.sin(), z);
        let o = -d * 3.0 + glam::Vec3A::new(0.01, -0.02, 0.03);
        if let Some(hit) = flat.accel.closest(o, d, f32::INFINITY) {
            let sp = flat.surface(&hit, o, d);
            assert_eq!(sp.n_shading, sp.n_geom, "ray {k}");
            assert!((sp.n_geom.length() - 1.0).abs() < 1e-5);
            hits += 1;
        }
    }
    assert!(hits > 150, "{hits} hits");
    // One mesh with vertex normals keeps every triangle's (the flat ones get their face normal).
    let both = scene_with(&["flat.obj", "smooth.obj"]);
    assert_eq!(both.tri_normals.len(), both.tri_verts.len());
    assert_eq!(both.tri_verts.len(), 40);
}
