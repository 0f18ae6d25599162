//! Materials in whole renders: MIS is unbiased and beats either strategy alone, glass and mirrors
//! conserve energy, textures and MTL keys map as documented, shading normals never add energy.

use std::path::Path;
use wavepath::film::Film;
use wavepath::materials::{Material, MaterialKind};
use wavepath::scene::LightStrategy;
use wavepath::{parse_scene, render, Overrides, RenderOptions, Scene};

fn scene(src: &str, o: &Overrides) -> Scene {
    parse_scene(src, "test.toml", Path::new("."), o).unwrap()
}

fn rendered(src: &str, o: Overrides) -> Film {
    render(&scene(src, &o), &RenderOptions::default()).film
}

use crate::common;
use crate::common::green_mean_se as mean_se;

fn rel_mse(f: &Film, reference: &Film) -> f64 {
    let mut s = 0.0;
    for (a, b) in f.pixels.iter().zip(&reference.pixels) {
        let (a, b) = (a.mean(), b.mean());
        for c in 0..3 {
            s += (a[c] - b[c]).powi(2) / (b[c] * b[c] + 1e-2);
        }
    }
    s / (3.0 * f.pixels.len() as f64)
}

const GLOSSY: &str = r#"
[camera]
position = [0, 1.2, -3]
look_at = [0, 0, 0]
fov = 45
resolution = [48, 48]

[render]
max_depth = 1

[materials.glossy]
type = "metallic_roughness"
albedo = [0.9, 0.9, 0.9]
roughness = 0.12
metalness = 1.0

[[shapes]]
type = "quad"
corner = [-2, 0, -2]
edge1 = [0, 0, 4]
edge2 = [4, 0, 0]
material = "glossy"

[[shapes]]
type = "quad"
corner = [-0.4, 1.5, 0.6]
edge1 = [0.8, 0, 0]
edge2 = [0, 0, 0.8]
emission = [10, 10, 10]
"#;

#[test]
fn mis_is_unbiased_and_beats_each_strategy_alone() {
    let run = |strategy, spp, seed| {
        rendered(
            GLOSSY,
            Overrides {
                light_strategy: Some(strategy),
                spp: Some(spp),
                seed: Some(seed),
                ..Default::default()
            },
        )
    };
    let reference = run(LightStrategy::Mis, 2048, 99);
    let results: Vec<(LightStrategy, Film)> = [
        LightStrategy::LightOnly,
        LightStrategy::BsdfOnly,
        LightStrategy::Mis,
    ]
    .into_iter()
    .map(|s| (s, run(s, 16, 1)))
    .collect();
    // Means agree pairwise within 5 combined standard errors (false-failure rate < 1e-6 per pair).
    for (i, (sa, a)) in results.iter().enumerate() {
        for (sb, b) in &results[i + 1..] {
            let ((ma, ea), (mb, eb)) = (mean_se(a), mean_se(b));
            assert!(
                (ma - mb).abs() < 5.0 * (ea * ea + eb * eb).sqrt(),
                "{sa:?} {ma} vs {sb:?} {mb}"
            );
        }
    }
    let err: Vec<f64> = results
        .iter()
        .map(|(_, f)| rel_mse(f, &reference))
        .collect();
    println!(
        "relMSE at 16 spp: light only {:.4}, BSDF only {:.4}, MIS {:.4}",
        err[0], err[1], err[2]
    );
    assert!(
        err[2] < err[0] && err[2] < err[1],
        "MIS relMSE {} not below {} and {}",
        err[2],
        err[0],
        err[1]
    );
}

fn furnace(material: &str, max_depth: i64) -> String {
    crate::common::furnace_scene(material, 16, 8, max_depth)
}

