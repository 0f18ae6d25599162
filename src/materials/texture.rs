//! Image textures: 8-bit images are sRGB-decoded to linear RGB at load, looked up bilinearly with
//! repeat wrapping. (u, v) follow OBJ: (0, 0) is the image's bottom-left corner.

use glam::{Vec2, Vec3A};
use std::path::Path;

#[derive(Clone, Debug)]
pub struct Texture {
    pub width: u32,
    pub height: u32,
    /// Linear RGB, row-major from the top row.
    pub texels: Vec<Vec3A>,
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

impl Texture {
    /// Loads an image file; `what` names the referring element in errors.
    pub fn load(path: &Path, what: &str) -> Result<Texture, String> {
        if !path.is_file() {
            return Err(format!(
                "{what}: texture '{}' does not exist or is not a file",
                path.display()
            ));
        }
        // The decoders return errors for bad files; a panic on a file they did not foresee is
        // an error too, not a crash.
        let img = std::panic::catch_unwind(|| image::open(path))
            .map_err(|_| {
                format!(
                    "{what}: texture '{}' is malformed (the decoder gave up)",
                    path.display()
                )
            })?
            .map_err(|e| format!("{what}: cannot read texture '{}': {e}", path.display()))?;
        let rgb = img.to_rgb8();
        let (width, height) = rgb.dimensions();
        if width == 0 || height == 0 {
            return Err(format!(
                "{what}: texture '{}' has a zero dimension",
                path.display()
            ));
        }
        let lut: Vec<f32> = (0..256).map(|i| srgb_to_linear(i as f32 / 255.0)).collect();
        let texels = rgb
            .pixels()
            .map(|p| Vec3A::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize]))
            .collect();
        Ok(Texture {
            width,
            height,
            texels,
        })
    }

    /// Bilinear lookup with repeat wrapping.
    #[inline(always)]
    pub fn lookup(&self, uv: Vec2) -> Vec3A {
        let (w, h) = (self.width as i64, self.height as i64);
        let x = uv.x.rem_euclid(1.0) * w as f32 - 0.5;
        let y = (1.0 - uv.y.rem_euclid(1.0)) * h as f32 - 0.5;
        if !(x.is_finite() && y.is_finite()) {
            return Vec3A::ZERO;
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let at = |xi: i64, yi: i64| self.texels[(yi.rem_euclid(h) * w + xi.rem_euclid(w)) as usize];
        let (xi, yi) = (x0 as i64, y0 as i64);
        let top = at(xi, yi).lerp(at(xi + 1, yi), fx);
        let bottom = at(xi, yi + 1).lerp(at(xi + 1, yi + 1), fx);
        top.lerp(bottom, fy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_and_wrap() {
        let t = Texture {
            width: 2,
            height: 1,
            texels: vec![Vec3A::ZERO, Vec3A::ONE],
        };
        assert!((t.lookup(Vec2::new(0.25, 0.5)).x - 0.0).abs() < 1e-6);
        assert!((t.lookup(Vec2::new(0.75, 0.5)).x - 1.0).abs() < 1e-6);
        assert!((t.lookup(Vec2::new(0.5, 0.5)).x - 0.5).abs() < 1e-6);
        assert!((t.lookup(Vec2::new(1.25, 0.5)) - t.lookup(Vec2::new(0.25, 0.5))).length() < 1e-6);
        assert!(
            (srgb_to_linear(1.0) - 1.0).abs() < 1e-6 && (srgb_to_linear(0.5) - 0.214).abs() < 1e-3
        );
    }
}
