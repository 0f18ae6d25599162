//! The documentation runs as written: every TOML block in README.md, scenes/README.md and docs/
//! loads
//! (a block without a `[camera]` is a fragment and loads under a camera), and every
//! `cargo run` command in them runs, at a tiny resolution and sample count and
//! with its output files sent to a scratch folder.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

const DOCS: &[&str] = &[
    "README.md",
    "scenes/README.md",
    "docs/performance.md",
    "docs/accuracy.md",
];
const BIN: &str = env!("CARGO_BIN_EXE_wavepath");

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The fenced blocks of `lang` in a Markdown text, with the line each starts on.
fn blocks(text: &str, lang: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut current: Option<(usize, String)> = None;
    for (n, line) in text.lines().enumerate() {
        let fence = line.trim_start().strip_prefix("```");
        match (&mut current, fence) {
            (None, Some(tag)) if tag.trim() == lang => current = Some((n + 1, String::new())),
            (Some(_), Some(_)) => out.push(current.take().unwrap()),
            (Some((_, body)), None) => {
                body.push_str(line);
                body.push('\n');
            }
            _ => {}
        }
    }
    out
}

#[test]
fn every_toml_block_loads_and_renders() {
    let mut checked = 0;
    for doc in DOCS {
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        for (line, block) in blocks(&text, "toml") {
            let name = format!("{doc} block at line {line}");
            let src = if block.contains("[camera]") {
                block.clone()
            } else {
                format!(
                    "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\nfov = 40\nresolution = [8, 8]\n\
                     [[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\n\
                     emission = [1, 1, 1]\n{block}"
                )
            };
            let o = Overrides {
                spp: Some(1),
                width: Some(8),
                height: Some(8),
                ..Default::default()
            };
            // Paths in the examples are relative to the scenes folder, where the scenes live.
            let scene = parse_scene(&src, &name, &root().join("scenes"), &o)
                .unwrap_or_else(|e| panic!("{name} does not load: {e}"));
            let out = render(&scene, &RenderOptions::default());
            assert_eq!(out.film.nonfinite(), 0, "{name}");
            checked += 1;
        }
    }
    assert!(checked >= 3, "found only {checked} TOML blocks");
}

/// `cargo run --release -- ARGS` commands: in sh blocks and in inline code.
fn commands(text: &str) -> Vec<String> {
    const PREFIX: &str = "cargo run --release -- ";
    let mut out = Vec::new();
    for line in text.lines() {
        let mut rest = line;
        while let Some(i) = rest.find(PREFIX) {
            let after = &rest[i + PREFIX.len()..];
            let end = after.find(['`', '#']).unwrap_or(after.len());
            out.push(after[..end].trim().to_string());
            rest = &after[end..];
        }
    }
    out
}

/// Replaces `key`'s value (or appends `key value`).
fn set(args: &mut Vec<String>, key: &str, value: &str) {
    match args.iter().position(|a| a == key) {
        Some(i) if i + 1 < args.len() => args[i + 1] = value.to_string(),
        _ => args.extend([key.to_string(), value.to_string()]),
    }
}

#[test]
fn every_documented_command_runs() {
    let scratch = common::scratch_dir("docs");
    let mut ran = 0;
    for doc in DOCS {
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        for cmd in commands(&text) {
            let mut args: Vec<String> = cmd.split_whitespace().map(String::from).collect();
            // Outputs go to the scratch folder, under their own names.
            for key in ["-o", "--json", "--csv", "--charts", "--plot", "--trace"] {
                if let Some(i) = args.iter().position(|a| a == key) {
                    let name = Path::new(&args[i + 1]).file_name().unwrap().to_owned();
                    args[i + 1] = scratch.join(name).display().to_string();
                }
            }
            match args[0].as_str() {
                "render" => {
                    set(&mut args, "--spp", "1");
                    set(&mut args, "--resolution", "16x16");
                    args.push("--quiet".into());
                    if !args.iter().any(|a| a == "-o") {
                        set(
                            &mut args,
                            "-o",
                            &scratch.join("render.exr").display().to_string(),
                        );
                    }
                }
                "bench" => {
                    set(&mut args, "--spp", "1");
                    set(&mut args, "--resolution", "8x8");
                    set(&mut args, "--reps", "1");
                    set(&mut args, "--warmup", "0");
                }
                "converge" => {
                    set(&mut args, "--resolution", "8x8");
                    set(&mut args, "--ref-spp", "2");
                    set(&mut args, "--start-spp", "1");
                    set(&mut args, "--max-spp", "2");
                }
                _ => {}
            }
            let out = Command::new(BIN)
                .args(&args)
                .current_dir(root())
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "{doc}: `cargo run --release -- {cmd}` fails (run as {args:?}):\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
            ran += 1;
        }
    }
    assert!(ran >= 10, "found only {ran} commands");
    std::fs::remove_dir_all(&scratch).ok();
}
