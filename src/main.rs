//! The `wavepath` command line: a thin layer over the library.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use wavepath::output::{write_image, ToneMap};
use wavepath::scene::LightStrategy;
use wavepath::{load_scene, render, Integrator, Overrides, RenderOptions};

#[derive(Parser)]
#[command(
    name = "wavepath",
    version,
    about = "A wavefront, data-oriented CPU path tracer"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene file to an image.
    Render(RenderArgs),
    /// Measure throughput and stage costs (see profiling/README.md).
    Bench(BenchArgs),
    /// Error against a reference as spp doubles (MSE, relMSE, efficiency per step).
    Converge(ConvergeArgs),
    /// Error of an image against a reference (both EXR): MSE and relMSE per DESIGN.md section 6.
    Diff {
        image: PathBuf,
        reference: PathBuf,
        /// Block size of the block-mean comparison (pixels).
        #[arg(long, default_value_t = 16)]
        block: u32,
    },
}

#[derive(clap::Args)]
struct ConvergeArgs {
    scene: PathBuf,
    /// Reference EXR; without it one is rendered at --ref-spp (independent seed) and cached.
    #[arg(long)]
    reference: Option<PathBuf>,
    #[arg(long, default_value_t = 1024)]
    ref_spp: u32,
    #[arg(long, default_value_t = 1)]
    start_spp: u32,
    #[arg(long, default_value_t = 256)]
    max_spp: u32,
    #[arg(long, value_parser = parse_resolution)]
    resolution: Option<(u32, u32)>,
    #[arg(long, allow_hyphen_values = true)]
    max_depth: Option<i64>,
    #[arg(long)]
    threads: Option<usize>,
    /// Random numbers of the measured renders (the reference always uses independent ones).
    #[arg(long, value_enum)]
    sampler: Option<wavepath::sampling::SamplerKind>,
    /// Compare settings on one plot: KEY=V1,V2,... (sampler, light_strategy, env_sampling,
    /// rr_start_depth, max_depth, wave_size, threads).
    #[arg(long)]
    sweep: Option<String>,
    /// Error-vs-time plot (log-log SVG), one curve per setting.
    #[arg(long)]
    plot: Option<PathBuf>,
    #[arg(long)]
    csv: Option<PathBuf>,
    #[arg(long)]
    json: Option<PathBuf>,
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Scene files (default: every .toml in scenes/).
    scenes: Vec<PathBuf>,
    /// Thread counts, e.g. 1,2,4.
    #[arg(long, value_delimiter = ',', default_value = "2")]
    threads: Vec<usize>,
    /// Wave sizes, e.g. 1024,4096,16384.
    #[arg(long, value_delimiter = ',', default_value = "4096")]
    wave_size: Vec<usize>,
    /// Timed repetitions per point.
    #[arg(long, default_value_t = 5)]
    reps: usize,
    /// Untimed warm-up renders per point.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    #[arg(long, default_value_t = 8)]
    spp: u32,
    /// WIDTHxHEIGHT.
    #[arg(long, value_parser = parse_resolution, default_value = "512x512")]
    resolution: (u32, u32),
    /// Scattering events (pbrt convention; Mitsuba's max_depth minus 1).
    #[arg(long, default_value_t = 7, allow_hyphen_values = true)]
    max_depth: i64,
    #[arg(long, default_value_t = 5)]
    rr_start_depth: u32,
    #[arg(long)]
    seed: Option<u64>,
    /// Skip the megakernel runs (no ratio).
    #[arg(long)]
    no_megakernel: bool,
    /// Shade in queue order instead of grouped by material kind.
    #[arg(long)]
    no_material_split: bool,
    /// Write the report as JSON (schema wavepath-bench/1).
    #[arg(long)]
    json: Option<PathBuf>,
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write stage-breakdown.svg and thread-scaling.svg into this folder.
    #[arg(long)]
    charts: Option<PathBuf>,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scene file (TOML, see scenes/README.md).
    scene: PathBuf,
    /// Output image: .exr (linear float) or .png (tone-mapped sRGB).
    #[arg(short, long, default_value = "render.exr")]
    output: PathBuf,
    /// Samples per pixel.
    #[arg(long)]
    spp: Option<u32>,
    /// Scattering events per path (pbrt convention; Mitsuba's max_depth minus 1); -1 = unlimited.
    #[arg(long, allow_hyphen_values = true)]
    max_depth: Option<i64>,
    #[arg(long)]
    width: Option<u32>,
    #[arg(long)]
    height: Option<u32>,
    /// WIDTHxHEIGHT, e.g. 1024x576.
    #[arg(long, value_parser = parse_resolution, conflicts_with_all = ["width", "height"])]
    resolution: Option<(u32, u32)>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    #[arg(long)]
    seed: Option<u64>,
    /// Depth from which Russian roulette may end paths.
    #[arg(long)]
    rr_start_depth: Option<u32>,
    /// Paths per wave.
    #[arg(long)]
    wave_size: Option<usize>,
    /// PNG exposure in stops (the EXR is always written unscaled).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// PNG tone mapping.
    #[arg(long, value_enum, default_value_t = ToneMap::Clamp)]
    tonemap: ToneMap,
    /// How direct light is estimated.
    #[arg(long, value_enum)]
    light_strategy: Option<LightStrategy>,
    /// Render without the scene's emitters (environment only).
    #[arg(long)]
    no_area_lights: bool,
    /// Render without the scene's environment / background.
    #[arg(long)]
    no_environment: bool,
    /// Fixed Russian-roulette survival probability (default: the throughput rule).
    #[arg(long)]
    rr_survival: Option<f32>,
    /// Clamp each sample's luminance (biased: trades fireflies for energy).
    #[arg(long)]
    clamp: Option<f32>,
    /// Random numbers: independent, or Owen-scrambled Sobol.
    #[arg(long, value_enum)]
    sampler: Option<wavepath::sampling::SamplerKind>,
    /// How next-event estimation samples the environment.
    #[arg(long, value_enum)]
    env_sampling: Option<wavepath::scene::EnvSampling>,
    /// Shade hits in queue order instead of grouped by material kind (to measure the grouping).
    #[arg(long)]
    no_material_split: bool,
    /// Which integrator runs the paths.
    #[arg(long, value_enum, default_value_t = Integrator::Wavefront)]
    integrator: Integrator,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Write a Chrome trace of the stage spans (open in Perfetto / chrome://tracing).
    #[arg(long)]
    trace: Option<PathBuf>,
}

fn parse_resolution(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("'{s}' is not WIDTHxHEIGHT"))?;
    let w = w
        .trim()
        .parse()
        .map_err(|_| format!("bad width in '{s}'"))?;
    let h = h
        .trim()
        .parse()
        .map_err(|_| format!("bad height in '{s}'"))?;
    Ok((w, h))
}

