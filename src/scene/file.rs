//! The TOML scene format (documented in scenes/README.md): parsing, validation with messages that
//! name the file, the element and its line, and the command-line overrides. Reads the scene file and
//! the meshes it names; writes a `Scene`.

use super::environment::{EnvFilter, EnvMap, Environment, RowLayout, SkyParams};
use super::mesh::{load_obj, load_placed_ply, ObjOptions, Placement};
use super::{radiance, reflectance};
use super::{CameraDesc, Emission, LineIndex, RenderSettings, Scene, SceneBuilder, SceneError};
use crate::lights::DeltaLightDesc;
use crate::materials::{
    conductor, texture::Texture, Distribution, Material, MetallicRoughness, Microfacet, PlasticBsdf,
};
use crate::sampling::filter::FilterDesc;
use crate::settings::Overrides;
use glam::{DMat4, DQuat, DVec3, Vec3A};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    camera: Spanned<CameraSection>,
    #[serde(default)]
    render: Option<Spanned<Overrides>>,
    #[serde(default)]
    background: Option<Spanned<BackgroundSection>>,
    #[serde(default)]
    environment: Option<Spanned<EnvironmentSection>>,
    #[serde(default)]
    materials: BTreeMap<String, Spanned<MaterialSection>>,
    #[serde(default)]
    shapes: Vec<Spanned<ShapeSection>>,
    #[serde(default)]
    lights: Vec<Spanned<LightSection>>,
    /// Named meshes that only `instances` place.
    #[serde(default)]
    meshes: BTreeMap<String, Spanned<ShapeSection>>,
    #[serde(default)]
    instances: Vec<Spanned<InstanceSection>>,
}

/// Copies of a named mesh (`[[instances]]`): each copy is placed by `transform` first, then by
/// one entry of `transforms` or one cell of `grid` (neither: one copy).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InstanceSection {
    mesh: String,
    #[serde(default)]
    transform: Option<TransformSection>,
    #[serde(default)]
    transforms: Option<Vec<TransformSection>>,
    #[serde(default)]
    grid: Option<GridSection>,
}

/// count[0] x count[1] x count[2] copies, cell (i, j, k) at origin + (i, j, k) * spacing,
/// copy n (in x-fastest order) turned by n * rotate_step_degrees about +y.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GridSection {
    count: [u32; 3],
    spacing: [f64; 3],
    #[serde(default)]
    origin: [f64; 3],
    #[serde(default)]
    rotate_step_degrees: f64,
}

/// Most copies one `[[instances]]` entry may make.
const MAX_INSTANCES: u64 = 1 << 24;

