//! The command line: renders the shipped scene to EXR and PNG, honours overrides, and fails with a
//! message naming the file on bad input.

use crate::common;

use std::process::Command;

fn wavepath() -> Command {
    Command::new(env!("CARGO_BIN_EXE_wavepath"))
}

#[test]
fn renders_exr_and_png_with_overrides() {
    let dir = common::scratch_dir("cli");
    let exr = dir.join("c.exr");
    let out = wavepath()
        .args([
            "render",
            "scenes/cornell-box.toml",
            "--spp",
            "2",
            "--resolution",
            "40x30",
            "--threads",
            "1",
            "--quiet",
            "-o",
        ])
        .arg(&exr)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(
        summary.contains("2400 samples")
            && summary.contains("M samples/s")
            && summary.contains("shadow"),
        "{summary}"
    );
    let (w, h, px) = wavepath::output::read_exr(&exr).unwrap();
    assert_eq!((w, h), (40, 30));
    assert!(px
        .iter()
        .all(|p| p.iter().all(|c| c.is_finite() && *c >= 0.0)));
    assert!(px.iter().any(|p| p[0] > 0.0));

    let png = dir.join("c.png");
    let out = wavepath()
        .args([
            "render",
            "scenes/cornell-box.toml",
            "--spp",
            "1",
            "--width",
            "16",
            "--height",
            "8",
            "--exposure",
            "1",
            "--quiet",
            "-o",
        ])
        .arg(&png)
        .output()
        .unwrap();
    assert!(out.status.success());
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (16, 8));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_input_fails_with_a_message_naming_the_file() {
    let dir = common::scratch_dir("cli-bad");
    let scene = dir.join("broken.toml");
    std::fs::write(&scene, "[camera]\nposition = [0, 0, 0]\nlook_at = [0, 0, 1]\nfov = 40\nresolution = [8, 8]\n[[shapes]]\ntype = \"obj\"\nfile = \"missing.obj\"\n").unwrap();
    let out = wavepath()
        .arg("render")
        .arg(&scene)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.toml") && err.contains("shapes[0]") && err.contains("missing.obj"),
        "{err}"
    );
    let out = wavepath()
        .args(["render", "no-such-scene.toml"])
        .output()
        .unwrap();
    assert!(
        !out.status.success()
            && String::from_utf8_lossy(&out.stderr).contains("no-such-scene.toml")
    );
    let out = wavepath()
        .args(["render", "scenes/cornell-box.toml", "--spp", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("spp"));
    std::fs::remove_dir_all(&dir).ok();
}

/// `--isa` forces a level the summary names, refuses one this CPU lacks or does not know, and
/// `WAVEPATH_ISA` does the same; `env-map` writes the sky in Mitsuba's grid and refuses a scene
/// without an environment.
#[test]
fn vector_levels_and_env_map() {
    let dir = common::scratch_dir("cli-isa");
    let run = |args: &[&str], env: Option<&str>| {
        let mut c = wavepath();
        c.args(args);
        if let Some(v) = env {
            c.env("WAVEPATH_ISA", v);
        }
        let out = c.output().unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).to_string(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let exr = dir.join("c.exr");
    let exr = exr.to_str().unwrap();
    let render = |isa: &'static str| -> Vec<&str> {
        vec![
            "--isa",
            isa,
            "render",
            "scenes/cornell-box.toml",
            "--spp",
            "1",
            "--resolution",
            "16x16",
            "--quiet",
            "-o",
            exr,
        ]
    };
    let (ok, stdout, stderr) = run(&render("sse2"), None);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("sse2 (4 lanes) vectors"), "{stdout}");
    let (ok, _, stderr) = run(&render("avx3"), None);
    assert!(
        !ok && stderr.contains("--isa: unknown vector level 'avx3'"),
        "{stderr}"
    );
    let (ok, _, stderr) = run(
        &["render", "scenes/cornell-box.toml", "-o", exr],
        Some("sse5"),
    );
    assert!(
        !ok && stderr.contains("WAVEPATH_ISA: unknown vector level 'sse5'"),
        "{stderr}"
    );
    for level in ["avx2", "avx512"] {
        let supported = wavepath::simd::Isa::parse(level).is_ok();
        let (ok, stdout, stderr) = run(&render(level), None);
        assert_eq!(ok, supported, "{level}: {stderr}");
        if supported {
            assert!(stdout.contains(&format!("{level} (")), "{stdout}");
        } else {
            assert!(stderr.contains("not supported by this CPU"), "{stderr}");
        }
    }

    let map = dir.join("sky.exr");
    let (ok, stdout, stderr) = run(
        &[
            "env-map",
            "scenes/sun-sky.toml",
            "--width",
            "64",
            "-o",
            map.to_str().unwrap(),
        ],
        None,
    );
    assert!(ok, "{stderr}");
    assert!(stdout.contains("64x33"), "{stdout}");
    let (w, h, px) = wavepath::output::read_exr(&map).unwrap();
    assert_eq!((w, h), (64, 33));
    assert!(px
        .iter()
        .all(|p| p.iter().all(|c| c.is_finite() && *c > 0.0)));
    let (ok, _, stderr) = run(
        &[
            "env-map",
            "scenes/cornell-box.toml",
            "-o",
            map.to_str().unwrap(),
        ],
        None,
    );
    assert!(
        !ok && stderr.contains("cornell-box.toml: the scene has no environment"),
        "{stderr}"
    );
    let (ok, _, stderr) = run(&["env-map", "scenes/sun-sky.toml", "-o", "sky.png"], None);
    assert!(!ok && stderr.contains("-o"), "{stderr}");
}
