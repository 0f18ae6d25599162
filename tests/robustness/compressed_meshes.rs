//! Gzip-compressed meshes: an `.obj.gz` (with its MTL) and a `.ply.gz` load exactly as the plain
//! files do, and damaged gzip data or a bad face inside one is an error that names the file.

use crate::common;

use std::io::Write;
use std::path::Path;
use wavepath::{parse_scene, render, Overrides, RenderOptions, Scene};

const HEAD: &str = r#"
[camera]
position = [0.5, 0.5, -3]
look_at = [0.5, 0.5, 0]
fov = 40
resolution = [16, 16]

[render]
spp = 4

[background]
radiance = [0.2, 0.3, 0.4]
"#;

const OBJ: &str = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 1 1\n\
usemtl lamp\nf 1 3 2\nusemtl red\nf 1 3 4\nf 2 6 5\n";
const MTL: &str = "newmtl lamp\nKd 0.5 0.5 0.5\nKe 2 2 2\nnewmtl red\nKd 0.8 0.1 0.1\n";
const PLY: &str = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n\
property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n\
0 0 0.5\n1 0 0.5\n1 1 0.5\n0 1 0.5\n3 0 1 2\n3 0 2 3\n";

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

fn scene(dir: &Path, obj: &str, ply: &str) -> Result<Scene, String> {
    let src = format!(
        "{HEAD}\n[[shapes]]\ntype = \"obj\"\nfile = \"{obj}\"\n\n[[shapes]]\ntype = \"ply\"\nfile = \"{ply}\"\n"
    );
    parse_scene(&src, "gz.toml", dir, &Overrides::default()).map_err(|e| e.0)
}

#[test]
fn gzipped_meshes_load_and_render_as_the_plain_ones() {
    let dir = common::scratch_dir("gz-meshes");
    std::fs::write(dir.join("m.obj"), OBJ).unwrap();
    std::fs::write(dir.join("m.mtl"), MTL).unwrap();
    std::fs::write(dir.join("p.ply"), PLY).unwrap();
    std::fs::write(dir.join("m.obj.gz"), gzip(OBJ.as_bytes())).unwrap();
    std::fs::write(dir.join("p.ply.gz"), gzip(PLY.as_bytes())).unwrap();
    let plain = scene(&dir, "m.obj", "p.ply").unwrap();
    let packed = scene(&dir, "m.obj.gz", "p.ply.gz").unwrap();
    // Five triangles, the lamp's one of them an emitter (the MTL came through the .gz's mtllib).
    assert_eq!(plain.primitive_count(), 5);
    assert_eq!(packed.primitive_count(), 5);
    assert_eq!(plain.lights.emitters.len(), 1);
    assert_eq!(packed.lights.emitters.len(), 1);
    let a = render(&plain, &RenderOptions::default()).film;
    let b = render(&packed, &RenderOptions::default()).film;
    assert_eq!(common::film_bits(&a), common::film_bits(&b));
    // The emitter and the red triangle are in the image, not only the background.
    assert!(a.pixels.iter().any(|p| p.mean()[0] > 0.5));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn damaged_gzip_and_bad_faces_inside_one_are_errors_naming_the_file() {
    let dir = common::scratch_dir("gz-damaged");
    std::fs::write(dir.join("m.mtl"), MTL).unwrap();
    std::fs::write(dir.join("p.ply"), PLY).unwrap();
    let whole = gzip(OBJ.as_bytes());
    std::fs::write(dir.join("cut.obj.gz"), &whole[..whole.len() / 2]).unwrap();
    let e = scene(&dir, "cut.obj.gz", "p.ply").unwrap_err();
    assert!(
        e.contains("gz.toml") && e.contains("cut.obj.gz") && e.contains("gzip"),
        "{e}"
    );

    let ply = gzip(PLY.as_bytes());
    std::fs::write(dir.join("m.obj.gz"), gzip(OBJ.as_bytes())).unwrap();
    std::fs::write(dir.join("cut.ply.gz"), &ply[..ply.len() - 12]).unwrap();
    let e = scene(&dir, "m.obj.gz", "cut.ply.gz").unwrap_err();
    assert!(e.contains("cut.ply.gz") && e.contains("gzip"), "{e}");

    let bad = OBJ.replace("f 2 6 5", "f 2 6 9");
    std::fs::write(dir.join("bad.obj.gz"), gzip(bad.as_bytes())).unwrap();
    let e = scene(&dir, "bad.obj.gz", "p.ply").unwrap_err();
    assert!(
        e.contains("bad.obj.gz") && e.contains("line 12") && e.contains("vertex 9"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
