//! The Mitsuba 3 XML importer: a Cornell box written as TOML and as XML renders to the identical
//! image; every supported element loads (tests/xml/every-element.xml); the envmap follows
//! Mitsuba's convention; every unsupported element and malformed file gives the documented
//! warning or error, naming file, line and element.

use crate::common;

use glam::Vec3A;
use std::path::{Path, PathBuf};
use wavepath::materials::{Material, MaterialKind, Reflectance};
use wavepath::scene::Environment;
use wavepath::{load_scene, render, Overrides, RenderOptions, Scene};

fn film_bits(scene: &Scene) -> Vec<u64> {
    let out = render(scene, &RenderOptions::default());
    assert!(out.complete(scene));
    common::film_bits(&out.film)
}

#[test]
fn toml_and_xml_twins_render_the_identical_image() {
    let toml = load_scene(Path::new("tests/xml/cornell.toml"), &Overrides::default()).unwrap();
    let xml = load_scene(Path::new("tests/xml/cornell.xml"), &Overrides::default()).unwrap();
    assert!(xml.warnings.is_empty(), "{:?}", xml.warnings);
    assert_eq!(toml.settings, xml.settings);
    assert_eq!(toml.primitive_count(), xml.primitive_count());
    assert_eq!(toml.tri_verts, xml.tri_verts);
    assert_eq!(toml.spheres, xml.spheres);
    let a = film_bits(&toml);
    assert!(a.iter().any(|&b| f64::from_bits(b) > 0.0));
    assert_eq!(a, film_bits(&xml), "the two files render differently");
    // The comparison can fail: one changed number in the XML changes the image.
    let o = Overrides {
        seed: Some(8),
        ..Default::default()
    };
    let other = load_scene(Path::new("tests/xml/cornell.xml"), &o).unwrap();
    assert_ne!(a, film_bits(&other));
}