#[test]
fn glass_and_mirror_spheres_are_invisible_in_energy() {
    // Every path through a clear glass sphere (IOR 1.5) carries throughput 1 (x 1/eta^2 in,
    // x eta^2 out) and escapes, so each sample is 1 unless max_depth cuts it; at max_depth 64 the
    // cut share is far below the 1% tolerance. The same holds for a white mirror after one bounce.
    for (m, depth) in [
        ("type = \"dielectric\"\nior = 1.5", 64),
        ("type = \"thin_dielectric\"\nior = 1.5", 64),
        ("type = \"mirror\"", 1),
    ] {
        let f = rendered(&furnace(m, depth), Overrides::default());
        let (mean, _) = mean_se(&f);
        assert!((mean - 1.0).abs() < 0.01, "{m}: mean {mean}");
        assert_eq!(f.nonfinite(), 0);
        assert!(f
            .pixels
            .iter()
            .all(|p| p.mean().iter().all(|c| *c <= 1.0 + 1e-4)));
    }
}

#[test]
fn rough_glass_receives_sampled_light_through_refraction() {
    // A rough glass sphere under a uniform background: light sampling must reach directions
    // behind the surface (through refraction), else MIS, which still down-weights the BSDF-sampled
    // paths there, loses their share. MIS and BSDF-only sampling are both unbiased, so their means
    // agree within 4 combined standard errors (false failure about 6e-5 per case). With light
    // sampled above the surface only (the fault this guards against), MIS was 9% darker: z = -14.
    for m in [
        "type = \"rough_dielectric\"\nior = 1.5\nroughness = 1.0",
        "type = \"rough_dielectric\"\nior = 1.5\nalpha_u = 0.9\nalpha_v = 0.5\ndistribution = \"beckmann\"",
    ] {
        let src = crate::common::furnace_scene(m, 16, 256, 32);
        let mean_of = |strategy| {
            mean_se(&rendered(
                &src,
                Overrides {
                    light_strategy: Some(strategy),
                    ..Default::default()
                },
            ))
        };
        let (mis, se_mis) = mean_of(LightStrategy::Mis);
        let (bsdf, se_bsdf) = mean_of(LightStrategy::BsdfOnly);
        let z = (mis - bsdf) / se_mis.hypot(se_bsdf);
        println!("{m}: MIS {mis} +- {se_mis}, BSDF only {bsdf} +- {se_bsdf}, z {z:.2}");
        assert!(z.abs() < 4.0, "{m}: MIS {mis} vs BSDF only {bsdf} (z {z:.1})");
    }
}