fn main() -> ExitCode {
    use tracing_subscriber::prelude::*;
    let cli = Cli::parse();
    let filter =
        || tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into());
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(filter());
    // The chrome layer sees every stage span (one per stage per wave); the guard flushes on drop.
    let trace_file = match &cli.command {
        Command::Render(a) => a.trace.clone(),
        _ => None,
    };
    let (chrome, _guard) = match trace_file {
        Some(f) => {
            let (layer, guard) = tracing_chrome::ChromeLayerBuilder::new()
                .file(f)
                .include_args(true)
                .build();
            (
                Some(layer.with_filter(tracing_subscriber::filter::LevelFilter::TRACE)),
                Some(guard),
            )
        }
        None => (None, None),
    };
    tracing_subscriber::registry().with(fmt).with(chrome).init();
    match cli.command {
        Command::Render(args) => run_render(args),
        Command::Bench(args) => run_bench(args),
        Command::Diff {
            image,
            reference,
            block,
        } => run_diff(&image, &reference, block),
        Command::Converge(args) => run_converge(args),
    }
}

fn run_converge(a: ConvergeArgs) -> ExitCode {
    let o = Overrides {
        width: a.resolution.map(|r| r.0),
        height: a.resolution.map(|r| r.1),
        max_depth: a.max_depth,
        threads: a.threads,
        ..Default::default()
    };
    let reference = match &a.reference {
        Some(p) => match wavepath::output::read_exr(p) {
            Ok((_, _, px)) => {
                eprintln!("reference: {}", p.display());
                px
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        },
        None => {
            let stem = a
                .scene
                .file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy().to_string());
            let res = a
                .resolution
                .map_or("file".into(), |r| format!("{}x{}", r.0, r.1));
            let depth = a.max_depth.map_or("file".into(), |d| d.to_string());
            let cache = PathBuf::from("target/wavepath-references")
                .join(format!("{stem}-{res}-d{depth}-{}spp.exr", a.ref_spp));
            match wavepath::output::read_exr(&cache) {
                Ok((_, _, px)) => {
                    eprintln!("reference: cached {}", cache.display());
                    px
                }
                Err(_) => {
                    eprintln!(
                        "reference: rendering {} spp (independent seed), caching it as {}",
                        a.ref_spp,
                        cache.display()
                    );
                    let o = Overrides {
                        spp: Some(a.ref_spp),
                        seed: Some(0x5eed_0f_5eed),
                        ..o.clone()
                    };
                    let scene = match load_scene(&a.scene, &o) {
                        Ok(s) => s,
                        Err(e) => {
                            eprintln!("error: {e}");
                            return ExitCode::FAILURE;
                        }
                    };
                    let out = render(
                        &scene,
                        &RenderOptions {
                            progress: true,
                            ..Default::default()
                        },
                    );
                    let _ = std::fs::create_dir_all(cache.parent().unwrap());
                    if let Err(e) = write_image(&cache, &out.film, 0.0, ToneMap::Clamp) {
                        eprintln!("warning: reference not cached: {e}");
                    }
                    out.film.to_rgb()
                }
            }
        }
    };
    let o = Overrides {
        sampler: a.sampler,
        ..o
    };
    let settings = match &a.sweep {
        Some(spec) => match wavepath::converge::sweep(spec, &o) {
            Ok(v) => v,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::FAILURE;
            }
        },
        None => vec![("default".to_string(), o.clone())],
    };
    let mut curves = Vec::new();
    for (label, o) in &settings {
        match wavepath::converge::run(&a.scene, o, &reference, a.start_spp, a.max_spp, 1) {
            Ok(steps) => curves.push((label.clone(), steps)),
            Err(e) => {
                eprintln!("error: {label}: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    let mut table = String::from("setting,spp,seconds,mse,relmse,efficiency,flip\n");
    for (label, steps) in &curves {
        for line in wavepath::converge::to_csv(steps).lines().skip(1) {
            table += &format!("{label},{line}\n");
        }
    }
    print!("{table}");
    if let Some(p) = &a.plot {
        let title = format!("{}: relMSE against time", a.scene.display());
        if let Err(e) = wavepath::converge::plot_svg(&curves, &title, p) {
            eprintln!("error: plot: {e}");
            return ExitCode::FAILURE;
        }
        eprintln!("wrote {}", p.display());
    }
    let steps = curves.last().map(|c| c.1.clone()).unwrap_or_default();
    // The slope below is of the last setting's curve.
    let pts: Vec<(f64, f64)> = steps.iter().map(|s| (s.spp as f64, s.mse)).collect();
    if pts.len() > 1 {
        eprintln!(
            "slope of log MSE against log spp: {:.3} (independent samples: -1)",
            wavepath::converge::log_log_slope(&pts)
        );
    }
    if let Some(p) = &a.csv {
        if let Err(e) = std::fs::write(p, &table) {
            eprintln!("error: cannot write '{}': {e}", p.display());
            return ExitCode::FAILURE;
        }
    }
    if let Some(p) = &a.json {
        if let Err(e) = std::fs::write(
            p,
            serde_json::to_string_pretty(&curves).expect("steps serialise"),
        ) {
            eprintln!("error: cannot write '{}': {e}", p.display());
            return ExitCode::FAILURE;
        }
    }
    ExitCode::SUCCESS
}

fn run_diff(image: &std::path::Path, reference: &std::path::Path, block: u32) -> ExitCode {
    let read = |p: &std::path::Path| wavepath::output::read_exr(p);
    if block == 0 {
        eprintln!("error: --block must be >= 1");
        return ExitCode::FAILURE;
    }
    match (read(image), read(reference)) {
        (Ok((w, h, a)), Ok((rw, rh, r))) if (w, h) == (rw, rh) => {
            let e = wavepath::metrics::errors(&a, &r);
            let f = wavepath::metrics::flip(&a, &r, w as u32, h as u32);
            let b = wavepath::metrics::block_difference(&a, &r, w as u32, h as u32, block);
            println!(
                "mse {:.6e} relmse {:.6e} flip {:.4} block{block} mean {:.4} max {:.4} mean-ratio r {:.4} g {:.4} b {:.4} ({}x{})",
                e.mse,
                e.rel_mse,
                f,
                b.mean_relative,
                b.max_relative,
                b.mean_ratio[0],
                b.mean_ratio[1],
                b.mean_ratio[2],
                w,
                h
            );
            ExitCode::SUCCESS
        }
        (Ok((w, h, _)), Ok((rw, rh, _))) => {
            eprintln!(
                "error: '{}' is {w}x{h} but the reference '{}' is {rw}x{rh}",
                image.display(),
                reference.display()
            );
            ExitCode::FAILURE
        }
        (Err(e), _) | (_, Err(e)) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run_bench(a: BenchArgs) -> ExitCode {
    let scenes = if a.scenes.is_empty() {
        wavepath::bench::shipped_scenes(std::path::Path::new("scenes"))
    } else {
        a.scenes.clone()
    };
    if scenes.is_empty() {
        eprintln!("error: no scenes given and none found in scenes/");
        return ExitCode::FAILURE;
    }
    let cfg = wavepath::bench::BenchConfig {
        scenes,
        threads: a.threads.clone(),
        wave_sizes: a.wave_size.clone(),
        reps: a.reps,
        warmup: a.warmup,
        overrides: Overrides {
            spp: Some(a.spp),
            width: Some(a.resolution.0),
            height: Some(a.resolution.1),
            max_depth: Some(a.max_depth),
            rr_start_depth: Some(a.rr_start_depth),
            seed: a.seed,
            split_by_material: a.no_material_split.then_some(false),
            ..Default::default()
        },
        megakernel: !a.no_megakernel,
    };
    let report = match wavepath::bench::run_bench(&cfg, |r| {
        eprintln!(
            "  {} {:?} {} threads wave {}: {:.3} M samples/s",
            r.scene,
            r.integrator,
            r.threads,
            r.wave_size,
            r.samples_per_second.median * 1e-6
        )
    }) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    print!("{}", wavepath::bench::to_table(&report));
    let write = |path: &PathBuf, text: String| -> bool {
        match std::fs::write(path, text) {
            Ok(()) => {
                eprintln!("wrote {}", path.display());
                true
            }
            Err(e) => {
                eprintln!("error: cannot write '{}': {e}", path.display());
                false
            }
        }
    };
    let mut ok = true;
    if let Some(p) = &a.json {
        ok &= write(
            p,
            serde_json::to_string_pretty(&report).expect("report serialises"),
        );
    }
    if let Some(p) = &a.csv {
        ok &= write(p, wavepath::bench::to_csv(&report));
    }
    if let Some(dir) = &a.charts {
        let _ = std::fs::create_dir_all(dir);
        let charts = [
            (
                "stage-breakdown.svg",
                wavepath::charts::stage_breakdown_svg(&report, &dir.join("stage-breakdown.svg")),
            ),
            (
                "thread-scaling.svg",
                wavepath::charts::thread_scaling_svg(&report, &dir.join("thread-scaling.svg")),
            ),
        ];
        for (name, result) in charts {
            match result {
                Ok(()) => eprintln!("wrote {}", dir.join(name).display()),
                Err(e) => {
                    eprintln!("error: chart {name}: {e}");
                    ok = false;
                }
            }
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn run_render(a: RenderArgs) -> ExitCode {
    let (width, height) = match a.resolution {
        Some((w, h)) => (Some(w), Some(h)),
        None => (a.width, a.height),
    };
    let overrides = Overrides {
        spp: a.spp,
        max_depth: a.max_depth,
        width,
        height,
        seed: a.seed,
        rr_start_depth: a.rr_start_depth,
        wave_size: a.wave_size,
        threads: a.threads,
        light_strategy: a.light_strategy,
        split_by_material: a.no_material_split.then_some(false),
        env_sampling: a.env_sampling,
        sampler: a.sampler,
        rr_survival: a.rr_survival.map(Some),
        clamp: a.clamp,
        no_area_lights: a.no_area_lights,
        no_environment: a.no_environment,
    };
    let load_start = std::time::Instant::now();
    let scene = match load_scene(&a.scene, &overrides) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let s = &scene.settings;
    eprintln!(
        "{}: {} primitives, {} emitters, BVH {:.1} ms, loaded in {:.1} ms; {}x{} at {} spp, max_depth {}, wave {}",
        a.scene.display(),
        scene.primitive_count(),
        scene.lights.emitters.len(),
        scene.accel.build_time.as_secs_f64() * 1e3,
        load_start.elapsed().as_secs_f64() * 1e3,
        s.width,
        s.height,
        s.spp,
        s.max_depth.map_or("unlimited".to_string(), |d| d.to_string()),
        s.wave_size
    );
    let interrupt = Arc::new(AtomicBool::new(false));
    {
        let flag = interrupt.clone();
        let _ = ctrlc::set_handler(move || {
            if flag.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\ninterrupted: finishing the waves in flight and writing what is done (Ctrl-C again to abort)");
        });
    }
    let out = render(
        &scene,
        &RenderOptions {
            progress: !a.quiet,
            integrator: a.integrator,
            interrupt: Some(interrupt),
        },
    );
    println!("{}", out.summary());
    let mut code = ExitCode::SUCCESS;
    if out.interrupted || out.error.is_some() || !out.complete(&scene) {
        let total =
            scene.settings.width as u64 * scene.settings.height as u64 * scene.settings.spp as u64;
        let (lo, hi) = out.film.sample_range();
        let why = out.error.clone().unwrap_or_else(|| "interrupted".into());
        eprintln!(
            "{why}: writing the {} of {total} samples that finished ({lo}..{hi} per pixel)",
            out.film.samples()
        );
        code = ExitCode::FAILURE;
    }
    if let Err(e) = write_image(&a.output, &out.film, a.exposure, a.tonemap) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    eprintln!("wrote {}", a.output.display());
    code
}
