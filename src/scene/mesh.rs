//! OBJ/MTL loading through tobj: positions, vertex normals, and MTL materials (Kd -> diffuse albedo,
//! Ke -> emission); and the placement every object-space mesh goes through (OBJ, PLY, the XML
//! importer's cube and disk). Reads the OBJ and MTL files (mesh files may be gzip-compressed:
//! `read_mesh_file`); writes triangles into a `SceneBuilder`.

use super::{Emission, SceneBuilder, SceneError};
use crate::materials::Material;
use crate::materials::{texture::Texture, MetallicRoughness};
use glam::{DMat4, DVec3, Vec2, Vec3A};
use std::path::Path;

/// An indexed triangle mesh in its own (object) coordinates.
#[derive(Debug, Default)]
pub struct ObjectMesh {
    pub positions: Vec<DVec3>,
    pub normals: Option<Vec<Vec3A>>,
    pub uvs: Option<Vec<Vec2>>,
    pub indices: Vec<u32>,
}

/// How an object-space mesh is put into the world.
#[derive(Clone, Copy, Debug)]
pub struct Placement {
    pub world_from_object: DMat4,
    /// Drop the mesh's vertex normals (flat shading).
    pub face_normals: bool,
    /// Reverse every triangle's winding (turns the face normals around).
    pub flip_winding: bool,
    /// A mesh without vertex normals gets angle-weighted ones computed from its faces (Mitsuba
    /// does this for OBJ and PLY unless `face_normals` is set); otherwise it is shaded flat.
    pub smooth_missing_normals: bool,
    /// Splits every triangle into 4^subdivide (edge midpoints, shared between neighbours): the
    /// same surface with more triangles, for scaling benchmarks.
    pub subdivide: u32,
}

/// Most subdivision levels a mesh may ask for, and most triangles the result may have.
pub const MAX_SUBDIVIDE: u32 = 6;
const MAX_SUBDIVIDED_TRIANGLES: usize = 1 << 28;

impl Placement {
    pub fn at(world_from_object: DMat4) -> Placement {
        Placement {
            world_from_object,
            face_normals: false,
            flip_winding: false,
            smooth_missing_normals: false,
            subdivide: 0,
        }
    }
}

/// One level of midpoint subdivision of an indexed mesh: each triangle becomes four, the new
/// vertex of an edge is shared by the triangles on both sides (so the mesh stays watertight),
/// and normals and texture coordinates are interpolated at it.
fn subdivide_once(
    positions: &mut Vec<DVec3>,
    normals: &mut Option<Vec<Vec3A>>,
    uvs: &mut Option<Vec<Vec2>>,
    indices: &[u32],
) -> Vec<u32> {
    let mut midpoints = std::collections::HashMap::with_capacity(indices.len());
    let mut mid = |a: u32, b: u32, positions: &mut Vec<DVec3>| -> u32 {
        let key = (a.min(b), a.max(b));
        *midpoints.entry(key).or_insert_with(|| {
            let (a, b) = (key.0 as usize, key.1 as usize);
            positions.push((positions[a] + positions[b]) * 0.5);
            if let Some(n) = normals.as_mut() {
                let m = (n[a] + n[b]).normalize_or_zero();
                n.push(m);
            }
            if let Some(t) = uvs.as_mut() {
                let m = (t[a] + t[b]) * 0.5;
                t.push(m);
            }
            (positions.len() - 1) as u32
        })
    };
    let mut out = Vec::with_capacity(indices.len() * 4);
    for t in indices.chunks_exact(3) {
        let (a, b, c) = (t[0], t[1], t[2]);
        let (ab, bc, ca) = (
            mid(a, b, positions),
            mid(b, c, positions),
            mid(c, a, positions),
        );
        out.extend([a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca]);
    }
    out
}

