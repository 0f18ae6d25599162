//! Degenerate and hostile input: each case is skipped with a warning or refused with a clear error
//! that names the element; none panics, none yields NaN.

use crate::common;

use std::path::Path;
use wavepath::{parse_scene, render, Overrides, RenderOptions, Scene};

const HEAD: &str = r#"
[camera]
position = [0, 0, -3]
look_at = [0, 0, 0]
fov = 40
resolution = [8, 8]

[render]
spp = 2
"#;

fn with_mesh(obj: &str, extra: &str) -> Result<Scene, String> {
    let dir = std::env::temp_dir().join(format!(
        "wavepath-hostile-{}-{}",
        std::process::id(),
        obj.len()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("m.obj"), obj).unwrap();
    let src = format!("{HEAD}\n[background]\nradiance = [1, 1, 1]\n{extra}\n[[shapes]]\ntype = \"obj\"\nfile = \"m.obj\"\n");
    let r = parse_scene(&src, "hostile.toml", &dir, &Overrides::default()).map_err(|e| e.0);
    std::fs::remove_dir_all(&dir).ok();
    r
}

fn renders_finite(s: &Scene) {
    let out = render(s, &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    assert!(out
        .film
        .pixels
        .iter()
        .all(|p| p.mean().iter().all(|c| c.is_finite())));
}

#[test]
fn degenerate_geometry_is_skipped_with_a_warning() {
    // Zero-area, collinear, duplicate-vertex and NaN/Inf triangles next to one good one.
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv nan 0 0\nv inf 1 1\n\
               f 1 2 3\nf 1 1 2\nf 1 2 4\nf 2 2 2\nf 1 5 2\nf 6 2 3\n";
    let s = with_mesh(obj, "").unwrap();
    assert_eq!(s.tri_verts.len(), 1);
    let w = s.warnings.join("\n");
    assert!(
        w.contains("2 triangle(s) with NaN or infinite") && w.contains("3 degenerate"),
        "{w}"
    );
    renders_finite(&s);
    // An empty mesh.
    let s = with_mesh("# nothing\n", "").unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("no usable triangles")),
        "{:?}",
        s.warnings
    );
    renders_finite(&s);
    // An index out of range is an error naming the triangle.
    let e = with_mesh("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "").unwrap_err();
    assert!(e.contains("m.obj") || e.contains("shapes[0]"), "{e}");
}

#[test]
fn empty_and_unlit_scenes_render_black_with_a_warning() {
    let s = parse_scene(HEAD, "empty.toml", Path::new("."), &Overrides::default()).unwrap();
    assert!(
        s.warnings.iter().any(|w| w.contains("no geometry"))
            && s.warnings.iter().any(|w| w.contains("no light"))
    );
    let out = render(&s, &RenderOptions::default());
    assert!(out
        .film
        .pixels
        .iter()
        .all(|p| p.mean() == [0.0; 3] && p.count == 2));
    let src = format!("{HEAD}\n[[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"m\"\n[materials.m]\ntype = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]\n");
    let s = parse_scene(&src, "unlit.toml", Path::new("."), &Overrides::default()).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("no light")));
    renders_finite(&s);
}

