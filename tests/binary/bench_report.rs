//! A tiny bench run produces JSON with the documented schema (stable keys) and matching CSV.

use crate::common;

use std::process::Command;

#[test]
fn tiny_bench_writes_the_documented_json_and_csv() {
    let dir = common::scratch_dir("bench");
    let (json, csv, charts) = (dir.join("b.json"), dir.join("b.csv"), dir.join("charts"));
    let out = Command::new(env!("CARGO_BIN_EXE_wavepath"))
        .args([
            "bench",
            "scenes/cornell-box.toml",
            "scenes/cornell-spheres.toml",
            "--spp",
            "1",
            "--resolution",
            "32x32",
            "--reps",
            "2",
            "--warmup",
            "0",
            "--threads",
            "1,2",
            "--wave-size",
            "256,1024",
        ])
        .arg("--json")
        .arg(&json)
        .arg("--csv")
        .arg(&csv)
        .arg("--charts")
        .arg(&charts)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["schema"], "wavepath-bench/1");
    for key in [
        "wavepath_version",
        "commit",
        "machine",
        "settings",
        "peak_rss_bytes",
        "results",
        "scaling",
        "ratios",
        "sampler_costs",
    ] {
        assert!(v.get(key).is_some(), "missing top-level key {key}");
    }
    for key in [
        "cpu_model",
        "logical_cores",
        "target_features",
        "isa",
        "isa_lanes",
        "isa_supported",
        "debug_assertions",
        "os",
        "arch",
    ] {
        assert!(v["machine"].get(key).is_some(), "missing machine.{key}");
    }
    // The level the bench ran at is one this CPU supports, with its lane count.
    let isa = v["machine"]["isa"].as_str().unwrap();
    let lanes = v["machine"]["isa_lanes"].as_u64().unwrap();
    assert!(v["machine"]["isa_supported"]
        .as_array()
        .unwrap()
        .iter()
        .any(|l| l == isa));
    assert_eq!(
        lanes,
        match isa {
            "avx512" => 16,
            "avx2" => 8,
            _ => 4,
        }
    );
    let results = v["results"].as_array().unwrap();
    // 2 scenes x 2 thread counts x 2 wave sizes x 2 integrators.
    assert_eq!(results.len(), 16);
    for r in results {
        for key in [
            "scene",
            "integrator",
            "sampler",
            "threads",
            "wave_size",
            "width",
            "height",
            "spp",
            "reps",
            "queue_bytes_per_worker",
            "nonfinite_samples",
            "primitives",
            "instanced_triangles",
            "instances",
            "placed_primitives",
            "bvh_build_seconds",
            "bvh_bytes",
        ] {
            assert!(r.get(key).is_some(), "missing results[].{key}");
        }
        // The Cornell box's 32 triangles, or the room's 12 and two spheres; no instances; at
        // least the primitives' 48 bytes each, and not much more.
        let prims = r["primitives"].as_u64().unwrap();
        assert!(prims == 32 || prims == 14, "{prims} primitives");
        assert_eq!(r["instanced_triangles"].as_u64(), Some(0));
        assert_eq!(r["instances"].as_u64(), Some(0));
        assert_eq!(r["placed_primitives"].as_u64(), Some(prims));
        let bytes = r["bvh_bytes"].as_u64().unwrap();
        assert!(
            bytes > prims * 48 && bytes < prims * 200,
            "{bytes} BVH bytes"
        );
        for key in [
            "wall_seconds",
            "samples_per_second",
            "camera_rays_per_second",
            "extension_rays_per_second",
            "shadow_rays_per_second",
        ] {
            let s = &r[key];
            let (med, min, max) = (
                s["median"].as_f64().unwrap(),
                s["min"].as_f64().unwrap(),
                s["max"].as_f64().unwrap(),
            );
            assert!(min <= med && med <= max && min > 0.0, "{key}: {s}");
        }
        assert_eq!(r["nonfinite_samples"], 0);
        let shares: f64 = r["stages"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s["share"].as_f64().unwrap())
            .sum();
        assert!((shares - 1.0).abs() < 0.05, "stage shares sum to {shares}");
        let bounces = r["paths_per_bounce"].as_array().unwrap();
        assert!((bounces[0].as_f64().unwrap() - 1.0).abs() < 1e-9);
        assert!(
            bounces
                .windows(2)
                .all(|w| w[1].as_f64().unwrap() <= w[0].as_f64().unwrap() + 1e-9),
            "occupancy must not grow"
        );
    }
    assert_eq!(v["ratios"].as_array().unwrap().len(), 8);
    assert_eq!(v["scaling"].as_array().unwrap().len(), 16);
    let csv = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(csv.lines().count(), 17);
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .starts_with("scene,integrator,sampler,threads,wave_size"));
    for chart in ["stage-breakdown.svg", "thread-scaling.svg"] {
        let svg = std::fs::read_to_string(charts.join(chart)).unwrap();
        assert!(svg.starts_with("<svg") && svg.len() > 1000, "{chart}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_bench_of_several_samplers_reports_each_ones_cost() {
    let dir = common::scratch_dir("bench-samplers");
    let json = dir.join("s.json");
    let out = Command::new(env!("CARGO_BIN_EXE_wavepath"))
        .args([
            "bench",
            "scenes/cornell-box.toml",
            "--spp",
            "1",
            "--resolution",
            "16x16",
            "--reps",
            "2",
            "--warmup",
            "0",
            "--threads",
            "1",
            "--no-megakernel",
            "--sampler",
            "independent,padded-sobol,sobol",
        ])
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("padded-sobol / independent"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let samplers: Vec<&str> = v["results"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["sampler"].as_str().unwrap())
        .collect();
    assert_eq!(samplers, ["independent", "padded_sobol", "sobol"]);
    let costs = v["sampler_costs"].as_array().unwrap();
    assert_eq!(costs.len(), 2);
    for (c, name) in costs.iter().zip(["padded_sobol", "sobol"]) {
        assert_eq!(c["sampler"], name);
        assert_eq!(c["baseline"], "independent");
        let t = &c["time_ratio"];
        let (med, min, max) = (
            t["median"].as_f64().unwrap(),
            t["min"].as_f64().unwrap(),
            t["max"].as_f64().unwrap(),
        );
        assert!(min <= med && med <= max && min > 0.0, "{t}");
        assert!(c["best"].as_f64().unwrap() > 0.0);
    }
    std::fs::remove_dir_all(&dir).ok();
}