#[test]
fn every_supported_element_loads() {
    let s = load_scene(
        Path::new("tests/xml/every-element.xml"),
        &Overrides::default(),
    )
    .unwrap();
    let w = s.warnings.join("\n");
    // Outside the subset but image-preserving: one warning each, with line and element.
    let expect = "(line 20): <sampler type=\"stratified\">";
    assert!(w.contains(expect), "missing warning {expect:?} in\n{w}");
    assert_eq!(s.warnings.len(), 1, "{w}");
    // The gaussian reconstruction filter is sampled, not approximated.
    assert!(matches!(
        s.camera.filter,
        wavepath::sampling::filter::PixelFilter::Tabulated { radius, .. } if radius == 2.0
    ));
    // $res substituted, film and sampler read.
    assert_eq!(
        (s.settings.width, s.settings.height, s.settings.spp),
        (32, 24, 2)
    );
    assert_eq!(s.settings.max_depth, None);
    // rectangles 2 + 2, spheres 2, cube 12 + sphere 1 + disk 256 + OBJ blocks 20 + PLY quad 2 + PLY tetrahedron 4.
    assert_eq!(s.primitive_count(), 300);
    assert_eq!(s.spheres.len(), 2);
    let kinds = s.material_kinds();
    // Every kind but the mirror and metallic-roughness, which only TOML and MTL name (XML
    // mirrors are conductors, XML plastics coated diffuse).
    for &k in MaterialKind::ALL {
        assert!(
            kinds.contains(&k) || k == MaterialKind::Mirror || k == MaterialKind::MetallicRoughness,
            "{k:?} missing from {kinds:?}"
        );
    }
    assert_eq!(s.textures.len(), 1);
    assert!(s.features.textures);
    assert!(matches!(s.environment, Some(Environment::Map(_))));
    // The disk (256 triangles) emits through the included, referenced area emitter.
    assert_eq!(s.lights.emitters.len(), 256);
    assert!(s.lights.environment_index().is_some());
    // Conductor preset Au: its complex index, (eta, k) = (0.143, 3.983) in red; the copper
    // given by eta and k is rough.
    // The copper's distribution is Mitsuba's default, Beckmann.
    assert!(s.materials.iter().any(|m| matches!(m,
        Material::Conductor { microfacet: Some(mf), .. }
            if mf.distribution == wavepath::materials::Distribution::Beckmann
                && mf.alpha_x == 0.2 && mf.alpha_y == 0.2)));
    let conductors: Vec<_> = s
        .materials
        .iter()
        .filter_map(|m| match m {
            Material::Conductor {
                reflectance: Reflectance::Complex { eta, k },
                microfacet,
                ..
            } => Some((*eta, *k, microfacet.map_or(0.0, |m| m.alpha_x))),
            _ => None,
        })
        .collect();
    assert!(conductors.iter().any(|&(eta, k, a)| a == 0.0
        && (eta.x - 0.143).abs() < 1e-6
        && (k.x - 3.983).abs() < 1e-6));
    assert!(conductors
        .iter()
        .any(|&(eta, _, a)| (a - 0.2).abs() < 1e-6 && (eta.x - 0.200438).abs() < 1e-6));
    // bk7 in air.
    assert!(s.materials.iter().any(
        |m| matches!(m, Material::Dielectric { ior } if (ior - 1.5046 / 1.000277).abs() < 1e-5)
    ));
    let o = Overrides {
        width: Some(16),
        height: Some(12),
        ..Default::default()
    };
    let small = load_scene(Path::new("tests/xml/every-element.xml"), &o).unwrap();
    let out = render(&small, &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    assert!(out.film.pixels.iter().any(|p| p.sum[1] > 0.0));
}

/// A scratch folder for XML files written by the tests below.
fn scratch() -> PathBuf {
    common::scratch_dir("xml")
}

fn write(name: &str, text: &str) -> PathBuf {
    let p = scratch().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A flat (not run-length encoded) Radiance HDR; width must be below 8.
fn write_hdr(name: &str, w: usize, h: usize, px: impl Fn(usize, usize) -> f32) -> PathBuf {
    let mut bytes = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
    for y in 0..h {
        for x in 0..w {
            // Powers of two only: mantissa 128 and an exponent.
            let v = px(x, y);
            let e = v.log2().round() as i32 + 1;
            bytes.extend([128, 128, 128, (e + 128) as u8]);
        }
    }
    let p = scratch().join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

const CAMERA: &str = r#"<sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, 0, -5" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>"#;

fn scene_with(name: &str, body: &str) -> PathBuf {
    write(
        name,
        &format!("<scene version=\"3.0.0\">\n{CAMERA}\n{body}\n</scene>\n"),
    )
}

#[test]
fn envmap_follows_mitsubas_lookup_convention() {
    // 4 x 4 map, one bright texel at column 1, row 1.
    write_hdr("bright.hdr", 4, 4, |x, y| {
        if (x, y) == (1, 1) {
            64.0
        } else {
            1.0
        }
    });
    let path = scene_with(
        "envmap.xml",
        r#"<emitter type="envmap"><string name="filename" value="bright.hdr"/>
           <transform name="to_world"><rotate y="1" angle="90"/></transform></emitter>
           <shape type="sphere"><float name="radius" value="0.1"/></shape>"#,
    );
    let s = load_scene(&path, &Overrides::default()).unwrap();
    let env = s.environment.as_ref().unwrap();
    // Mitsuba 3: local (u, v) = (atan2(x, -z) / 2pi, acos(y) / pi), then to_world.
    let (theta, phi) = (
        std::f32::consts::PI * 1.5 / 4.0,
        std::f32::consts::TAU * 1.5 / 4.0,
    );
    let local = Vec3A::new(
        theta.sin() * phi.sin(),
        theta.cos(),
        -theta.sin() * phi.cos(),
    );
    let rot = glam::Mat3A::from_rotation_y(90f32.to_radians());
    let bright = env.radiance(rot * local);
    assert!(bright.x > 30.0, "{bright}");
    // wavepath's own convention (atan2(x, z)) would land elsewhere, as would ignoring to_world.
    let ours = Vec3A::new(local.x, local.y, -local.z);
    assert!(env.radiance(rot * ours).x < 2.0);
    assert!(env.radiance(local).x < 2.0);
}

#[test]
fn envmap_rows_lie_on_the_poles_and_are_interpolated_as_in_mitsuba() {
    // Mitsuba 3 puts map row r at theta = r pi / (H - 1) and interpolates bilinearly. A 4 x 4 map
    // whose first row differs tells that layout from texel centres ((r + 0.5) pi / H): at
    // theta = pi / 3 Mitsuba reads row 1 exactly (1.0), centres would give 1/6 of row 0 (8.17).
    write_hdr(
        "first-row.hdr",
        4,
        4,
        |_, y| if y == 0 { 64.0 } else { 1.0 },
    );
    let path = scene_with(
        "first-row.xml",
        r#"<emitter type="envmap"><string name="filename" value="first-row.hdr"/></emitter>
           <shape type="sphere"><float name="radius" value="0.1"/></shape>"#,
    );
    let s = load_scene(&path, &Overrides::default()).unwrap();
    let env = s.environment.as_ref().unwrap();
    let at = |theta: f32| Vec3A::new(theta.sin() * 0.6, theta.cos(), theta.sin() * 0.8);
    let pi = std::f32::consts::PI;
    let close = |got: Vec3A, want: f32| (got.x - want).abs() < 1e-3 * want;
    assert!(
        close(env.radiance(Vec3A::Y), 64.0),
        "{}",
        env.radiance(Vec3A::Y)
    );
    assert!(
        close(env.radiance(at(pi / 3.0)), 1.0),
        "{}",
        env.radiance(at(pi / 3.0))
    );
    // Halfway between rows 0 and 1 (theta = pi / 6): their mean.
    assert!(
        close(env.radiance(at(pi / 6.0)), 32.5),
        "{}",
        env.radiance(at(pi / 6.0))
    );
    assert!(close(env.radiance(-Vec3A::Y), 1.0));
}

/// Loads `body` in a scene and returns the error message.
fn error_of(name: &str, body: &str) -> String {
    let p = scene_with(name, body);
    match load_scene(&p, &Overrides::default()) {
        Ok(_) => panic!("{name} loaded, but should have been refused"),
        Err(e) => e.0,
    }
}

#[test]
fn malformed_files_and_unsupported_elements_are_errors_with_file_and_line() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "missing-mesh.xml",
            r#"<shape type="obj"><string name="filename" value="nope.obj"/></shape>"#,
            "nope.obj",
        ),
        (
            "unknown-ref.xml",
            r#"<shape type="sphere"><ref id="chalk"/></shape>"#,
            "unknown id 'chalk'",
        ),
        (
            "bad-number.xml",
            r#"<shape type="sphere"><float name="radius" value="1.5x"/></shape>"#,
            "'1.5x' is not a list of finite numbers",
        ),
        (
            "nan-colour.xml",
            r#"<bsdf type="diffuse" id="d"><rgb name="reflectance" value="0.5, nan, 0.5"/></bsdf><shape type="sphere"><ref id="d"/></shape>"#,
            "not a list of finite numbers",
        ),
        (
            "too-bright.xml",
            r#"<shape type="sphere"><bsdf type="diffuse"><rgb name="reflectance" value="1.2, 0.5, 0.5"/></bsdf></shape>"#,
            "must be <= 1",
        ),
        (
            "negative-radiance.xml",
            r#"<shape type="sphere"><emitter type="area"><rgb name="radiance" value="-1"/></emitter></shape>"#,
            ">= 0",
        ),
        (
            "distribution.xml",
            r#"<shape type="sphere"><bsdf type="roughconductor"><string name="distribution" value="phong"/></bsdf></shape>"#,
            "unknown microfacet distribution 'phong' (known: beckmann, ggx)",
        ),
        (
            "half-anisotropic.xml",
            r#"<shape type="sphere"><bsdf type="roughdielectric"><float name="alpha_u" value="0.1"/></bsdf></shape>"#,
            "alpha_u and alpha_v come together",
        ),
        (
            "negative-alpha.xml",
            r#"<shape type="sphere"><bsdf type="roughplastic"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="-0.1"/></bsdf></shape>"#,
            "alpha must be >= 0",
        ),
        (
            "bsdf.xml",
            r#"<shape type="sphere"><bsdf type="principled"/></shape>"#,
            "BSDF type 'principled' is not supported",
        ),
        (
            "blend.xml",
            r#"<shape type="sphere"><bsdf type="blendbsdf"/></shape>"#,
            "BSDF type 'blendbsdf' is not supported",
        ),
        (
            "projector.xml",
            r#"<emitter type="projector"/>"#,
            "emitter type 'projector' is not supported",
        ),
        (
            "medium.xml",
            r#"<medium type="homogeneous"/>"#,
            "participating media",
        ),
        (
            "shape.xml",
            r#"<shape type="heightfield"/>"#,
            "shape type 'heightfield' is not supported",
        ),
        (
            "param.xml",
            r#"<shape type="sphere"><float name="radius" value="$size"/></shape>"#,
            "no <default> defines",
        ),
        (
            "two-sides.xml",
            r#"<shape type="sphere"><bsdf type="twosided"><bsdf type="diffuse"/><bsdf type="diffuse"/></bsdf></shape>"#,
            "exactly one nested",
        ),
        (
            "transform.xml",
            r#"<shape type="sphere"><transform name="to_world"><scale x="1" y="2"/></transform></shape>"#,
            "similarity",
        ),
        (
            "hidden.xml",
            r#"<integrator type="path"><boolean name="hide_emitters" value="true"/></integrator>"#,
            "hide_emitters",
        ),
        (
            "depth.xml",
            r#"<integrator type="path"><integer name="max_depth" value="0"/></integrator>"#,
            "max_depth 0",
        ),
        (
            "spectral.xml",
            r#"<shape type="sphere"><bsdf type="diffuse"><spectrum name="reflectance" value="400:0.1, 700:0.5"/></bsdf></shape>"#,
            "wavelength:value",
        ),
        (
            "plastic.xml",
            r#"<shape type="sphere"><bsdf type="plastic"><float name="int_ior" value="1.3"/><float name="ext_ior" value="1.3"/></bsdf></shape>"#,
            "the coating's indices must differ",
        ),
        (
            "anisotropic-plastic.xml",
            r#"<shape type="sphere"><bsdf type="roughplastic"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.3"/></bsdf></shape>"#,
            "anisotropic roughness on a plastic is not supported",
        ),
        (
            "texture.xml",
            r#"<shape type="sphere"><bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf></shape>"#,
            "bitmap",
        ),
        (
            "bad-ply.xml",
            r#"<shape type="ply"><string name="filename" value="bad.ply"/></shape>"#,
            "bad.ply",
        ),
    ];
    write(
        "bad.ply",
        "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\nzz\n",
    );
    for (name, body, expect) in cases {
        let e = error_of(name, body);
        assert!(
            e.contains(name) && e.contains("(line ") && e.contains(expect),
            "{name}: expected file, line and {expect:?} in: {e}"
        );
    }
}

