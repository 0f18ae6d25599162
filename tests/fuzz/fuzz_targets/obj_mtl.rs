//! Fuzz target: an OBJ and its MTL (the input split at the first NUL byte) loaded through a scene
//! file must load or be refused, never panic; what loads renders without a non-finite sample.
#![no_main]
use libfuzzer_sys::fuzz_target;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

fuzz_target!(|data: &[u8]| {
    let (obj, mtl) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (data, &[][..]),
    };
    let dir = std::env::temp_dir().join(format!("wavepath-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut obj_text = b"mtllib f.mtl\n".to_vec();
    obj_text.extend_from_slice(obj);
    std::fs::write(dir.join("f.obj"), obj_text).unwrap();
    std::fs::write(dir.join("f.mtl"), mtl).unwrap();
    let src = "[camera]\nposition = [0, 0, -5]\nlook_at = [0, 0, 0]\nfov = 40\nresolution = [2, 2]\n[render]\nspp = 1\nmax_depth = 2\n[background]\nradiance = [1, 1, 1]\n[[shapes]]\ntype = \"obj\"\nfile = \"f.obj\"\n";
    let o = Overrides::default();
    if let Ok(scene) = parse_scene(src, "fuzz.toml", &dir, &o) {
        assert_eq!(
            render(&scene, &RenderOptions::default()).film.nonfinite(),
            0
        );
    }
});
