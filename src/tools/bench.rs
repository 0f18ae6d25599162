//! `wavepath bench`: throughput and stage-cost measurement. Per scene, integrator, thread count and
//! wave size: warm-up renders, then repeated renders, reported as median and spread of samples/s
//! and rays/s (camera, extension, shadow), time per stage and its share, paths alive per bounce,
//! peak memory, the wavefront / megakernel ratio, and, with several samplers, each sampler's time
//! per sample over the first one's (interleaved runs, paired ratios). Results go to a table on stdout and to JSON
//! (schema `wavepath-bench/1`, documented in profiling/README.md) and CSV, with the machine, the
//! commit and the settings recorded. Reads scene files; writes reports.

use crate::render::{render, Integrator, RenderOptions, RenderOutput};
use crate::sampling::SamplerKind;
use crate::scene::load_scene;
use crate::settings::Overrides;
use crate::simd::Isa;
use crate::stats::Stage;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
pub struct BenchConfig {
    pub scenes: Vec<PathBuf>,
    pub threads: Vec<usize>,
    pub wave_sizes: Vec<usize>,
    pub reps: usize,
    pub warmup: usize,
    pub overrides: Overrides,
    /// Also run the megakernel at every (threads, wave size) point, for the ratio.
    pub megakernel: bool,
    /// The wavefront runs once per sampler at every point (interleaved); the megakernel with the
    /// first. Empty: the scene's own sampler.
    pub samplers: Vec<SamplerKind>,
}

