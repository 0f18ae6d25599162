//! The same scene and seed give the same image, bit for bit, on any thread count and wave size.

use crate::common;

use std::path::Path;
use wavepath::sampling::SamplerKind;
use wavepath::{load_scene, render, Overrides, RenderOptions};

fn film_bits(sampler: SamplerKind, threads: usize, wave_size: usize, seed: u64) -> Vec<u64> {
    let o = Overrides {
        sampler: Some(sampler),
        spp: Some(4),
        width: Some(48),
        height: Some(48),
        seed: Some(seed),
        ..Default::default()
    };
    let scene = load_scene(Path::new("scenes/cornell-box.toml"), &o).unwrap();
    let opts = RenderOptions {
        threads,
        wave_size,
        ..Default::default()
    };
    common::film_bits(&render(&scene, &opts).film)
}

#[test]
fn identical_for_threads_and_wave_sizes() {
    for s in [
        SamplerKind::Independent,
        SamplerKind::PaddedSobol,
        SamplerKind::Sobol,
    ] {
        let reference = film_bits(s, 1, 4096, 5);
        assert_eq!(reference, film_bits(s, 2, 4096, 5), "{s:?}: 1 vs 2 threads");
        assert_eq!(
            reference,
            film_bits(s, 2, 333, 5),
            "{s:?}: wave 4096 vs 333"
        );
        assert_eq!(reference, film_bits(s, 1, 64, 5), "{s:?}: wave 4096 vs 64");
        assert_ne!(
            reference,
            film_bits(s, 1, 4096, 6),
            "{s:?}: a different seed must change the image"
        );
    }
}