#[test]
fn malformed_xml_and_scene_level_problems() {
    let p = write(
        "broken.xml",
        "<scene version=\"3.0.0\">\n<shape type=\"obj\">\n</scene>\n",
    );
    let e = load_scene(&p, &Overrides::default()).unwrap_err().0;
    assert!(
        e.contains("broken.xml") && e.contains("malformed XML") && e.contains("3:"),
        "{e}"
    );

    let p = write("v2.xml", "<scene version=\"2.1.0\"/>");
    let e = load_scene(&p, &Overrides::default()).unwrap_err().0;
    assert!(
        e.contains("v2.xml (line 1)") && e.contains("version \"2.1.0\""),
        "{e}"
    );

    let p = write(
        "nosensor.xml",
        "<scene version=\"3.0.0\"><shape type=\"sphere\"/></scene>",
    );
    let e = load_scene(&p, &Overrides::default()).unwrap_err().0;
    assert!(e.contains("no <sensor>"), "{e}");

    let p = write(
        "loop.xml",
        "<scene version=\"3.0.0\"><include filename=\"loop.xml\"/></scene>",
    );
    let e = load_scene(&p, &Overrides::default()).unwrap_err().0;
    assert!(
        e.contains("form a cycle") && e.contains("loop.xml (line 1)"),
        "{e}"
    );
}

