//! Render orchestration: splits the film into waves (contiguous pixel ranges of `wave_size`),
//! runs passes of sample indices over all waves in parallel on a rayon pool, and keeps going until
//! every sample is done, Ctrl-C is pressed, or a worker fails — in the last two cases the film keeps
//! every sample finished so far. Reads the scene; writes a `Film` and `RenderStats`.

use crate::film::Film;
use crate::megakernel;
use crate::scene::Scene;
use crate::simd::Isa;
use crate::stats::RenderStats;
use crate::transport::RenderPlan;
use crate::wavefront::{render_wave, Workspace};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Which integrator runs the paths.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[cfg_attr(feature = "tools", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// SoA queues through separate stages (the default).
    #[default]
    Wavefront,
    /// One path at a time per thread: the baseline and test oracle.
    Megakernel,
}

/// How a render executes: none of these change the image (it is the same on any thread count
/// and wave size, and the two integrators agree bit for bit).
#[derive(Clone)]
pub struct RenderOptions {
    pub progress: bool,
    pub integrator: Integrator,
    /// Worker threads; 0 = one per core.
    pub threads: usize,
    /// Paths per wave (per worker task).
    pub wave_size: usize,
    /// Set (by a Ctrl-C handler, say) to stop after the waves in flight.
    pub interrupt: Option<Arc<AtomicBool>>,
    /// The vector level of the hot stages; None = `Isa::active()` (the widest the CPU has, or
    /// `WAVEPATH_ISA`). Every level gives the same image.
    pub isa: Option<Isa>,
}

/// Most paths a wave may hold.
pub const MAX_WAVE_SIZE: usize = 1 << 24;

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            progress: false,
            integrator: Integrator::Wavefront,
            threads: 0,
            wave_size: 4096,
            interrupt: None,
            isa: None,
        }
    }
}

impl RenderOptions {
    pub fn validate(&self) -> Result<(), String> {
        if let Some(isa) = self.isa {
            isa.check_supported()?;
        }
        if self.wave_size == 0 || self.wave_size > MAX_WAVE_SIZE {
            return Err(format!(
                "wave_size {} must be in 1..={MAX_WAVE_SIZE}",
                self.wave_size
            ));
        }
        Ok(())
    }
}

pub struct RenderOutput {
    pub film: Film,
    pub stats: RenderStats,
    pub wall: Duration,
    pub threads: usize,
    pub interrupted: bool,
    /// A worker failed; the film holds what finished before.
    pub error: Option<String>,
    /// Queue bytes of one worker's workspace.
    pub queue_bytes_per_worker: usize,
    /// The vector level the wavefront's hot stages ran at; None for the megakernel (scalar).
    pub isa: Option<Isa>,
}

impl RenderOutput {
    pub fn complete(&self, scene: &Scene) -> bool {
        self.film.sample_range().0 == scene.settings.spp
    }

    /// One line: wall time, samples/s, rays/s, stage split.
    pub fn summary(&self) -> String {
        let secs = self.wall.as_secs_f64().max(1e-9);
        let s = &self.stats;
        let samples = self.film.samples();
        let (lo, hi) = self.film.sample_range();
        format!(
            "{:.3}s wall, {} threads, {} vectors | {} samples ({} spp{}) {:.3} M samples/s | rays/s: camera+extension {:.2} M, shadow {:.2} M | non-finite samples: {} | stages (thread time): {}",
            secs,
            self.threads,
            self.isa.map_or("scalar".to_string(), |l| l.to_string()),
            samples,
            lo,
            if hi != lo { format!("..{hi}") } else { String::new() },
            samples as f64 / secs * 1e-6,
            (s.camera_rays + s.extension_rays) as f64 / secs * 1e-6,
            s.shadow_rays as f64 / secs * 1e-6,
            self.film.nonfinite(),
            s.stage_summary(),
        )
    }
}

/// Most worker threads a render starts per core: beyond that, threads only add scheduling,
/// memory and start-up time.
pub const MAX_THREADS_PER_CORE: usize = 4;

/// The worker threads a render of `requested` threads (0 = one per core) starts, and a warning
/// when the request was capped at `MAX_THREADS_PER_CORE` per core.
pub fn worker_threads(requested: usize) -> (usize, Option<String>) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cap = cores * MAX_THREADS_PER_CORE;
    match requested {
        0 => (cores, None),
        n if n > cap => (
            cap,
            Some(format!(
                "{n} threads is far above the {cores} core(s) of this machine: using {cap}"
            )),
        ),
        n => (n, None),
    }
}

