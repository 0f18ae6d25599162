//! Image error metrics against a reference (DESIGN.md section 6): MSE and relMSE, the mean over
//! pixels and channels of (x - ref)^2 / (ref^2 + 1e-2). Reads two images; writes nothing.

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

#[cfg(test)]
mod tests {
    use super::*;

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
