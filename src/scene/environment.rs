//! Environment lights: a constant radiance, or a lat-long (equirectangular) map from OpenEXR,
//! Radiance .hdr, or the built-in procedural sky, importance-sampled with an alias table over its
//! texels. Reads map files; sampling and lookup read the map and its table only.
//!
//! Direction <-> texel convention (the original assignment's): theta is the angle from +y, phi the
//! angle around +y, a direction is w = (sin theta sin phi, cos theta, sin theta cos phi);
//! u = phi / (2 pi), v = 1 - theta / pi; the image's row 0 (top) is +y and column 0 is phi = 0,
//! where w(theta, 0) lies in the y-z plane on the +z side. In pixels:
//! column = u W, row = (1 - v) H = theta H / pi. `rotation_degrees` turns the map about +y.
//! Texel centres: column c at u = (c + 0.5) / W; row r at theta = (r + 0.5) pi / H
//! (`RowLayout::Centres`, wavepath's and pbrt's) or at theta = r pi / (H - 1), the first and last
//! rows on the poles (`RowLayout::Poles`, Mitsuba 3's).
//!
//! Radiance is looked up bilinearly between texel centres (the default; `EnvFilter::Nearest`
//! takes the nearest texel). Sampling picks a cell of the W x H grid (cell (r, c) spans
//! theta in [r, r + 1] pi / H, phi in [c, c + 1] 2 pi / W) through an alias table and a point
//! uniformly in it; the pdf is that piecewise-constant density, and the radiance of a sampled or
//! hit direction is always the lookup, so both MIS strategies see the same radiance and pdf. A
//! cell's weight is the mean luminance of the lookup over it (exact for bilinear lookups between
//! centres, by the trapezoid rule at the cell's corners, edge midpoints and centre), times
//! sin theta: positive wherever the lookup is.

use crate::math::luminance;
use crate::sampling::{warps, AliasTable};
use crate::simd::lanes::{F32s, Mask};
use glam::{Mat3A, Vec2, Vec3A};
use std::f32::consts::PI;
use std::path::Path;

/// How radiance is read between texels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EnvFilter {
    /// Bilinear between texel centres (Mitsuba, pbrt and Cycles do this).
    #[default]
    Bilinear,
    /// The nearest texel.
    Nearest,
}

/// Where a map's rows lie in theta (see the module header).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RowLayout {
    /// Row r centred at theta = (r + 0.5) pi / H.
    #[default]
    Centres,
    /// Row r at theta = r pi / (H - 1): Mitsuba 3's envmap.
    Poles,
}

/// Where a direction falls on a map (its texel cell, sin theta and map coordinates): located
/// once, then prefetched and looked up (`EnvMap::point_of`).
#[derive(Clone, Copy, Debug, Default)]
pub struct MapPoint {
    col: usize,
    row: usize,
    sin_theta: f32,
    u: f32,
    v: f32,
}

/// A lat-long radiance map with its sampling table.
#[derive(Clone, Debug)]
pub struct EnvMap {
    pub width: u32,
    pub height: u32,
    pub filter: EnvFilter,
    pub layout: RowLayout,
    /// Linear RGB radiance (already scaled), row-major from the top row.
    pub texels: Vec<Vec3A>,
    table: AliasTable,
    /// World direction -> map direction (an orthogonal matrix: the rotation about +y, or a
    /// Mitsuba `to_world`'s inverse composed with Mitsuba's mirrored convention), and its inverse.
    map_from_world: Mat3A,
    world_from_map: Mat3A,
    /// Integral of luminance over the sphere (for light selection by power).
    pub luminance_integral: f64,
    /// (sin, cos) of each row's top edge, theta = pi r / H, and of each column's left edge,
    /// phi = 2 pi c / W: a sampled angle is an edge plus an offset below one texel, whose sine
    /// and cosine a short polynomial gives (`sample`).
    row_edges: Vec<(f32, f32)>,
    col_edges: Vec<(f32, f32)>,
}

/// W directions sampled from a map (`EnvMap::sample_lanes`): world direction and radiance by
/// axis, solid-angle pdf, and the lanes where `sample` gives a direction (sin theta > 0).
pub struct EnvSamples<const W: usize> {
    pub wi: [F32s<W>; 3],
    pub radiance: [F32s<W>; 3],
    pub pdf: F32s<W>,
    pub valid: Mask<W>,
}

/// (sin, cos) of `n` equal steps of `span / n`, each rounded from f64.
fn edge_angles(n: u32, span: f64) -> Vec<(f32, f32)> {
    (0..n)
        .map(|i| {
            let (s, c) = (span * i as f64 / n as f64).sin_cos();
            (s as f32, c as f32)
        })
        .collect()
}

#[derive(Clone, Debug)]
pub enum Environment {
    Constant(Vec3A),
    Map(Box<EnvMap>),
}

/// How directions toward the environment are sampled for next-event estimation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "tools", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum EnvSampling {
    /// Texels by luminance x sin(theta), through the alias table (the default).
    #[default]
    Alias,
    /// Uniform directions on the sphere (the baseline the alias table is measured against).
    Uniform,
}

/// Parameters of the procedural sky: a vertical gradient plus a sun disk.
#[derive(Clone, Copy, Debug)]
pub struct SkyParams {
    pub zenith: Vec3A,
    pub horizon: Vec3A,
    pub ground: Vec3A,
    /// Unit direction towards the sun.
    pub sun_direction: Vec3A,
    pub sun_radiance: Vec3A,
    /// Angular diameter.
    pub sun_angle_degrees: f32,
    pub width: u32,
}