/// Moves `mesh` to the world (positions by the transform, normals by its inverse transpose),
/// applies `face_normals` and `flip_winding`, and adds it to `builder`; returns the triangles kept.
pub fn add_placed_mesh(
    builder: &mut SceneBuilder,
    source: &str,
    mesh: &ObjectMesh,
    place: &Placement,
    material: u32,
    emission: Option<Emission>,
) -> Result<usize, SceneError> {
    let m = place.world_from_object;
    let positions: Vec<DVec3> = mesh
        .positions
        .iter()
        .map(|&p| m.transform_point3(p))
        .collect();
    let normal_from = m.inverse().transpose();
    let normals: Option<Vec<Vec3A>> =
        mesh.normals
            .as_ref()
            .filter(|_| !place.face_normals)
            .map(|ns| {
                ns.iter()
                    .map(|n| {
                        let w = normal_from
                            .transform_vector3(n.as_dvec3())
                            .normalize_or_zero();
                        Vec3A::new(w.x as f32, w.y as f32, w.z as f32)
                    })
                    .collect()
            });
    let flipped: Vec<u32>;
    let indices = if place.flip_winding {
        flipped = mesh
            .indices
            .chunks_exact(3)
            .flat_map(|t| [t[0], t[2], t[1]])
            .collect();
        &flipped
    } else {
        &mesh.indices
    };
    let mut normals = match normals {
        None if place.smooth_missing_normals && !place.face_normals => {
            Some(angle_weighted_normals(&positions, indices))
        }
        n => n,
    };
    if place.subdivide == 0 {
        return builder.add_mesh(
            source,
            &positions,
            indices,
            normals.as_deref(),
            mesh.uvs.as_deref(),
            material,
            emission,
        );
    }
    let triangles =
        (indices.len() / 3).saturating_mul(1 << (2 * place.subdivide.min(MAX_SUBDIVIDE)));
    if place.subdivide > MAX_SUBDIVIDE || triangles > MAX_SUBDIVIDED_TRIANGLES {
        return Err(SceneError(format!(
            "{source}: subdivide = {} would make {} triangles; at most {MAX_SUBDIVIDE} levels and \
             {MAX_SUBDIVIDED_TRIANGLES} triangles",
            place.subdivide,
            if place.subdivide > MAX_SUBDIVIDE {
                "too many".to_string()
            } else {
                triangles.to_string()
            }
        )));
    }
    // Refer to vertices that exist only: a bad index is reported by add_mesh on the original.
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(SceneError(format!(
            "{source}: a triangle refers to vertex {bad}, but the mesh has {} vertices",
            positions.len()
        )));
    }
    let mut positions = positions;
    let mut uvs = mesh.uvs.clone().filter(|t| t.len() >= positions.len());
    if normals.as_ref().is_some_and(|n| n.len() < positions.len()) {
        normals = None;
    }
    let mut indices = indices.to_vec();
    for _ in 0..place.subdivide {
        indices = subdivide_once(&mut positions, &mut normals, &mut uvs, &indices);
    }
    builder.add_mesh(
        source,
        &positions,
        &indices,
        normals.as_deref(),
        uvs.as_deref(),
        material,
        emission,
    )
}

/// Vertex normals as the sum of the adjacent faces' unit normals, each weighted by the face's
/// angle at the vertex (Mitsuba's rule). Degenerate faces add nothing; a vertex left with a zero
/// normal falls back to its faces' normals in `SceneBuilder::add_mesh`.
pub fn angle_weighted_normals(positions: &[DVec3], indices: &[u32]) -> Vec<Vec3A> {
    let mut acc = vec![DVec3::ZERO; positions.len()];
    for t in indices.chunks_exact(3) {
        let Some(v) = t
            .iter()
            .map(|&i| positions.get(i as usize).copied())
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero();
        if n == DVec3::ZERO || !n.is_finite() {
            continue;
        }
        for j in 0..3 {
            let d0 = (v[(j + 1) % 3] - v[j]).normalize_or_zero();
            let d1 = (v[(j + 2) % 3] - v[j]).normalize_or_zero();
            let angle = d0.dot(d1).clamp(-1.0, 1.0).acos();
            acc[t[j] as usize] += n * angle;
        }
    }
    acc.iter()
        .map(|n| n.normalize_or_zero().as_vec3a())
        .collect()
}

