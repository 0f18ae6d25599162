//! The architecture's rules that a compiler does not check (ARCHITECTURE.md): the renderer core
//! does not depend on the measuring tools' crates, and no integrator imports the other's
//! internals.

use std::path::Path;

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_core_needs_none_of_the_tools_crates() {
    let manifest: toml::Table = std::fs::read_to_string("Cargo.toml")
        .unwrap()
        .parse()
        .unwrap();
    let deps = manifest["dependencies"].as_table().unwrap();
    for name in ["clap", "plotters", "nv-flip"] {
        let optional = deps[name].get("optional").and_then(|v| v.as_bool());
        assert_eq!(
            optional,
            Some(true),
            "{name} must be an optional dependency"
        );
    }
    let tools: Vec<&str> = manifest["features"]["tools"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert!(["dep:clap", "dep:plotters", "dep:nv-flip"]
        .iter()
        .all(|d| tools.contains(d)));
    // Outside src/tools and main.rs, the crates appear only behind the feature.
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    for f in files {
        let s = f.to_string_lossy().replace('\\', "/");
        if s.starts_with("src/tools/") || s == "src/main.rs" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in text.lines().enumerate() {
            for name in ["clap::", "plotters::", "nv_flip::"] {
                if line.contains(name) {
                    assert!(
                        line.contains("cfg_attr(feature = \"tools\"")
                            || line.trim_start().starts_with("//"),
                        "{s}:{}: {name} outside the tools feature: {line}",
                        n + 1
                    );
                }
            }
        }
    }
}

#[test]
fn integrators_share_transport_and_not_each_other() {
    let mega = std::fs::read_to_string("src/megakernel.rs").unwrap();
    assert!(
        !mega.contains("crate::wavefront"),
        "megakernel.rs imports wavefront internals"
    );
    let mut files = Vec::new();
    rust_files(Path::new("src/wavefront"), &mut files);
    rust_files(Path::new("src/transport"), &mut files);
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(
            !text.contains("crate::megakernel"),
            "{}: imports the megakernel",
            f.display()
        );
        if f.starts_with("src/transport") {
            assert!(
                !text.contains("crate::wavefront"),
                "{}: transport imports wavefront",
                f.display()
            );
        }
    }
    // scene/file.rs and scene/mitsuba/ do not import each other.
    let file = std::fs::read_to_string("src/scene/file.rs").unwrap();
    assert!(
        !file.contains("mitsuba::"),
        "scene/file.rs imports the XML importer"
    );
    let mut xml = Vec::new();
    rust_files(Path::new("src/scene/mitsuba"), &mut xml);
    for f in xml {
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(
            !text.contains("file::"),
            "{}: imports scene/file.rs",
            f.display()
        );
    }
}
