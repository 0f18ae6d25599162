//! Image output: linear float EXR (the film's mean radiance, untouched) and 8-bit sRGB PNG
//! (exposure 2^ev, then clamp or Reinhard, then the sRGB transfer curve). Also reads EXR for
//! references. Reads a film; writes files.
//!
//! Every file this crate writes goes through `write_atomic`: a temporary file in the target's
//! folder, flushed to disk, then renamed over the target, so a failed write (full disk, a
//! signal) leaves the old file as it was. `check_output` refuses a path before any work is done.

use crate::film::Film;
use std::path::{Path, PathBuf};

/// Image extensions `write_image` knows.
pub const IMAGE_EXTENSIONS: &[&str] = &["exr", "png"];

fn extension_of(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// The folder a path's file lands in (`.` for a bare file name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Checks, before anything is computed, that `path` can be written: its extension is one of
/// `extensions` (any when empty), it is not a folder, and its folder exists and takes new files.
/// `what` names the option in the message (`-o`, `--json`, ...).
pub fn check_output(path: &Path, what: &str, extensions: &[&str]) -> Result<(), String> {
    let shown = path.display();
    if path.as_os_str().is_empty() {
        return Err(format!("{what}: the output path is empty"));
    }
    if !extensions.is_empty() {
        match extension_of(path) {
            Some(e) if extensions.contains(&e.as_str()) => {}
            _ => {
                let list: Vec<String> = extensions.iter().map(|e| format!(".{e}")).collect();
                return Err(format!(
                    "{what} '{shown}': unknown format (the name must end in {})",
                    list.join(" or ")
                ));
            }
        }
    }
    if path.is_dir() {
        return Err(format!("{what} '{shown}' is a folder, not a file"));
    }
    check_folder_writable(&folder_of(path), &format!("{what} '{shown}'"))
}

/// Checks that `dir` is an existing folder this process can create files in (by creating and
/// removing a probe file: permission bits do not tell the whole story, e.g. for root or a
/// read-only mount).
pub fn check_folder_writable(dir: &Path, what: &str) -> Result<(), String> {
    if !dir.is_dir() {
        return Err(format!(
            "{what}: the folder '{}' does not exist",
            dir.display()
        ));
    }
    let probe = dir.join(format!(".wavepath-probe-{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => Err(format!(
            "{what}: cannot create files in the folder '{}': {e}",
            dir.display()
        )),
    }
}

/// The path as the file system resolves it (the folder resolved when the file does not exist yet).
fn resolved(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Some(p);
    }
    let name = path.file_name()?;
    Some(folder_of(path).canonicalize().ok()?.join(name))
}

/// Refuses an output path that is one of the files a scene was read from (the scene file, its
/// meshes, textures, maps, includes): writing it would destroy the input.
pub fn check_not_input(path: &Path, what: &str, inputs: &[PathBuf]) -> Result<(), String> {
    let Some(out) = resolved(path) else {
        return Ok(());
    };
    for input in inputs {
        if resolved(input).as_deref() == Some(out.as_path()) {
            return Err(format!(
                "{what} '{}' is the input file '{}': refusing to overwrite it",
                path.display(),
                input.display()
            ));
        }
    }
    Ok(())
}

/// Writes `path` through a temporary file in the same folder: `write` fills the temporary path
/// (which keeps the target's extension), the file is flushed to disk and renamed over `path`. On
/// any failure the temporary file is removed and an existing `path` is left untouched.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let fail = |e: String| format!("cannot write '{}': {e}", path.display());
    if path.file_name().is_none() {
        return Err(fail("the path names no file".into()));
    }
    let tmp = temporary_path(path);
    *PENDING.lock().unwrap_or_else(|p| p.into_inner()) = Some(tmp.clone());
    let result = write(&tmp)
        .and_then(|()| {
            std::fs::File::open(&tmp)
                .and_then(|f| f.sync_all())
                .map_err(|e| format!("flushing to disk failed: {e}"))
        })
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| format!("renaming failed: {e}")));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    *PENDING.lock().unwrap_or_else(|p| p.into_inner()) = None;
    result.map_err(fail)
}

/// The temporary file being written, if any (so that an exit on a signal can remove it).
static PENDING: std::sync::Mutex<Option<PathBuf>> = std::sync::Mutex::new(None);

/// A short temporary name next to `path` (a long target name stays within the file system's
/// name limit), keeping the target's extension so that writers that go by it still work.
pub fn temporary_path(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU32, Ordering};
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let ext = extension_of(path).map_or(String::new(), |e| format!(".{e}"));
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    folder_of(path).join(format!(".wavepath-{}-{n}.tmp{ext}", std::process::id()))
}

