//! Fuzz target: the Mitsuba XML importer must load or refuse any file, never panic; what loads
//! renders (tiny) without a non-finite sample. The input is written next to the test scenes in
//! tests/xml/ so that relative mesh, texture and include paths can resolve.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use wavepath::{load_scene, render, Overrides, RenderOptions};

fuzz_target!(|data: &[u8]| {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../xml");
    let path = dir.join(format!("corrupt-fuzz-{}.xml", std::process::id()));
    std::fs::write(&path, data).unwrap();
    let o = Overrides {
        spp: Some(1),
        width: Some(2),
        height: Some(2),
        max_depth: Some(2),
        ..Default::default()
    };
    let loaded = load_scene(&path, &o);
    let _ = std::fs::remove_file(&path);
    if let Ok(scene) = loaded {
        assert_eq!(
            render(&scene, &RenderOptions::default()).film.nonfinite(),
            0
        );
    }
});
