//! Fuzz target: the TOML scene parser must parse or refuse any input, never panic; what parses
//! renders (tiny) without a non-finite sample.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let o = Overrides {
        spp: Some(1),
        width: Some(2),
        height: Some(2),
        max_depth: Some(2),
        ..Default::default()
    };
    if let Ok(scene) = parse_scene(src, "fuzz.toml", Path::new("/nonexistent"), &o) {
        assert_eq!(
            render(&scene, &RenderOptions::default()).film.nonfinite(),
            0
        );
    }
});
