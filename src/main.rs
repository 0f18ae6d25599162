//! The `wavepath` command line: a thin layer over the library.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use wavepath::output::{write_image, ToneMap};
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
    /// Vector level of the hot stages: auto (the widest this CPU has), sse2 (4 lanes), avx2 (8),
    /// avx512 (16). Overrides WAVEPATH_ISA. Every level gives the same image.
    #[arg(long, global = true, value_name = "LEVEL")]
    isa: Option<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene file to an image.
    Render(RenderArgs),
    /// Measure throughput and stage costs (see profiling/README.md).
    Bench(BenchArgs),
    /// Time wavepath's traversal on rays written by `bench --dump-rays` (a BVH built over the
    /// dumped triangles; each batch traced as the intersect and shadow stages trace it).
    TraceRays {
        /// A folder `bench --dump-rays` wrote for one scene.
        dir: PathBuf,
        /// Thread counts, e.g. 1,2.
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Timed repetitions per batch (the fastest counts).
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Also write the report as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// obvhs's BVH build preset: fastest, very_fast, fast, medium (the renderer's), slow,
        /// very_slow.
        #[arg(long, default_value = "medium")]
        bvh_quality: String,
    },
    /// Error against a reference as spp doubles (MSE, relMSE, efficiency per step).
    Converge(ConvergeArgs),
    /// Error of an image against a reference (both EXR): MSE, relMSE (mean of (x - ref)^2 /
    /// (ref^2 + 0.01)), FLIP and block means.
    Diff {
        image: PathBuf,
        reference: PathBuf,
        /// Block size of the block-mean comparison (pixels).
        #[arg(long, default_value_t = 16)]
        block: u32,
    },
    /// Write a scene's environment (map or procedural sky, after its scale and rotation) as a
    /// lat-long EXR in Mitsuba 3's envmap convention (for comparisons with Mitsuba).
    EnvMap {
        scene: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
        /// Columns of the map (it has width / 2 + 1 rows, pole to pole).
        #[arg(long, default_value_t = 2048)]
        width: u32,
        /// Directions averaged per texel along each axis.
        #[arg(long, default_value_t = 4)]
        supersample: u32,
    },
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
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
#[command(allow_negative_numbers = true)]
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
    /// Shade the diffuse group one path at a time instead of in SIMD lanes.
    #[arg(long)]
    scalar_shading: bool,
    /// Samplers to compare, e.g. independent,padded-sobol,sobol: the wavefront renders each
    /// (interleaved), and the report gives each one's time per sample over the first's. Default:
    /// the scene's sampler.
    #[arg(long, value_enum, value_delimiter = ',')]
    sampler: Vec<wavepath::sampling::SamplerKind>,
    /// Write the report as JSON (schema wavepath-bench/1).
    #[arg(long)]
    json: Option<PathBuf>,
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write stage-breakdown.svg and thread-scaling.svg into this folder.
    #[arg(long)]
    charts: Option<PathBuf>,
    /// Instead of timing: render each scene once on one thread (at --spp, --resolution) and
    /// write its triangles and every bounce's closest-hit and shadow rays into DIR/<scene>/, for
    /// `trace-rays` and profiling/embree_rays.py.
    #[arg(long, value_name = "DIR")]
    dump_rays: Option<PathBuf>,
}

#[derive(clap::Args)]
#[command(allow_negative_numbers = true)]
struct RenderArgs {
    /// Scene file (TOML, see scenes/README.md).
    scene: PathBuf,
    /// Output image: .exr (linear float) or .png (tone-mapped sRGB).
    #[arg(short, long, default_value = "render.exr")]
    output: PathBuf,
    /// The render settings (the scene file's `[render]` keys, and the resolution).
    #[command(flatten)]
    settings: Overrides,
    /// WIDTHxHEIGHT, e.g. 1024x576.
    #[arg(long, value_parser = parse_resolution, conflicts_with_all = ["width", "height"])]
    resolution: Option<(u32, u32)>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0, hide_default_value = true)]
    threads: usize,
    /// Paths per wave.
    #[arg(long, default_value_t = RenderOptions::default().wave_size)]
    wave_size: usize,
    /// PNG exposure in stops (the EXR is always written unscaled).
    #[arg(long, default_value_t = 0.0, value_parser = wavepath::settings::finite)]
    exposure: f32,
    /// PNG tone mapping.
    #[arg(long, value_enum, default_value_t = ToneMap::Clamp)]
    tonemap: ToneMap,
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

