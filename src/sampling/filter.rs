//! Pixel reconstruction filters by filter importance sampling: a camera sample's offset from the
//! pixel centre is drawn from the filter itself (separably in x and y), so every sample has
//! weight 1, the film keeps one sample per path and pixel, and nothing is splatted. Box (width
//! 1, the default: a uniform point of the pixel), tent (Mitsuba's `radius`, default 1) and
//! Gaussian (Mitsuba's: `stddev`, default 0.5, truncated at 4 stddev and shifted to reach zero
//! there). The Gaussian is sampled exactly from its piecewise-linear interpolant on 1,024
//! intervals (pick an interval by its area, invert the linear density inside it), which is
//! within 1e-4 of the filter (tested). Reads the filter; writes offsets.

use glam::Vec2;
use std::sync::Arc;

/// A filter as a scene file describes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FilterDesc {
    Box,
    Tent { radius: f32 },
    Gaussian { stddev: f32 },
}

impl FilterDesc {
    pub fn check(&self) -> Result<(), String> {
        match *self {
            FilterDesc::Box => Ok(()),
            FilterDesc::Tent { radius } if radius.is_finite() && radius > 0.0 && radius <= 16.0 => {
                Ok(())
            }
            FilterDesc::Tent { radius } => Err(format!(
                "the tent filter's radius must be in (0, 16] pixels, got {radius}"
            )),
            FilterDesc::Gaussian { stddev }
                if stddev.is_finite() && stddev > 0.0 && stddev <= 4.0 =>
            {
                Ok(())
            }
            FilterDesc::Gaussian { stddev } => Err(format!(
                "the gaussian filter's stddev must be in (0, 4] pixels, got {stddev}"
            )),
        }
    }
}

/// A filter ready to sample.
#[derive(Clone, Debug)]
pub enum PixelFilter {
    Box,
    Tent {
        radius: f32,
    },
    /// The 1D filter on a uniform grid over [-radius, radius]: its values at the nodes and the
    /// cumulative trapezoid areas (normalised to 1 at the end).
    Tabulated {
        radius: f32,
        values: Arc<[f32]>,
        cdf: Arc<[f32]>,
        /// The trapezoid area under `values`.
        total: f32,
    },
}

/// Intervals of the tabulated filter.
const TABLE: usize = 1024;

impl PixelFilter {
    pub fn new(desc: FilterDesc) -> PixelFilter {
        match desc {
            FilterDesc::Box => PixelFilter::Box,
            FilterDesc::Tent { radius } => PixelFilter::Tent { radius },
            FilterDesc::Gaussian { stddev } => tabulate(|x| gaussian(x, stddev), 4.0 * stddev),
        }
    }

    /// The film position of sample `u` (in [0, 1)^2) in pixel (x, y). The box filter keeps the
    /// uniform point x + u exactly.
    #[inline(always)]
    pub fn film_point(&self, x: u32, y: u32, u: Vec2) -> Vec2 {
        match self {
            PixelFilter::Box => Vec2::new(x as f32 + u.x, y as f32 + u.y),
            _ => {
                Vec2::new(x as f32 + 0.5, y as f32 + 0.5)
                    + Vec2::new(self.offset(u.x), self.offset(u.y))
            }
        }
    }

    /// One coordinate's offset from the pixel centre, distributed as the filter.
    #[inline(always)]
    pub fn offset(&self, u: f32) -> f32 {
        match self {
            PixelFilter::Box => u - 0.5,
            PixelFilter::Tent { radius } => {
                if u < 0.5 {
                    radius * ((2.0 * u).sqrt() - 1.0)
                } else {
                    radius * (1.0 - (2.0 - 2.0 * u).max(0.0).sqrt())
                }
            }
            PixelFilter::Tabulated {
                radius,
                values,
                cdf,
                total,
            } => {
                // The interval whose area holds u, then the linear density inside it inverted:
                // area(t) = h (f0 t + (f1 - f0) t^2 / 2) = u - cdf[i], solved in the stable form.
                let i = cdf.partition_point(|&c| c <= u).clamp(1, cdf.len() - 1) - 1;
                let h = 2.0 * radius / (cdf.len() - 1) as f32;
                let (f0, f1) = (values[i], values[i + 1]);
                let area = (u - cdf[i]).max(0.0);
                let c = area * total / h;
                let a = 0.5 * (f1 - f0);
                let disc = (f0 * f0 + 4.0 * a * c).max(0.0).sqrt();
                let t = if f0 + disc > 0.0 {
                    (2.0 * c / (f0 + disc)).clamp(0.0, 1.0)
                } else {
                    0.5
                };
                -radius + (i as f32 + t) * h
            }
        }
    }
}

/// Mitsuba's Gaussian filter: exp(-x^2 / (2 stddev^2)) minus its value at 4 stddev, clamped at 0.
pub fn gaussian(x: f32, stddev: f32) -> f32 {
    let a = -1.0 / (2.0 * stddev as f64 * stddev as f64);
    let r = 4.0 * stddev as f64;
    ((a * x as f64 * x as f64).exp() - (a * r * r).exp()).max(0.0) as f32
}

