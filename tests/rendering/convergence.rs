//! Convergence: with independent random numbers the Cornell box's MSE against a converged
//! reference falls as 1/spp, and max_depth leaves exactly its analytic truncation bias.

use crate::common;

use std::path::Path;
use wavepath::tools::converge::{log_log_slope, render_image, run};
use wavepath::{parse_scene, render, Overrides, RenderOptions};

#[test]
fn mse_falls_as_one_over_spp() {
    // 64x64, reference 2048 spp (independent seed); steps 4..256 spp. The fitted slope of log MSE
    // against log spp must be -1 +- 0.15. Seeds are fixed, so the outcome is reproducible; the
    // reference's own error (1/8 of the 256-spp step's) flattens the slope by < 0.03.
    let scene = Path::new("scenes/cornell-box.toml");
    let o = Overrides {
        width: Some(64),
        height: Some(64),
        sampler: Some(wavepath::sampling::SamplerKind::Independent),
        ..Default::default()
    };
    let (reference, _) = render_image(scene, &o, &RenderOptions::default(), 2048, 0xfeed).unwrap();
    let steps = run(scene, &o, &RenderOptions::default(), &reference, 4, 256, 1).unwrap();
    let mse: Vec<(f64, f64)> = steps.iter().map(|s| (s.spp as f64, s.mse)).collect();
    let slope = log_log_slope(&mse);
    let rel: Vec<(f64, f64)> = steps.iter().map(|s| (s.spp as f64, s.rel_mse)).collect();
    println!(
        "MSE slope {slope:.3}, relMSE slope {:.3}; steps {steps:?}",
        log_log_slope(&rel)
    );
    assert!((slope + 1.0).abs() < 0.15, "slope {slope}");
    assert!(
        steps.windows(2).all(|w| w[1].rel_mse < w[0].rel_mse * 1.2),
        "relMSE must fall"
    );
}

#[test]
fn max_depth_bias_is_the_analytic_truncation_error() {
    // Closed emitting sphere, albedo a = 0.5, Le = 1: the unlimited image is Le / (1 - a) = 2, and
    // max_depth = D leaves the bias -Le a^(D+1) / (1 - a). Measured bias within 5 combined
    // standard errors of the analytic value (false-failure rate < 1e-6 per case).
    let src = |d: i64| common::closed_sphere_scene(d, 64, 3, 5);
    let mean_se = |d: i64| {
        let s = parse_scene(
            &src(d),
            "furnace.toml",
            Path::new("."),
            &Overrides::default(),
        )
        .unwrap();
        let f = render(&s, &RenderOptions::default()).film;
        common::green_mean_se(&f)
    };
    let (unlimited, se_u) = mean_se(-1);
    for d in [1, 2, 4] {
        let (m, se) = mean_se(d);
        let bias = m - unlimited;
        let expect = -(0.5f64.powi(d as i32 + 1)) / 0.5;
        let tol = 5.0 * (se * se + se_u * se_u).sqrt();
        println!("max_depth {d}: bias {bias:.5} (analytic {expect:.5}, 5 se = {tol:.5})");
        assert!(
            (bias - expect).abs() < tol,
            "max_depth {d}: bias {bias} vs {expect}"
        );
    }
}

#[test]
fn sobol_has_lower_error_than_independent_numbers_at_equal_spp() {
    use wavepath::sampling::SamplerKind;
    // Same reference for both; at 16 and 64 spp the Owen-scrambled Sobol image must have lower
    // MSE and relMSE. Measured margins are printed (typically 2x in relMSE, more in MSE).
    let scene = Path::new("scenes/cornell-box.toml");
    let o = Overrides {
        width: Some(48),
        height: Some(48),
        sampler: Some(SamplerKind::Independent),
        ..Default::default()
    };
    let (reference, _) = render_image(scene, &o, &RenderOptions::default(), 2048, 0xbeef).unwrap();
    for spp in [16, 64] {
        let err = |s| {
            let (img, _) = render_image(
                scene,
                &Overrides {
                    sampler: Some(s),
                    ..o.clone()
                },
                &RenderOptions::default(),
                spp,
                3,
            )
            .unwrap();
            wavepath::tools::metrics::errors(&img, &reference)
        };
        let (ind, sob) = (err(SamplerKind::Independent), err(SamplerKind::Sobol));
        println!(
            "{spp} spp: independent MSE {:.3e} relMSE {:.3e}; sobol MSE {:.3e} relMSE {:.3e}",
            ind.mse, ind.rel_mse, sob.mse, sob.rel_mse
        );
        assert!(
            sob.mse < ind.mse && sob.rel_mse < ind.rel_mse,
            "{spp} spp: {sob:?} vs {ind:?}"
        );
    }
}