/// Removes the temporary file a `write_atomic` in progress is writing (called before an exit
/// that cannot wait for it to finish).
pub fn remove_pending() {
    if let Ok(mut p) = PENDING.try_lock() {
        if let Some(tmp) = p.take() {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// `write_atomic` for text (JSON, CSV, SVG).
pub fn write_text(path: &Path, text: &str) -> Result<(), String> {
    write_atomic(path, |tmp| {
        std::fs::write(tmp, text).map_err(|e| e.to_string())
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "tools", derive(clap::ValueEnum))]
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
    if !exposure_ev.is_finite() {
        return Err(format!(
            "exposure {exposure_ev} must be a finite number of stops"
        ));
    }
    let ext = extension_of(path);
    let rgb = film.to_rgb();
    let (w, h) = (film.width as usize, film.height as usize);
    match ext.as_deref() {
        Some("exr") => write_exr(path, w, h, &rgb),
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
            write_atomic(path, |tmp| img.save(tmp).map_err(|e| e.to_string()))
        }
        _ => Err(format!(
            "'{}': unknown image format (use .exr or .png)",
            path.display()
        )),
    }
}

/// Writes `w` x `h` linear RGB rows (top row first) as a float EXR, atomically.
pub fn write_exr(path: &Path, w: usize, h: usize, rgb: &[[f32; 3]]) -> Result<(), String> {
    write_atomic(path, |tmp| {
        exr::prelude::write_rgb_file(tmp, w, h, |x, y| {
            let p = rgb[y * w + x];
            (p[0], p[1], p[2])
        })
        .map_err(|e| e.to_string())
    })
}

/// Reads the first RGB(A) layer of an EXR as linear RGB rows; returns (width, height, pixels).
pub fn read_exr(path: &Path) -> Result<(usize, usize, Vec<[f32; 3]>), String> {
    use exr::prelude::*;
    use std::io::Read;
    let shown = path.display();
    let mut magic = [0u8; 4];
    let head = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut magic))
        .map_err(|e| format!("cannot read '{shown}': {e}"))?;
    if head == 0 {
        return Err(format!(
            "'{shown}' is empty (0 bytes), not an OpenEXR image"
        ));
    }
    if head < 4 || magic != [0x76, 0x2f, 0x31, 0x01] {
        let kind = match &magic[..head] {
            [0x89, b'P', b'N', b'G'] => " (it is a PNG; compare linear EXR images)",
            [b'#', b'?', ..] => " (it is a Radiance HDR)",
            _ => "",
        };
        return Err(format!("'{shown}' is not an OpenEXR image{kind}"));
    }
    // exr returns errors for damaged files; a panic on one it did not foresee is an error too.
    let image = std::panic::catch_unwind(|| {
        read_first_rgba_layer_from_file(
            path,
            |res, _| (res.width(), vec![[0f32; 3]; res.width() * res.height()]),
            |(w, px), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                px[pos.y() * *w + pos.x()] = [r, g, b]
            },
        )
    })
    .map_err(|_| format!("'{shown}' is a damaged OpenEXR image (the decoder gave up)"))?
    .map_err(|e| format!("'{shown}' is a damaged or unsupported OpenEXR image: {e}"))?;
    let size = image.layer_data.size;
    let (_, px) = image.layer_data.channel_data.pixels;
    Ok((size.width(), size.height(), px))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("wavepath-output-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn files_in(d: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let d = scratch("fail");
        let target = d.join("out.exr");
        std::fs::write(&target, b"old").unwrap();
        // The writer fills part of the temporary file, then fails (a full disk, say).
        let e = write_atomic(&target, |tmp| {
            std::fs::write(tmp, b"half").unwrap();
            Err("no space left on device".into())
        })
        .unwrap_err();
        assert!(e.contains("out.exr") && e.contains("no space"), "{e}");
        assert_eq!(std::fs::read(&target).unwrap(), b"old");
        assert_eq!(files_in(&d), ["out.exr"]);
        // A good write replaces it, again leaving only the target.
        write_atomic(&target, |tmp| {
            std::fs::write(tmp, b"new").map_err(|e| e.to_string())
        })
        .unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(files_in(&d), ["out.exr"]);
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    #[cfg(unix)]
    fn outputs_are_refused_by_extension_folder_and_input() {
        let d = scratch("check");
        let exts = IMAGE_EXTENSIONS;
        assert!(check_output(&d.join("a.exr"), "-o", exts).is_ok());
        assert!(check_output(&d.join("a.PNG"), "-o", exts).is_ok());
        assert!(check_output(&d.join("a.jpg"), "-o", exts)
            .unwrap_err()
            .contains("unknown format"));
        assert!(check_output(&d.join("no/a.exr"), "-o", exts)
            .unwrap_err()
            .contains("does not exist"));
        std::fs::create_dir_all(d.join("dir.exr")).unwrap();
        assert!(check_output(&d.join("dir.exr"), "-o", exts)
            .unwrap_err()
            .contains("folder"));
        // The same file under another name (a symlink, `..`) is still the input.
        let input = d.join("map.exr");
        std::fs::write(&input, b"map").unwrap();
        std::os::unix::fs::symlink(&input, d.join("link.exr")).unwrap();
        let inputs = [input.clone()];
        for alias in [
            d.join("link.exr"),
            d.join("dir.exr/../map.exr"),
            input.clone(),
        ] {
            assert!(
                check_not_input(&alias, "-o", &inputs).is_err(),
                "{}",
                alias.display()
            );
        }
        assert!(check_not_input(&d.join("other.exr"), "-o", &inputs).is_ok());
        assert!(files_in(&d).iter().all(|f| !f.contains("probe")));
        std::fs::remove_dir_all(&d).ok();
    }
}
