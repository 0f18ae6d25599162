//! Image output: linear float EXR (the film's mean radiance, untouched) and 8-bit sRGB PNG
//! (exposure 2^ev, then clamp or Reinhard, then the sRGB transfer curve). Also reads EXR for
//! references. Reads a film; writes files.

use crate::film::Film;
use std::path::Path;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum ToneMap {
    /// Clamp to [0, 1].
    #[default]
    Clamp,
    /// c / (1 + c).
    Reinhard,
}

pub fn linear_to_srgb(c: f32) -> f32 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// Linear radiance -> an 8-bit sRGB value (clamped to [0, 1] first).
pub fn linear_to_srgb8(c: f32) -> u8 {
    (linear_to_srgb(c.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8
}

/// Writes the film by extension: `.exr` (linear float) or `.png` (tone-mapped sRGB).
pub fn write_image(
    path: &Path,
    film: &Film,
    exposure_ev: f32,
    tonemap: ToneMap,
) -> Result<(), String> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let rgb = film.to_rgb();
    let (w, h) = (film.width as usize, film.height as usize);
    match ext.as_deref() {
        Some("exr") => exr::prelude::write_rgb_file(path, w, h, |x, y| {
            let p = rgb[y * w + x];
            (p[0], p[1], p[2])
        })
        .map_err(|e| format!("cannot write '{}': {e}", path.display())),
        Some("png") => {
            let scale = 2f32.powf(exposure_ev);
            let mut img = image::RgbImage::new(w as u32, h as u32);
            for (i, px) in img.pixels_mut().enumerate() {
                let c = rgb[i].map(|v| {
                    let v = v * scale;
                    let v = match tonemap {
                        ToneMap::Clamp => v,
                        ToneMap::Reinhard => v / (1.0 + v),
                    };
                    linear_to_srgb8(v)
                });
                *px = image::Rgb(c);
            }
            img.save(path)
                .map_err(|e| format!("cannot write '{}': {e}", path.display()))
        }
        _ => Err(format!(
            "'{}': unknown image format (use .exr or .png)",
            path.display()
        )),
    }
}

/// Reads the first RGB(A) layer of an EXR as linear RGB rows; returns (width, height, pixels).
pub fn read_exr(path: &Path) -> Result<(usize, usize, Vec<[f32; 3]>), String> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |res, _| (res.width(), vec![[0f32; 3]; res.width() * res.height()]),
        |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| px[pos.y() * *w + pos.x()] = [r, g, b],
    )
    .map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
    let size = image.layer_data.size;
    let (_, px) = image.layer_data.channel_data.pixels;
    Ok((size.width(), size.height(), px))
}
