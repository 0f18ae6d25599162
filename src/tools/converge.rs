//! `wavepath converge`: error against a reference as samples grow. Renders the scene at spp =
//! start, 2 start, 4 start, ... max (each step an independent render with its own seed), and
//! records per step the wall time, spp, MSE, relMSE and FLIP (metrics.rs) against a reference image —
//! given, or rendered here at high spp with an independent seed. Reads a scene; writes steps.

use crate::render::{render, RenderOptions};
use crate::scene::load_scene;
use crate::scene::Scene;
use crate::settings::Overrides;
use crate::tools::metrics::{errors, Errors};
use serde::Serialize;
use std::path::Path;

#[derive(Clone, Debug, Serialize)]
pub struct Step {
    pub spp: u32,
    pub seconds: f64,
    pub mse: f64,
    pub rel_mse: f64,
    /// 1 / (relMSE x seconds): higher is better; the ratio of two is the ratio of their errors at
    /// equal time.
    pub efficiency: f64,
    /// Mean LDR-FLIP against the reference (perceptual; 0 = identical).
    pub flip: f64,
}

/// Renders `scene` at `spp` with `seed`, returning the image and the wall time.
pub fn render_image(
    scene: &Path,
    o: &Overrides,
    opts: &RenderOptions,
    spp: u32,
    seed: u64,
) -> Result<(Vec<[f32; 3]>, f64), String> {
    let mut s = load_scene(scene, o).map_err(|e| e.0)?;
    render_loaded(&mut s, opts, spp, seed)
}

/// Renders an already loaded scene at `spp` with `seed` (only the settings change between steps,
/// so the scene file, meshes, maps and BVH are loaded once).
fn render_loaded(
    s: &mut Scene,
    opts: &RenderOptions,
    spp: u32,
    seed: u64,
) -> Result<(Vec<[f32; 3]>, f64), String> {
    s.settings.spp = spp;
    s.settings.seed = seed;
    s.settings.validate()?;
    let out = render(s, opts);
    if let Some(e) = out.error {
        return Err(e);
    }
    Ok((out.film.to_rgb(), out.wall.as_secs_f64()))
}

/// Spp doubling from `start` to `max` against `reference`.
pub fn run(
    scene: &Path,
    o: &Overrides,
    opts: &RenderOptions,
    reference: &[[f32; 3]],
    start: u32,
    max: u32,
    seed: u64,
) -> Result<Vec<Step>, String> {
    let mut loaded = load_scene(scene, o).map_err(|e| e.0)?;
    let mut steps = Vec::new();
    let mut spp = start.max(1);
    let mut k = 0u64;
    while spp <= max {
        let (img, seconds) = render_loaded(&mut loaded, opts, spp, seed.wrapping_add(k))?;
        if img.len() != reference.len() {
            return Err(format!(
                "the reference has {} pixels, the render {}",
                reference.len(),
                img.len()
            ));
        }
        let Errors { mse, rel_mse } = errors(&img, reference);
        let (w, h) = (loaded.settings.width, loaded.settings.height);
        steps.push(Step {
            spp,
            seconds,
            mse,
            rel_mse,
            efficiency: 1.0 / (rel_mse * seconds).max(1e-300),
            flip: crate::tools::metrics::flip(&img, reference, w, h),
        });
        spp = spp.saturating_mul(2);
        k += 1;
    }
    Ok(steps)
}

/// Least-squares slope of log(y) against log(x).
pub fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mut sx, mut sy, mut sxx, mut sxy) = (0.0, 0.0, 0.0, 0.0);
    for &(x, y) in points {
        let (lx, ly) = (x.ln(), y.ln());
        sx += lx;
        sy += ly;
        sxx += lx * lx;
        sxy += lx * ly;
    }
    (n * sxy - sx * sy) / (n * sxx - sx * sx)
}

/// One setting to sweep: `key=v1,v2,...` with key any `[render]` setting (sampler,
/// light_strategy, env_sampling, rr_start_depth, rr_survival (a probability or `throughput`),
/// clamp (a luminance or `none`), max_depth, ...) or an execution option (threads, wave_size).
/// Returns (label, settings, options) per value.
pub fn sweep(
    spec: &str,
    base: &Overrides,
    opts: &RenderOptions,
) -> Result<Vec<(String, Overrides, RenderOptions)>, String> {
    let (key, values) = spec
        .split_once('=')
        .ok_or_else(|| format!("--sweep '{spec}': expected KEY=V1,V2,..."))?;
    let key = key.trim();
    let mut out = Vec::new();
    for v in values.split(',').map(str::trim).filter(|v| !v.is_empty()) {
        let bad = |e: String| format!("--sweep {key}: bad value '{v}': {e}");
        let (mut o, mut r) = (base.clone(), opts.clone());
        match key {
            "threads" => r.threads = v.parse().map_err(|e| bad(format!("{e}")))?,
            "wave_size" => r.wave_size = v.parse().map_err(|e| bad(format!("{e}")))?,
            k => o.set(k, v).map_err(|e| format!("--sweep: {e}"))?,
        }
        r.validate().map_err(bad)?;
        out.push((format!("{key}={v}"), o, r));
    }
    if out.is_empty() {
        return Err(format!("--sweep '{spec}': no values"));
    }
    Ok(out)
}

/// Error against time, log-log, one curve per setting.
pub fn plot_svg(curves: &[(String, Vec<Step>)], title: &str, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let pts = curves
        .iter()
        .flat_map(|(_, s)| s.iter())
        .filter(|s| s.rel_mse > 0.0 && s.seconds > 0.0);
    let (mut t0, mut t1, mut e0, mut e1) = (f64::MAX, 0.0f64, f64::MAX, 0.0f64);
    for s in pts {
        t0 = t0.min(s.seconds);
        t1 = t1.max(s.seconds);
        e0 = e0.min(s.rel_mse);
        e1 = e1.max(s.rel_mse);
    }
    if t1 <= 0.0 {
        return Ok(());
    }
    let root = SVGBackend::new(path, (800, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (t0 * 0.8..t1 * 1.25).log_scale(),
            (e0 * 0.8..e1 * 1.25).log_scale(),
        )
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("seconds")
        .y_desc("relMSE")
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, (label, steps)) in curves.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let line: Vec<(f64, f64)> = steps
            .iter()
            .filter(|s| s.rel_mse > 0.0)
            .map(|s| (s.seconds, s.rel_mse))
            .collect();
        chart
            .draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
        chart
            .draw_series(line.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(|e| e.to_string())?;
    }
    crate::tools::charts::legend_and_present(&mut chart, &root)
}

pub fn to_csv(steps: &[Step]) -> String {
    let mut s = String::from("spp,seconds,mse,relmse,efficiency,flip\n");
    for st in steps {
        s += &format!(
            "{},{:.6},{:.6e},{:.6e},{:.6e},{:.6}\n",
            st.spp, st.seconds, st.mse, st.rel_mse, st.efficiency, st.flip
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slope_of_a_power_law() {
        let pts: Vec<(f64, f64)> = (0..8)
            .map(|i| (2f64.powi(i), 3.0 * 2f64.powi(-i)))
            .collect();
        assert!((log_log_slope(&pts) + 1.0).abs() < 1e-12);
    }
}
