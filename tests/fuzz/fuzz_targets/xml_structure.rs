//! Fuzz target: XML nesting and references. The input bytes are a small program that builds a
//! Mitsuba scene: nested BSDFs (deep nesting), ids and refs to them (self-references, cycles,
//! forward and unknown refs), and includes of the scene itself or of a second file (include
//! cycles). The importer must load or refuse every such scene by file and line, never overflow
//! the stack or panic, and what loads renders without a non-finite sample.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;
use wavepath::{load_scene, render, Overrides, RenderOptions};

const HEAD: &str = r#"<scene version="3.0.0"><sensor type="perspective"><float name="fov" value="40"/><film type="hdrfilm"><integer name="width" value="2"/><integer name="height" value="2"/></film></sensor><emitter type="constant"/>"#;

fn build(data: &[u8], main: &str, other: &str) -> (String, String) {
    let mut body = String::new();
    let mut open = 0usize;
    let mut second = String::from(r#"<scene version="3.0.0">"#);
    let mut bytes = data.iter().copied();
    while let Some(op) = bytes.next() {
        let arg = bytes.next().unwrap_or(0);
        match op % 8 {
            // Open a twosided BSDF, with an id when arg is odd, inside a shape at the top level.
            0 => {
                if open == 0 {
                    body += r#"<shape type="sphere">"#;
                }
                if arg % 2 == 1 {
                    body += &format!(r#"<bsdf type="twosided" id="b{}">"#, arg / 2 % 8);
                } else {
                    body += r#"<bsdf type="twosided">"#;
                }
                open += 1;
            }
            // Close one level (a diffuse BSDF innermost).
            1 if open > 0 => {
                body += r#"<bsdf type="diffuse"/></bsdf>"#;
                open -= 1;
                if open == 0 {
                    body += "</shape>";
                }
            }
            // A ref to an id that may be the one being defined, an outer one, or none.
            2 => body += &format!(r#"<ref id="b{}"/>"#, arg % 10),
            // A top-level declaration with an id.
            3 if open == 0 => {
                body += &format!(
                    r#"<bsdf type="twosided" id="b{}"><ref id="b{}"/></bsdf>"#,
                    arg % 8,
                    arg / 8 % 10
                )
            }
            // Many levels at once.
            4 => {
                for _ in 0..(arg as usize * 8) {
                    if open == 0 {
                        body += r#"<shape type="sphere">"#;
                    }
                    body += r#"<bsdf type="twosided">"#;
                    open += 1;
                }
            }
            // Includes: itself, the second file, or a missing one.
            5 if open == 0 => {
                let f = match arg % 3 {
                    0 => main,
                    1 => other,
                    _ => "missing.xml",
                };
                body += &format!(r#"<include filename="{f}"/>"#);
            }
            // The second file includes the first (a cycle) or declares an id.
            6 => {
                if arg % 2 == 0 {
                    second += &format!(r#"<include filename="{main}"/>"#);
                } else {
                    second += &format!(r#"<bsdf type="diffuse" id="b{}"/>"#, arg % 10);
                }
            }
            _ => body += r#"<shape type="sphere"><float name="radius" value="0.5"/></shape>"#,
        }
    }
    for _ in 0..open {
        body += r#"<bsdf type="diffuse"/></bsdf>"#;
    }
    if open > 0 {
        body += "</shape>";
    }
    second += "</scene>";
    (format!("{HEAD}{body}</scene>"), second)
}

fuzz_target!(|data: &[u8]| {
    let dir = std::env::temp_dir().join(format!("wavepath-fuzz-xml-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (main, other) = ("main.xml", "other.xml");
    let (text, second) = build(data, main, other);
    let path: PathBuf = dir.join(main);
    std::fs::write(&path, text).unwrap();
    std::fs::write(dir.join(other), second).unwrap();
    let o = Overrides {
        spp: Some(1),
        width: Some(2),
        height: Some(2),
        max_depth: Some(2),
        ..Default::default()
    };
    match load_scene(&path, &o) {
        Ok(scene) => assert_eq!(
            render(&scene, &RenderOptions::default()).film.nonfinite(),
            0
        ),
        // Every refusal names a file.
        Err(e) => assert!(e.0.contains(".xml"), "{}", e.0),
    }
});
