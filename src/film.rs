//! The film: per-pixel sums in f64 (value and square, per channel) and sample counts, a counter of
//! non-finite samples (counted, never written), and the stage `accumulate_wave` that adds one
//! wave's radiance. Writing images lives in `output`.

use glam::Vec3A;

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FilmPixel {
    pub sum: [f64; 3],
    pub sum_sq: [f64; 3],
    pub count: u32,
    /// Samples whose radiance was NaN or infinite (they count as taken, with zero radiance).
    pub nonfinite: u32,
}

impl FilmPixel {
    /// Mean radiance (zero when no sample finished).
    pub fn mean(&self) -> [f64; 3] {
        if self.count == 0 {
            return [0.0; 3];
        }
        let n = self.count as f64;
        [self.sum[0] / n, self.sum[1] / n, self.sum[2] / n]
    }

    /// Variance of the mean, per channel.
    pub fn variance_of_mean(&self) -> [f64; 3] {
        if self.count < 2 {
            return [f64::INFINITY; 3];
        }
        let n = self.count as f64;
        let m = self.mean();
        let mut v = [0.0; 3];
        for c in 0..3 {
            v[c] = ((self.sum_sq[c] / n - m[c] * m[c]).max(0.0)) * n / (n - 1.0) / n;
        }
        v
    }
}

#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<FilmPixel>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Film {
        Film {
            width,
            height,
            pixels: vec![FilmPixel::default(); width as usize * height as usize],
        }
    }

    pub fn nonfinite(&self) -> u64 {
        self.pixels.iter().map(|p| p.nonfinite as u64).sum()
    }

    pub fn samples(&self) -> u64 {
        self.pixels.iter().map(|p| p.count as u64).sum()
    }

    /// (fewest, most) samples any pixel has.
    pub fn sample_range(&self) -> (u32, u32) {
        let lo = self.pixels.iter().map(|p| p.count).min().unwrap_or(0);
        let hi = self.pixels.iter().map(|p| p.count).max().unwrap_or(0);
        (lo, hi)
    }

    /// Mean radiance per pixel as f32 RGB, row-major from the top-left.
    pub fn to_rgb(&self) -> Vec<[f32; 3]> {
        self.pixels
            .iter()
            .map(|p| p.mean().map(|c| c as f32))
            .collect()
    }

    /// Mean over the whole image per channel.
    pub fn image_mean(&self) -> [f64; 3] {
        let mut s = [0.0; 3];
        for p in &self.pixels {
            let m = p.mean();
            for c in 0..3 {
                s[c] += m[c];
            }
        }
        let n = self.pixels.len().max(1) as f64;
        s.map(|x| x / n)
    }
}

/// Stage `accumulate_wave`: adds each slot's radiance to its pixel (slot i = pixels[i]).
/// Reads the wave radiance buffer; writes the film pixels of the wave.
#[inline(never)]
pub fn accumulate_wave(pixels: &mut [FilmPixel], radiance: &[[f32; 3]]) {
    for (px, l) in pixels.iter_mut().zip(radiance) {
        accumulate_sample(px, l);
    }
}

/// Scales a sample down so its luminance is at most `c` (radiance clamping: removes fireflies at the
/// price of bias). Non-finite samples pass through to be counted.
#[inline(always)]
pub fn clamp_luminance(l: [f32; 3], c: f32) -> [f32; 3] {
    let lum = 0.2126 * l[0] + 0.7152 * l[1] + 0.0722 * l[2];
    if lum > c && lum.is_finite() {
        let s = c / lum;
        [l[0] * s, l[1] * s, l[2] * s]
    } else {
        l
    }
}

/// Adds one sample; a non-finite one is counted and contributes zero.
#[inline(always)]
pub fn accumulate_sample(px: &mut FilmPixel, l: &[f32; 3]) {
    px.count += 1;
    if !Vec3A::from(*l).is_finite() {
        px.nonfinite += 1;
        return;
    }
    for c in 0..3 {
        let x = l[c] as f64;
        px.sum[c] += x;
        px.sum_sq[c] += x * x;
    }
}