/// The world-from-object matrices of an `[[instances]]` entry's copies.
fn instance_placements(inst: &InstanceSection, ctx: &str) -> Result<Vec<DMat4>, SceneError> {
    let first = placement(&inst.transform, ctx)?;
    match (&inst.transforms, &inst.grid) {
        (Some(_), Some(_)) => Err(SceneError(format!(
            "{ctx}: give either transforms or grid, not both"
        ))),
        (None, None) => Ok(vec![first]),
        (Some(list), None) => {
            if list.is_empty() {
                return Err(SceneError(format!("{ctx}: transforms is empty")));
            }
            list.iter()
                .enumerate()
                .map(|(k, t)| Ok(transform_matrix(t, &format!("{ctx}: transforms[{k}]"))? * first))
                .collect()
        }
        (None, Some(g)) => {
            let n: u64 = g.count.iter().map(|&c| c as u64).product();
            if n == 0 || n > MAX_INSTANCES {
                return Err(SceneError(format!(
                    "{ctx}: grid.count {:?} makes {n} copies; it must make 1 to {MAX_INSTANCES}",
                    g.count
                )));
            }
            let spacing = finite3(g.spacing, &format!("{ctx}: grid.spacing"))?;
            let origin = finite3(g.origin, &format!("{ctx}: grid.origin"))?;
            if !g.rotate_step_degrees.is_finite() {
                return Err(SceneError(format!(
                    "{ctx}: grid.rotate_step_degrees must be finite, got {}",
                    g.rotate_step_degrees
                )));
            }
            let mut out = Vec::with_capacity(n as usize);
            for k in 0..g.count[2] {
                for j in 0..g.count[1] {
                    for i in 0..g.count[0] {
                        let cell = DVec3::new(i as f64, j as f64, k as f64);
                        let turn = (out.len() as f64 * g.rotate_step_degrees).to_radians();
                        out.push(
                            DMat4::from_translation(origin + cell * spacing)
                                * DMat4::from_rotation_y(turn)
                                * first,
                        );
                    }
                }
            }
            Ok(out)
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraSection {
    position: [f64; 3],
    look_at: [f64; 3],
    #[serde(default = "default_up")]
    up: [f64; 3],
    /// Vertical field of view in degrees.
    fov: f64,
    resolution: [u32; 2],
    /// Thin lens (0 = pinhole); needs `focus_distance`.
    #[serde(default)]
    aperture_radius: f64,
    focus_distance: Option<f64>,
    #[serde(default)]
    near_clip: f64,
    /// Nothing beyond this distance along the view direction is seen (default: no clip).
    far_clip: Option<f64>,
    /// Pixel reconstruction filter: "box" (default), "tent" or "gaussian".
    #[serde(default)]
    filter: FilterKind,
    /// The tent's radius in pixels (default 1).
    filter_radius: Option<f64>,
    /// The gaussian's standard deviation in pixels (default 0.5).
    filter_stddev: Option<f64>,
}

#[derive(Deserialize, Default, Clone, Copy)]
#[serde(rename_all = "snake_case")]
enum FilterKind {
    #[default]
    Box,
    Tent,
    Gaussian,
}

fn default_up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BackgroundSection {
    radiance: [f64; 3],
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum EnvironmentSection {
    Constant {
        radiance: [f64; 3],
    },
    Map {
        file: String,
        #[serde(default = "one")]
        scale: f64,
        #[serde(default)]
        rotation_degrees: f64,
        #[serde(default)]
        filter: EnvFilter,
    },
    Sky {
        #[serde(default = "sun_default")]
        sun_direction: [f64; 3],
        #[serde(default = "sun_radiance_default")]
        sun_radiance: [f64; 3],
        #[serde(default = "half")]
        sun_angle_degrees: f64,
        #[serde(default = "zenith_default")]
        zenith: [f64; 3],
        #[serde(default = "horizon_default")]
        horizon: [f64; 3],
        #[serde(default = "ground_default")]
        ground: [f64; 3],
        #[serde(default = "sky_width")]
        width: u32,
        #[serde(default = "one")]
        scale: f64,
        #[serde(default)]
        rotation_degrees: f64,
        #[serde(default)]
        filter: EnvFilter,
    },
}

fn one() -> f64 {
    1.0
}
fn half() -> f64 {
    0.5
}
fn sun_default() -> [f64; 3] {
    [0.4, 0.6, -0.7]
}
fn sun_radiance_default() -> [f64; 3] {
    [4.0e4, 3.6e4, 3.0e4]
}
fn zenith_default() -> [f64; 3] {
    [0.15, 0.3, 0.8]
}
fn horizon_default() -> [f64; 3] {
    [0.7, 0.8, 1.0]
}
fn ground_default() -> [f64; 3] {
    [0.2, 0.18, 0.15]
}
fn sky_width() -> u32 {
    2048
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum MaterialSection {
    Diffuse {
        #[serde(default = "grey")]
        albedo: [f64; 3],
        /// Image file (sRGB), replaces albedo; UVs from the mesh.
        texture: Option<String>,
    },
    /// `roughness` (alpha = roughness^2), or `alpha_u` and `alpha_v`; `distribution` "ggx"
    /// (default) or "beckmann".
    MetallicRoughness {
        albedo: [f64; 3],
        roughness: Option<f64>,
        metalness: f64,
        #[serde(default)]
        distribution: Distribution,
        alpha_u: Option<f64>,
        alpha_v: Option<f64>,
    },
    Mirror {
        #[serde(default = "white")]
        tint: [f64; 3],
    },
    Dielectric {
        ior: f64,
    },
    ThinDielectric {
        ior: f64,
    },
    /// Roughness keys as metallic_roughness.
    RoughDielectric {
        ior: f64,
        roughness: Option<f64>,
        #[serde(default)]
        distribution: Distribution,
        alpha_u: Option<f64>,
        alpha_v: Option<f64>,
    },
    /// A metal by its complex index: a `preset` ("Au", "Ag", "Cu", "Al", ...; "none" = perfect)
    /// or `eta` and `k` (RGB); `alpha` (or `alpha_u` and `alpha_v`) = microfacet roughness of
    /// `distribution` ("ggx" or "beckmann"); smooth without one.
    Conductor {
        preset: Option<String>,
        eta: Option<[f64; 3]>,
        k: Option<[f64; 3]>,
        #[serde(default = "white")]
        tint: [f64; 3],
        alpha: Option<f64>,
        #[serde(default)]
        distribution: Distribution,
        alpha_u: Option<f64>,
        alpha_v: Option<f64>,
    },
    /// A dielectric coating (relative index `ior`, default 1.49) over a diffuse base of albedo
    /// `diffuse`; `alpha` and `distribution` as for conductor (smooth without; isotropic only),
    /// `tint` on the coating's reflection, `nonlinear` as Mitsuba's.
    Plastic {
        #[serde(default = "mid_grey")]
        diffuse: [f64; 3],
        #[serde(default = "plastic_ior")]
        ior: f64,
        alpha: Option<f64>,
        #[serde(default)]
        distribution: Distribution,
        #[serde(default = "white")]
        tint: [f64; 3],
        #[serde(default)]
        nonlinear: bool,
    },
}

fn mid_grey() -> [f64; 3] {
    [0.5; 3]
}

fn plastic_ior() -> f64 {
    1.49
}

fn grey() -> [f64; 3] {
    [0.8; 3]
}

fn white() -> [f64; 3] {
    [1.0; 3]
}

#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum ShapeSection {
    Obj {
        file: String,
        #[serde(default)]
        transform: Option<TransformSection>,
        material: Option<String>,
        emission: Option<[f64; 3]>,
        #[serde(default)]
        two_sided: bool,
        /// Without vertex normals in the file: compute angle-weighted ones (Mitsuba's default)
        /// instead of shading flat.
        #[serde(default)]
        smooth_normals: bool,
        /// Levels of midpoint subdivision (each makes 4 triangles of one).
        #[serde(default)]
        subdivide: u32,
    },
    Ply {
        file: String,
        #[serde(default)]
        transform: Option<TransformSection>,
        material: Option<String>,
        emission: Option<[f64; 3]>,
        #[serde(default)]
        two_sided: bool,
        #[serde(default)]
        smooth_normals: bool,
        #[serde(default)]
        subdivide: u32,
    },
    Quad {
        corner: [f64; 3],
        edge1: [f64; 3],
        edge2: [f64; 3],
        material: Option<String>,
        emission: Option<[f64; 3]>,
        #[serde(default)]
        two_sided: bool,
    },
    Sphere {
        center: [f64; 3],
        radius: f64,
        material: Option<String>,
        emission: Option<[f64; 3]>,
        #[serde(default)]
        two_sided: bool,
    },
}

/// A point, spot or directional light (`[[lights]]`).
#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum LightSection {
    Point {
        position: [f64; 3],
        /// Radiant intensity, W/sr.
        intensity: [f64; 3],
    },
    Spot {
        position: [f64; 3],
        /// The point the spot aims at.
        look_at: [f64; 3],
        intensity: [f64; 3],
        #[serde(default = "spot_cutoff_default")]
        cutoff_angle: f64,
        /// Default: three quarters of `cutoff_angle`.
        beam_width: Option<f64>,
    },
    Directional {
        /// The direction the light travels.
        direction: [f64; 3],
        /// W/m^2 on a surface facing the light.
        irradiance: [f64; 3],
    },
}

fn spot_cutoff_default() -> f64 {
    20.0
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Scale {
    Uniform(f64),
    PerAxis([f64; 3]),
}

/// Applied as scale, then rotation, then translation; or a full row-major `matrix`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TransformSection {
    scale: Option<Scale>,
    rotate_axis: Option<[f64; 3]>,
    rotate_degrees: Option<f64>,
    translate: Option<[f64; 3]>,
    matrix: Option<[[f64; 4]; 4]>,
}

/// ` (line n, key 'k' in [table])` for a byte offset of a TOML text: the line, the key its line
/// assigns and the table header above it, whichever are there.
fn where_in_toml(src: &str, offset: usize) -> String {
    let offset = offset.min(src.len());
    let line = LineIndex::new(src).line(offset);
    let start = src[..offset].rfind('\n').map_or(0, |i| i + 1);
    let text = src[start..].lines().next().unwrap_or("");
    let mut at = format!(" (line {line}");
    if let Some((key, _)) = text.split_once('=') {
        let key = key.trim();
        if !key.is_empty() && !key.starts_with('[') && !key.starts_with('#') {
            at += &format!(", key '{key}'");
        }
    }
    let table = src[..start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['));
    if let Some(t) = table {
        let t = t.split('#').next().unwrap_or(t).trim();
        at += &format!(" in {t}");
    }
    at + ")"
}

fn finite_f32(v: f64, what: &str) -> Result<f32, SceneError> {
    if v.is_finite() && v.abs() <= f32::MAX as f64 {
        Ok(v as f32)
    } else {
        Err(SceneError(format!(
            "{what} must be a finite number, got {v}"
        )))
    }
}

fn finite3(v: [f64; 3], what: &str) -> Result<DVec3, SceneError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(DVec3::from(v))
    } else {
        Err(SceneError(format!("{what} must be finite, got {v:?}")))
    }
}

/// A shape's world-from-object matrix (the identity without a `transform`).
fn placement(t: &Option<TransformSection>, ctx: &str) -> Result<DMat4, SceneError> {
    t.as_ref()
        .map_or(Ok(DMat4::IDENTITY), |t| transform_matrix(t, ctx))
}

fn transform_matrix(t: &TransformSection, ctx: &str) -> Result<DMat4, SceneError> {
    if let Some(m) = t.matrix {
        if t.scale.is_some() || t.rotate_axis.is_some() || t.translate.is_some() {
            return Err(SceneError(format!(
                "{ctx}: transform.matrix cannot be combined with scale/rotate/translate"
            )));
        }
        let m = DMat4::from_cols_array_2d(&m).transpose();
        if !m.is_finite() || m.determinant().abs() < 1e-300 {
            return Err(SceneError(format!(
                "{ctx}: transform.matrix must be finite and invertible"
            )));
        }
        return Ok(m);
    }
    let scale = match t.scale {
        None => DVec3::ONE,
        Some(Scale::Uniform(s)) => DVec3::splat(s),
        Some(Scale::PerAxis(s)) => DVec3::from(s),
    };
    if !scale.is_finite() || scale.x * scale.y * scale.z == 0.0 {
        return Err(SceneError(format!(
            "{ctx}: transform.scale must be finite and non-zero, got {scale}"
        )));
    }
    let rotation = match (t.rotate_axis, t.rotate_degrees) {
        (None, None) => DQuat::IDENTITY,
        (Some(axis), Some(deg)) => {
            let axis = finite3(axis, &format!("{ctx}: transform.rotate_axis"))?;
            if axis.length() == 0.0 || !deg.is_finite() {
                return Err(SceneError(format!(
                    "{ctx}: transform.rotate_axis must be non-zero and rotate_degrees finite"
                )));
            }
            DQuat::from_axis_angle(axis.normalize(), deg.to_radians())
        }
        _ => {
            return Err(SceneError(format!(
                "{ctx}: transform needs both rotate_axis and rotate_degrees"
            )))
        }
    };
    let translate = finite3(
        t.translate.unwrap_or([0.0; 3]),
        &format!("{ctx}: transform.translate"),
    )?;
    Ok(DMat4::from_scale_rotation_translation(
        scale, rotation, translate,
    ))
}

/// Applies the command line's values to settings read from a scene file, then validates them.
/// Parses a scene from TOML text. `name` names the file in messages, `base` resolves mesh paths.
pub fn parse_scene(
    src: &str,
    name: &str,
    base: &Path,
    overrides: &Overrides,
) -> Result<Scene, SceneError> {
    let file: SceneFile = toml::from_str(src).map_err(|e| {
        let at = e
            .span()
            .map(|s| where_in_toml(src, s.start))
            .unwrap_or_default();
        SceneError(format!("{name}{at}: {}", e.message()))
    })?;
    let lines = LineIndex::new(src);
    let at = |span: std::ops::Range<usize>| format!("line {}", lines.line(span.start));

    // Settings: file, then command line.
    let render_ctx = file
        .render
        .as_ref()
        .map(|r| format!("{name}: [render] ({})", at(r.span())))
        .unwrap_or_default();
    let r = file.render.map(Spanned::into_inner).unwrap_or_default();
    let cam_ctx = format!("{name}: [camera] ({})", at(file.camera.span()));
    let cam = file.camera.into_inner();
    let mut s = RenderSettings {
        width: cam.resolution[0],
        height: cam.resolution[1],
        ..Default::default()
    };
    s.apply(&r, &render_ctx).map_err(SceneError)?;
    s.apply(overrides, name).map_err(SceneError)?;

    let filter = match (cam.filter, cam.filter_radius, cam.filter_stddev) {
        (FilterKind::Box, None, None) => FilterDesc::Box,
        (FilterKind::Tent, r, None) => FilterDesc::Tent {
            radius: r.unwrap_or(1.0) as f32,
        },
        (FilterKind::Gaussian, None, s) => FilterDesc::Gaussian {
            stddev: s.unwrap_or(0.5) as f32,
        },
        _ => {
            return Err(SceneError(format!(
                "{cam_ctx}: filter_radius belongs to the tent filter, filter_stddev to the gaussian"
            )))
        }
    };
    let camera = CameraDesc {
        aperture_radius: cam.aperture_radius,
        focus_distance: cam.focus_distance.unwrap_or(1.0),
        near_clip: cam.near_clip,
        far_clip: cam.far_clip.unwrap_or(f64::INFINITY),
        filter,
        ..CameraDesc::pinhole(
            finite3(cam.position, &format!("{cam_ctx}: position"))?,
            finite3(cam.look_at, &format!("{cam_ctx}: look_at"))?,
            finite3(cam.up, &format!("{cam_ctx}: up"))?,
            cam.fov,
        )
    };
    if camera.aperture_radius > 0.0 && cam.focus_distance.is_none() {
        return Err(SceneError(format!(
            "{cam_ctx}: aperture_radius > 0 needs a focus_distance"
        )));
    }
    super::validate_camera(&camera, &cam_ctx)?;

    let mut b = SceneBuilder::new();
    if let Some(bg) = file.background.filter(|_| !overrides.no_environment) {
        let ctx = format!("{name}: [background] ({})", at(bg.span()));
        if file.environment.is_some() {
            return Err(SceneError(format!(
                "{ctx}: a scene has either [background] or [environment], not both"
            )));
        }
        b.set_background(radiance(
            bg.into_inner().radiance,
            &format!("{ctx}: radiance"),
        )?);
    }
    if let Some(env) = file.environment.filter(|_| !overrides.no_environment) {
        let ctx = format!("{name}: [environment] ({})", at(env.span()));
        let positive = |v: f64, key: &str| -> Result<f32, SceneError> {
            if v.is_finite() && v > 0.0 && v <= f32::MAX as f64 {
                Ok(v as f32)
            } else {
                Err(SceneError(format!(
                    "{ctx}: {key} must be a finite number > 0, got {v}"
                )))
            }
        };
        // A loaded map with the lookup the scene asks for.
        let filtered = |map: Result<EnvMap, String>, filter: EnvFilter| {
            let mut map = map.map_err(SceneError)?;
            if filter != EnvFilter::default() {
                map.set_lookup(filter, RowLayout::Centres, &ctx)
                    .map_err(SceneError)?;
            }
            Ok::<_, SceneError>(Environment::Map(Box::new(map)))
        };
        let environment = match env.into_inner() {
            EnvironmentSection::Constant { radiance: r } => {
                Environment::Constant(radiance(r, &format!("{ctx}: radiance"))?)
            }
            EnvironmentSection::Map {
                file,
                scale,
                rotation_degrees,
                filter,
            } => {
                let scale = positive(scale, "scale")?;
                b.inputs.push(base.join(&file));
                let map = EnvMap::load(
                    &base.join(&file),
                    scale,
                    finite_f32(rotation_degrees, &format!("{ctx}: rotation_degrees"))?,
                    &ctx,
                    &mut b.warnings,
                );
                filtered(map, filter)?
            }
            EnvironmentSection::Sky {
                sun_direction,
                sun_radiance,
                sun_angle_degrees,
                zenith,
                horizon,
                ground,
                width,
                scale,
                rotation_degrees,
                filter,
            } => {
                let dir = finite3(sun_direction, &format!("{ctx}: sun_direction"))?;
                if dir.length() == 0.0 {
                    return Err(SceneError(format!("{ctx}: sun_direction must not be zero")));
                }
                if !(sun_angle_degrees > 0.0 && sun_angle_degrees <= 180.0) {
                    return Err(SceneError(format!(
                        "{ctx}: sun_angle_degrees must be in (0, 180], got {sun_angle_degrees}"
                    )));
                }
                if !(8..=16384).contains(&width) {
                    return Err(SceneError(format!(
                        "{ctx}: width must be in 8..=16384, got {width}"
                    )));
                }
                let p = SkyParams {
                    zenith: radiance(zenith, &format!("{ctx}: zenith"))?,
                    horizon: radiance(horizon, &format!("{ctx}: horizon"))?,
                    ground: radiance(ground, &format!("{ctx}: ground"))?,
                    sun_direction: Vec3A::new(dir.x as f32, dir.y as f32, dir.z as f32).normalize(),
                    sun_radiance: radiance(sun_radiance, &format!("{ctx}: sun_radiance"))?,
                    sun_angle_degrees: positive(sun_angle_degrees, "sun_angle_degrees")?,
                    width,
                };
                let map = EnvMap::sky(
                    &p,
                    positive(scale, "scale")?,
                    finite_f32(rotation_degrees, &format!("{ctx}: rotation_degrees"))?,
                    &ctx,
                    &mut b.warnings,
                );
                filtered(map, filter)?
            }
        };
        b.set_environment(environment);
    }
    let mut material_ids = BTreeMap::new();
    for (mname, m) in &file.materials {
        let ctx = format!("{name}: materials.{mname} ({})", at(m.span()));
        let reflectance = |v: [f64; 3], key: &str| reflectance(v, &format!("{ctx}: {key}"));
        let unit = |v: f64, key: &str| -> Result<f32, SceneError> {
            if v.is_finite() && (0.0..=1.0).contains(&v) {
                Ok(v as f32)
            } else {
                Err(SceneError(format!(
                    "{ctx}: {key} must be in [0, 1], got {v}"
                )))
            }
        };
        // The microfacet alphas from `key` (an isotropic value, mapped to alpha by `to_alpha`)
        // or `alpha_u` and `alpha_v`; None where none is given.
        let alphas = |iso: Option<f64>,
                      key: &str,
                      to_alpha: fn(f32) -> f32,
                      u: Option<f64>,
                      v: Option<f64>|
         -> Result<Option<(f32, f32)>, SceneError> {
            match (iso, u, v) {
                (Some(_), Some(_), _) | (Some(_), _, Some(_)) => Err(SceneError(format!(
                    "{ctx}: give {key} or alpha_u and alpha_v, not both"
                ))),
                (None, Some(u), Some(v)) => Ok(Some((unit(u, "alpha_u")?, unit(v, "alpha_v")?))),
                (None, Some(_), None) | (None, None, Some(_)) => Err(SceneError(format!(
                    "{ctx}: alpha_u and alpha_v come together"
                ))),
                (Some(a), None, None) => {
                    let a = to_alpha(unit(a, key)?);
                    Ok(Some((a, a)))
                }
                (None, None, None) => Ok(None),
            }
        };
        let rough = |iso: Option<f64>,
                     dist: Distribution,
                     u: Option<f64>,
                     v: Option<f64>|
         -> Result<Microfacet, SceneError> {
            let (ax, ay) = alphas(iso, "roughness", |r| r * r, u, v)?.ok_or_else(|| {
                SceneError(format!("{ctx}: needs roughness (or alpha_u and alpha_v)"))
            })?;
            Ok(Microfacet::new(dist, ax, ay))
        };
        let mat = match m.get_ref() {
            MaterialSection::Diffuse { albedo, texture } => {
                let texture = match texture {
                    Some(file) => Some({
                        b.inputs.push(base.join(file));
                        b.add_texture(
                            Texture::load(&base.join(file), &format!("{ctx}: texture"))
                                .map_err(SceneError)?,
                        )
                    }),
                    None => None,
                };
                Material::Diffuse {
                    albedo: reflectance(*albedo, "albedo")?,
                    texture,
                }
            }
            MaterialSection::MetallicRoughness {
                albedo,
                roughness,
                metalness,
                distribution,
                alpha_u,
                alpha_v,
            } => Material::MetallicRoughness(MetallicRoughness {
                albedo: reflectance(*albedo, "albedo")?,
                metalness: unit(*metalness, "metalness")?,
                microfacet: rough(*roughness, *distribution, *alpha_u, *alpha_v)?,
            }),
            MaterialSection::Mirror { tint } => Material::Mirror {
                tint: reflectance(*tint, "tint")?,
            },
            MaterialSection::Dielectric { ior } => {
                if !(ior.is_finite() && *ior > 0.0 && *ior < 100.0) {
                    return Err(SceneError(format!(
                        "{ctx}: ior must be in (0, 100), got {ior}"
                    )));
                }
                Material::Dielectric { ior: *ior as f32 }
            }
            MaterialSection::ThinDielectric { ior } => {
                if !(ior.is_finite() && *ior >= 1.0 && *ior < 100.0) {
                    return Err(SceneError(format!(
                        "{ctx}: ior must be in [1, 100), got {ior}"
                    )));
                }
                Material::ThinDielectric { ior: *ior as f32 }
            }
            MaterialSection::RoughDielectric {
                ior,
                roughness,
                distribution,
                alpha_u,
                alpha_v,
            } => {
                if !(ior.is_finite() && *ior > 0.0 && *ior < 100.0) {
                    return Err(SceneError(format!(
                        "{ctx}: ior must be in (0, 100), got {ior}"
                    )));
                }
                Material::RoughDielectric {
                    ior: *ior as f32,
                    microfacet: rough(*roughness, *distribution, *alpha_u, *alpha_v)?,
                }
            }
            MaterialSection::Conductor {
                preset,
                eta,
                k,
                tint,
                alpha,
                distribution,
                alpha_u,
                alpha_v,
            } => Material::Conductor {
                reflectance: conductor::reflectance_of(preset.as_deref(), *eta, *k)
                    .map_err(|e| SceneError(format!("{ctx}: {e}")))?,
                tint: reflectance(*tint, "tint")?,
                microfacet: alphas(*alpha, "alpha", |a| a, *alpha_u, *alpha_v)?
                    .filter(|&(ax, ay)| ax > 0.0 || ay > 0.0)
                    .map(|(ax, ay)| Microfacet::new(*distribution, ax, ay)),
            },
            MaterialSection::Plastic {
                diffuse,
                ior,
                alpha,
                distribution,
                tint,
                nonlinear,
            } => {
                if !(ior.is_finite() && *ior > 0.0 && *ior < 100.0 && (ior - 1.0).abs() > 1e-6) {
                    return Err(SceneError(format!(
                        "{ctx}: ior must be in (0, 100) and not 1, got {ior}"
                    )));
                }
                let a = match alpha {
                    Some(a) => unit(*a, "alpha")?,
                    None => 0.0,
                };
                Material::Plastic(PlasticBsdf::new(
                    *ior as f32,
                    Microfacet::new(*distribution, a, a),
                    reflectance(*diffuse, "diffuse")?,
                    reflectance(*tint, "tint")?,
                    *nonlinear,
                    crate::materials::plastic::InternalReflectance::Integral,
                ))
            }
        };
        material_ids.insert(mname.clone(), b.add_material(mat));
    }
    let lookup = |m: &Option<String>,
                  emissive: bool,
                  ctx: &str,
                  b: &mut SceneBuilder|
     -> Result<Option<u32>, SceneError> {
        match m {
            Some(n) => material_ids.get(n).copied().map(Some).ok_or_else(|| {
                let known: Vec<&String> = material_ids.keys().collect();
                SceneError(format!(
                    "{ctx}: unknown material '{n}' (defined: {known:?})"
                ))
            }),
            None if emissive => Ok(Some(b.add_material(Material::Diffuse {
                albedo: Vec3A::ZERO,
                texture: None,
            }))),
            None => Ok(None),
        }
    };
    let no_area_lights = overrides.no_area_lights;
    let emission_of =
        |e: Option<[f64; 3]>, two_sided: bool, ctx: &str| -> Result<Option<Emission>, SceneError> {
            e.filter(|_| !no_area_lights)
                .map(|e| {
                    radiance(e, &format!("{ctx}: emission")).map(|r| Emission {
                        radiance: r,
                        two_sided,
                    })
                })
                .transpose()
        };
    let add_shape = |b: &mut SceneBuilder,
                     shape: &Spanned<ShapeSection>,
                     head: &str|
     -> Result<(), SceneError> {
        let line = at(shape.span());
        match shape.get_ref() {
            ShapeSection::Obj {
                file: mesh_file,
                transform,
                material,
                emission,
                two_sided,
                smooth_normals,
                subdivide,
            } => {
                let ctx = format!("{head} (obj, {line})");
                let world_from_object = placement(transform, &ctx)?;
                let material = lookup(material, false, &ctx, b)?;
                let emission = emission_of(*emission, *two_sided, &ctx)?;
                let opts = ObjOptions {
                    context: &ctx,
                    place: Placement {
                        smooth_missing_normals: *smooth_normals,
                        subdivide: *subdivide,
                        ..Placement::at(world_from_object)
                    },
                    material,
                    emission,
                    two_sided: *two_sided,
                    no_emission: no_area_lights,
                };
                load_obj(b, &base.join(mesh_file), &opts)?;
            }
            ShapeSection::Ply {
                file: mesh_file,
                transform,
                material,
                emission,
                two_sided,
                smooth_normals,
                subdivide,
            } => {
                let ctx = format!("{head} (ply, {line})");
                let world_from_object = placement(transform, &ctx)?;
                let emission_declared = emission.is_some();
                let emission = emission_of(*emission, *two_sided, &ctx)?;
                let material = match lookup(material, emission_declared, &ctx, b)? {
                    Some(m) => m,
                    None => b.add_material(Material::Diffuse {
                        albedo: Vec3A::splat(0.8),
                        texture: None,
                    }),
                };
                load_placed_ply(
                    b,
                    &base.join(mesh_file),
                    &ctx,
                    &Placement {
                        smooth_missing_normals: *smooth_normals,
                        subdivide: *subdivide,
                        ..Placement::at(world_from_object)
                    },
                    material,
                    emission,
                )?;
            }
            ShapeSection::Quad {
                corner,
                edge1,
                edge2,
                material,
                emission,
                two_sided,
            } => {
                let ctx = format!("{head} (quad, {line})");
                let emission_declared = emission.is_some();
                let emission = emission_of(*emission, *two_sided, &ctx)?;
                let material = lookup(material, emission_declared, &ctx, b)?.ok_or_else(|| {
                    SceneError(format!("{ctx}: needs a material (or an emission)"))
                })?;
                let (c, e1, e2) = (
                    finite3(*corner, &ctx)?,
                    finite3(*edge1, &ctx)?,
                    finite3(*edge2, &ctx)?,
                );
                b.add_quad(&ctx, c, e1, e2, material, emission)?;
            }
            ShapeSection::Sphere {
                center,
                radius,
                material,
                emission,
                two_sided,
            } => {
                let ctx = format!("{head} (sphere, {line})");
                let emission_declared = emission.is_some();
                let emission = emission_of(*emission, *two_sided, &ctx)?;
                let material = lookup(material, emission_declared, &ctx, b)?.ok_or_else(|| {
                    SceneError(format!("{ctx}: needs a material (or an emission)"))
                })?;
                b.add_sphere(&ctx, finite3(*center, &ctx)?, *radius, material, emission)?;
            }
        }
        Ok(())
    };
    for (i, shape) in file.shapes.iter().enumerate() {
        add_shape(&mut b, shape, &format!("{name}: shapes[{i}]"))?;
    }
    let mut proto_ids = BTreeMap::new();
    for (mname, mesh) in &file.meshes {
        let head = format!("{name}: meshes.{mname}");
        if !matches!(
            mesh.get_ref(),
            ShapeSection::Obj { .. } | ShapeSection::Ply { .. }
        ) {
            return Err(SceneError(format!(
                "{head} ({}): an instanced mesh is an obj or ply file",
                at(mesh.span())
            )));
        }
        proto_ids.insert(mname.clone(), b.begin_prototype(mname));
        add_shape(&mut b, mesh, &head)?;
        b.end_prototype();
    }
    for (i, inst) in file.instances.iter().enumerate() {
        let ctx = format!("{name}: instances[{i}] ({})", at(inst.span()));
        let inst = inst.get_ref();
        let proto = *proto_ids.get(&inst.mesh).ok_or_else(|| {
            let known: Vec<&String> = proto_ids.keys().collect();
            SceneError(format!(
                "{ctx}: unknown mesh '{}' (defined under [meshes]: {known:?})",
                inst.mesh
            ))
        })?;
        for m in instance_placements(inst, &ctx)? {
            b.add_instance(proto, m, &ctx)?;
        }
    }
    for (i, light) in file.lights.iter().enumerate() {
        let line = at(light.span());
        let (kind, desc) = match light.get_ref() {
            LightSection::Point {
                position,
                intensity,
            } => ("point", {
                let ctx = format!("{name}: lights[{i}] (point, {line})");
                DeltaLightDesc::Point {
                    position: finite3(*position, &ctx)?,
                    intensity: radiance(*intensity, &format!("{ctx}: intensity"))?,
                }
            }),
            LightSection::Spot {
                position,
                look_at,
                intensity,
                cutoff_angle,
                beam_width,
            } => ("spot", {
                let ctx = format!("{name}: lights[{i}] (spot, {line})");
                let position = finite3(*position, &ctx)?;
                DeltaLightDesc::Spot {
                    position,
                    axis: finite3(*look_at, &ctx)? - position,
                    intensity: radiance(*intensity, &format!("{ctx}: intensity"))?,
                    cutoff_degrees: *cutoff_angle,
                    beam_width_degrees: beam_width.unwrap_or(cutoff_angle * 0.75),
                }
            }),
            LightSection::Directional {
                direction,
                irradiance,
            } => ("directional", {
                let ctx = format!("{name}: lights[{i}] (directional, {line})");
                DeltaLightDesc::Directional {
                    direction: finite3(*direction, &ctx)?,
                    irradiance: radiance(*irradiance, &format!("{ctx}: irradiance"))?,
                }
            }),
        };
        b.add_light(desc)
            .map_err(|e| SceneError(format!("{name}: lights[{i}] ({kind}, {line}): {e}")))?;
    }
    b.build(camera, s)
        .map_err(|e| SceneError(format!("{name}: {}", e.0)))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
[camera]
position = [0, 0, -5]
look_at = [0, 0, 0]
fov = 40
resolution = [16, 16]

[materials.white]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[[shapes]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "white"
"#;

    fn parse(src: &str) -> Result<Scene, SceneError> {
        parse_scene(src, "test.toml", Path::new("."), &Overrides::default())
    }

    #[test]
    fn minimal_scene_parses_with_defaults() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.settings.width, 16);
        assert_eq!(s.settings.spp, RenderSettings::default().spp);
        assert_eq!(s.spheres.len(), 1);
        assert!(!s.features.emitters && !s.features.environment);
    }

    #[test]
    fn errors_name_file_element_and_line() {
        let bad_radius = MINIMAL.replace("radius = 1", "radius = -2");
        let e = parse(&bad_radius).unwrap_err().0;
        assert!(
            e.contains("test.toml")
                && e.contains("shapes[0]")
                && e.contains("line 12")
                && e.contains("radius"),
            "{e}"
        );

        let unknown = MINIMAL.replace("material = \"white\"", "material = \"chalk\"");
        let e = parse(&unknown).unwrap_err().0;
        assert!(e.contains("unknown material 'chalk'"), "{e}");

        let typo = MINIMAL.replace("radius = 1", "radius = 1\nradious = 2");
        let e = parse(&typo).unwrap_err().0;
        assert!(
            e.contains("test.toml (line") && e.contains("radious"),
            "{e}"
        );

        let nan = MINIMAL.replace("albedo = [0.5, 0.5, 0.5]", "albedo = [nan, 0.5, 0.5]");
        let e = parse(&nan).unwrap_err().0;
        assert!(e.contains("materials.white") && e.contains("albedo"), "{e}");

        let too_bright = MINIMAL.replace("albedo = [0.5, 0.5, 0.5]", "albedo = [1.5, 0.5, 0.5]");
        assert!(parse(&too_bright).unwrap_err().0.contains("<= 1"));

        let zero_res = MINIMAL.replace("[16, 16]", "[0, 16]");
        assert!(parse(&zero_res).unwrap_err().0.contains("zero side"));

        let mut spp0 = MINIMAL.to_string();
        spp0.push_str("\n[render]\nspp = 0\n");
        assert!(parse(&spp0).unwrap_err().0.contains("spp is 0"));

        let missing_mesh = format!("{MINIMAL}\n[[shapes]]\ntype = \"obj\"\nfile = \"nope.obj\"\n");
        let e = parse(&missing_mesh).unwrap_err().0;
        assert!(e.contains("shapes[1]") && e.contains("nope.obj"), "{e}");

        let parallel_up =
            MINIMAL.replace("look_at = [0, 0, 0]", "look_at = [0, 0, 0]\nup = [0, 0, 1]");
        assert!(parse(&parallel_up).unwrap_err().0.contains("parallel"));
    }

    #[test]
    fn overrides_beat_the_file() {
        let o = Overrides {
            spp: Some(3),
            max_depth: Some(-1),
            width: Some(8),
            ..Default::default()
        };
        let s = parse_scene(MINIMAL, "t", Path::new("."), &o).unwrap();
        assert_eq!(
            (
                s.settings.spp,
                s.settings.max_depth,
                s.settings.width,
                s.settings.height
            ),
            (3, None, 8, 16)
        );
        let o = Overrides {
            max_depth: Some(-7),
            ..Default::default()
        };
        assert!(parse_scene(MINIMAL, "t", Path::new("."), &o).is_err());
    }
}