#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Spread {
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(values: &[f64]) -> Spread {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n == 0 {
            f64::NAN
        } else if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Spread {
            median,
            min: *v.first().unwrap_or(&f64::NAN),
            max: *v.last().unwrap_or(&f64::NAN),
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct StageCost {
    pub stage: &'static str,
    /// Median thread-seconds per render.
    pub seconds: f64,
    /// Share of all stage time.
    pub share: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchResult {
    pub scene: String,
    pub integrator: Integrator,
    pub sampler: SamplerKind,
    pub threads: usize,
    pub wave_size: usize,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub reps: usize,
    pub wall_seconds: Spread,
    pub samples_per_second: Spread,
    /// Samples/s of each repetition, in order (interleaved with the other integrator's).
    pub samples_per_rep: Vec<f64>,
    pub camera_rays_per_second: Spread,
    pub extension_rays_per_second: Spread,
    pub shadow_rays_per_second: Spread,
    pub stages: Vec<StageCost>,
    /// Paths alive at the start of each bounce, per camera sample (1.0 at bounce 0).
    pub paths_per_bounce: Vec<f64>,
    pub queue_bytes_per_worker: usize,
    pub nonfinite_samples: u64,
    /// Distinct primitives (each instanced mesh's triangles once).
    pub primitives: usize,
    /// Triangles the instances place (0 without instances).
    pub instanced_triangles: u64,
    pub instances: usize,
    /// Primitives in the image: the scene's own ones and every instance's triangles.
    pub placed_primitives: u64,
    /// The BVH build (both levels), and its bytes with the triangles it holds.
    pub bvh_build_seconds: f64,
    pub bvh_bytes: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct ScalingPoint {
    pub scene: String,
    pub integrator: Integrator,
    pub sampler: SamplerKind,
    pub wave_size: usize,
    pub threads: usize,
    pub samples_per_second: f64,
    pub speedup: f64,
    /// speedup / threads.
    pub efficiency: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Ratio {
    pub scene: String,
    pub threads: usize,
    pub wave_size: usize,
    /// Median wavefront samples/s over median megakernel samples/s.
    pub wavefront_over_megakernel: f64,
    /// Fastest wavefront rep over fastest megakernel rep: on a machine whose noise only ever slows
    /// runs down (other tenants, throttling), the least disturbed runs compare the code.
    pub best: f64,
    /// The ratio within each interleaved pair of repetitions (wavefront rep i, then megakernel
    /// rep i): median, min, max. Drift of the machine between reps cancels in these.
    pub paired: Spread,
}

#[derive(Clone, Debug, Serialize)]
pub struct Machine {
    pub cpu_model: String,
    pub logical_cores: usize,
    pub target_features: Vec<&'static str>,
    /// The vector level the wavefront's hot stages ran at (`--isa`, `WAVEPATH_ISA` or the
    /// widest supported) and its lanes.
    pub isa: &'static str,
    pub isa_lanes: usize,
    /// Every level this CPU runs.
    pub isa_supported: Vec<&'static str>,
    pub debug_assertions: bool,
    pub os: &'static str,
    pub arch: &'static str,
}

/// One sampler's cost against the first sampler of the bench, same scene and point (wavefront).
#[derive(Clone, Debug, Serialize)]
pub struct SamplerCost {
    pub scene: String,
    pub threads: usize,
    pub wave_size: usize,
    pub sampler: SamplerKind,
    pub baseline: SamplerKind,
    /// Wall time per sample over the baseline's, within each interleaved round of repetitions:
    /// median, min, max.
    pub time_ratio: Spread,
    /// The fastest repetition's time over the baseline's fastest.
    pub best: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Settings {
    pub reps: usize,
    pub warmup: usize,
    pub spp: Option<u32>,
    pub width: Option<u32>,
    pub height: Option<u32>,
    pub max_depth: Option<i64>,
    pub rr_start_depth: Option<u32>,
    pub seed: Option<u64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub schema: &'static str,
    pub wavepath_version: &'static str,
    pub commit: String,
    pub machine: Machine,
    pub settings: Settings,
    /// Peak resident set size of the process over the whole bench.
    pub peak_rss_bytes: u64,
    pub results: Vec<BenchResult>,
    pub scaling: Vec<ScalingPoint>,
    pub ratios: Vec<Ratio>,
    pub sampler_costs: Vec<SamplerCost>,
}

pub const SCHEMA: &str = "wavepath-bench/1";

pub fn machine() -> Machine {
    let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    let mut f = Vec::new();
    macro_rules! feature {
        ($($name:tt),*) => {$(if cfg!(target_feature = $name) { f.push($name); })*};
    }
    feature!("sse2", "sse4.1", "sse4.2", "avx", "avx2", "fma", "avx512f", "neon");
    Machine {
        cpu_model,
        logical_cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
        target_features: f,
        isa: Isa::active().name(),
        isa_lanes: Isa::active().width(),
        isa_supported: Isa::ALL
            .into_iter()
            .filter(|l| l.supported())
            .map(Isa::name)
            .collect(),
        debug_assertions: cfg!(debug_assertions),
        os: std::env::consts::OS,
        arch: std::env::consts::ARCH,
    }
}

/// The commit of the working directory, or "unknown" outside a git checkout.
pub fn commit() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// Peak resident set size (VmHWM) in bytes, where /proc reports it.
pub fn peak_rss_bytes() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<u64>().ok())
        })
        .map_or(0, |kb| kb * 1024)
}

/// Every `.toml` scene directly in `dir`, sorted.
pub fn shipped_scenes(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|e| e == "toml"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Renders one bench point for each of `integrators`, the repetitions interleaved (A B A B ...)
/// after the warm-ups, so that a machine whose speed drifts affects them alike.
fn measure(
    scene_path: &Path,
    cfg: &BenchConfig,
    integrators: &[Integrator],
    threads: usize,
    wave: usize,
) -> Result<Vec<BenchResult>, String> {
    let mut scene = load_scene(scene_path, &cfg.overrides).map_err(|e| e.0)?;
    let samplers = if cfg.samplers.is_empty() {
        vec![scene.settings.sampler]
    } else {
        cfg.samplers.clone()
    };
    // (integrator, sampler) points, rendered interleaved: every wavefront sampler, and the
    // megakernel with the first sampler.
    let points: Vec<(Integrator, SamplerKind)> = integrators
        .iter()
        .flat_map(|&i| {
            let n = if i == Integrator::Wavefront {
                samplers.len()
            } else {
                1
            };
            samplers[..n].iter().map(move |&s| (i, s))
        })
        .collect();
    let opts = |integrator| RenderOptions {
        integrator,
        threads,
        wave_size: wave,
        ..Default::default()
    };
    let mut runs: Vec<Vec<RenderOutput>> = points.iter().map(|_| Vec::new()).collect();
    for round in 0..cfg.warmup + cfg.reps.max(1) {
        for (k, &(integrator, sampler)) in points.iter().enumerate() {
            scene.settings.sampler = sampler;
            let out = render(&scene, &opts(integrator));
            if round >= cfg.warmup {
                runs[k].push(out);
            }
        }
    }
    Ok(points
        .iter()
        .zip(&runs)
        .map(|(&(i, s), r)| {
            scene.settings.sampler = s;
            summarise(scene_path, &scene, i, wave, r)
        })
        .collect())
}

fn summarise(
    scene_path: &Path,
    scene: &crate::scene::Scene,
    integrator: Integrator,
    wave: usize,
    runs: &[RenderOutput],
) -> BenchResult {
    let per =
        |f: &dyn Fn(&RenderOutput) -> f64| Spread::of(&runs.iter().map(f).collect::<Vec<_>>());
    let secs = |r: &RenderOutput| r.wall.as_secs_f64().max(1e-9);
    let total_stage: Vec<f64> = runs
        .iter()
        .map(|r| r.stats.total_stage_ns().max(1) as f64)
        .collect();
    let stages = Stage::ALL
        .iter()
        .filter(|s| runs[0].stats.stage_ns[**s as usize] > 0)
        .map(|s| {
            let seconds = per(&|r| r.stats.stage_ns[*s as usize] as f64 * 1e-9).median;
            let share = Spread::of(
                &runs
                    .iter()
                    .zip(&total_stage)
                    .map(|(r, t)| r.stats.stage_ns[*s as usize] as f64 / t)
                    .collect::<Vec<_>>(),
            )
            .median;
            StageCost {
                stage: s.name(),
                seconds,
                share,
            }
        })
        .collect();
    let first = &runs[0];
    let cam = first.stats.camera_rays.max(1) as f64;
    BenchResult {
        scene: scene_path.display().to_string(),
        integrator,
        sampler: scene.settings.sampler,
        threads: first.threads,
        wave_size: wave,
        width: scene.settings.width,
        height: scene.settings.height,
        spp: scene.settings.spp,
        reps: runs.len(),
        wall_seconds: per(&|r| secs(r)),
        samples_per_second: per(&|r| r.film.samples() as f64 / secs(r)),
        samples_per_rep: runs
            .iter()
            .map(|r| r.film.samples() as f64 / secs(r))
            .collect(),
        camera_rays_per_second: per(&|r| r.stats.camera_rays as f64 / secs(r)),
        extension_rays_per_second: per(&|r| r.stats.extension_rays as f64 / secs(r)),
        shadow_rays_per_second: per(&|r| r.stats.shadow_rays as f64 / secs(r)),
        stages,
        paths_per_bounce: first
            .stats
            .paths_per_bounce
            .iter()
            .map(|&n| n as f64 / cam)
            .collect(),
        queue_bytes_per_worker: first.queue_bytes_per_worker,
        nonfinite_samples: runs.iter().map(|r| r.film.nonfinite()).sum(),
        primitives: scene.primitive_count(),
        instanced_triangles: scene.instanced_triangles(),
        instances: scene.instance_count(),
        placed_primitives: scene.placed_primitives(),
        bvh_build_seconds: scene.accel.build_time.as_secs_f64(),
        bvh_bytes: scene.accel.bytes(),
    }
}

/// Runs the whole bench; `progress` gets one line per finished point.
pub fn run_bench(
    cfg: &BenchConfig,
    mut progress: impl FnMut(&BenchResult),
) -> Result<BenchReport, String> {
    let mut results = Vec::new();
    for scene in &cfg.scenes {
        for &t in &cfg.threads {
            for &w in &cfg.wave_sizes {
                let mut integrators = vec![Integrator::Wavefront];
                if cfg.megakernel {
                    integrators.push(Integrator::Megakernel);
                }
                for r in measure(scene, cfg, &integrators, t, w)? {
                    progress(&r);
                    results.push(r);
                }
            }
        }
    }
    let mut scaling = Vec::new();
    let mut ratios = Vec::new();
    for r in &results {
        let base = results
            .iter()
            .filter(|b| {
                b.scene == r.scene
                    && b.integrator == r.integrator
                    && b.sampler == r.sampler
                    && b.wave_size == r.wave_size
            })
            .min_by_key(|b| b.threads)
            .unwrap();
        let speedup =
            r.samples_per_second.median / base.samples_per_second.median * base.threads as f64;
        scaling.push(ScalingPoint {
            scene: r.scene.clone(),
            integrator: r.integrator,
            sampler: r.sampler,
            wave_size: r.wave_size,
            threads: r.threads,
            samples_per_second: r.samples_per_second.median,
            speedup,
            efficiency: speedup / r.threads as f64,
        });
        if r.integrator == Integrator::Wavefront {
            if let Some(m) = results.iter().find(|m| {
                m.integrator == Integrator::Megakernel
                    && m.sampler == r.sampler
                    && m.scene == r.scene
                    && m.threads == r.threads
                    && m.wave_size == r.wave_size
            }) {
                let pairs: Vec<f64> = r
                    .samples_per_rep
                    .iter()
                    .zip(&m.samples_per_rep)
                    .map(|(a, b)| a / b)
                    .collect();
                ratios.push(Ratio {
                    scene: r.scene.clone(),
                    threads: r.threads,
                    wave_size: r.wave_size,
                    wavefront_over_megakernel: r.samples_per_second.median
                        / m.samples_per_second.median,
                    best: r.samples_per_second.max / m.samples_per_second.max,
                    paired: Spread::of(&pairs),
                });
            }
        }
    }
    let mut sampler_costs = Vec::new();
    for r in results
        .iter()
        .filter(|r| r.integrator == Integrator::Wavefront)
    {
        // The first wavefront result of the point is the baseline (the first sampler).
        let base = results
            .iter()
            .find(|b| {
                b.integrator == Integrator::Wavefront
                    && b.scene == r.scene
                    && b.threads == r.threads
                    && b.wave_size == r.wave_size
            })
            .unwrap();
        if base.sampler == r.sampler {
            continue;
        }
        let pairs: Vec<f64> = r
            .samples_per_rep
            .iter()
            .zip(&base.samples_per_rep)
            .map(|(a, b)| b / a)
            .collect();
        sampler_costs.push(SamplerCost {
            scene: r.scene.clone(),
            threads: r.threads,
            wave_size: r.wave_size,
            sampler: r.sampler,
            baseline: base.sampler,
            time_ratio: Spread::of(&pairs),
            best: base.samples_per_second.max / r.samples_per_second.max,
        });
    }
    let o = &cfg.overrides;
    Ok(BenchReport {
        schema: SCHEMA,
        wavepath_version: env!("CARGO_PKG_VERSION"),
        commit: commit(),
        machine: machine(),
        settings: Settings {
            reps: cfg.reps,
            warmup: cfg.warmup,
            spp: o.spp,
            width: o.width,
            height: o.height,
            max_depth: o.max_depth,
            rr_start_depth: o.rr_start_depth,
            seed: o.seed,
        },
        peak_rss_bytes: peak_rss_bytes(),
        results,
        scaling,
        ratios,
        sampler_costs,
    })
}

/// The results as CSV: one row per result, stage seconds as columns.
pub fn to_csv(report: &BenchReport) -> String {
    let mut out = String::from("scene,integrator,sampler,threads,wave_size,width,height,spp,reps,samples_per_s_median,samples_per_s_min,samples_per_s_max,camera_rays_per_s,extension_rays_per_s,shadow_rays_per_s");
    for s in Stage::ALL {
        out += &format!(",{}_s", s.name());
    }
    out += ",queue_bytes_per_worker,commit,cpu\n";
    for r in &report.results {
        let integrator = match r.integrator {
            Integrator::Wavefront => "wavefront",
            Integrator::Megakernel => "megakernel",
        };
        out += &format!(
            "{},{},{},{},{},{},{},{},{},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1}",
            r.scene,
            integrator,
            sampler_name(r.sampler),
            r.threads,
            r.wave_size,
            r.width,
            r.height,
            r.spp,
            r.reps,
            r.samples_per_second.median,
            r.samples_per_second.min,
            r.samples_per_second.max,
            r.camera_rays_per_second.median,
            r.extension_rays_per_second.median,
            r.shadow_rays_per_second.median
        );
        for s in Stage::ALL {
            let v = r
                .stages
                .iter()
                .find(|c| c.stage == s.name())
                .map_or(0.0, |c| c.seconds);
            out += &format!(",{v:.4}");
        }
        out += &format!(
            ",{},{},\"{}\"\n",
            r.queue_bytes_per_worker, report.commit, report.machine.cpu_model
        );
    }
    out
}

/// The sampler's command-line name.
pub fn sampler_name(s: SamplerKind) -> &'static str {
    match s {
        SamplerKind::Independent => "independent",
        SamplerKind::PaddedSobol => "padded-sobol",
        SamplerKind::Sobol => "sobol",
    }
}

/// A human-readable table.
pub fn to_table(report: &BenchReport) -> String {
    let mut out = format!(
        "wavepath bench | commit {} | {} ({} logical cores, vector level {} ({} lanes), compiled \
         for {:?}) | peak RSS {:.1} MiB\n",
        report.commit,
        report.machine.cpu_model,
        report.machine.logical_cores,
        report.machine.isa,
        report.machine.isa_lanes,
        report.machine.target_features,
        report.peak_rss_bytes as f64 / (1 << 20) as f64
    );
    out += &format!(
        "{:<34} {:<10} {:<12} {:>3} {:>6} {:>22} {:>9} {:>9} {:>9}  stages (share of thread time)\n",
        "scene",
        "integrator",
        "sampler",
        "thr",
        "wave",
        "Msamples/s med [min,max]",
        "cam Mr/s",
        "ext Mr/s",
        "shd Mr/s"
    );
    for r in &report.results {
        let stages: Vec<String> = r
            .stages
            .iter()
            .map(|s| format!("{} {:.0}%", s.stage, 100.0 * s.share))
            .collect();
        out += &format!(
            "{:<34} {:<10} {:<12} {:>3} {:>6} {:>8.3} [{:.3},{:.3}] {:>9.2} {:>9.2} {:>9.2}  {}\n",
            r.scene,
            format!("{:?}", r.integrator).to_lowercase(),
            sampler_name(r.sampler),
            r.threads,
            r.wave_size,
            r.samples_per_second.median * 1e-6,
            r.samples_per_second.min * 1e-6,
            r.samples_per_second.max * 1e-6,
            r.camera_rays_per_second.median * 1e-6,
            r.extension_rays_per_second.median * 1e-6,
            r.shadow_rays_per_second.median * 1e-6,
            stages.join(", ")
        );
    }
    if !report.ratios.is_empty() {
        out += "wavefront / megakernel samples/s (median over median; best = fastest rep over fastest rep; paired = median [min, max] of the ratio within interleaved rep pairs):\n";
        for r in &report.ratios {
            out += &format!(
                "  {:<34} {} threads, wave {}: {:.3}   best {:.3}   paired {:.3} [{:.3}, {:.3}]\n",
                r.scene,
                r.threads,
                r.wave_size,
                r.wavefront_over_megakernel,
                r.best,
                r.paired.median,
                r.paired.min,
                r.paired.max
            );
        }
    }
    if !report.sampler_costs.is_empty() {
        out += "time per sample over the first sampler's (wavefront; paired = median [min, max] within interleaved rounds; best = fastest rep over fastest rep):\n";
        for c in &report.sampler_costs {
            out += &format!(
                "  {:<34} {} threads, wave {}: {} / {}: paired {:.3} [{:.3}, {:.3}]   best {:.3}\n",
                c.scene,
                c.threads,
                c.wave_size,
                sampler_name(c.sampler),
                sampler_name(c.baseline),
                c.time_ratio.median,
                c.time_ratio.min,
                c.time_ratio.max,
                c.best
            );
        }
    }
    let threads: std::collections::BTreeSet<usize> =
        report.scaling.iter().map(|s| s.threads).collect();
    if threads.len() > 1 {
        out += "scaling (speedup over the fewest threads, parallel efficiency):\n";
        for s in &report.scaling {
            out += &format!(
                "  {:<34} {:<10} {:<12} wave {:>6} {:>3} threads: {:.3} Msamples/s, speedup {:.2}, efficiency {:.0}%\n",
                s.scene,
                format!("{:?}", s.integrator).to_lowercase(),
                sampler_name(s.sampler),
                s.wave_size,
                s.threads,
                s.samples_per_second * 1e-6,
                s.speedup,
                100.0 * s.efficiency
            );
        }
    }
    out
}
