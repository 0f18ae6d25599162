//! Scale and position invariance: the Cornell box scaled by 1e-4, 1 and 1e4, and translated by 1e5,
//! renders the same image. The scene is recentred and rescaled by a power of two at load, so the
//! sample streams are the same and the images differ only by rounding: we assert a relMSE far
//! below the 16-spp noise level (which would be ~1e-1), i.e. the same paths, not just the same
//! statistics.

use std::path::Path;
use wavepath::tools::metrics::errors;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

fn cornell(scale: f64, translate: [f64; 3]) -> String {
    let p = |v: [f64; 3]| {
        format!(
            "[{}, {}, {}]",
            v[0] * scale + translate[0],
            v[1] * scale + translate[1],
            v[2] * scale + translate[2]
        )
    };
    format!(
        r#"
[camera]
position = {}
look_at = {}
fov = 39.3
resolution = [64, 64]

[render]
spp = 16
max_depth = 7
seed = 3

[[shapes]]
type = "obj"
file = "cornell-box/walls.obj"
transform = {{ scale = {scale:e}, translate = [{}, {}, {}] }}

[[shapes]]
type = "obj"
file = "cornell-box/blocks.obj"
transform = {{ scale = {scale:e}, translate = [{}, {}, {}] }}
"#,
        p([278.0, 273.0, -800.0]),
        p([278.0, 273.0, -799.0]),
        translate[0],
        translate[1],
        translate[2],
        translate[0],
        translate[1],
        translate[2]
    )
}

fn image(scale: f64, translate: [f64; 3]) -> (Vec<[f32; 3]>, u64) {
    let scene = parse_scene(
        &cornell(scale, translate),
        "scaled.toml",
        Path::new("scenes"),
        &Overrides::default(),
    )
    .unwrap();
    let out = render(&scene, &RenderOptions::default());
    (out.film.to_rgb(), out.film.nonfinite())
}

#[test]
fn cornell_box_is_the_same_at_every_scale_and_position() {
    let (reference, nf) = image(1.0, [0.0; 3]);
    assert_eq!(nf, 0);
    // Scales by powers of two would be exact; 1e-4 and 1e4 round the normalised coordinates.
    for (scale, t, bound) in [
        (1e-4, [0.0; 3], 1e-3),
        (1e4, [0.0; 3], 1e-3),
        (1.0, [1e5, 1e5, 1e5], 1e-3),
        (1e-4, [1e5, 0.0, 0.0], 1e-3),
    ] {
        let (img, nf) = image(scale, t);
        assert_eq!(nf, 0);
        let e = errors(&img, &reference);
        let m = |v: &[[f32; 3]]| v.iter().map(|p| p[1] as f64).sum::<f64>() / v.len() as f64;
        println!(
            "scale {scale:e}, translate {t:?}: relMSE {:.3e} against scale 1 (means {} vs {})",
            e.rel_mse,
            m(&img),
            m(&reference)
        );
        assert!(
            e.rel_mse < bound,
            "scale {scale}, translate {t:?}: relMSE {}",
            e.rel_mse
        );
        // No light leaks or lost contact shadows: the image means agree to 0.5%.
        let mean = |v: &[[f32; 3]]| v.iter().map(|p| p[1] as f64).sum::<f64>() / v.len() as f64;
        assert!((mean(&img) - mean(&reference)).abs() < 5e-3 * mean(&reference));
    }
}