#[test]
fn textures_and_mtl_keys_map_as_documented() {
    let dir = common::scratch_dir("mtl");
    // A 2x1 texture: left texel red, right texel blue (sRGB 255 -> linear 1).
    let mut img = image::RgbImage::new(2, 1);
    img.put_pixel(0, 0, image::Rgb([255, 0, 0]));
    img.put_pixel(1, 0, image::Rgb([0, 0, 255]));
    img.save(dir.join("tex.png")).unwrap();
    std::fs::write(
        dir.join("m.mtl"),
        "newmtl tex\nKd 1 1 1\nmap_Kd tex.png\n\
         newmtl chrome\nillum 3\nKs 0.9 0.9 0.9\n\
         newmtl glass\nillum 7\nNi 1.33\n\
         newmtl pbr\nKd 0.5 0.5 0.5\nPr 0.25\nPm 1\n\
         newmtl plastic\nKd 0.5 0.1 0.1\nKs 0.5 0.5 0.5\nNs 100\n",
    )
    .unwrap();
    // A quad with UVs facing the camera (-z), plus tiny triangles using the other materials.
    let mut obj = String::from("mtllib m.mtl\nv -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl tex\nf 1/1 2/2 3/3 4/4\n");
    for (i, m) in ["chrome", "glass", "pbr", "plastic"].iter().enumerate() {
        let z = 5.0 + i as f32;
        obj += &format!(
            "usemtl {m}\nv 0 0 {z}\nv 0.01 0 {z}\nv 0 0.01 {z}\nf {0} {1} {2}\n",
            5 + 3 * i,
            6 + 3 * i,
            7 + 3 * i
        );
    }
    std::fs::write(dir.join("m.obj"), obj).unwrap();
    let src = r#"
[camera]
position = [0, 0, -3]
look_at = [0, 0, 0]
fov = 30
resolution = [32, 32]

[render]
spp = 64
max_depth = 1

[background]
radiance = [1, 1, 1]

[[shapes]]
type = "obj"
file = "m.obj"
"#;
    let s = parse_scene(src, "tex.toml", &dir, &Overrides::default()).unwrap();
    assert!(
        s.features.textures && s.features.delta && s.features.glossy && s.features.transmission
    );
    let kinds: Vec<MaterialKind> = s.material_kinds();
    // Every kind an MTL can name (a thin sheet has no MTL spelling).
    assert_eq!(kinds, MaterialKind::ALL[..4].to_vec());
    assert!(s.materials.contains(&Material::Mirror {
        tint: glam::Vec3A::splat(0.9)
    }));
    assert!(s.materials.contains(&Material::Dielectric { ior: 1.33 }));
    assert!(s.materials.iter().any(|m| matches!(m, Material::MetallicRoughness(mr) if mr.microfacet.alpha_x == 0.0625 && mr.microfacet.alpha_y == 0.0625 && mr.metalness == 1.0)));
    let alpha = (2.0f32 / 102.0).sqrt();
    assert!(s.materials.iter().any(|m| matches!(m, Material::MetallicRoughness(mr) if (mr.microfacet.alpha_x - alpha).abs() < 1e-6 && mr.metalness == 0.0)));
    // The textured quad under a white background shows the texture (diffuse plane: radiance = albedo).
    // Image +x is world -x here (camera looks down +z), so world-left red appears on the image's right.
    let f = render(&s, &RenderOptions::default()).film;
    // Mean of a 3x3 block: the environment is light-sampled, so single pixels are noisy.
    let px = |x: usize, y: usize| {
        let mut m = [0.0; 3];
        for dy in 0..3 {
            for dx in 0..3 {
                let p = f.pixels[(y + dy - 1) * 32 + x + dx - 1].mean();
                for c in 0..3 {
                    m[c] += p[c] / 9.0;
                }
            }
        }
        m
    };
    let (right, left) = (px(26, 16), px(5, 16));
    assert!(
        right[0] > 0.9 && right[2] < 0.1,
        "image right (texture left) {right:?}"
    );
    assert!(
        left[2] > 0.9 && left[0] < 0.1,
        "image left (texture right) {left:?}"
    );

    // A missing texture is an error naming the key and the file.
    std::fs::write(dir.join("m.mtl"), "newmtl tex\nmap_Kd nowhere.png\n").unwrap();
    let e = parse_scene(src, "tex.toml", &dir, &Overrides::default())
        .unwrap_err()
        .0;
    assert!(e.contains("map_Kd") && e.contains("nowhere.png"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn tilted_shading_normals_never_add_energy_or_nan() {
    // A diffuse quad whose vertex normals lean 80 degrees away from the face normal, under a white
    // background: a sample is albedo (escaped) or 0 (sampled under the geometric surface), never more.
    let dir = common::scratch_dir("normals");
    let (s, c) = (80f32.to_radians().sin(), 80f32.to_radians().cos());
    std::fs::write(
        dir.join("q.obj"),
        format!("v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvn {s} 0 {c}\nvn 0 {s} -{c}\nvn -{s} 0 {c}\nvn 0 -{s} -{c}\nf 1//1 2//2 3//3 4//4\n"),
    )
    .unwrap();
    let src = r#"
[camera]
position = [0, 0, -3]
look_at = [0, 0, 0]
fov = 30
resolution = [24, 24]

[render]
spp = 16
max_depth = -1

[background]
radiance = [1, 1, 1]

[materials.grey]
type = "diffuse"
albedo = [0.8, 0.8, 0.8]

[[shapes]]
type = "obj"
file = "q.obj"
material = "grey"
"#;
    let f = render(
        &parse_scene(src, "n.toml", &dir, &Overrides::default()).unwrap(),
        &RenderOptions::default(),
    )
    .film;
    assert_eq!(f.nonfinite(), 0);
    for p in &f.pixels {
        for c in p.mean() {
            assert!(c.is_finite() && c <= 1.0 + 1e-6, "{c}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