/// Loads the PLY `path` and adds it, placed, to `builder` (the file is recorded as an input);
/// `ctx` names the referring element. Returns the triangles kept; none kept is a warning.
pub fn load_placed_ply(
    builder: &mut SceneBuilder,
    path: &Path,
    ctx: &str,
    place: &Placement,
    material: u32,
    emission: Option<Emission>,
) -> Result<usize, SceneError> {
    if !path.is_file() {
        return Err(SceneError(format!(
            "{ctx}: mesh file '{}' does not exist or is not a file",
            path.display()
        )));
    }
    builder.inputs.push(path.to_path_buf());
    let mesh = super::ply::load_ply(path, ctx).map_err(SceneError)?;
    let source = format!("{ctx}: '{}'", path.display());
    let kept = add_placed_mesh(builder, &source, &mesh, place, material, emission)?;
    if kept == 0 {
        builder.warnings.push(format!(
            "{ctx}: mesh '{}' has no usable triangles",
            path.display()
        ));
    }
    Ok(kept)
}

/// What to do with an OBJ shape.
pub struct ObjOptions<'a> {
    /// `file: shapes[i] (line n)`, used in messages.
    pub context: &'a str,
    pub place: Placement,
    /// Overrides the MTL materials when set.
    pub material: Option<u32>,
    /// Overrides the MTL emission when set.
    pub emission: Option<Emission>,
    pub two_sided: bool,
    /// Ignore MTL Ke (no emitters from this mesh).
    pub no_emission: bool,
}

/// Loads `path` into `builder`; returns the number of triangles kept.
pub fn load_obj(
    builder: &mut SceneBuilder,
    path: &Path,
    opts: &ObjOptions,
) -> Result<usize, SceneError> {
    let ctx = opts.context;
    if !path.is_file() {
        return Err(SceneError(format!(
            "{ctx}: mesh file '{}' does not exist or is not a file",
            path.display()
        )));
    }
    let load = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    builder.inputs.push(path.to_path_buf());
    say_when_large(path, ctx);
    let text = read_mesh_file(path)
        .map_err(|e| SceneError(format!("{ctx}: cannot read mesh '{}': {e}", path.display())))?;
    // tobj 4.0.5 panics on some malformed MTL lines (an `Ke` with one number, found by fuzzing);
    // `check_mtl_colours` refuses the known ones with a line number, this catches the rest.
    check_mtl_colours(path, &text, ctx, builder, opts.material.is_none())?;
    let mtl_dir = path.parent().unwrap_or(Path::new("."));
    let loaded = std::panic::catch_unwind(|| {
        tobj::load_obj_buf(&mut text.as_slice(), &load, |mtl| {
            tobj::load_mtl(mtl_dir.join(mtl))
        })
    })
    .map_err(|_| {
        SceneError(format!(
            "{ctx}: mesh '{}' or its MTL is malformed (the OBJ reader gave up on it)",
            path.display()
        ))
    })?;
    let (models, materials) = loaded.map_err(|e| {
        let detail = bad_face_line(&text).unwrap_or_else(|| e.to_string());
        SceneError(format!(
            "{ctx}: cannot load mesh '{}': {detail}",
            path.display()
        ))
    })?;
    let mtl = match materials {
        Ok(m) => m,
        Err(e) => {
            if opts.material.is_none() && models.iter().any(|m| m.mesh.material_id.is_some()) {
                builder.warnings.push(format!(
                    "{ctx}: cannot load the MTL of '{}' ({e}); its faces use the default grey diffuse material",
                    path.display()
                ));
            }
            Vec::new()
        }
    };
    // Map each MTL material to a scene material, validating its numbers.
    let mut mtl_ids = Vec::with_capacity(mtl.len());
    let mut mtl_emission = Vec::with_capacity(mtl.len());
    for m in &mtl {
        let material = mtl_material(builder, m, ctx, mtl_dir)?;
        mtl_ids.push(builder.add_material(material));
        let ke = match m.emissive {
            Some(ke) => checked_rgb(ke, &format!("{ctx}: MTL material '{}' Ke", m.name))?,
            None => Vec3A::ZERO,
        };
        mtl_emission.push(
            (ke.max_element() > 0.0 && !opts.no_emission).then_some(Emission {
                radiance: ke,
                two_sided: opts.two_sided,
            }),
        );
    }
    let default_material = builder.add_material(Material::Diffuse {
        albedo: Vec3A::splat(0.8),
        texture: None,
    });
    let mut kept = 0;
    for model in &models {
        let mesh = &model.mesh;
        let object = ObjectMesh {
            positions: mesh
                .positions
                .chunks_exact(3)
                .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
                .collect(),
            normals: (mesh.normals.len() == mesh.positions.len() && !mesh.normals.is_empty()).then(
                || {
                    mesh.normals
                        .chunks_exact(3)
                        .map(|n| Vec3A::new(n[0], n[1], n[2]))
                        .collect()
                },
            ),
            uvs: (!mesh.texcoords.is_empty()
                && mesh.texcoords.len() / 2 == mesh.positions.len() / 3)
                .then(|| {
                    mesh.texcoords
                        .chunks_exact(2)
                        .map(|t| Vec2::new(t[0], t[1]))
                        .collect()
                }),
            indices: mesh.indices.clone(),
        };
        let (material, mut emission) = match (opts.material, mesh.material_id) {
            (Some(m), _) => (m, None),
            (None, Some(id)) if id < mtl_ids.len() => (mtl_ids[id], mtl_emission[id]),
            _ => (default_material, None),
        };
        if opts.emission.is_some() {
            emission = opts.emission;
        } else if opts.material.is_some() {
            emission = mesh
                .material_id
                .and_then(|id| mtl_emission.get(id).copied().flatten());
        }
        let source = format!("{ctx}: '{}' object '{}'", path.display(), model.name);
        kept += add_placed_mesh(builder, &source, &object, &opts.place, material, emission)?;
    }
    if kept == 0 {
        builder.warnings.push(format!(
            "{ctx}: mesh '{}' has no usable triangles",
            path.display()
        ));
    }
    Ok(kept)
}

