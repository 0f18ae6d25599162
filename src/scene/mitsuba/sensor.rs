//! The sensor (camera, film, sampler) and the integrator: camera description and render
//! settings. Reads `<sensor>` and `<integrator>`; writes `CameraDesc` and `RenderSettings`.

use super::*;
use crate::sampling::filter::FilterDesc;

/// The sensor: camera, resolution, samples per pixel and seed.
pub(super) fn sensor(
    e: &Elem,
    s: &mut RenderSettings,
    warnings: &mut Vec<String>,
) -> Result<CameraDesc> {
    let ty = e.required("type")?;
    if ty != "perspective" && ty != "thinlens" {
        return e.err(format!(
            "sensor type '{ty}' is not supported (perspective, thinlens)"
        ));
    }
    let mut p = Params::new(e)?;
    let mut width = 768u32;
    let mut height = 576u32;
    let mut filter = FilterDesc::Box;
    for c in p.nested.clone() {
        let mut q = Params::new(c)?;
        match c.tag.as_str() {
            "film" => {
                if c.attr("type") != Some("hdrfilm") {
                    return c.err("only hdrfilm is supported");
                }
                let dim = |q: &mut Params, k: &str, d: f64| -> Result<u32> {
                    let v = q.number(k, d)?;
                    if v >= 1.0 && v <= crate::scene::MAX_RESOLUTION as f64 && v.fract() == 0.0 {
                        Ok(v as u32)
                    } else {
                        c.err(format!(
                            "{k} must be a whole number in 1..={}",
                            crate::scene::MAX_RESOLUTION
                        ))
                    }
                };
                width = dim(&mut q, "width", 768.0)?;
                height = dim(&mut q, "height", 576.0)?;
                for k in [
                    "crop_offset_x",
                    "crop_offset_y",
                    "crop_width",
                    "crop_height",
                ] {
                    if q.opt_number(k)?.is_some() {
                        return c.err(format!("{k} (crop windows) is not supported"));
                    }
                }
                // Output formats: the image is the same.
                for k in ["pixel_format", "file_format", "component_format"] {
                    q.string(k)?;
                }
                q.boolean("banner", false)?;
                for f in q.nested.clone() {
                    let mut fp = Params::new(f)?;
                    filter = match f.attr("type") {
                        _ if f.tag != "rfilter" => return f.err("unexpected element in a film"),
                        Some("box") => FilterDesc::Box,
                        Some("tent") => FilterDesc::Tent {
                            radius: fp.number("radius", 1.0)? as f32,
                        },
                        Some("gaussian") => FilterDesc::Gaussian {
                            stddev: fp.number("stddev", 0.5)? as f32,
                        },
                        Some(t) => {
                            warnings.push(format!(
                                "{}: reconstruction filter '{t}' (negative lobes) is rendered as a \
                                 box filter (one uniform sample per pixel); the image is slightly \
                                 sharper and its noise differs",
                                f.at()
                            ));
                            FilterDesc::Box
                        }
                        None => return f.err("an rfilter needs a type"),
                    };
                    filter.check().or_else(|m| f.err(m))?;
                    fp.finish(warnings);
                }
            }
            "sampler" => {
                let n = q.number("sample_count", 4.0)?;
                if !(n >= 1.0 && n <= u32::MAX as f64 && n.fract() == 0.0) {
                    return c.err("sample_count must be a whole number >= 1");
                }
                s.spp = n as u32;
                if let Some(seed) = q.opt_number("seed")? {
                    s.seed = seed as u64;
                }
                if c.attr("type") != Some("independent") {
                    warnings.push(format!(
                        "{}: sampler '{}' is replaced by wavepath's own (padded \
                            (0,2)-sequences by default, --sampler); the expected image is the same",
                        c.at(),
                        c.attr("type").unwrap_or("?")
                    ));
                }
                q.boolean("jitter", true)?;
                q.number("scramble_type", 0.0)?;
            }
            other => return c.err(format!("<{other}> inside a sensor is not supported")),
        }
        q.finish(warnings);
    }
    s.width = width;
    s.height = height;
    let m = p.transform("to_world")?;
    let origin = m.transform_point3(DVec3::ZERO);
    let forward = m.transform_vector3(DVec3::Z).normalize();
    let up = m.transform_vector3(DVec3::Y).normalize();
    let x = m.transform_vector3(DVec3::X);
    let flip_x = x.dot(up.cross(forward)) < 0.0;
    if p.opt_number("focal_length")?.is_some() || p.string("focal_length")?.is_some() {
        return e.err("focal_length is not supported; give fov");
    }
    let fov = match p.opt_number("fov")? {
        Some(f) => f,
        None => return e.err("needs a fov (degrees)"),
    };
    if !(fov > 0.0 && fov < 180.0) {
        return e.err(format!("fov must be in (0, 180) degrees, got {fov}"));
    }
    let t = (fov.to_radians() * 0.5).tan();
    let (w, h) = (width as f64, height as f64);
    let axis = p.string("fov_axis")?.unwrap_or_else(|| "x".into());
    // The vertical field of view; given directly when fov already measures y.
    let fov_y = match axis.as_str() {
        "x" => 2.0 * (t * h / w).atan().to_degrees(),
        "y" => fov,
        "diagonal" => 2.0 * (t * h / (w * w + h * h).sqrt()).atan().to_degrees(),
        "smaller" if w < h => 2.0 * (t * h / w).atan().to_degrees(),
        "smaller" => fov,
        "larger" if w > h => 2.0 * (t * h / w).atan().to_degrees(),
        "larger" => fov,
        a => {
            return e.err(format!(
                "fov_axis '{a}' is not one of x, y, diagonal, smaller, larger"
            ))
        }
    };
    let near_clip = p.number("near_clip", 1e-2)?;
    let far_clip = p.number("far_clip", 1e4)?;
    if !(near_clip > 0.0 && far_clip > near_clip) {
        return e.err("near_clip must be > 0 and far_clip > near_clip");
    }
    let (aperture_radius, focus_distance) = if ty == "thinlens" {
        (
            p.number("aperture_radius", 0.03)?,
            p.number("focus_distance", 0.0)?,
        )
    } else {
        if p.opt_number("focus_distance")?.is_some() {
            warnings.push(format!(
                "{}: focus_distance has no effect on a perspective (pinhole) sensor",
                e.at()
            ));
        }
        (0.0, 1.0)
    };
    if ty == "thinlens" && !(focus_distance > 0.0) {
        return e.err("a thinlens needs focus_distance > 0");
    }
    p.finish(warnings);
    let camera = CameraDesc {
        aperture_radius,
        focus_distance,
        near_clip,
        flip_x,
        filter,
        far_clip,
        ..CameraDesc::pinhole(origin, origin + forward, up, fov_y)
    };
    Ok(camera)
}