/// `f` on [-radius, radius] at `TABLE` + 1 nodes, with its normalised cumulative trapezoid areas.
fn tabulate(f: impl Fn(f32) -> f32, radius: f32) -> PixelFilter {
    let h = 2.0 * radius as f64 / TABLE as f64;
    let values: Vec<f32> = (0..=TABLE)
        .map(|i| f((-radius as f64 + i as f64 * h) as f32))
        .collect();
    let mut cdf = vec![0.0f64; TABLE + 1];
    for i in 0..TABLE {
        cdf[i + 1] = cdf[i] + 0.5 * h * (values[i] as f64 + values[i + 1] as f64);
    }
    let total = cdf[TABLE];
    PixelFilter::Tabulated {
        radius,
        values: values.into(),
        cdf: cdf
            .iter()
            .map(|c| (c / total) as f32)
            .collect::<Vec<_>>()
            .into(),
        total: total as f32,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Chi-square of 10^6 offsets in 64 bins against the filter's own integral per bin; at most 63
    /// degrees of freedom, 99.99th percentile 110 (false-failure rate < 1e-4 per filter).
    fn chi2_of(filter: &PixelFilter, f: impl Fn(f32) -> f32, radius: f32) -> f64 {
        const BINS: usize = 64;
        let n = 1_000_000u32;
        let mut counts = [0u32; BINS];
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..n {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 40) as f32 / (1u64 << 24) as f32;
            let x = filter.offset(u);
            assert!(x.abs() <= radius * 1.0001, "{x} outside the support");
            let b = (((x + radius) / (2.0 * radius)) * BINS as f32) as usize;
            counts[b.min(BINS - 1)] += 1;
        }
        let mut expected = [0.0f64; BINS];
        for (b, e) in expected.iter_mut().enumerate() {
            let sub = 200;
            for s in 0..sub {
                let x = -radius
                    + 2.0 * radius * (b as f32 + (s as f32 + 0.5) / sub as f32) / BINS as f32;
                *e += f(x) as f64;
            }
        }
        let total: f64 = expected.iter().sum();
        // Bins expecting fewer than 5 samples (the Gaussian's tails) are pooled into one.
        let (mut chi2, mut pooled_e, mut pooled_c) = (0.0, 0.0, 0.0);
        for (e, c) in expected.iter().zip(counts) {
            let e = e / total * n as f64;
            if e < 5.0 {
                pooled_e += e;
                pooled_c += c as f64;
            } else {
                chi2 += (c as f64 - e).powi(2) / e;
            }
        }
        if pooled_e > 0.0 {
            chi2 += (pooled_c - pooled_e).powi(2) / pooled_e.max(5.0);
        }
        chi2
    }

    #[test]
    fn sampled_offsets_follow_the_filter() {
        for radius in [0.5f32, 1.0, 2.5] {
            let tent = PixelFilter::new(FilterDesc::Tent { radius });
            let c = chi2_of(&tent, |x| (1.0 - x.abs() / radius).max(0.0), radius);
            assert!(c < 110.0, "tent {radius}: chi2 {c}");
        }
        for stddev in [0.25f32, 0.5, 1.0] {
            let g = PixelFilter::new(FilterDesc::Gaussian { stddev });
            let c = chi2_of(&g, |x| gaussian(x, stddev), 4.0 * stddev);
            assert!(c < 110.0, "gaussian {stddev}: chi2 {c}");
        }
        let boxf = PixelFilter::new(FilterDesc::Box);
        assert!(chi2_of(&boxf, |_| 1.0, 0.5) < 110.0);
    }

    #[test]
    fn the_gaussian_table_is_within_1e_4_of_the_filter() {
        // The sampled density is the linear interpolant of the node values: check it halfway
        // between nodes, where linear interpolation errs most, against the filter's peak.
        for stddev in [0.25f32, 0.5, 1.0] {
            let PixelFilter::Tabulated { radius, values, .. } =
                PixelFilter::new(FilterDesc::Gaussian { stddev })
            else {
                unreachable!()
            };
            let h = 2.0 * radius / TABLE as f32;
            let worst = (0..TABLE)
                .map(|i| {
                    let mid = -radius + (i as f32 + 0.5) * h;
                    (0.5 * (values[i] + values[i + 1]) - gaussian(mid, stddev)).abs()
                })
                .fold(0.0f32, f32::max);
            assert!(
                worst < 1e-4 * gaussian(0.0, stddev),
                "stddev {stddev}: {worst}"
            );
        }
    }

    #[test]
    fn the_box_filter_is_the_uniform_point() {
        let f = PixelFilter::new(FilterDesc::Box);
        let u = Vec2::new(0.25, 0.75);
        assert_eq!(f.film_point(3, 7, u), Vec2::new(3.25, 7.75));
    }
}