/// A mesh file's bytes, gunzipped when the file is gzip data (by its first two bytes, whatever
/// its name), so that large meshes can ship compressed (`dragon.ply.gz`, `kitchen.obj.gz`).
pub fn read_mesh_file(path: &Path) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let bytes = std::fs::read(path)?;
    if !bytes.starts_with(&[0x1f, 0x8b]) {
        return Ok(bytes);
    }
    let mut out = Vec::with_capacity(bytes.len() * 4);
    flate2::read::MultiGzDecoder::new(bytes.as_slice())
        .read_to_end(&mut out)
        .map_err(|e| std::io::Error::new(e.kind(), format!("bad gzip data: {e}")))?;
    Ok(out)
}

/// Mesh and map files above this size are announced on stderr before they load (seconds of silence
/// otherwise).
const LARGE_MESH_BYTES: u64 = 64 << 20;

/// Says on stderr that a large mesh is loading.
pub fn say_when_large(path: &Path, ctx: &str) {
    use std::io::Write;
    if let Ok(m) = std::fs::metadata(path) {
        if m.len() >= LARGE_MESH_BYTES {
            let _ = writeln!(
                std::io::stderr(),
                "{ctx}: loading '{}' ({} MB)",
                path.display(),
                m.len() >> 20
            );
        }
    }
}

/// An MTL colour under the limits the scene formats apply (finite, >= 0, at most 1e30).
fn checked_rgb(c: [f32; 3], what: &str) -> Result<Vec3A, SceneError> {
    let max = super::MAX_RADIANCE as f32;
    if c.iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= max) {
        Ok(Vec3A::from(c))
    } else {
        Err(SceneError(format!(
            "{what} is {c:?}: values must be finite, >= 0 and at most 1e30"
        )))
    }
}

