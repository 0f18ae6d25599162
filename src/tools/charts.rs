//! SVG charts of a bench report (plotters): the stage breakdown (one stacked bar per scene, the
//! wavefront at the most threads and the first wave size) and the thread scaling (samples/s
//! against threads, one line per scene and integrator). Reads a `BenchReport`; writes SVG files.

use crate::render::Integrator;
use crate::stats::Stage;
use crate::tools::bench::BenchReport;
use plotters::prelude::*;
use std::path::Path;

const COLORS: [RGBColor; 7] = [
    RGBColor(78, 121, 167),
    RGBColor(242, 142, 43),
    RGBColor(225, 87, 89),
    RGBColor(118, 183, 178),
    RGBColor(89, 161, 79),
    RGBColor(237, 201, 72),
    RGBColor(176, 122, 161),
];

fn short(scene: &str) -> String {
    Path::new(scene)
        .file_stem()
        .map_or(scene.to_string(), |s| s.to_string_lossy().to_string())
}

/// Stacked bars: share of thread time per stage, per scene.
pub fn stage_breakdown_svg(report: &BenchReport, path: &Path) -> Result<(), String> {
    let max_threads = report.results.iter().map(|r| r.threads).max().unwrap_or(1);
    let mut rows: Vec<_> = report
        .results
        .iter()
        .filter(|r| r.integrator == Integrator::Wavefront && r.threads == max_threads)
        .collect();
    rows.dedup_by(|a, b| a.scene == b.scene);
    if rows.is_empty() {
        return Ok(());
    }
    let height = 120 + 50 * rows.len() as u32;
    let root = SVGBackend::new(path, (900, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("wavefront stage share of thread time ({max_threads} threads)"),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(170)
        .build_cartesian_2d(0f64..100f64, 0f64..rows.len() as f64)
        .map_err(|e| e.to_string())?;
    let names: Vec<String> = rows.iter().map(|r| short(&r.scene)).collect();
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc("% of stage time")
        .y_labels(rows.len())
        .y_label_formatter(&|y| names.get(y.floor() as usize).cloned().unwrap_or_default())
        .draw()
        .map_err(|e| e.to_string())?;
    for (si, stage) in Stage::ALL.iter().enumerate() {
        let mut bars = Vec::new();
        for (ri, r) in rows.iter().enumerate() {
            let before: f64 = Stage::ALL[..si]
                .iter()
                .map(|s| {
                    r.stages
                        .iter()
                        .find(|c| c.stage == s.name())
                        .map_or(0.0, |c| c.share)
                })
                .sum();
            let share = r
                .stages
                .iter()
                .find(|c| c.stage == stage.name())
                .map_or(0.0, |c| c.share);
            if share > 0.0 {
                bars.push(Rectangle::new(
                    [
                        (100.0 * before, ri as f64 + 0.2),
                        (100.0 * (before + share), ri as f64 + 0.8),
                    ],
                    COLORS[si].filled(),
                ));
            }
        }
        if bars.is_empty() {
            continue;
        }
        chart
            .draw_series(bars)
            .map_err(|e| e.to_string())?
            .label(stage.name())
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 10, y + 5)], COLORS[si].filled())
            });
    }
    legend_and_present(&mut chart, &root)
}

/// Draws the series legend in the chart's corner and writes the file: the last step of every
/// chart wavepath makes.
pub(crate) fn legend_and_present<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    root: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE.mix(0.9))
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Samples/s against thread count, one line per (scene, integrator) at the first wave size.
pub fn thread_scaling_svg(report: &BenchReport, path: &Path) -> Result<(), String> {
    let wave = report.results.first().map_or(0, |r| r.wave_size);
    let pts: Vec<_> = report
        .scaling
        .iter()
        .filter(|s| s.wave_size == wave)
        .collect();
    let max_t = pts.iter().map(|s| s.threads).max().unwrap_or(1) as f64;
    let max_s = pts.iter().map(|s| s.samples_per_second).fold(0.0, f64::max) * 1e-6 * 1.1;
    if pts.is_empty() || max_s <= 0.0 {
        return Ok(());
    }
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("thread scaling (wave {wave})"), ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.5f64..max_t + 0.5, 0f64..max_s)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("threads")
        .y_desc("M samples/s")
        .draw()
        .map_err(|e| e.to_string())?;
    let mut keys: Vec<(String, Integrator)> = pts
        .iter()
        .map(|s| (s.scene.clone(), s.integrator))
        .collect();
    keys.sort_by(|a, b| a.0.cmp(&b.0).then((a.1 as u8).cmp(&(b.1 as u8))));
    keys.dedup();
    for (i, (scene, integrator)) in keys.iter().enumerate() {
        let mut line: Vec<(f64, f64)> = pts
            .iter()
            .filter(|s| &s.scene == scene && s.integrator == *integrator)
            .map(|s| (s.threads as f64, s.samples_per_second * 1e-6))
            .collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        let color = COLORS[i % COLORS.len()];
        let style = if *integrator == Integrator::Wavefront {
            color.stroke_width(3)
        } else {
            color.stroke_width(1)
        };
        chart
            .draw_series(LineSeries::new(line, style))
            .map_err(|e| e.to_string())?
            .label(format!(
                "{} ({})",
                short(scene),
                format!("{integrator:?}").to_lowercase()
            ))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    legend_and_present(&mut chart, &root)
}
