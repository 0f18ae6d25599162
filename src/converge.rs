//! `wavepath converge`: error against a reference as samples grow. Renders the scene at spp =
//! start, 2 start, 4 start, ... max (each step an independent render with its own seed), and
//! records per step the wall time, spp, MSE and relMSE (metrics.rs) against a reference image —
//! given, or rendered here at high spp with an independent seed. Reads a scene; writes steps.

use crate::metrics::{errors, Errors};
use crate::render::{render, RenderOptions};
use crate::scene::file::{load_scene, Overrides};
use serde::Serialize;
use std::path::Path;

#[derive(Clone, Debug, Serialize)]
pub struct Step {
    pub spp: u32,
    pub seconds: f64,
    pub mse: f64,
    pub rel_mse: f64,
    /// 1 / (relMSE x seconds): DESIGN.md section 6.
    pub efficiency: f64,
}

/// Renders `scene` at `spp` with `seed`, returning the image and the wall time.
pub fn render_image(
    scene: &Path,
    o: &Overrides,
    spp: u32,
    seed: u64,
) -> Result<(Vec<[f32; 3]>, f64), String> {
    let o = Overrides {
        spp: Some(spp),
        seed: Some(seed),
        ..o.clone()
    };
    let s = load_scene(scene, &o).map_err(|e| e.0)?;
    let out = render(&s, &RenderOptions::default());
    if let Some(e) = out.error {
        return Err(e);
    }
    Ok((out.film.to_rgb(), out.wall.as_secs_f64()))
}

/// Spp doubling from `start` to `max` against `reference`.
pub fn run(
    scene: &Path,
    o: &Overrides,
    reference: &[[f32; 3]],
    start: u32,
    max: u32,
    seed: u64,
) -> Result<Vec<Step>, String> {
    let mut steps = Vec::new();
    let mut spp = start.max(1);
    let mut k = 0u64;
    while spp <= max {
        let (img, seconds) = render_image(scene, o, spp, seed.wrapping_add(k))?;
        if img.len() != reference.len() {
            return Err(format!(
                "the reference has {} pixels, the render {}",
                reference.len(),
                img.len()
            ));
        }
        let Errors { mse, rel_mse } = errors(&img, reference);
        steps.push(Step {
            spp,
            seconds,
            mse,
            rel_mse,
            efficiency: 1.0 / (rel_mse * seconds).max(1e-300),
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

pub fn to_csv(steps: &[Step]) -> String {
    let mut s = String::from("spp,seconds,mse,relmse,efficiency\n");
    for st in steps {
        s += &format!(
            "{},{:.6},{:.6e},{:.6e},{:.6e}\n",
            st.spp, st.seconds, st.mse, st.rel_mse, st.efficiency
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