#[test]
fn ignorable_extras_are_warned_once_by_element() {
    let p = scene_with(
        "extras.xml",
        r#"<shape type="sphere"><float name="wobble" value="3"/>
           <bsdf type="diffuse"/></shape>
           <spline type="none"/>
           <bsdf type="diffuse"/>
           <emitter type="area"><rgb name="radiance" value="1"/></emitter>"#,
    );
    let s = load_scene(&p, &Overrides::default()).unwrap();
    let w = s.warnings.join("\n");
    for expect in [
        "(line 5): <float name=\"wobble\">: parameter 'wobble' of ",
        "extras.xml (line 5): <shape type=\"sphere\"> is not supported and was ignored",
        "(line 7): <spline type=\"none\">: <spline> is not supported",
        "(line 8): <bsdf type=\"diffuse\">: has no id",
        "(line 9): <emitter type=\"area\">: an area emitter outside a shape",
    ] {
        assert!(w.contains(expect), "missing {expect:?} in\n{w}");
    }
}

#[test]
fn thin_lens_parameters_are_checked_in_both_formats() {
    let p = write(
        "lens.xml",
        r#"<scene version="3.0.0"><sensor type="thinlens"><float name="fov" value="40"/><float name="aperture_radius" value="0.1"/></sensor></scene>"#,
    );
    let e = load_scene(&p, &Overrides::default()).unwrap_err().0;
    assert!(e.contains("focus_distance"), "{e}");
    let toml = std::fs::read_to_string("tests/xml/cornell.toml").unwrap();
    let no_focus = toml.replace("focus_distance = 900\n", "");
    let e = wavepath::parse_scene(
        &no_focus,
        "t.toml",
        Path::new("tests/xml"),
        &Overrides::default(),
    )
    .unwrap_err()
    .0;
    assert!(
        e.contains("[camera]") && e.contains("focus_distance"),
        "{e}"
    );
    let negative = toml.replace("aperture_radius = 4", "aperture_radius = -4");
    let e = wavepath::parse_scene(
        &negative,
        "t.toml",
        Path::new("tests/xml"),
        &Overrides::default(),
    )
    .unwrap_err()
    .0;
    assert!(e.contains("aperture_radius"), "{e}");
}