/// Bytes the film of a `width` x `height` render holds.
pub fn film_bytes(width: u32, height: u32) -> u64 {
    width as u64 * height as u64 * std::mem::size_of::<crate::film::FilmPixel>() as u64
}

/// Refuses a render whose film would not fit in the memory this machine has free (an allocation
/// failure aborts the process instead of failing with a message). Linux only; elsewhere nothing
/// is checked.
pub fn check_memory(settings: &crate::scene::RenderSettings) -> Result<(), String> {
    let need = film_bytes(settings.width, settings.height);
    let Some(free) = available_memory() else {
        return Ok(());
    };
    if need > free / 10 * 9 {
        return Err(format!(
            "a {}x{} film needs {:.1} GiB, more than the {:.1} GiB of memory free",
            settings.width,
            settings.height,
            need as f64 / (1u64 << 30) as f64,
            free as f64 / (1u64 << 30) as f64
        ));
    }
    Ok(())
}

/// `MemAvailable` from /proc/meminfo, in bytes.
fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

pub fn render(scene: &Scene, opts: &RenderOptions) -> RenderOutput {
    let settings = &scene.settings;
    let mut plan = RenderPlan::new(scene);
    if let Some(isa) = opts.isa.filter(|l| l.supported()) {
        plan.isa = isa;
    }
    let mut film = Film::new(settings.width, settings.height);
    let pool = match rayon::ThreadPoolBuilder::new()
        .num_threads(worker_threads(opts.threads).0)
        .build()
    {
        Ok(p) => p,
        Err(e) => {
            return RenderOutput {
                film,
                stats: RenderStats::default(),
                wall: Duration::ZERO,
                threads: 0,
                interrupted: false,
                error: Some(format!("cannot start the worker threads: {e}")),
                queue_bytes_per_worker: 0,
                isa: None,
            }
        }
    };
    let threads = pool.current_num_threads();
    let wave = opts.wave_size.min(film.pixels.len()).max(1);
    let total = film.pixels.len() as u64 * settings.spp as u64;
    let bar = if opts.progress {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    if opts.progress {
        bar.set_draw_target(ProgressDrawTarget::stderr_with_hz(4));
        bar.set_style(
            ProgressStyle::with_template(
                "{bar:40} {percent:>3}% {pos}/{len} samples, {elapsed} elapsed, ~{eta} left",
            )
            .unwrap(),
        );
    }
    let workspaces: Mutex<Vec<Workspace>> = Mutex::new(Vec::new());
    let merged = Mutex::new(RenderStats::default());
    let never = AtomicBool::new(false);
    let stop: &AtomicBool = opts.interrupt.as_deref().unwrap_or(&never);
    let start = Instant::now();
    let mut error = None;
    let (mut next, mut pass_len) = (0u32, 1u32);
    while next < settings.spp && !stop.load(Ordering::Relaxed) {
        let end = settings.spp.min(next + pass_len);
        let pass = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| {
                film.pixels
                    .par_chunks_mut(wave)
                    .enumerate()
                    .for_each(|(ci, chunk)| {
                        let mut ws = workspaces
                            .lock()
                            .unwrap()
                            .pop()
                            .unwrap_or_else(|| Workspace::new(wave));
                        for sample in next..end {
                            if stop.load(Ordering::Relaxed) {
                                break;
                            }
                            let first = (ci * wave) as u32;
                            match opts.integrator {
                                Integrator::Wavefront => {
                                    render_wave(scene, &plan, &mut ws, sample, first, chunk)
                                }
                                Integrator::Megakernel => megakernel::render_chunk(
                                    scene,
                                    &plan,
                                    sample,
                                    first,
                                    chunk,
                                    &mut ws.stats,
                                ),
                            }
                            bar.inc(chunk.len() as u64);
                        }
                        merged.lock().unwrap().merge(&ws.stats);
                        ws.stats = RenderStats::default();
                        workspaces.lock().unwrap().push(ws);
                    })
            })
        }));
        if let Err(panic) = pass {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            error = Some(format!("a render worker failed: {msg}"));
            break;
        }
        next = end;
        pass_len = (pass_len * 2).min(64);
    }
    bar.finish_and_clear();
    let wall = start.elapsed();
    let ws = workspaces.into_inner().unwrap();
    let queue_bytes_per_worker = ws.first().map_or(0, Workspace::queue_bytes);
    RenderOutput {
        interrupted: stop.load(Ordering::Relaxed) && opts.interrupt.is_some(),
        film,
        stats: merged.into_inner().unwrap(),
        wall,
        threads,
        error,
        queue_bytes_per_worker,
        isa: (opts.integrator == Integrator::Wavefront).then_some(plan.isa),
    }
}