#[test]
fn fixed_roulette_survival_is_unbiased_and_clamping_is_bounded() {
    // The closed emitting sphere without a depth limit shows 2 (a = 0.5, Le = 1) under either
    // roulette rule (5 standard errors); clamping each sample's luminance at 1 caps every pixel
    // at 1 and so loses energy (the bias the accuracy report shows).
    let src = &common::closed_sphere_scene(-1, 64, 1, 9);
    for survival in [Some(0.8f32), Some(0.5)] {
        let o = Overrides {
            rr_survival: survival,
            ..Default::default()
        };
        let s = parse_scene(src, "rr.toml", Path::new("."), &o).unwrap();
        let f = render(&s, &RenderOptions::default()).film;
        let (m, se) = common::green_mean_se(&f);
        println!("rr_survival {survival:?}: mean {m} (se {se:.1e})");
        assert!((m - 2.0).abs() < 5.0 * se, "rr_survival {survival:?}: {m}");
    }
    let o = Overrides {
        clamp: Some(1.0),
        ..Default::default()
    };
    let s = parse_scene(src, "clamp.toml", Path::new("."), &o).unwrap();
    let f = render(&s, &RenderOptions::default()).film;
    assert!(f.pixels.iter().all(|p| p.mean()[1] <= 1.0 + 1e-6));
    let bad = parse_scene(
        src,
        "clamp.toml",
        Path::new("."),
        &Overrides {
            clamp: Some(-1.0),
            ..Default::default()
        },
    )
    .unwrap_err()
    .0;
    assert!(bad.contains("clamp"), "{bad}");
    let bad = parse_scene(
        src,
        "rr.toml",
        Path::new("."),
        &Overrides {
            rr_survival: Some(1.5),
            ..Default::default()
        },
    )
    .unwrap_err()
    .0;
    assert!(bad.contains("rr_survival"), "{bad}");
}

/// A checker-textured floor (an OBJ with UVs, the checker repeated 6 times) under a square area
/// light, with a sphere casting a soft shadow: texture edges are what correlated numbers would
/// show first.
fn textured_floor_scene(dir: &Path) -> std::path::PathBuf {
    let checker = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/textures/checker.png");
    std::fs::write(
        dir.join("floor.obj"),
        "v -2 0 -2\nv 2 0 -2\nv 2 0 2\nv -2 0 2\nvt 0 0\nvt 6 0\nvt 6 6\nvt 0 6\nvn 0 1 0\n\
         f 1/1/1 4/4/1 3/3/1\nf 1/1/1 3/3/1 2/2/1\n",
    )
    .unwrap();
    let scene = dir.join("textured.toml");
    std::fs::write(
        &scene,
        format!(
            r#"
[camera]
position = [0, 1.5, -3]
look_at = [0, 0, 0]
fov = 45
resolution = [32, 32]

[render]
max_depth = 5

[materials.checker]
type = "diffuse"
texture = "{}"

[materials.grey]
type = "diffuse"
albedo = [0.6, 0.6, 0.6]

[[shapes]]
type = "obj"
file = "floor.obj"
material = "checker"

[[shapes]]
type = "sphere"
center = [0, 0.5, 0]
radius = 0.5
material = "grey"

[[shapes]]
type = "quad"
corner = [-0.5, 2, -0.5]
edge1 = [1, 0, 0]
edge2 = [0, 0, 1]
material = "grey"
emission = [8, 8, 8]
"#,
            checker.display()
        ),
    )
    .unwrap();
    scene
}