impl EnvMap {
    /// Builds the map and its table from texels (row-major, top row first). Non-finite or negative
    /// texels are set to zero and counted in `warnings`; a map that is then black is an error.
    pub fn new(
        width: u32,
        height: u32,
        mut texels: Vec<Vec3A>,
        scale: f32,
        rotation_degrees: f32,
        what: &str,
        warnings: &mut Vec<String>,
    ) -> Result<EnvMap, String> {
        if width == 0 || height == 0 || texels.len() != width as usize * height as usize {
            return Err(format!(
                "{what}: environment map has a zero dimension ({width}x{height})"
            ));
        }
        if !(scale.is_finite() && scale > 0.0) {
            return Err(format!(
                "{what}: scale must be a finite number > 0, got {scale}"
            ));
        }
        if !rotation_degrees.is_finite() {
            return Err(format!("{what}: rotation must be finite"));
        }
        let mut bad = 0usize;
        let mut first_bad = None;
        for (i, t) in texels.iter_mut().enumerate() {
            if !(t.is_finite() && t.min_element() >= 0.0) {
                bad += 1;
                first_bad.get_or_insert((i % width as usize, i / width as usize));
                *t = Vec3A::ZERO;
            } else {
                *t *= scale;
            }
        }
        if bad > 0 {
            let (x, y) = first_bad.unwrap();
            warnings.push(format!("{what}: {bad} texel(s) were NaN, infinite or negative (first at column {x}, row {y}); set to zero"));
        }
        let r = rotation_degrees.to_radians();
        let (c, s) = (r.cos(), r.sin());
        let map_from_world =
            Mat3A::from_cols(Vec3A::new(c, 0.0, s), Vec3A::Y, Vec3A::new(-s, 0.0, c));
        let mut map = EnvMap {
            width,
            height,
            filter: EnvFilter::default(),
            layout: RowLayout::default(),
            texels: crate::memory::on_huge_pages(texels),
            table: AliasTable::new(&[1.0]).expect("a one-entry table"),
            map_from_world,
            world_from_map: map_from_world.transpose(),
            luminance_integral: 0.0,
            row_edges: edge_angles(height, std::f64::consts::PI),
            col_edges: edge_angles(width, 2.0 * std::f64::consts::PI),
        };
        map.build_table(what)?;
        Ok(map)
    }

    /// Chooses the lookup and the row layout, and rebuilds the sampling table to match.
    pub fn set_lookup(
        &mut self,
        filter: EnvFilter,
        layout: RowLayout,
        what: &str,
    ) -> Result<(), String> {
        if layout == RowLayout::Poles && self.height < 2 {
            return Err(format!(
                "{what}: a map with its rows on the poles needs at least 2 rows, got {}",
                self.height
            ));
        }
        self.filter = filter;
        self.layout = layout;
        self.build_table(what)
    }