/// Prints to stdout; a closed or broken stdout (`| head`, `| true`) is not an error worth losing
/// a render over, so failures are ignored.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// `say!` for stderr.
macro_rules! tell {
    ($($t:tt)*) => {{
        use std::io::Write;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

/// Prints `error: ...` and returns a failing exit code.
fn fail(msg: impl std::fmt::Display) -> ExitCode {
    tell!("error: {msg}");
    ExitCode::FAILURE
}

/// A trace file sink that never panics: tracing-chrome unwraps every write, so errors (a full
/// disk, say) are recorded here and reported after the render instead.
struct TraceSink {
    file: std::io::BufWriter<std::fs::File>,
    error: Arc<std::sync::Mutex<Option<String>>>,
}

impl TraceSink {
    fn record(&self, e: std::io::Error) {
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        slot.get_or_insert_with(|| e.to_string());
    }

    fn failed(&self) -> bool {
        self.error
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .is_some()
    }
}

impl std::io::Write for TraceSink {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if !self.failed() {
            if let Err(e) = self.file.write_all(buf) {
                self.record(e);
            }
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if !self.failed() {
            if let Err(e) = self
                .file
                .flush()
                .and_then(|()| self.file.get_ref().sync_all())
            {
                self.record(e);
            }
        }
        Ok(())
    }
}

/// The trace's temporary file, removed by an exit on a signal.
static TRACE_TMP: std::sync::Mutex<Option<PathBuf>> = std::sync::Mutex::new(None);

fn remove_trace_tmp() {
    if let Ok(mut t) = TRACE_TMP.try_lock() {
        if let Some(p) = t.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// A trace being written to a temporary file, renamed over `target` when the render is done
/// (removed if the render never gets there).
struct Trace {
    target: PathBuf,
    tmp: PathBuf,
    error: Arc<std::sync::Mutex<Option<String>>>,
    guard: Option<tracing_chrome::FlushGuard>,
}

impl Trace {
    /// Flushes the trace and moves it into place; the message says what went wrong.
    fn finish(mut self) -> Result<(), String> {
        drop(self.guard.take());
        let error = self.error.lock().unwrap_or_else(|p| p.into_inner()).clone();
        let result = match error {
            Some(e) => Err(e),
            None => std::fs::rename(&self.tmp, &self.target).map_err(|e| e.to_string()),
        };
        if result.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        *TRACE_TMP.lock().unwrap_or_else(|p| p.into_inner()) = None;
        result.map_err(|e| format!("--trace '{}': {e}", self.target.display()))
    }
}

impl Drop for Trace {
    fn drop(&mut self) {
        if self.guard.is_some() {
            drop(self.guard.take());
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

fn main() -> ExitCode {
    use tracing_subscriber::prelude::*;
    let cli = Cli::parse();
    // An invalid level is reported before anything runs; without one, `Isa::active` picks the
    // widest the CPU has.
    let isa = match &cli.isa {
        Some(name) => wavepath::simd::Isa::parse(name)
            .map(Some)
            .map_err(|e| format!("--isa: {e}")),
        None => wavepath::simd::Isa::from_env(),
    };
    match isa {
        Ok(Some(isa)) => wavepath::simd::Isa::select(isa),
        Ok(None) => {}
        Err(e) => return fail(e),
    }
    let filter =
        || tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into());
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_filter(filter());
    // The chrome layer sees every stage span (one per stage per wave).
    let mut trace = None;
    if let Command::Render(a) = &cli.command {
        if let Some(target) = &a.trace {
            if let Err(e) = wavepath::output::check_output(target, "--trace", &["json"]) {
                return fail(e);
            }
            let tmp = wavepath::output::temporary_path(target);
            let file = match std::fs::File::create(&tmp) {
                Ok(f) => f,
                Err(e) => return fail(format!("--trace '{}': {e}", target.display())),
            };
            *TRACE_TMP.lock().unwrap_or_else(|p| p.into_inner()) = Some(tmp.clone());
            let error = Arc::new(std::sync::Mutex::new(None));
            let sink = TraceSink {
                file: std::io::BufWriter::new(file),
                error: error.clone(),
            };
            let (layer, guard) = tracing_chrome::ChromeLayerBuilder::new()
                .writer(sink)
                .include_args(true)
                .build();
            trace = Some((
                layer.with_filter(tracing_subscriber::filter::LevelFilter::TRACE),
                Trace {
                    target: target.clone(),
                    tmp,
                    error,
                    guard: Some(guard),
                },
            ));
        }
    }
    let (chrome, trace) = match trace {
        Some((layer, t)) => (Some(layer), Some(t)),
        None => (None, None),
    };
    tracing_subscriber::registry().with(fmt).with(chrome).init();
    match cli.command {
        Command::Render(args) => run_render(args, trace),
        Command::Bench(args) => run_bench(args),
        Command::TraceRays {
            dir,
            threads,
            reps,
            json,
            bvh_quality,
        } => run_trace_rays(&dir, &threads, reps, json.as_deref(), &bvh_quality),
        Command::Diff {
            image,
            reference,
            block,
        } => run_diff(&image, &reference, block),
        Command::Converge(args) => run_converge(args),
        Command::EnvMap {
            scene,
            output,
            width,
            supersample,
        } => run_env_map(&scene, &output, width, supersample),
    }
}

/// A 64-bit FNV-1a hash, for cache keys (stable across runs and builds, unlike `DefaultHasher`).
fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The cache key of a reference render: the bytes of every file the scene was read from, every
/// setting that changes the image, and the renderer's version.
fn reference_key(scene: &wavepath::Scene) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for input in &scene.inputs {
        h = fnv1a(h, input.to_string_lossy().as_bytes());
        match std::fs::read(input) {
            Ok(bytes) => h = fnv1a(h, &bytes),
            // A file that could not be read (an optional MTL) keys as absent.
            Err(_) => h = fnv1a(h, b"<absent>"),
        }
    }
    h = fnv1a(h, format!("{:?}", scene.settings).as_bytes());
    fnv1a(h, env!("CARGO_PKG_VERSION").as_bytes())
}

fn run_converge(a: ConvergeArgs) -> ExitCode {
    if a.start_spp == 0 || a.ref_spp == 0 {
        return fail("--start-spp and --ref-spp must be >= 1");
    }
    if a.max_spp < a.start_spp {
        return fail(format!(
            "--max-spp {} is below --start-spp {}: no step would run",
            a.max_spp, a.start_spp
        ));
    }
    for (p, what, ext) in [
        (&a.plot, "--plot", "svg"),
        (&a.csv, "--csv", "csv"),
        (&a.json, "--json", "json"),
    ] {
        if let Some(p) = p {
            if let Err(e) = wavepath::output::check_output(p, what, &[ext]) {
                return fail(e);
            }
        }
    }
    let o = Overrides {
        width: a.resolution.map(|r| r.0),
        height: a.resolution.map(|r| r.1),
        max_depth: a.max_depth,
        ..Default::default()
    };
    let opts = RenderOptions {
        threads: a.threads.unwrap_or(0),
        ..Default::default()
    };
    let base = Overrides {
        sampler: a.sampler,
        ..o.clone()
    };
    let settings = match &a.sweep {
        Some(spec) => match wavepath::tools::converge::sweep(spec, &base, &opts) {
            Ok(v) => v,
            Err(e) => return fail(e),
        },
        None => vec![("default".to_string(), base, opts.clone())],
    };
    let reference = match &a.reference {
        Some(p) => match wavepath::output::read_exr(p) {
            Ok((_, _, px)) => {
                tell!("reference: {}", p.display());
                px
            }
            Err(e) => return fail(e),
        },
        None => {
            let o = Overrides {
                spp: Some(a.ref_spp),
                seed: Some(0x5eed_0f_5eed),
                sampler: Some(wavepath::sampling::SamplerKind::Independent),
                ..o.clone()
            };
            let scene = match load_scene(&a.scene, &o) {
                Ok(s) => s,
                Err(e) => return fail(e),
            };
            let key = reference_key(&scene);
            let stem = a
                .scene
                .file_stem()
                .map_or("scene".into(), |s| s.to_string_lossy().to_string());
            let cache = PathBuf::from("target/wavepath-references")
                .join(format!("{stem}-{}spp-{key:016x}.exr", a.ref_spp));
            match wavepath::output::read_exr(&cache) {
                Ok((w, h, px))
                    if (w as u32, h as u32) == (scene.settings.width, scene.settings.height) =>
                {
                    tell!("reference: cached {}", cache.display());
                    px
                }
                _ => {
                    tell!(
                        "reference: rendering {} spp (independent seed), caching it as {}",
                        a.ref_spp,
                        cache.display()
                    );
                    let out = render(
                        &scene,
                        &RenderOptions {
                            progress: true,
                            ..opts.clone()
                        },
                    );
                    if let Some(e) = &out.error {
                        return fail(e);
                    }
                    let _ = std::fs::create_dir_all(
                        cache.parent().unwrap_or(std::path::Path::new(".")),
                    );
                    if let Err(e) = write_image(&cache, &out.film, 0.0, ToneMap::Clamp) {
                        tell!("warning: reference not cached: {e}");
                    }
                    out.film.to_rgb()
                }
            }
        }
    };
    let mut curves = Vec::new();
    for (label, o, opts) in &settings {
        let steps = wavepath::tools::converge::run(
            &a.scene,
            o,
            opts,
            &reference,
            a.start_spp,
            a.max_spp,
            1,
        );
        match steps {
            Ok(steps) => curves.push((label.clone(), steps)),
            Err(e) => return fail(format!("{label}: {e}")),
        }
    }
    let mut table = String::from("setting,spp,seconds,mse,relmse,efficiency,flip\n");
    for (label, steps) in &curves {
        for line in wavepath::tools::converge::to_csv(steps).lines().skip(1) {
            table += &format!("{label},{line}\n");
        }
    }
    say!("{}", table.trim_end());
    if let Some(p) = &a.plot {
        let title = format!("{}: relMSE against time", a.scene.display());
        let written = wavepath::output::write_atomic(p, |tmp| {
            wavepath::tools::converge::plot_svg(&curves, &title, tmp)
        });
        if let Err(e) = written {
            return fail(format!("--plot: {e}"));
        }
        tell!("wrote {}", p.display());
    }
    let steps = curves.last().map(|c| c.1.clone()).unwrap_or_default();
    // The slope below is of the last setting's curve.
    let pts: Vec<(f64, f64)> = steps.iter().map(|s| (s.spp as f64, s.mse)).collect();
    if pts.len() > 1 {
        tell!(
            "slope of log MSE against log spp: {:.3} (independent samples: -1)",
            wavepath::tools::converge::log_log_slope(&pts)
        );
    }
    if let Some(p) = &a.csv {
        if let Err(e) = wavepath::output::write_text(p, &table) {
            return fail(format!("--csv: {e}"));
        }
    }
    if let Some(p) = &a.json {
        let text = serde_json::to_string_pretty(&curves).unwrap_or_default();
        if let Err(e) = wavepath::output::write_text(p, &text) {
            return fail(format!("--json: {e}"));
        }
    }
    ExitCode::SUCCESS
}

/// Pixels that are NaN or infinite in either image are set to zero in both (so they count as
/// equal) and reported, instead of turning every metric into NaN.
fn drop_nonfinite(a: &mut [[f32; 3]], b: &mut [[f32; 3]]) -> usize {
    let mut n = 0;
    for (p, q) in a.iter_mut().zip(b.iter_mut()) {
        if !(p.iter().chain(q.iter()).all(|c| c.is_finite())) {
            *p = [0.0; 3];
            *q = [0.0; 3];
            n += 1;
        }
    }
    n
}

fn run_env_map(
    scene_file: &std::path::Path,
    output: &std::path::Path,
    width: u32,
    supersample: u32,
) -> ExitCode {
    if let Err(e) = wavepath::output::check_output(output, "-o", &["exr"]) {
        return fail(e);
    }
    if !(2..=16384).contains(&width) || !(1..=16).contains(&supersample) {
        return fail("--width must be in 2..=16384 and --supersample in 1..=16");
    }
    let scene = match load_scene(scene_file, &Overrides::default()) {
        Ok(s) => s,
        Err(e) => return fail(format!("{}: {e}", scene_file.display())),
    };
    let Some(env) = &scene.environment else {
        return fail(format!(
            "{}: the scene has no environment",
            scene_file.display()
        ));
    };
    let (w, h, rows) = wavepath::tools::envmap::mitsuba_map(env, width, supersample);
    match wavepath::output::write_exr(output, w as usize, h as usize, &rows) {
        Ok(()) => {
            say!(
                "wrote {} ({w}x{h}, Mitsuba 3 envmap convention)",
                output.display()
            );
            ExitCode::SUCCESS
        }
        Err(e) => fail(format!("-o '{}': {e}", output.display())),
    }
}

fn run_diff(image: &std::path::Path, reference: &std::path::Path, block: u32) -> ExitCode {
    let read = |p: &std::path::Path| wavepath::output::read_exr(p);
    if block == 0 {
        return fail("--block must be >= 1");
    }
    match (read(image), read(reference)) {
        (Ok((w, h, mut a)), Ok((rw, rh, mut r))) if (w, h) == (rw, rh) => {
            let bad = drop_nonfinite(&mut a, &mut r);
            if bad > 0 {
                tell!(
                    "warning: {bad} pixel(s) are NaN or infinite in '{}' or '{}'; they are left out of the error (counted as equal)",
                    image.display(),
                    reference.display()
                );
            }
            let e = wavepath::tools::metrics::errors(&a, &r);
            let f = wavepath::tools::metrics::flip(&a, &r, w as u32, h as u32);
            let b = wavepath::tools::metrics::block_difference(&a, &r, w as u32, h as u32, block);
            say!(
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
        (Ok((w, h, _)), Ok((rw, rh, _))) => fail(format!(
            "'{}' is {w}x{h} but the reference '{}' is {rw}x{rh}",
            image.display(),
            reference.display()
        )),
        (Err(e), _) | (_, Err(e)) => fail(e),
    }
}

fn run_trace_rays(
    dir: &std::path::Path,
    threads: &[usize],
    reps: usize,
    json: Option<&std::path::Path>,
    bvh_quality: &str,
) -> ExitCode {
    if threads.is_empty() || threads.contains(&0) || reps == 0 {
        return fail("--threads needs counts >= 1 and --reps must be >= 1");
    }
    let quality = match wavepath::bvh::BuildQuality::parse(bvh_quality) {
        Ok(q) => q,
        Err(e) => return fail(format!("--bvh-quality: {e}")),
    };
    if let Some(p) = json {
        if let Err(e) = wavepath::output::check_output(p, "--json", &["json"]) {
            return fail(e);
        }
    }
    let report = match wavepath::tools::rays::trace(dir, threads, reps, quality) {
        Ok(r) => r,
        Err(e) => return fail(e),
    };
    say!("{}", wavepath::tools::rays::to_table(&report).trim_end());
    if let Some(p) = json {
        let text = serde_json::to_string_pretty(&report).unwrap_or_default();
        if let Err(e) = wavepath::output::write_text(p, &text) {
            return fail(e);
        }
    }
    ExitCode::SUCCESS
}

fn run_bench(a: BenchArgs) -> ExitCode {
    if a.reps == 0 {
        return fail("--reps must be >= 1");
    }
    if a.threads.is_empty() || a.wave_size.is_empty() {
        return fail("--threads and --wave-size need at least one value");
    }
    if let Some(w) = a.wave_size.iter().find(|&&w| w == 0 || w > 1 << 24) {
        return fail(format!("--wave-size {w} must be in 1..=16777216"));
    }
    for (p, what, ext) in [(&a.json, "--json", "json"), (&a.csv, "--csv", "csv")] {
        if let Some(p) = p {
            if let Err(e) = wavepath::output::check_output(p, what, &[ext]) {
                return fail(e);
            }
        }
    }
    if let Some(dir) = &a.charts {
        if dir.exists() && !dir.is_dir() {
            return fail(format!(
                "--charts '{}' is a file, not a folder",
                dir.display()
            ));
        }
        let folder = if dir.is_dir() {
            dir.clone()
        } else {
            dir.parent()
                .filter(|p| !p.as_os_str().is_empty())
                .map_or(PathBuf::from("."), PathBuf::from)
        };
        if let Err(e) = wavepath::output::check_folder_writable(
            &folder,
            &format!("--charts '{}'", dir.display()),
        ) {
            return fail(e);
        }
    }
    let scenes = if a.scenes.is_empty() {
        wavepath::tools::bench::shipped_scenes(std::path::Path::new("scenes"))
    } else {
        a.scenes.clone()
    };
    if scenes.is_empty() {
        return fail("no scenes given and none found in scenes/");
    }
    let cfg = wavepath::tools::bench::BenchConfig {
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
            lane_shading: a.scalar_shading.then_some(false),
            ..Default::default()
        },
        megakernel: !a.no_megakernel,
        samplers: a.sampler.clone(),
    };
    if let Some(dir) = &a.dump_rays {
        for path in &cfg.scenes {
            let scene = match load_scene(path, &cfg.overrides) {
                Ok(s) => s,
                Err(e) => return fail(e),
            };
            let stem = path.file_stem().unwrap_or_default().to_string_lossy();
            let out = dir.join(&*stem);
            match wavepath::tools::rays::dump(&scene, &out) {
                Ok(index) => {
                    let rays: usize = index.batches.iter().map(|b| b.rays).sum();
                    say!(
                        "{}: {} triangles, {} rays in {} batches -> {}",
                        path.display(),
                        index.triangles,
                        rays,
                        index.batches.len(),
                        out.display()
                    );
                }
                Err(e) => return fail(format!("{}: {e}", path.display())),
            }
        }
        return ExitCode::SUCCESS;
    }
    // Every scene is loaded (and refused) before the first timed render.
    for scene in &cfg.scenes {
        match load_scene(scene, &cfg.overrides) {
            Ok(s) => {
                let outputs = [(&a.json, "--json"), (&a.csv, "--csv")];
                for (p, what) in outputs {
                    if let Some(p) = p {
                        if let Err(e) = wavepath::output::check_not_input(p, what, &s.inputs) {
                            return fail(e);
                        }
                    }
                }
            }
            Err(e) => return fail(e),
        }
    }
    let report = match wavepath::tools::bench::run_bench(&cfg, |r| {
        tell!(
            "  {} {:?} {} threads wave {}: {:.3} M samples/s",
            r.scene,
            r.integrator,
            r.threads,
            r.wave_size,
            r.samples_per_second.median * 1e-6
        )
    }) {
        Ok(r) => r,
        Err(e) => return fail(e),
    };
    say!("{}", wavepath::tools::bench::to_table(&report).trim_end());
    let write = |path: &PathBuf, what: &str, text: String| -> bool {
        match wavepath::output::write_text(path, &text) {
            Ok(()) => {
                tell!("wrote {}", path.display());
                true
            }
            Err(e) => {
                tell!("error: {what}: {e}");
                false
            }
        }
    };
    let mut ok = true;
    if let Some(p) = &a.json {
        ok &= write(
            p,
            "--json",
            serde_json::to_string_pretty(&report).unwrap_or_default(),
        );
    }
    if let Some(p) = &a.csv {
        ok &= write(p, "--csv", wavepath::tools::bench::to_csv(&report));
    }
    if let Some(dir) = &a.charts {
        if let Err(e) = std::fs::create_dir_all(dir) {
            return fail(format!("--charts '{}': {e}", dir.display()));
        }
        type Chart =
            fn(&wavepath::tools::bench::BenchReport, &std::path::Path) -> Result<(), String>;
        let charts: [(&str, Chart); 2] = [
            (
                "stage-breakdown.svg",
                wavepath::tools::charts::stage_breakdown_svg,
            ),
            (
                "thread-scaling.svg",
                wavepath::tools::charts::thread_scaling_svg,
            ),
        ];
        for (name, draw) in charts {
            let path = dir.join(name);
            match wavepath::output::write_atomic(&path, |tmp| draw(&report, tmp)) {
                Ok(()) => tell!("wrote {}", path.display()),
                Err(e) => {
                    tell!("error: chart {name}: {e}");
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

/// What the process is doing when a stop signal arrives.
const LOADING: u8 = 0;
const RENDERING: u8 = 1;
const WRITING: u8 = 2;

/// SIGINT, SIGTERM and SIGHUP: during loading, exit at once (nothing has been written); while
/// rendering, stop after the waves in flight and write what is done; a second signal exits at
/// once. Output files are only ever replaced by a rename, so an exit leaves them intact.
fn install_stop_handler(phase: Arc<std::sync::atomic::AtomicU8>, stop: Arc<AtomicBool>) {
    let installed = ctrlc::set_handler(move || {
        let second = stop.swap(true, Ordering::SeqCst);
        match phase.load(Ordering::SeqCst) {
            LOADING => {
                remove_trace_tmp();
                tell!("\nstopped while loading the scene: nothing was rendered or written");
                std::process::exit(130);
            }
            _ if second => {
                wavepath::output::remove_pending();
                remove_trace_tmp();
                tell!("\nstopped again: exiting now; existing output files are left as they were");
                std::process::exit(130);
            }
            RENDERING => tell!(
                "\nstopping: finishing the waves in flight and writing what is done (signal again to exit at once)"
            ),
            _ => tell!("\nstopping: the image is being written (signal again to exit at once)"),
        }
    });
    if let Err(e) = installed {
        tell!("warning: cannot catch stop signals ({e}); an interrupted render will be lost");
    }
}

fn run_render(a: RenderArgs, trace: Option<Trace>) -> ExitCode {
    let phase = Arc::new(std::sync::atomic::AtomicU8::new(LOADING));
    let interrupt = Arc::new(AtomicBool::new(false));
    install_stop_handler(phase.clone(), interrupt.clone());
    let image_exts = wavepath::output::IMAGE_EXTENSIONS;
    if let Err(e) = wavepath::output::check_output(&a.output, "-o", image_exts) {
        return fail(e);
    }
    let overrides = Overrides {
        width: a.resolution.map(|r| r.0).or(a.settings.width),
        height: a.resolution.map(|r| r.1).or(a.settings.height),
        ..a.settings.clone()
    };
    let opts = RenderOptions {
        progress: !a.quiet,
        integrator: a.integrator,
        threads: a.threads,
        wave_size: a.wave_size,
        interrupt: Some(interrupt),
        isa: None,
    };
    if let Err(e) = opts.validate() {
        return fail(format!("--wave-size: {e}"));
    }
    let load_start = std::time::Instant::now();
    let scene = match load_scene(&a.scene, &overrides) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    let mut outputs = vec![(a.output.clone(), "-o")];
    if let Some(t) = &trace {
        outputs.push((t.target.clone(), "--trace"));
    }
    for (p, what) in &outputs {
        if let Err(e) = wavepath::output::check_not_input(p, what, &scene.inputs) {
            return fail(e);
        }
    }
    for w in &scene.warnings {
        tell!("warning: {w}");
    }
    if let Err(e) = wavepath::render::check_memory(&scene.settings) {
        return fail(format!("{}: {e}", a.scene.display()));
    }
    let (threads, capped) = wavepath::render::worker_threads(opts.threads);
    if let Some(c) = capped {
        tell!("warning: {c}");
    }
    let s = &scene.settings;
    tell!(
        "{}: {} primitives{}, {} emitters{}, BVH {:.1} ms, loaded in {:.1} ms; {}x{} at {} spp, max_depth {}, {} sampler, wave {}, {threads} threads",
        a.scene.display(),
        scene.primitive_count(),
        match scene.instance_count() {
            0 => String::new(),
            n => format!(
                ", {n} instance(s) placing {} triangles ({} unique)",
                scene.instanced_triangles(),
                scene
                    .accel
                    .instances()
                    .map_or(0, |i| i.prototype_triangles())
            ),
        },
        scene.lights.emitters.len(),
        match scene.lights.delta.len() {
            0 => String::new(),
            n => format!(", {n} point/spot/directional light(s)"),
        },
        scene.accel.build_time.as_secs_f64() * 1e3,
        load_start.elapsed().as_secs_f64() * 1e3,
        s.width,
        s.height,
        s.spp,
        s.max_depth.map_or("unlimited".to_string(), |d| d.to_string()),
        wavepath::tools::bench::sampler_name(s.sampler),
        opts.wave_size
    );
    // A stop that arrived while loading was handled by the handler (exit); from here on it
    // stops the render.
    phase.store(RENDERING, Ordering::SeqCst);
    let out = render(&scene, &opts);
    phase.store(WRITING, Ordering::SeqCst);
    let mut code = ExitCode::SUCCESS;
    if out.interrupted || out.error.is_some() || !out.complete(&scene) {
        let total =
            scene.settings.width as u64 * scene.settings.height as u64 * scene.settings.spp as u64;
        let (lo, hi) = out.film.sample_range();
        let why = out.error.clone().unwrap_or_else(|| "interrupted".into());
        tell!(
            "{why}: writing the {} of {total} samples that finished ({lo}..{hi} per pixel)",
            out.film.samples()
        );
        code = ExitCode::FAILURE;
    }
    if let Err(e) = write_image(&a.output, &out.film, a.exposure, a.tonemap) {
        return fail(e);
    }
    tell!("wrote {}", a.output.display());
    if let Some(t) = trace {
        match t.finish() {
            Ok(()) => tell!("wrote {}", outputs[1].0.display()),
            Err(e) => {
                tell!("error: {e}");
                code = ExitCode::FAILURE;
            }
        }
    }
    say!("{}", out.summary());
    code
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn trace_write_errors_are_recorded_not_raised() {
        // A file opened read-only fails every write, as a full disk would.
        let path = std::env::temp_dir().join(format!("wavepath-trace-{}", std::process::id()));
        std::fs::write(&path, b"x").unwrap();
        let error = Arc::new(std::sync::Mutex::new(None));
        let mut sink = TraceSink {
            file: std::io::BufWriter::with_capacity(4, std::fs::File::open(&path).unwrap()),
            error: error.clone(),
        };
        assert_eq!(sink.write(b"[{\"a\": 1}]").unwrap(), 10);
        assert!(sink.flush().is_ok());
        assert!(
            error.lock().unwrap().is_some(),
            "the failure was not recorded"
        );
        std::fs::remove_file(&path).ok();
    }
}