pub(super) fn integrator(
    e: &Elem,
    s: &mut RenderSettings,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let ty = e.required("type")?;
    let mut p = Params::new(e)?;
    match ty {
        "path" | "volpath" | "bdpt" | "ptracer" => {
            if ty != "path" {
                warnings.push(format!(
                    "{}: rendered with wavepath's path tracer (same expected \
                    image for surfaces without media)",
                    e.at()
                ));
            }
            let d = p.number("max_depth", -1.0)?;
            if d.fract() != 0.0 {
                return e.err("max_depth must be a whole number");
            }
            s.max_depth = match d as i64 {
                0 => return e.err("max_depth 0 renders nothing"),
                -1 => None,
                d if d < -1 => return e.err(format!("max_depth {d} must be -1 or >= 1")),
                d => depth_from(d - 1, &e.at()).map_err(SceneError)?,
            };
            let rr = p.number("rr_depth", 5.0)?;
            if !(rr >= 1.0 && rr.fract() == 0.0 && rr <= u32::MAX as f64) {
                return e.err("rr_depth must be a whole number >= 1");
            }
            s.rr_start_depth = rr as u32;
            if p.boolean("hide_emitters", false)? {
                return e.err("hide_emitters = true is not supported");
            }
        }
        "direct" => s.max_depth = Some(1),
        other => {
            return e.err(format!(
                "integrator '{other}' is not supported (path, direct)"
            ))
        }
    }
    p.finish(warnings);
    Ok(())
}