    /// The sampling weights (mean luminance of the lookup over each cell, times sin theta) and
    /// the luminance integral.
    fn build_table(&mut self, what: &str) -> Result<(), String> {
        use rayon::prelude::*;
        let (w, h) = (self.width as usize, self.height as usize);
        let cell_solid_angle_factor =
            (2.0 * std::f64::consts::PI / w as f64) * (std::f64::consts::PI / h as f64);
        let exact_texels = self.filter == EnvFilter::Nearest && self.layout == RowLayout::Centres;
        let map: &EnvMap = self;
        let mut weights = vec![0.0f64; w * h];
        weights
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(row, out)| {
                let sin_theta = ((row as f64 + 0.5) / h as f64 * std::f64::consts::PI).sin();
                for (col, weight) in out.iter_mut().enumerate() {
                    let mean = if exact_texels {
                        luminance(map.texels[row * w + col]) as f64
                    } else if map.layout == RowLayout::Centres {
                        map.cell_mean_luminance_centres(col, row)
                    } else {
                        map.cell_mean_luminance(col, row)
                    };
                    *weight = mean * sin_theta;
                }
            });
        self.luminance_integral = weights.iter().sum::<f64>() * cell_solid_angle_factor;
        self.table = AliasTable::new(&weights).map_err(|e| {
            format!("{what}: environment map cannot be sampled: {e} (is it black?)")
        })?;
        Ok(())
    }

    /// Mean luminance of the lookup over grid cell (col, row), by the tensor trapezoid rule on the
    /// cell's corners, edge midpoints and centre.
    fn cell_mean_luminance(&self, col: usize, row: usize) -> f64 {
        const WEIGHT: [f64; 3] = [0.25, 0.5, 0.25];
        let mut sum = 0.0;
        for (j, wy) in WEIGHT.iter().enumerate() {
            let v = (row as f32 + 0.5 * j as f32) / self.height as f32;
            for (i, wx) in WEIGHT.iter().enumerate() {
                let u = (col as f32 + 0.5 * i as f32) / self.width as f32;
                sum += wx * wy * luminance(self.lookup_uv(u, v)) as f64;
            }
        }
        sum
    }

    /// `cell_mean_luminance` for bilinear lookups between centres in closed form: the trapezoid
    /// rule's nine points reduce to the separable filter [1/8, 3/4, 1/8] over the texel and its
    /// neighbours (columns wrap, rows clamp), without nine lookups per cell.
    fn cell_mean_luminance_centres(&self, col: usize, row: usize) -> f64 {
        const TAP: [f64; 3] = [0.125, 0.75, 0.125];
        let (w, h) = (self.width as usize, self.height as usize);
        let mut sum = 0.0;
        for (dy, wy) in TAP.iter().enumerate() {
            let r = (row + dy).saturating_sub(1).min(h - 1);
            for (dx, wx) in TAP.iter().enumerate() {
                let c = (col + w + dx - 1) % w;
                sum += wy * wx * luminance(self.texels[r * w + c]) as f64;
            }
        }
        sum
    }

    /// Radiance at map coordinates u = phi / (2 pi) in [0, 1] (wrapping) and v = theta / pi in
    /// [0, 1], by the map's filter and layout.
    #[inline(always)]
    fn lookup_uv(&self, u: f32, v: f32) -> Vec3A {
        let (w, h) = (self.width as usize, self.height as usize);
        let x = u * w as f32 - 0.5;
        let y = match self.layout {
            RowLayout::Centres => v * h as f32 - 0.5,
            RowLayout::Poles => v * (h - 1) as f32,
        }
        .clamp(0.0, (h - 1) as f32);
        match self.filter {
            EnvFilter::Nearest => {
                let col = (x + 0.5).floor().rem_euclid(w as f32) as usize % w;
                let row = match self.layout {
                    RowLayout::Centres => (y + 0.5).floor(),
                    RowLayout::Poles => y.round(),
                } as usize;
                self.texels[row.min(h - 1) * w + col]
            }
            EnvFilter::Bilinear => {
                let (x0, y0) = (x.floor(), y.floor());
                let (fx, fy) = (x - x0, y - y0);
                let [c0, c1, r0, r1] = self.bilinear_cells(x0, y0);
                let t = |r: usize, c: usize| self.texels[r * w + c];
                let top = t(r0, c0) * (1.0 - fx) + t(r0, c1) * fx;
                let bottom = t(r1, c0) * (1.0 - fx) + t(r1, c1) * fx;
                top * (1.0 - fy) + bottom * fy
            }
        }
    }

    /// The columns and rows (c0, c1, r0, r1) of the bilinear lookup's four texels, from the
    /// floors of its texel-space coordinates: u in [0, 1] puts x in [-0.5, W - 0.5], so the left
    /// neighbour of column 0 is the last column, found without a division.
    #[inline(always)]
    fn bilinear_cells(&self, x0: f32, y0: f32) -> [usize; 4] {
        let (w, h) = (self.width as usize, self.height as usize);
        let c0 = if x0 < 0.0 {
            w - 1
        } else {
            (x0 as usize).min(w - 1)
        };
        let c1 = if c0 + 1 == w { 0 } else { c0 + 1 };
        let r0 = (y0 as usize).min(h - 1);
        [c0, c1, r0, (r0 + 1).min(h - 1)]
    }

    /// Radiance at map coordinates (u, v) lying in grid cell `cell` (column, row).
    #[inline(always)]
    fn lookup(&self, u: f32, v: f32, cell: (usize, usize)) -> Vec3A {
        if self.filter == EnvFilter::Nearest && self.layout == RowLayout::Centres {
            return self.texels[cell.1 * self.width as usize + cell.0];
        }
        self.lookup_uv(u, v)
    }

    /// `lookup(u[l], v[l], (col[l], row[l]))` for W lanes, bit for bit: the nearest texel of a
    /// cell, or the bilinear weights and the four texels' rows in lanes (`lookup_uv`'s operations
    /// in its order; each texel loaded whole and transposed). Nearest texels with poles on the
    /// first and last rows go lane by lane.
    #[inline(always)]
    pub fn lookup_lanes<const W: usize>(
        &self,
        u: F32s<W>,
        v: F32s<W>,
        col: [u32; W],
        row: [u32; W],
    ) -> [F32s<W>; 3] {
        use crate::simd::lanes::transpose_xyz;
        let (w, h) = (self.width as usize, self.height as usize);
        let texels = &self.texels[..];
        let mut taps = [[&texels[0]; W]; 4];
        match (self.filter, self.layout) {
            (EnvFilter::Nearest, RowLayout::Centres) => {
                for l in 0..W {
                    taps[0][l] = &texels[row[l] as usize * w + col[l] as usize];
                }
                transpose_xyz(taps[0])
            }
            (EnvFilter::Nearest, RowLayout::Poles) => {
                let mut out = [F32s::splat(0.0); 3];
                for l in 0..W {
                    let r = self.lookup_uv(u.0[l], v.0[l]);
                    (out[0].0[l], out[1].0[l], out[2].0[l]) = (r.x, r.y, r.z);
                }
                out
            }
            (EnvFilter::Bilinear, layout) => {
                let c = F32s::<W>::splat;
                let x = u * c(w as f32) - c(0.5);
                let y = match layout {
                    RowLayout::Centres => v * c(h as f32) - c(0.5),
                    RowLayout::Poles => v * c((h - 1) as f32),
                };
                // `f32::clamp`, comparison for comparison (-0.0 stays -0.0).
                let (low, high) = (c(0.0), c((h - 1) as f32));
                let y = y.lt(low).select(low, y);
                let y = y.gt(high).select(high, y);
                let (mut x0, mut y0) = (x, y);
                for l in 0..W {
                    (x0.0[l], y0.0[l]) = (x.0[l].floor(), y.0[l].floor());
                    let [c0, c1, r0, r1] = self.bilinear_cells(x0.0[l], y0.0[l]);
                    taps[0][l] = &texels[r0 * w + c0];
                    taps[1][l] = &texels[r0 * w + c1];
                    taps[2][l] = &texels[r1 * w + c0];
                    taps[3][l] = &texels[r1 * w + c1];
                }
                let (fx, fy) = (x - x0, y - y0);
                let (gx, gy) = (c(1.0) - fx, c(1.0) - fy);
                let [t00, t01, t10, t11] = [
                    transpose_xyz(taps[0]),
                    transpose_xyz(taps[1]),
                    transpose_xyz(taps[2]),
                    transpose_xyz(taps[3]),
                ];
                let mut out = [c(0.0); 3];
                for k in 0..3 {
                    let top = t00[k] * gx + t01[k] * fx;
                    let bottom = t10[k] * gx + t11[k] * fx;
                    out[k] = top * gy + bottom * fy;
                }
                out
            }
        }
    }

    /// Loads .exr (first RGB(A) layer) or .hdr.
    pub fn load(
        path: &Path,
        scale: f32,
        rotation_degrees: f32,
        what: &str,
        warnings: &mut Vec<String>,
    ) -> Result<EnvMap, String> {
        if !path.is_file() {
            return Err(format!(
                "{what}: environment map '{}' does not exist or is not a file",
                path.display()
            ));
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        super::mesh::say_when_large(path, what);
        let (w, h, texels) = match ext.as_deref() {
            Some("exr") => {
                let (w, h, px) =
                    crate::output::read_exr(path).map_err(|e| format!("{what}: {e}"))?;
                (
                    w as u32,
                    h as u32,
                    px.into_iter().map(Vec3A::from).collect(),
                )
            }
            Some("hdr") => {
                let img = std::panic::catch_unwind(|| image::open(path))
                    .map_err(|_| {
                        format!(
                            "{what}: '{}' is malformed (the decoder gave up)",
                            path.display()
                        )
                    })?
                    .map_err(|e| format!("{what}: cannot read '{}': {e}", path.display()))?
                    .to_rgb32f();
                let (w, h) = img.dimensions();
                (
                    w,
                    h,
                    img.pixels().map(|p| Vec3A::new(p[0], p[1], p[2])).collect(),
                )
            }
            _ => {
                return Err(format!(
                    "{what}: '{}' is not an .exr or .hdr environment map",
                    path.display()
                ))
            }
        };
        EnvMap::new(
            w,
            h,
            texels,
            scale,
            rotation_degrees,
            &format!("{what} ('{}')", path.display()),
            warnings,
        )
    }

    /// Rasterises the procedural sky (sun disk supersampled 4x4 per texel) at width x width / 2.
    /// A sky whose sun is black has no sun: its radiance depends on the row only, so it takes 8
    /// columns (the map and its sampling table then stay in cache where 2048 columns miss it).
    pub fn sky(
        p: &SkyParams,
        scale: f32,
        rotation_degrees: f32,
        what: &str,
        warnings: &mut Vec<String>,
    ) -> Result<EnvMap, String> {
        use rayon::prelude::*;
        let has_sun = p.sun_radiance != Vec3A::ZERO;
        let h = p.width.max(8) / 2;
        let w = if has_sun { p.width.max(8) } else { 8 };
        if w >= 4096 {
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "{what}: rasterising the {w}x{h} sky and its sampling table"
            );
        }
        let sun_cos = (p.sun_angle_degrees.to_radians() * 0.5).cos();
        let sun = p.sun_direction.normalize();
        // The 4x4 sub-sample directions of a texel, as the angles' sines and cosines: theta
        // depends on the row only, phi on the column only.
        let sub = |i: u32, n: u32, span: f32| -> [(f32, f32); 4] {
            std::array::from_fn(|s| {
                let a = span * (i as f32 + (s as f32 + 0.5) / 4.0) / n as f32;
                (a.sin(), a.cos())
            })
        };
        let phis: Vec<[(f32, f32); 4]> = (0..w).map(|col| sub(col, w, 2.0 * PI)).collect();
        // A texel whose centre lies farther from the sun than the sun's radius plus the texel's
        // diagonal cannot see the sun: its value is the gradient's, which depends on the row only.
        let reach = (p.sun_angle_degrees.to_radians() as f64 * 0.5
            + 2.0 * std::f64::consts::PI * (1.0 / h as f64 + 2.0 / w as f64))
            .min(std::f64::consts::PI);
        let near_cos = reach.cos();
        let mut texels = vec![Vec3A::ZERO; w as usize * h as usize];
        texels
            .par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(row, out)| {
                let thetas = sub(row as u32, h, PI);
                let base_of = |cos_theta: f32| {
                    if cos_theta >= 0.0 {
                        p.horizon.lerp(p.zenith, cos_theta.sqrt())
                    } else {
                        p.ground
                    }
                };
                // The same sum, in the same order, as the per-sample loop below.
                let mut gradient = Vec3A::ZERO;
                for (_, cos_t) in thetas {
                    for _ in 0..4 {
                        gradient += base_of(cos_t);
                    }
                }
                let centre_theta = PI * (row as f32 + 0.5) / h as f32;
                for (col, texel) in out.iter_mut().enumerate() {
                    let centre_phi = 2.0 * PI * (col as f32 + 0.5) / w as f32;
                    let centre = glam::DVec3::new(
                        (centre_theta.sin() * centre_phi.sin()) as f64,
                        centre_theta.cos() as f64,
                        (centre_theta.sin() * centre_phi.cos()) as f64,
                    );
                    let to_sun = glam::DVec3::new(sun.x as f64, sun.y as f64, sun.z as f64);
                    if !has_sun || centre.dot(to_sun) < near_cos {
                        *texel = gradient / 16.0;
                        continue;
                    }
                    let mut c = Vec3A::ZERO;
                    for &(sin_t, cos_t) in &thetas {
                        for &(sin_p, cos_p) in &phis[col] {
                            let d = Vec3A::new(sin_t * sin_p, cos_t, sin_t * cos_p);
                            c += if d.dot(sun) >= sun_cos {
                                p.sun_radiance
                            } else {
                                base_of(d.y)
                            };
                        }
                    }
                    *texel = c / 16.0;
                }
            });
        EnvMap::new(w, h, texels, scale, rotation_degrees, what, warnings)
    }

    /// Replaces the rotation with any orthogonal world-to-map matrix (reflections allowed).
    pub fn set_frame(&mut self, map_from_world: Mat3A) {
        self.map_from_world = map_from_world;
        self.world_from_map = map_from_world.transpose();
    }

    /// World direction -> map direction.
    #[inline(always)]
    fn to_map(&self, w: Vec3A) -> Vec3A {
        self.map_from_world * w
    }

    #[inline(always)]
    fn to_world(&self, m: Vec3A) -> Vec3A {
        self.world_from_map * m
    }

    /// (column, row, sin theta) of a unit world direction.
    #[inline(always)]
    fn texel_of(&self, w: Vec3A) -> (usize, usize, f32) {
        let (col, row, sin_theta, _) = self.locate(w);
        (col, row, sin_theta)
    }

    /// (column, row, sin theta, (u, v)) of a unit world direction.
    #[inline(always)]
    fn locate(&self, w: Vec3A) -> (usize, usize, f32, (f32, f32)) {
        let m = self.to_map(w);
        // w is unit length: sin(theta) is the length of its x-z part (no sin(atan2(..)) needed).
        let sin_theta = (m.x * m.x + m.z * m.z).sqrt();
        let theta = crate::math::atan2(sin_theta, m.y);
        let mut phi = crate::math::atan2(m.x, m.z);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let (u, v) = (phi / (2.0 * PI), theta / PI);
        let col = ((u * self.width as f32) as usize).min(self.width as usize - 1);
        let row = ((v * self.height as f32) as usize).min(self.height as usize - 1);
        (col, row, sin_theta, (u, v))
    }

    #[inline(always)]
    pub fn radiance(&self, w: Vec3A) -> Vec3A {
        let (c, r, _, (u, v)) = self.locate(w);
        self.lookup(u, v, (c, r))
    }

    /// Solid-angle density of `sample` at direction `w`.
    #[inline(always)]
    pub fn pdf(&self, w: Vec3A) -> f32 {
        let (c, r, sin_theta) = self.texel_of(w);
        if sin_theta <= 0.0 {
            return 0.0;
        }
        let p = self.table.pmf(r * self.width as usize + c);
        p * (self.width as f32 * self.height as f32) / (2.0 * PI * PI * sin_theta)
    }

    /// Radiance and `pdf` at `w` with one texel lookup (what an escaped ray needs).
    #[inline(always)]
    pub fn radiance_pdf(&self, w: Vec3A) -> (Vec3A, f32) {
        self.radiance_pdf_at(&self.point_of(w))
    }

    /// Where the unit world direction `w` falls on the map.
    #[inline(always)]
    pub fn point_of(&self, w: Vec3A) -> MapPoint {
        let (col, row, sin_theta, (u, v)) = self.locate(w);
        MapPoint {
            col,
            row,
            sin_theta,
            u,
            v,
        }
    }

    /// Fetches what `radiance_pdf_at(p)` will read into the cache ahead of time: the texel rows
    /// around the point and its table bin.
    #[inline(always)]
    pub fn prefetch_point(&self, p: &MapPoint) {
        let w = self.width as usize;
        let at = p.row * w + p.col;
        self.table.prefetch_pmf(at);
        crate::simd::prefetch(&self.texels[at]);
        if p.row > 0 {
            crate::simd::prefetch(&self.texels[at - w]);
        }
        if p.row + 1 < self.height as usize {
            crate::simd::prefetch(&self.texels[at + w]);
        }
    }

    /// Fetches the table bin `sample(u_bin, ..)` will read into the cache ahead of time.
    #[inline(always)]
    pub fn prefetch_sample(&self, u_bin: f32) {
        self.table.prefetch_sample(u_bin);
    }

    /// Fetches the texel rows `sample(u_bin, u_keep, ..)` will read (reads the bin: call it once
    /// `prefetch_sample` has had time to bring it).
    #[inline(always)]
    pub fn prefetch_sample_texels(&self, u_bin: f32, u_keep: f32) {
        let (i, _) = self.table.sample(u_bin, u_keep);
        let w = self.width as usize;
        crate::simd::prefetch(&self.texels[i]);
        if i >= w {
            crate::simd::prefetch(&self.texels[i - w]);
        }
        if i + w < self.texels.len() {
            crate::simd::prefetch(&self.texels[i + w]);
        }
    }

    /// `radiance_pdf` at a located point.
    #[inline(always)]
    pub fn radiance_pdf_at(&self, p: &MapPoint) -> (Vec3A, f32) {
        let (c, r, sin_theta, u, v) = (p.col, p.row, p.sin_theta, p.u, p.v);
        let i = r * self.width as usize + c;
        let pdf = if sin_theta > 0.0 {
            self.table.pmf(i) * (self.width as f32 * self.height as f32)
                / (2.0 * PI * PI * sin_theta)
        } else {
            0.0
        };
        (self.lookup(u, v, (c, r)), pdf)
    }

    /// A direction by the alias table: (unit world direction, radiance, solid-angle pdf).
    #[inline(always)]
    pub fn sample(&self, u_bin: f32, u_keep: f32, u: Vec2) -> Option<(Vec3A, Vec3A, f32)> {
        let (i, p) = self.table.sample(u_bin, u_keep);
        let (w, h) = (self.width as usize, self.height as usize);
        let (row, col) = (i / w, i % w);
        // theta = pi (row + u.y) / H and phi = 2 pi (col + u.x) / W by angle addition from the
        // cell's edges: the offsets are below one texel, within sin_cos_quarter's pi/4 on every
        // map of at least 4 rows and 8 columns (smaller ones take libm).
        let (sin_theta, cos_theta, sin_phi, cos_phi) = if h >= 4 && w >= 8 {
            let (st, ct) = self.row_edges[row];
            let (sp, cp) = self.col_edges[col];
            let (sd, cd) = warps::sin_cos_quarter(PI * u.y / h as f32);
            let (se, ce) = warps::sin_cos_quarter(2.0 * PI * u.x / w as f32);
            (
                st * cd + ct * sd,
                ct * cd - st * sd,
                sp * ce + cp * se,
                cp * ce - sp * se,
            )
        } else {
            let theta = PI * (row as f32 + u.y) / h as f32;
            let phi = 2.0 * PI * (col as f32 + u.x) / w as f32;
            (theta.sin(), theta.cos(), phi.sin(), phi.cos())
        };
        if !(sin_theta > 0.0) {
            return None;
        }
        let m = Vec3A::new(sin_theta * sin_phi, cos_theta, sin_theta * cos_phi);
        let pdf = p * (w as f32 * h as f32) / (2.0 * PI * PI * sin_theta);
        let (mu, mv) = ((col as f32 + u.x) / w as f32, (row as f32 + u.y) / h as f32);
        Some((
            self.to_world(m).normalize(),
            self.lookup(mu, mv, (col, row)),
            pdf,
        ))
    }

    /// Whether `sample_lanes` takes this map: `sample`'s angles from the edge tables (maps of at
    /// least 4 rows and 8 columns).
    pub fn samples_in_lanes(&self) -> bool {
        self.height >= 4 && self.width >= 8
    }

    /// `sample` for W lanes (`u` as x and y lanes), lane l answering as `sample(u_bin[l],
    /// u_keep[l], (ux[l], uy[l]))` bit for bit: the alias pick, the cell, the angles and the pdf
    /// in lanes, each lane's radiance by `lookup`. Only where `samples_in_lanes`.
    #[inline(always)]
    pub fn sample_lanes<const W: usize>(
        &self,
        u_bin: F32s<W>,
        u_keep: F32s<W>,
        ux: F32s<W>,
        uy: F32s<W>,
    ) -> EnvSamples<W> {
        debug_assert!(self.samples_in_lanes());
        let c = F32s::<W>::splat;
        let (bin, p) = self.table.sample_lanes(u_bin, u_keep);
        let (w, h) = (self.width, self.height);
        let inv_w = 1.0 / w as f64;
        let (mut row, mut col) = ([0u32; W], [0u32; W]);
        let (mut st, mut ct, mut sp, mut cp) = ([0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        for l in 0..W {
            // (i + 1/2) / W is at least 1 / (2 W) from an integer and its f64 product with the
            // rounded 1 / W is within i 2^-52 / W of it: the floor is exact (i < 2^32).
            row[l] = ((bin[l] as f64 + 0.5) * inv_w) as u32;
            col[l] = bin[l] - row[l] * w;
            (st[l], ct[l]) = self.row_edges[row[l] as usize];
            (sp[l], cp[l]) = self.col_edges[col[l] as usize];
        }
        let (st, ct, sp, cp) = (F32s(st), F32s(ct), F32s(sp), F32s(cp));
        let (sd, cd) = warps::sin_cos_quarter_lanes(c(PI) * uy / c(h as f32));
        let (se, ce) = warps::sin_cos_quarter_lanes(c(2.0 * PI) * ux / c(w as f32));
        let sin_theta = st * cd + ct * sd;
        let cos_theta = ct * cd - st * sd;
        let sin_phi = sp * ce + cp * se;
        let cos_phi = cp * ce - sp * se;
        let m = [sin_theta * sin_phi, cos_theta, sin_theta * cos_phi];
        // `world_from_map * m` (glam's order of sums), then `normalize`.
        let axes = [
            self.world_from_map.x_axis,
            self.world_from_map.y_axis,
            self.world_from_map.z_axis,
        ];
        let mut wi = [c(0.0); 3];
        for (k, o) in wi.iter_mut().enumerate() {
            *o = c(axes[0][k]) * m[0] + c(axes[1][k]) * m[1] + c(axes[2][k]) * m[2];
        }
        let length = (wi[0] * wi[0] + wi[1] * wi[1] + wi[2] * wi[2]).sqrt();
        // (Not `map`: its closure would be compiled outside the kernel, a call per division.)
        let wi = [wi[0] / length, wi[1] / length, wi[2] / length];
        let pdf = p * c(w as f32 * h as f32) / (c(2.0 * PI * PI) * sin_theta);
        let (mut col_f, mut row_f) = ([0.0; W], [0.0; W]);
        for l in 0..W {
            (col_f[l], row_f[l]) = (col[l] as f32, row[l] as f32);
        }
        let mu = (F32s(col_f) + ux) / c(w as f32);
        let mv = (F32s(row_f) + uy) / c(h as f32);
        let radiance = self.lookup_lanes(mu, mv, col, row);
        EnvSamples {
            wi,
            radiance,
            pdf,
            valid: sin_theta.gt(c(0.0)),
        }
    }

    /// Bytes held by the texels, the table and the edge angles.
    pub fn bytes(&self) -> usize {
        self.texels.len() * 16
            + self.table.bytes()
            + (self.row_edges.len() + self.col_edges.len()) * 8
    }
}

impl Environment {
    #[inline(always)]
    pub fn radiance(&self, w: Vec3A) -> Vec3A {
        match self {
            Environment::Constant(l) => *l,
            Environment::Map(m) => m.radiance(w),
        }
    }

    /// Radiance toward `w` and the density with which `sample` picks `w` under `mode`.
    #[inline(always)]
    pub fn radiance_pdf(&self, w: Vec3A, mode: EnvSampling) -> (Vec3A, f32) {
        match (self, mode) {
            (Environment::Map(m), EnvSampling::Alias) => m.radiance_pdf(w),
            _ => (self.radiance(w), warps::UNIFORM_SPHERE_PDF),
        }
    }

    /// Density of `sample` for `w` under `mode`.
    #[inline(always)]
    pub fn pdf(&self, w: Vec3A, mode: EnvSampling) -> f32 {
        match (self, mode) {
            (Environment::Map(m), EnvSampling::Alias) => m.pdf(w),
            _ => warps::UNIFORM_SPHERE_PDF,
        }
    }

    /// A direction toward the environment: (unit direction, radiance, solid-angle pdf).
    #[inline(always)]
    pub fn sample(
        &self,
        u_bin: f32,
        u_keep: f32,
        u: Vec2,
        mode: EnvSampling,
    ) -> Option<(Vec3A, Vec3A, f32)> {
        match (self, mode) {
            (Environment::Map(m), EnvSampling::Alias) => m.sample(u_bin, u_keep, u),
            _ => {
                let w = warps::sample_uniform_sphere(u);
                Some((w, self.radiance(w), warps::UNIFORM_SPHERE_PDF))
            }
        }
    }

    /// Integral of luminance over the sphere.
    pub fn luminance_integral(&self) -> f64 {
        match self {
            Environment::Constant(l) => luminance(*l) as f64 * 4.0 * std::f64::consts::PI,
            Environment::Map(m) => m.luminance_integral,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(w: u32, h: u32, f: impl Fn(u32, u32) -> f32) -> EnvMap {
        let texels = (0..h)
            .flat_map(|r| (0..w).map(move |c| (r, c)))
            .map(|(r, c)| Vec3A::splat(f(c, r)))
            .collect();
        EnvMap::new(w, h, texels, 1.0, 0.0, "test", &mut Vec::new()).unwrap()
    }

    /// The sampled directions built by angle addition from the cell edges agree with the
    /// direct sin/cos of theta and phi to a few float roundings (1e-6), on a map large enough to
    /// use the tables and on one small enough to take libm (which must agree exactly).
    #[test]
    fn sampled_directions_match_the_direct_angles() {
        for (w, h) in [(64u32, 32u32), (2048, 1024), (6, 3)] {
            let m = map(w, h, |c, r| 1.0 + ((c * 7 + r * 3) % 5) as f32);
            let mut k = 3u64;
            let mut unit = || {
                k = crate::sampling::rng::mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15));
                (k >> 40) as f32 / (1u64 << 24) as f32
            };
            for _ in 0..20_000 {
                let (u_bin, u_keep, u) = (unit(), unit(), Vec2::new(unit(), unit()));
                let (i, _) = m.table.sample(u_bin, u_keep);
                let (row, col) = (i / w as usize, i % w as usize);
                let theta = PI * (row as f32 + u.y) / h as f32;
                let phi = 2.0 * PI * (col as f32 + u.x) / w as f32;
                let direct = Vec3A::new(
                    theta.sin() * phi.sin(),
                    theta.cos(),
                    theta.sin() * phi.cos(),
                );
                let Some((got, _, pdf)) = m.sample(u_bin, u_keep, u) else {
                    assert!(!(theta.sin() > 0.0));
                    continue;
                };
                assert!(pdf > 0.0 && pdf.is_finite());
                let want = m.to_world(direct).normalize();
                let err = (got - want).abs().max_element();
                let bound = if h >= 4 && w >= 8 { 1e-6 } else { 0.0 };
                assert!(err <= bound, "{w}x{h}: {got} vs {want} ({err})");
            }
        }
    }

    /// Every filter and row layout.
    const LOOKUPS: [(EnvFilter, RowLayout); 4] = [
        (EnvFilter::Bilinear, RowLayout::Centres),
        (EnvFilter::Nearest, RowLayout::Centres),
        (EnvFilter::Bilinear, RowLayout::Poles),
        (EnvFilter::Nearest, RowLayout::Poles),
    ];

    /// A w x h map whose channels repeat with periods 7, 3 and 5 texels, turned by `rotation`.
    fn striped_map(w: u32, h: u32, rotation: f32, filter: EnvFilter, layout: RowLayout) -> EnvMap {
        let texels = (0..w * h)
            .map(|i| Vec3A::new(1.0 + (i % 7) as f32, 0.5 + (i % 3) as f32, (i % 5) as f32))
            .collect();
        let mut m = EnvMap::new(w, h, texels, 1.0, rotation, "test", &mut Vec::new()).unwrap();
        m.set_lookup(filter, layout, "test").unwrap();
        m
    }

    /// The lane sampler answers as `sample` lane by lane, bit for bit (direction, radiance, pdf
    /// and which lanes have a direction), at the widths this CPU runs, for rotated maps of
    /// several shapes (8 columns, a wide one, one with the 8-wide sky's shape), every filter and
    /// row layout, and numbers at the ends of [0, 1).
    #[test]
    fn lanes_sample_as_one_at_a_time() {
        crate::simd::at_widths!(lanes_sample; 4);
    }

    fn lanes_sample<const W: usize>() {
        let mut k = 11u64;
        let mut unit = || {
            k = crate::sampling::rng::mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15));
            (k >> 40) as f32 / (1u64 << 24) as f32
        };
        for (w, h) in [(8u32, 4u32), (64, 32), (8, 1024), (300, 7)] {
            for (filter, layout) in LOOKUPS {
                let m = striped_map(w, h, 37.0, filter, layout);
                assert!(m.samples_in_lanes());
                for round in 0..100 {
                    let mut u: [F32s<W>; 4] = std::array::from_fn(|_| F32s::from_fn(|_| unit()));
                    if round == 0 {
                        let last = 1.0 - 1.0 / (1u32 << 24) as f32;
                        u.iter_mut()
                            .for_each(|x| (x.0[0], x.0[W - 1]) = (0.0, last));
                    }
                    let got = m.sample_lanes(u[0], u[1], u[2], u[3]);
                    for l in 0..W {
                        let uv = Vec2::new(u[2].0[l], u[3].0[l]);
                        let want = m.sample(u[0].0[l], u[1].0[l], uv);
                        assert_eq!(got.valid.lane(l), want.is_some(), "{w}x{h} lane {l}");
                        let Some((wi, radiance, pdf)) = want else {
                            continue;
                        };
                        let lane = |c: &[F32s<W>; 3]| [c[0].0[l], c[1].0[l], c[2].0[l]];
                        let bits = |v: [f32; 3]| v.map(f32::to_bits);
                        assert_eq!(bits(lane(&got.wi)), bits(wi.to_array()), "{w}x{h} lane {l}");
                        assert_eq!(bits(lane(&got.radiance)), bits(radiance.to_array()));
                        assert_eq!(got.pdf.0[l].to_bits(), pdf.to_bits(), "{w}x{h} lane {l}");
                    }
                }
            }
        }
    }

    /// The lane lookup answers as `lookup` lane by lane, bit for bit, at the widths this CPU
    /// runs, every filter and row layout, on map coordinates that include both ends of [0, 1]
    /// (the wrap of the columns, the clamp of the rows).
    #[test]
    fn lanes_look_up_as_one_at_a_time() {
        crate::simd::at_widths!(lanes_lookup; 4);
    }

    fn lanes_lookup<const W: usize>() {
        let mut k = 5u64;
        let mut unit = || {
            k = crate::sampling::rng::mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15));
            (k >> 40) as f32 / (1u64 << 24) as f32
        };
        for (w, h) in [(8u32, 4u32), (300, 7)] {
            for (filter, layout) in LOOKUPS {
                let m = striped_map(w, h, 0.0, filter, layout);
                for round in 0..200 {
                    let (mut u, mut v) =
                        (F32s::<W>::from_fn(|_| unit()), F32s::from_fn(|_| unit()));
                    if round < 4 {
                        let ends = [0.0, 1.0];
                        (u.0[0], v.0[0]) = (ends[round & 1], ends[round >> 1]);
                    }
                    let cell = |x: f32, n: u32| ((x * n as f32) as u32).min(n - 1);
                    let col = u.0.map(|x| cell(x, w));
                    let row = v.0.map(|x| cell(x, h));
                    let got = m.lookup_lanes(u, v, col, row);
                    for l in 0..W {
                        let want = m.lookup(u.0[l], v.0[l], (col[l] as usize, row[l] as usize));
                        let lane = [got[0].0[l], got[1].0[l], got[2].0[l]];
                        assert_eq!(
                            lane.map(f32::to_bits),
                            want.to_array().map(f32::to_bits),
                            "{w}x{h} {filter:?} {layout:?} at ({}, {})",
                            u.0[l],
                            v.0[l]
                        );
                    }
                }
            }
        }
    }

    /// A sky with a black sun is rasterised to 8 columns and, away from where its sun would be,
    /// looks up and samples as the full-width raster of the same sky with a faint sun under the
    /// ground does (radiance to 1e-5, pdf to 1e-3; the full raster's columns are equal there).
    #[test]
    fn a_sunless_sky_keeps_its_rows_in_eight_columns() {
        let params = |sun: f32| SkyParams {
            zenith: Vec3A::new(0.6, 0.7, 0.9),
            horizon: Vec3A::new(1.5, 1.5, 1.4),
            ground: Vec3A::new(0.2, 0.18, 0.15),
            sun_direction: -Vec3A::Y,
            sun_radiance: Vec3A::splat(sun),
            sun_angle_degrees: 0.5,
            width: 256,
        };
        let narrow = EnvMap::sky(&params(0.0), 1.0, 30.0, "t", &mut Vec::new()).unwrap();
        let full = EnvMap::sky(&params(1e-30), 1.0, 30.0, "t", &mut Vec::new()).unwrap();
        assert_eq!((narrow.width, narrow.height), (8, 128));
        assert_eq!((full.width, full.height), (256, 128));
        let mut k = 11u64;
        let mut unit = || {
            k = crate::sampling::rng::mix64(k.wrapping_add(0x9e37_79b9_7f4a_7c15));
            (k >> 40) as f32 / (1u64 << 24) as f32
        };
        for _ in 0..5_000 {
            let theta = PI * (0.02 + 0.96 * unit());
            let phi = 2.0 * PI * unit();
            let d = Vec3A::new(
                theta.sin() * phi.sin(),
                theta.cos(),
                theta.sin() * phi.cos(),
            );
            let (a, b) = (narrow.radiance(d), full.radiance(d));
            assert!(
                (a - b).abs().max_element() <= 1e-5 * b.max_element(),
                "{d}: {a} vs {b}"
            );
            let (pa, pb) = (narrow.pdf(d), full.pdf(d));
            assert!((pa - pb).abs() <= 1e-3 * pb, "{d}: pdf {pa} vs {pb}");
        }
    }

    #[test]
    fn convention_matches_the_assignment() {
        // Row 0 is +y; column 0 at the horizon is +z; a quarter turn of phi is +x.
        let m = map(8, 4, |c, r| (r * 8 + c) as f32 + 1.0);
        assert_eq!(m.texel_of(Vec3A::Y).1, 0);
        assert_eq!(m.texel_of(-Vec3A::Y).1, 3);
        assert_eq!(m.texel_of(Vec3A::Z), (0, 2, 1.0));
        assert_eq!(m.texel_of(Vec3A::X).0, 2);
        // The assignment's formula u = (atan2(-x, -z) / pi + 1) / 2 for a few directions.
        for d in [
            Vec3A::new(0.3, 0.2, -0.9),
            Vec3A::new(-0.7, -0.1, 0.2),
            Vec3A::new(0.5, 0.5, 0.5),
        ] {
            let d = d.normalize();
            let u = ((-d.x).atan2(-d.z) / PI + 1.0) / 2.0;
            assert_eq!(m.texel_of(d).0, (u * 8.0) as usize % 8, "{d}");
        }
    }

    #[test]
    fn rotation_turns_the_map_about_y() {
        let mut texels = vec![Vec3A::ZERO; 8 * 4];
        texels[2 * 8] = Vec3A::ONE; // row 2, column 0: just below the horizon at +z
        let mut m = EnvMap::new(8, 4, texels, 1.0, 90.0, "t", &mut Vec::new()).unwrap();
        m.set_lookup(EnvFilter::Nearest, RowLayout::Centres, "t")
            .unwrap();
        // +z rotated by 90 degrees about +y is +x.
        let d = Vec3A::new(1.0, -0.2, -0.1).normalize();
        assert_eq!(m.radiance(d), Vec3A::ONE);
        let (dir, l, pdf) = m.sample(0.5, 0.5, Vec2::splat(0.5)).unwrap();
        assert!(dir.x > 0.8 && l == Vec3A::ONE && (pdf - m.pdf(dir)).abs() < 1e-3 * pdf);
    }

    /// The unit direction at polar angle `theta` (from +y), phi = 1 (any: the test maps have
    /// constant rows).
    fn at_theta(theta: f32) -> Vec3A {
        Vec3A::new(
            theta.sin() * 1f32.sin(),
            theta.cos(),
            theta.sin() * 1f32.cos(),
        )
    }

    #[test]
    fn bilinear_lookup_and_the_two_row_layouts() {
        // Row r holds the value r + 1 (H = 5 rows).
        let h = 5u32;
        let mut m = map(8, h, |_, r| r as f32 + 1.0);
        let close = |a: Vec3A, b: f32| (a.y - b).abs() < 1e-4;
        // Centres: row r at theta = (r + 0.5) pi / H, linear in between, clamped at the poles.
        for r in 0..h {
            assert!(close(
                m.radiance(at_theta((r as f32 + 0.5) * PI / h as f32)),
                r as f32 + 1.0
            ));
        }
        assert!(close(m.radiance(at_theta(PI / h as f32)), 1.5));
        assert!(close(m.radiance(Vec3A::Y), 1.0) && close(m.radiance(-Vec3A::Y), 5.0));
        // Poles (Mitsuba 3): row r at theta = r pi / (H - 1), first and last rows on the poles.
        m.set_lookup(EnvFilter::Bilinear, RowLayout::Poles, "t")
            .unwrap();
        for r in 0..h {
            assert!(close(
                m.radiance(at_theta(r as f32 * PI / (h - 1) as f32)),
                r as f32 + 1.0
            ));
        }
        assert!(close(m.radiance(at_theta(0.5 * PI / (h - 1) as f32)), 1.5));
        // The two layouts differ off the poles: theta = pi / (H - 1) reads row 1 exactly in one,
        // 1 + (H / (H - 1) - 0.5) = 1.75 in the other.
        let d = at_theta(PI / (h - 1) as f32);
        assert!(close(m.radiance(d), 2.0));
        m.set_lookup(EnvFilter::Bilinear, RowLayout::Centres, "t")
            .unwrap();
        assert!(close(m.radiance(d), 1.75));
        // Nearest: the texel whose cell holds the direction.
        m.set_lookup(EnvFilter::Nearest, RowLayout::Centres, "t")
            .unwrap();
        assert!(close(m.radiance(at_theta(1.9 * PI / h as f32)), 2.0));
        m.set_lookup(EnvFilter::Nearest, RowLayout::Poles, "t")
            .unwrap();
        assert!(close(m.radiance(at_theta(0.6 * PI / (h - 1) as f32)), 2.0));
    }

    #[test]
    fn the_pdf_is_positive_wherever_the_lookup_is_and_the_integral_matches() {
        // One bright texel: bilinear lookup spreads it into the neighbouring cells, whose
        // sampling weights must then be positive (else light sampling alone would be biased).
        for layout in [RowLayout::Centres, RowLayout::Poles] {
            let mut m = map(16, 8, |c, r| if (c, r) == (5, 3) { 100.0 } else { 0.0 });
            m.set_lookup(EnvFilter::Bilinear, layout, "t").unwrap();
            let mut state = 0x9e37_79b9_7f4a_7c15u64;
            let mut next = || {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 24) as f32
            };
            let n = 200_000;
            let mut integral = 0.0f64;
            for _ in 0..n {
                let d = warps::sample_uniform_sphere(Vec2::new(next(), next()));
                let (l, pdf) = m.radiance_pdf(d);
                assert!(
                    l.y <= 0.0 || pdf > 0.0,
                    "{layout:?}: radiance {l} with pdf 0 at {d}"
                );
                integral += luminance(l) as f64 / warps::UNIFORM_SPHERE_PDF as f64;
            }
            integral /= n as f64;
            // The table's integral (cell means by the trapezoid rule x sin theta at the cell
            // centre) against a Monte Carlo estimate; 200,000 uniform directions put ~2,000 in
            // the lit cells, so 10% is about 4 standard errors.
            let rel = (m.luminance_integral / integral - 1.0).abs();
            assert!(
                rel < 0.1,
                "{layout:?}: {} vs {integral}",
                m.luminance_integral
            );
        }
    }

    #[test]
    fn the_closed_form_cell_mean_is_the_trapezoid_rule() {
        let m = map(7, 5, |c, r| ((c * 13 + r * 7) % 11) as f32 + 0.5);
        for row in 0..5 {
            for col in 0..7 {
                let (a, b) = (
                    m.cell_mean_luminance(col, row),
                    m.cell_mean_luminance_centres(col, row),
                );
                assert!((a - b).abs() < 1e-5 * a, "({col}, {row}): {a} vs {b}");
            }
        }
    }

    #[test]
    fn bad_maps_are_refused_or_repaired() {
        let mut warnings = Vec::new();
        assert!(EnvMap::new(0, 4, vec![], 1.0, 0.0, "t", &mut warnings).is_err());
        assert!(
            EnvMap::new(2, 1, vec![Vec3A::ZERO; 2], 1.0, 0.0, "t", &mut warnings)
                .unwrap_err()
                .contains("black")
        );
        let m = EnvMap::new(
            2,
            1,
            vec![Vec3A::new(f32::NAN, 1.0, 1.0), Vec3A::ONE],
            1.0,
            0.0,
            "t",
            &mut warnings,
        )
        .unwrap();
        assert_eq!(m.texels[0], Vec3A::ZERO);
        assert!(warnings
            .iter()
            .any(|w| w.contains("1 texel(s)") && w.contains("column 0, row 0")));
        assert!(EnvMap::new(2, 1, vec![Vec3A::ONE; 2], -1.0, 0.0, "t", &mut warnings).is_err());
    }
}