mod corrupted {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        // A fixed seed (the same cases every run) and room for rejected draws (the default cap of
    // 1,024 made the intersection properties, which reject a third of theirs, fail one run in ten).
    #![proptest_config(ProptestConfig {
        cases: 128,
        max_global_rejects: 1 << 20,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed),
        ..ProptestConfig::default()
    })]

        /// Cut, duplicated or replaced spans of a valid file load or fail with a message that
        /// names the file: never a panic. (The twin's meshes resolve from the scratch folder,
        /// so most cases end in an error about them, or earlier.)
        #[test]
        fn edits_of_a_valid_file_never_panic(at in 0.0f64..1.0, len in 0usize..40, what in 0u8..3, with in "[ a-z0-9<>/=\"$.,-]{0,12}") {
            let src = std::fs::read_to_string("tests/xml/cornell.xml").unwrap();
            let start = ((src.len() as f64 * at) as usize).min(src.len());
            let end = (start + len).min(src.len());
            let (start, end) = (src.floor_char_boundary(start), src.floor_char_boundary(end));
            let edited = match what {
                0 => format!("{}{}", &src[..start], &src[end..]),
                1 => format!("{}{}{}", &src[..end], &src[start..end], &src[end..]),
                _ => format!("{}{}{}", &src[..start], with, &src[end..]),
            };
            let dir = std::path::Path::new("tests/xml");
            let name = format!("corrupt-{}.xml", std::process::id());
            let path = dir.join(&name);
            std::fs::write(&path, &edited).unwrap();
            let result = load_scene(&path, &Overrides { width: Some(4), height: Some(4), ..Default::default() });
            std::fs::remove_file(&path).unwrap();
            if let Err(e) = result {
                prop_assert!(e.0.contains(&name), "{}", e.0);
            }
        }
    }
}

