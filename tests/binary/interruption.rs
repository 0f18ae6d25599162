//! An interrupted render keeps every finished sample: per-pixel counts stay consistent and the
//! image of what finished is written.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use wavepath::{load_scene, render, Overrides, RenderOptions};

#[test]
fn interrupt_mid_render_keeps_finished_samples() {
    let o = Overrides {
        spp: Some(100_000),
        width: Some(32),
        height: Some(32),
        ..Default::default()
    };
    let scene = load_scene(Path::new("scenes/cornell-box.toml"), &o).unwrap();
    let flag = Arc::new(AtomicBool::new(false));
    let setter = {
        let f = flag.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(300));
            f.store(true, Ordering::SeqCst);
        })
    };
    let out = render(
        &scene,
        &RenderOptions {
            progress: false,
            interrupt: Some(flag),
            ..Default::default()
        },
    );
    setter.join().unwrap();
    assert!(out.interrupted && !out.complete(&scene));
    let samples = out.film.samples();
    let total = 32 * 32 * 100_000u64;
    assert!(samples > 0 && samples < total, "{samples} of {total}");
    // Pixels differ in count by at most the samples of one pass (passes grow to 64).
    let (lo, hi) = out.film.sample_range();
    assert!(lo > 0 && hi - lo <= 64, "{lo}..{hi}");
    assert!(out
        .film
        .pixels
        .iter()
        .all(|p| p.mean().iter().all(|c| c.is_finite())));
    assert!(out.summary().contains("samples"));
}

#[test]
fn interrupt_before_start_renders_nothing() {
    let o = Overrides {
        spp: Some(4),
        width: Some(8),
        height: Some(8),
        ..Default::default()
    };
    let scene = load_scene(Path::new("scenes/cornell-box.toml"), &o).unwrap();
    let out = render(
        &scene,
        &RenderOptions {
            progress: false,
            interrupt: Some(Arc::new(AtomicBool::new(true))),
            ..Default::default()
        },
    );
    assert!(out.interrupted);
    assert_eq!(out.film.samples(), 0);
}