#[test]
fn padded_pairs_converge_faster_than_independent_numbers() {
    use wavepath::sampling::SamplerKind;
    // Per scene, 32x32: a 4096-spp reference with independent numbers, then MSE at 4 and 64 spp
    // with each sampler (fixed seeds). The padded (0,2)-sequences must have at most 0.6x the
    // error of independent numbers at 64 spp, and their error must fall at least as fast (the
    // log-log slope no flatter than independent numbers' + 0.05). Scenes: the Cornell box
    // (diffuse interreflection, depth 7), spheres of glass and mirror (specular chains), the
    // material showcase, and a textured floor. Measured (seeds 5 and 6): MSE 2.5-11.9x lower,
    // slopes steeper by 0.01-0.68. Correlated pairs fail it: with one index shuffle shared by all
    // pairs (so that two pairs of a path differ by a constant XOR) the showcase gains only 1.4x
    // and its slope flattens by 0.09.
    let textured = textured_floor_scene(&common::scratch_dir("textured-convergence"));
    let scenes = [
        Path::new("scenes/cornell-box.toml").to_path_buf(),
        Path::new("scenes/cornell-spheres.toml").to_path_buf(),
        Path::new("scenes/material-showcase.toml").to_path_buf(),
        textured,
    ];
    let o = Overrides {
        width: Some(32),
        height: Some(32),
        ..Default::default()
    };
    for scene in &scenes {
        let independent = Overrides {
            sampler: Some(SamplerKind::Independent),
            ..o.clone()
        };
        let (reference, _) =
            render_image(scene, &independent, &RenderOptions::default(), 4096, 0xc0de).unwrap();
        let mse = |sampler, spp| {
            let o = Overrides {
                sampler: Some(sampler),
                ..o.clone()
            };
            let (img, _) = render_image(scene, &o, &RenderOptions::default(), spp, 5).unwrap();
            wavepath::tools::metrics::errors(&img, &reference).mse
        };
        let slope = |s| log_log_slope(&[(4.0, mse(s, 4)), (64.0, mse(s, 64))]);
        let (ind, pad) = (
            mse(SamplerKind::Independent, 64),
            mse(SamplerKind::PaddedSobol, 64),
        );
        let (ind_slope, pad_slope) = (
            slope(SamplerKind::Independent),
            slope(SamplerKind::PaddedSobol),
        );
        println!(
            "{}: 64 spp MSE independent {ind:.3e} padded {pad:.3e} ({:.2}x); slopes {ind_slope:.3} / {pad_slope:.3}",
            scene.display(),
            ind / pad
        );
        assert!(pad < 0.6 * ind, "{}: {pad} vs {ind}", scene.display());
        assert!(
            pad_slope < ind_slope + 0.05,
            "{}: slope {pad_slope} vs {ind_slope}",
            scene.display()
        );
    }
}

#[test]
fn padded_pairs_stay_unbiased_over_many_bounces() {
    // The closed emitting sphere (albedo 0.5, Le = 1, no depth limit, roulette from bounce 3):
    // every pixel's expectation is Le / (1 - a) = 2 however deep the paths go (streams to bounce
    // 30 and beyond). Within 5 standard errors (false-failure rate < 1e-6).
    let src = common::closed_sphere_scene(-1, 256, 3, 11);
    let o = Overrides {
        sampler: Some(wavepath::sampling::SamplerKind::PaddedSobol),
        ..Default::default()
    };
    let s = parse_scene(&src, "furnace.toml", Path::new("."), &o).unwrap();
    let f = render(&s, &RenderOptions::default()).film;
    let (m, se) = common::green_mean_se(&f);
    println!("padded furnace: {m:.5} +- {se:.5}");
    assert!((m - 2.0).abs() < 5.0 * se, "{m} +- {se}");
}