/// The first face line of an OBJ that refers to a vertex, texture coordinate or normal that does
/// not exist (OBJ indices are 1-based; negative ones count back from the last element read).
fn bad_face_line(text: &[u8]) -> Option<String> {
    let text = String::from_utf8_lossy(text);
    let (mut v, mut vt, mut vn) = (0i64, 0i64, 0i64);
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => v += 1,
            Some("vt") => vt += 1,
            Some("vn") => vn += 1,
            Some("f") => {
                for corner in words {
                    for (k, part) in corner.split('/').enumerate() {
                        if part.is_empty() && k > 0 {
                            continue;
                        }
                        let (what, count) =
                            [("vertex", v), ("texture coordinate", vt), ("normal", vn)]
                                .get(k)
                                .copied()
                                .unwrap_or(("index", 0));
                        let ok = match part.parse::<i64>() {
                            Ok(i) if i > 0 => i <= count,
                            Ok(i) if i < 0 => -i <= count,
                            _ => false,
                        };
                        if !ok {
                            return Some(format!(
                                "line {}: face corner '{corner}' refers to {what} {part}, but {count} {what}(s) come before it",
                                n + 1
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    None
}

/// Maps one MTL material (documented in scenes/README.md):
/// - `illum 3` or `5` -> mirror with tint Ks (white when Ks is absent or black);
/// - `illum 4`, `6` or `7` -> glass with index Ni (default 1.5);
/// - PBR keys `Pr` (roughness) / `Pm` (metalness) present -> metallic_roughness with albedo Kd;
/// - Ks non-black otherwise -> metallic_roughness, metalness 0, roughness from Ns by the
///   Blinn-Phong / Beckmann correspondence alpha = sqrt(2 / (Ns + 2)), roughness = sqrt(alpha);
/// - else diffuse with albedo Kd (default 0.8) and texture `map_Kd` when given.
fn mtl_material(
    builder: &mut SceneBuilder,
    m: &tobj::Material,
    ctx: &str,
    dir: &Path,
) -> Result<Material, SceneError> {
    let what = |key: &str| format!("{ctx}: MTL material '{}' {key}", m.name);
    let kd = checked_rgb(m.diffuse.unwrap_or([0.8, 0.8, 0.8]), &what("Kd"))?;
    if kd.max_element() > 1.0 {
        builder.warnings.push(format!(
            "{}: {kd} above 1 reflects more than it receives; clamped to 1",
            what("Kd")
        ));
    }
    let kd = kd.min(Vec3A::ONE);
    let ks = match m.specular {
        Some(ks) => checked_rgb(ks, &what("Ks"))?.min(Vec3A::ONE),
        None => Vec3A::ZERO,
    };
    let scalar = |key: &str| -> Result<Option<f32>, SceneError> {
        match m.unknown_param.get(key) {
            None => Ok(None),
            Some(v) => match v.trim().parse::<f32>() {
                Ok(x) if x.is_finite() && (0.0..=1.0).contains(&x) => Ok(Some(x)),
                _ => Err(SceneError(format!(
                    "{} is '{v}': expected a number in [0, 1]",
                    what(key)
                ))),
            },
        }
    };
    match m.illumination_model {
        Some(3) | Some(5) => {
            let tint = if ks.max_element() > 0.0 {
                ks
            } else {
                Vec3A::ONE
            };
            return Ok(Material::Mirror { tint });
        }
        Some(4) | Some(6) | Some(7) => {
            let ior = m.optical_density.unwrap_or(1.5);
            if !(ior.is_finite() && ior > 0.0) {
                return Err(SceneError(format!(
                    "{} is {ior}: the index of refraction must be > 0",
                    what("Ni")
                )));
            }
            return Ok(Material::Dielectric { ior });
        }
        _ => {}
    }
    let (pr, pm) = (scalar("Pr")?, scalar("Pm")?);
    if pr.is_some() || pm.is_some() {
        return Ok(Material::MetallicRoughness(MetallicRoughness::new(
            kd,
            pr.unwrap_or(1.0),
            pm.unwrap_or(0.0),
        )));
    }
    if ks.max_element() > 0.0 {
        let ns = m.shininess.unwrap_or(10.0).max(0.0);
        if !ns.is_finite() {
            return Err(SceneError(format!(
                "{} is {ns}: must be finite",
                what("Ns")
            )));
        }
        let alpha = (2.0 / (ns + 2.0)).sqrt();
        return Ok(Material::MetallicRoughness(MetallicRoughness::new(
            kd,
            alpha.sqrt(),
            0.0,
        )));
    }
    let texture = match &m.diffuse_texture {
        Some(file) => {
            builder.inputs.push(dir.join(file.trim()));
            Some(builder.add_texture(
                Texture::load(&dir.join(file.trim()), &what("map_Kd")).map_err(SceneError)?,
            ))
        }
        None => None,
    };
    Ok(Material::Diffuse {
        albedo: kd,
        texture,
    })
}

/// tobj unwraps colour triples it cannot read: refuse, by file and line, any MTL colour key
/// (Ka, Kd, Ks, Ke, Kt, Tf) of the OBJ's `mtllib`s that does not hold three numbers.
/// Also warns (when `warn_missing`) about every `mtllib` that cannot be read, naming the OBJ line.
fn check_mtl_colours(
    obj: &Path,
    text: &[u8],
    ctx: &str,
    builder: &mut SceneBuilder,
    warn_missing: bool,
) -> Result<(), SceneError> {
    let text = String::from_utf8_lossy(text);
    let dir = obj.parent().unwrap_or(Path::new("."));
    for (obj_line, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() != Some("mtllib") {
            continue;
        }
        for name in words {
            let mtl = dir.join(name);
            builder.inputs.push(mtl.clone());
            let bytes = match std::fs::read(&mtl) {
                Ok(b) => b,
                Err(e) => {
                    if warn_missing {
                        builder.warnings.push(format!(
                            "{ctx}: '{}' line {}: cannot read the MTL '{}' ({e}); its faces use the default grey diffuse material",
                            obj.display(),
                            obj_line + 1,
                            mtl.display()
                        ));
                    }
                    continue;
                }
            };
            for (n, l) in String::from_utf8_lossy(&bytes).lines().enumerate() {
                let mut w = l.split_whitespace();
                if let Some(key @ ("Ka" | "Kd" | "Ks" | "Ke" | "Kt" | "Tf")) = w.next() {
                    let numbers = w.take(3).filter(|x| x.parse::<f32>().is_ok()).count();
                    if numbers != 3 {
                        return Err(SceneError(format!(
                            "{ctx}: {} line {}: {key} needs three numbers, got '{}'",
                            mtl.display(),
                            n + 1,
                            l.trim()
                        )));
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod normal_tests {
    use super::*;

    #[test]
    fn angle_weighted_normals_of_a_cube_corner_and_a_plane() {
        // Three faces of a unit cube meeting at the origin, each split into two triangles with
        // outward-facing winding: the corner's normal points along -(1, 1, 1) (outward there).
        let p = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        let positions = vec![
            p(0.0, 0.0, 0.0),
            p(1.0, 0.0, 0.0),
            p(1.0, 1.0, 0.0),
            p(0.0, 1.0, 0.0),
            p(0.0, 0.0, 1.0),
            p(1.0, 0.0, 1.0),
            p(0.0, 1.0, 1.0),
        ];
        // z = 0 face (normal -z), y = 0 face (normal -y), x = 0 face (normal -x).
        let indices = vec![0, 2, 1, 0, 3, 2, 0, 1, 5, 0, 5, 4, 0, 4, 6, 0, 6, 3];
        let n = angle_weighted_normals(&positions, &indices);
        let corner = -Vec3A::ONE.normalize();
        assert!((n[0] - corner).length() < 1e-6, "{:?}", n[0]);
        // A flat quad: every vertex gets the plane's normal.
        let quad = vec![
            p(0.0, 0.0, 0.0),
            p(1.0, 0.0, 0.0),
            p(1.0, 1.0, 0.0),
            p(0.0, 1.0, 0.0),
        ];
        for m in angle_weighted_normals(&quad, &[0, 1, 2, 0, 2, 3]) {
            assert!((m - Vec3A::Z).length() < 1e-6, "{m:?}");
        }
        // A degenerate triangle adds nothing; its lone vertex gets zero (add_mesh falls back).
        let m = angle_weighted_normals(
            &[p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(2.0, 0.0, 0.0)],
            &[0, 1, 2],
        );
        assert!(m.iter().all(|v| *v == Vec3A::ZERO));
    }
}
