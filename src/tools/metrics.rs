//! Image error metrics against a reference: MSE and relMSE, the mean over
//! pixels and channels of (x - ref)^2 / (ref^2 + 1e-2); FLIP (NVIDIA's perceptual metric, the
//! nv-flip crate: LDR-FLIP of the sRGB-encoded images, clamped to [0, 1], 67 pixels per degree);
//! and block means (the images averaged over blocks, which removes most of the noise and leaves the
//! bias). Reads two images; writes nothing.

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Errors {
    pub mse: f64,
    pub rel_mse: f64,
}

/// Errors of `image` against `reference` (same length, linear RGB).
pub fn errors(image: &[[f32; 3]], reference: &[[f32; 3]]) -> Errors {
    assert_eq!(image.len(), reference.len(), "images differ in size");
    let (mut mse, mut rel) = (0.0f64, 0.0f64);
    for (a, r) in image.iter().zip(reference) {
        for c in 0..3 {
            let (x, y) = (a[c] as f64, r[c] as f64);
            let d2 = (x - y) * (x - y);
            mse += d2;
            rel += d2 / (y * y + 1e-2);
        }
    }
    let n = (3 * image.len()).max(1) as f64;
    Errors {
        mse: mse / n,
        rel_mse: rel / n,
    }
}

fn to_rgb8(image: &[[f32; 3]]) -> Vec<u8> {
    image
        .iter()
        .flat_map(|p| p.map(crate::output::linear_to_srgb8))
        .collect()
}

/// Mean FLIP error (0 = identical, 1 = maximally different) of `image` against `reference`, both
/// `width` x `height` linear RGB.
pub fn flip(image: &[[f32; 3]], reference: &[[f32; 3]], width: u32, height: u32) -> f64 {
    assert_eq!(image.len(), reference.len(), "images differ in size");
    assert_eq!(image.len(), (width * height) as usize);
    let r = nv_flip::FlipImageRgb8::with_data(width, height, &to_rgb8(reference));
    let t = nv_flip::FlipImageRgb8::with_data(width, height, &to_rgb8(image));
    let map = nv_flip::flip(r, t, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    nv_flip::FlipPool::from_image(&map).mean() as f64
}

/// How far the images' local averages disagree: both are averaged over `block` x `block` pixel
/// blocks (partial blocks at the edges included).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockDifference {
    /// Mean over blocks and channels of |a - r| / (r + 1e-2) of the block means.
    pub mean_relative: f64,
    /// The largest of those.
    pub max_relative: f64,
    /// Whole-image mean of `image` over that of `reference`, per channel (energy agreement).
    pub mean_ratio: [f64; 3],
}

pub fn block_difference(
    image: &[[f32; 3]],
    reference: &[[f32; 3]],
    width: u32,
    height: u32,
    block: u32,
) -> BlockDifference {
    assert_eq!(image.len(), reference.len(), "images differ in size");
    assert_eq!(image.len(), (width * height) as usize);
    let (bw, bh) = (width.div_ceil(block), height.div_ceil(block));
    let mut sums = vec![([0.0f64; 3], [0.0f64; 3], 0u32); (bw * bh) as usize];
    let (mut ta, mut tr) = ([0.0f64; 3], [0.0f64; 3]);
    for y in 0..height {
        for x in 0..width {
            let i = (y * width + x) as usize;
            let b = &mut sums[((y / block) * bw + x / block) as usize];
            for c in 0..3 {
                b.0[c] += image[i][c] as f64;
                b.1[c] += reference[i][c] as f64;
                ta[c] += image[i][c] as f64;
                tr[c] += reference[i][c] as f64;
            }
            b.2 += 1;
        }
    }
    let (mut sum, mut max) = (0.0f64, 0.0f64);
    for (a, r, n) in &sums {
        for c in 0..3 {
            let (a, r) = (a[c] / *n as f64, r[c] / *n as f64);
            let d = (a - r).abs() / (r + 1e-2);
            sum += d;
            max = max.max(d);
        }
    }
    BlockDifference {
        mean_relative: sum / (3 * sums.len()).max(1) as f64,
        max_relative: max,
        mean_ratio: [0, 1, 2].map(|c| if tr[c] > 0.0 { ta[c] / tr[c] } else { f64::NAN }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flip_is_zero_for_equal_images_and_grows_with_the_difference() {
        let (w, h) = (32u32, 32u32);
        let r: Vec<[f32; 3]> = (0..w * h)
            .map(|i| [(i % w) as f32 / w as f32, 0.3, (i / w) as f32 / h as f32])
            .collect();
        assert_eq!(flip(&r, &r, w, h), 0.0);
        let shift = |d: f32| {
            r.iter()
                .map(|p| p.map(|c| (c + d).min(1.0)))
                .collect::<Vec<_>>()
        };
        let (small, large) = (flip(&shift(0.02), &r, w, h), flip(&shift(0.3), &r, w, h));
        assert!(
            small > 0.0 && large > 2.0 * small && large <= 1.0,
            "{small} {large}"
        );
        // Black against white is close to the maximum.
        let black = vec![[0.0f32; 3]; (w * h) as usize];
        let white = vec![[1.0f32; 3]; (w * h) as usize];
        assert!(flip(&black, &white, w, h) > 0.8);
    }

    #[test]
    fn block_difference_known_answers() {
        let (w, h) = (4u32, 4u32);
        let r = vec![[1.0f32, 0.5, 0.0]; 16];
        let d = block_difference(&r, &r, w, h, 2);
        assert_eq!((d.mean_relative, d.max_relative), (0.0, 0.0));
        assert_eq!(d.mean_ratio[0], 1.0);
        // Noise that averages out within each 2x2 block leaves no block difference.
        let noisy: Vec<[f32; 3]> = (0..16u32)
            .map(|i| {
                let s = if (i % 2) == ((i / 4) % 2) { 0.2 } else { -0.2 };
                [1.0 + s, 0.5, 0.0]
            })
            .collect();
        let d = block_difference(&noisy, &r, w, h, 2);
        assert!(d.mean_relative < 1e-6, "{d:?}");
        // A 10% brighter image: red 0.1 / 1.01, green 0.05 / 0.51, blue 0.
        let bright: Vec<[f32; 3]> = r.iter().map(|p| p.map(|c| c * 1.1)).collect();
        let d = block_difference(&bright, &r, w, h, 2);
        let expect = (0.1 / 1.01 + 0.05 / 0.51) / 3.0;
        assert!((d.mean_relative - expect).abs() < 1e-6, "{d:?}");
        assert!((d.mean_ratio[0] - 1.1).abs() < 1e-6 && d.mean_ratio[2].is_nan());
    }

    #[test]
    fn known_answers() {
        let r = vec![[1.0f32, 0.0, 0.5]; 4];
        assert_eq!(
            errors(&r, &r),
            Errors {
                mse: 0.0,
                rel_mse: 0.0
            }
        );
        let a = vec![[2.0f32, 0.1, 0.5]; 4];
        let e = errors(&a, &r);
        assert!((e.mse - (1.0 + 0.01) / 3.0).abs() < 1e-7);
        assert!((e.rel_mse - (1.0 / 1.01 + 0.01 / 0.01) / 3.0).abs() < 1e-6);
    }
}