#[test]
fn far_clip_cuts_what_lies_beyond_it() {
    // A unit sphere 5 in front of the eye under a white sky: with far_clip 3 every camera ray
    // stops short of it and sees the sky (1); with far_clip 4.5 the sphere's near side (4) is
    // visible, and so it is in the TOML twin.
    let xml = |far: f64| {
        format!(
            r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="5"/>
            <float name="far_clip" value="{far}"/>
            <transform name="to_world"><lookat origin="0, 0, -5" target="0, 0, 0" up="0, 1, 0"/></transform>
            <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/></film>
            </sensor><emitter type="constant"/>
            <shape type="sphere"><float name="radius" value="1"/><bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf></shape></scene>"#
        )
    };
    let mean = |p: &Path| {
        let s = load_scene(p, &Overrides::default()).unwrap();
        render(&s, &RenderOptions::default()).film.image_mean()[1]
    };
    assert_eq!(mean(&write("far3.xml", &xml(3.0))), 1.0);
    assert_eq!(mean(&write("far45.xml", &xml(4.5))), 0.0);
    let toml = |far: &str| {
        format!(
            "[camera]\nposition = [0, 0, -5]\nlook_at = [0, 0, 0]\nfov = 5\nresolution = [4, 4]\n{far}\n\
             [background]\nradiance = [1, 1, 1]\n[materials.black]\ntype = \"diffuse\"\nalbedo = [0, 0, 0]\n\
             [[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"black\"\n"
        )
    };
    assert_eq!(mean(&write("far3.toml", &toml("far_clip = 3"))), 1.0);
    assert_eq!(mean(&write("far45.toml", &toml("far_clip = 4.5"))), 0.0);
    // Both integrators clip alike.
    let s = load_scene(
        &write("far3m.toml", &toml("far_clip = 3")),
        &Overrides::default(),
    )
    .unwrap();
    let opts = RenderOptions {
        integrator: wavepath::Integrator::Megakernel,
        ..Default::default()
    };
    assert_eq!(render(&s, &opts).film.image_mean()[1], 1.0);
}

#[test]
fn the_cornell_box_file_renders_as_mitsuba_renders_it() {
    // tests/xml/cornell-mitsuba.exr: Mitsuba 3.9.1 (scalar_rgb), 16,384 spp, by
    // `profiling/mitsuba_reference.py tests/xml/cornell.xml tests/xml/cornell-mitsuba.exr --spp 16384`.
    // 4096 spp of wavepath (seeds 1-3): relMSE 2.4e-4..2.5e-4, mean ratios within 0.3%, 8x8
    // blocks 0.0023..0.0025 apart on average and 0.012..0.027 at most. Before the OBJ without
    // normals got Mitsuba's angle-weighted vertex normals (it was shaded flat) the same file gave
    // mean ratios 0.943 / 0.964 / 0.998 and blocks 0.046 apart on average, 0.77 at most.
    let (e, b) = common::against_mitsuba(
        "tests/xml/cornell.xml",
        "tests/xml/cornell-mitsuba.exr",
        4096,
        1,
    );
    assert!(e.rel_mse < 4e-4, "relMSE {}", e.rel_mse);
    for r in b.mean_ratio {
        assert!((r - 1.0).abs() < 0.01, "mean ratio {r}");
    }
    assert!(
        b.mean_relative < 0.004,
        "mean block difference {}",
        b.mean_relative
    );
    assert!(b.max_relative < 0.05, "block difference {}", b.max_relative);
}
