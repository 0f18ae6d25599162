//! Long accumulation keeps its mean, and the non-finite sentinel counts instead of writing.

use std::path::Path;
use wavepath::film::{accumulate_sample, FilmPixel};
use wavepath::{load_scene, parse_scene, render, Overrides, RenderOptions};

#[test]
fn a_million_samples_keep_their_mean_to_1e_minus_6() {
    // A pixel that sees only a background of 0.3: each of 10^6 samples is exactly 0.3f32. An f32
    // running sum would drift by ~1e-3 relative; the film's f64 sums keep 1e-6.
    let src = r#"
[camera]
position = [0, 0, 0]
look_at = [0, 0, 1]
fov = 40
resolution = [1, 1]

[render]
spp = 1000000

[background]
radiance = [0.3, 0.3, 0.3]
"#;
    let scene = parse_scene(
        src,
        "accumulate.toml",
        Path::new("."),
        &Overrides::default(),
    )
    .unwrap();
    let out = render(&scene, &RenderOptions::default());
    let p = out.film.pixels[0];
    assert_eq!(p.count, 1_000_000);
    let expect = 0.3f32 as f64;
    assert!(
        (p.mean()[1] - expect).abs() <= 1e-6 * expect,
        "{}",
        p.mean()[1]
    );
    // The f32 sum the film avoids, for the record.
    let naive = (0..1_000_000).fold(0.0f32, |s, _| s + 0.3) as f64 / 1e6;
    println!(
        "f64 film mean error {:.2e}, f32 running sum error {:.2e}",
        (p.mean()[1] - expect).abs() / expect,
        (naive - expect).abs() / expect
    );
}

#[test]
fn non_finite_samples_are_counted_not_written() {
    let mut px = FilmPixel::default();
    accumulate_sample(&mut px, &[1.0, 2.0, 3.0]);
    accumulate_sample(&mut px, &[f32::NAN, 0.0, 0.0]);
    accumulate_sample(&mut px, &[0.0, f32::INFINITY, 0.0]);
    assert_eq!((px.count, px.nonfinite), (3, 2));
    assert_eq!(px.sum, [1.0, 2.0, 3.0]);
}

#[test]
fn every_shipped_scene_renders_with_no_non_finite_sample() {
    let mut scenes = wavepath::tools::bench::shipped_scenes(Path::new("scenes"));
    scenes.push("scenes/veach-bidir/scene.xml".into());
    for path in scenes {
        let o = Overrides {
            spp: Some(8),
            width: Some(48),
            height: Some(32),
            ..Default::default()
        };
        let scene = load_scene(&path, &o).unwrap();
        let out = render(&scene, &RenderOptions::default());
        assert_eq!(out.film.nonfinite(), 0, "{}", path.display());
        assert!(
            out.summary().contains("non-finite samples: 0"),
            "{}",
            out.summary()
        );
    }
}