#[test]
fn lights_of_zero_area_or_power_are_not_lights() {
    let zero_power = format!("{HEAD}\n[[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nemission = [0, 0, 0]\n");
    let s = parse_scene(&zero_power, "z.toml", Path::new("."), &Overrides::default()).unwrap();
    assert!(s.lights.is_empty());
    renders_finite(&s);
    let zero_area = format!("{HEAD}\n[[shapes]]\ntype = \"quad\"\ncorner = [0, 0, 0]\nedge1 = [1, 0, 0]\nedge2 = [2, 0, 0]\nemission = [1, 1, 1]\n");
    let e = parse_scene(&zero_area, "za.toml", Path::new("."), &Overrides::default())
        .unwrap_err()
        .0;
    assert!(e.contains("shapes[0]") && e.contains("no area"), "{e}");
    // Zero-area emissive triangles in a mesh are skipped like any degenerate triangle.
    let s = with_mesh("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "").unwrap();
    assert!(s.lights.emitters.is_empty());
}

#[test]
fn bad_numbers_and_absurd_parameters_are_refused_by_name() {
    let sphere = |mat: &str| {
        format!("{HEAD}\n[materials.m]\n{mat}\n[[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"m\"\n")
    };
    for (mat, key) in [
        ("type = \"diffuse\"\nalbedo = [-0.5, 0.5, 0.5]", "albedo"),
        ("type = \"diffuse\"\nalbedo = [nan, 0.5, 0.5]", "albedo"),
        ("type = \"metallic_roughness\"\nalbedo = [0.5, 0.5, 0.5]\nroughness = -1\nmetalness = 0", "roughness"),
        ("type = \"metallic_roughness\"\nalbedo = [0.5, 0.5, 0.5]\nroughness = 0.5\nmetalness = nan", "metalness"),
        ("type = \"dielectric\"\nior = 0", "ior"),
        ("type = \"dielectric\"\nior = inf", "ior"),
        ("type = \"mirror\"\ntint = [2, 1, 1]", "tint"),
    ] {
        let e = parse_scene(&sphere(mat), "bad.toml", Path::new("."), &Overrides::default()).unwrap_err().0;
        assert!(e.contains("bad.toml") && e.contains("materials.m") && e.contains(key), "{mat}: {e}");
    }
    let ok = sphere("type = \"diffuse\"\nalbedo = [0.5, 0.5, 0.5]");
    for (o, needle) in [
        (
            Overrides {
                spp: Some(0),
                ..Default::default()
            },
            "spp",
        ),
        (
            Overrides {
                width: Some(0),
                ..Default::default()
            },
            "zero side",
        ),
        (
            Overrides {
                width: Some(1_000_000),
                height: Some(1_000_000),
                ..Default::default()
            },
            "too large",
        ),
        (
            Overrides {
                max_depth: Some(1_000_000),
                ..Default::default()
            },
            "max_depth",
        ),
    ] {
        let e = parse_scene(&ok, "p.toml", Path::new("."), &o)
            .unwrap_err()
            .0;
        assert!(e.contains(needle), "{needle}: {e}");
    }
    let zero_wave = wavepath::RenderOptions {
        wave_size: 0,
        ..Default::default()
    };
    assert!(zero_wave.validate().unwrap_err().contains("wave_size"));
    for (bad, needle) in [
        ("radius = 1", "radius = nan"),
        ("radius = 1", "radius = 0"),
        ("center = [0, 0, 0]", "center = [inf, 0, 0]"),
    ] {
        let e = parse_scene(
            &ok.replace(bad, needle),
            "s.toml",
            Path::new("."),
            &Overrides::default(),
        )
        .unwrap_err()
        .0;
        assert!(e.contains("shapes[0]"), "{needle}: {e}");
    }
    let cam = ok.replace("fov = 40", "fov = 180");
    assert!(
        parse_scene(&cam, "c.toml", Path::new("."), &Overrides::default())
            .unwrap_err()
            .0
            .contains("fov")
    );
    let cam = ok.replace("position = [0, 0, -3]", "position = [nan, 0, -3]");
    assert!(
        parse_scene(&cam, "c.toml", Path::new("."), &Overrides::default())
            .unwrap_err()
            .0
            .contains("camera")
    );
}

#[test]
fn malformed_mtl_found_by_fuzzing_is_an_error_not_a_panic() {
    // tests/fuzz obj_mtl crash: `Ke 1 ` (one number) made tobj panic.
    let dir = common::scratch_dir("mtl-fuzz");
    std::fs::write(
        dir.join("f.obj"),
        "mtllib f.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("f.mtl"),
        "newmtl a\nKd 0.5 0.5 0.5\nKe 1 \nNi 1.5\n",
    )
    .unwrap();
    let src = format!("{HEAD}\n[[shapes]]\ntype = \"obj\"\nfile = \"f.obj\"\n");
    let e = parse_scene(&src, "fuzz.toml", &dir, &Overrides::default())
        .unwrap_err()
        .0;
    assert!(
        e.contains("fuzz.toml")
            && e.contains("f.mtl line 3")
            && e.contains("Ke needs three numbers"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
