//! PLY meshes (ASCII and binary, through ply-rs-bw): vertex positions, optional normals and UVs,
//! and polygon faces triangulated as fans. Reads the PLY file (gzipped or not); returns an
//! object-space mesh.

use super::mesh::ObjectMesh;
use glam::{DVec3, Vec2, Vec3A};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{DefaultElement, Property};
use std::path::Path;

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

fn index_list(p: &Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUChar(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUShort(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListInt(v) => v.iter().map(|&x| x as i64).collect(),
        Property::ListUInt(v) => v.iter().map(|&x| x as i64).collect(),
        _ => return None,
    })
}

/// The PLY reader's message without its parser internals: "Line 3: Couldn't parse line.
/// String: '...' Error: ParseError { ... }" becomes "Line 3: couldn't parse 'element vertex x'".
fn plain(message: &str) -> String {
    let mut lines = message.split('\n');
    let head = lines
        .next()
        .unwrap_or("")
        .trim()
        .trim_end_matches('.')
        .to_string();
    let rest: Vec<&str> = lines.collect();
    let rest = rest.join("\n");
    let mut out = head
        .replacen("Line ", "line ", 1)
        .replace("Couldn't", "couldn't");
    if let Some(s) = rest.split("String: '").nth(1) {
        let text = s.split('\'').next().unwrap_or("").trim();
        out += &format!(": '{text}'");
    }
    if let Some(e) = rest.split("Error: ").nth(1) {
        let e = e.lines().next().unwrap_or("").trim().trim_end_matches('.');
        if !e.starts_with("ParseError") && !e.is_empty() {
            out += &format!(" ({e})");
        }
    }
    out
}

/// Loads `path`; `what` names the referring element in errors.
pub fn load_ply(path: &Path, what: &str) -> Result<ObjectMesh, String> {
    super::mesh::say_when_large(path, what);
    let bytes = super::mesh::read_mesh_file(path)
        .map_err(|e| format!("{what}: cannot read mesh '{}': {e}", path.display()))?;
    let mut reader = bytes.as_slice();
    let parser = Parser::<DefaultElement>::new();
    let ply = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        parser.read_ply(&mut reader)
    }))
    .map_err(|_| {
        format!(
            "{what}: mesh '{}' is malformed (the PLY reader gave up on it)",
            path.display()
        )
    })?
    .map_err(|e| {
        format!(
            "{what}: cannot read PLY '{}': {}",
            path.display(),
            plain(&e.to_string())
        )
    })?;
    let bad = |m: String| format!("{what}: PLY '{}': {m}", path.display());
    let vertices = ply
        .payload
        .get("vertex")
        .ok_or_else(|| bad("no 'vertex' element".into()))?;
    let get = |v: &DefaultElement, k: &str| v.get(k).and_then(scalar);
    let mut mesh = ObjectMesh::default();
    for (i, v) in vertices.iter().enumerate() {
        match (get(v, "x"), get(v, "y"), get(v, "z")) {
            (Some(x), Some(y), Some(z)) => mesh.positions.push(DVec3::new(x, y, z)),
            _ => return Err(bad(format!("vertex {i} lacks a numeric x, y or z"))),
        }
    }
    let first = vertices.first();
    if first.is_some_and(|v| get(v, "nx").is_some()) {
        mesh.normals = vertices
            .iter()
            .map(|v| {
                Some(Vec3A::new(
                    get(v, "nx")? as f32,
                    get(v, "ny")? as f32,
                    get(v, "nz")? as f32,
                ))
            })
            .collect();
    }
    let uv_keys = [("u", "v"), ("s", "t"), ("texture_u", "texture_v")];
    if let Some((ku, kv)) = uv_keys
        .iter()
        .find(|(u, _)| first.is_some_and(|v| get(v, u).is_some()))
    {
        mesh.uvs = vertices
            .iter()
            .map(|v| Some(Vec2::new(get(v, ku)? as f32, get(v, kv)? as f32)))
            .collect();
    }
    let n = mesh.positions.len() as i64;
    for (fi, f) in ply
        .payload
        .get("face")
        .map(|v| v.as_slice())
        .unwrap_or(&[])
        .iter()
        .enumerate()
    {
        let list = f
            .get("vertex_indices")
            .or_else(|| f.get("vertex_index"))
            .and_then(index_list)
            .ok_or_else(|| bad(format!("face {fi} has no integer list 'vertex_indices'")))?;
        if list.len() < 3 {
            return Err(bad(format!("face {fi} has {} vertices (< 3)", list.len())));
        }
        if let Some(&i) = list.iter().find(|&&i| i < 0 || i >= n) {
            return Err(bad(format!(
                "face {fi} refers to vertex {i}, but the mesh has {n} vertices"
            )));
        }
        for k in 1..list.len() - 1 {
            mesh.indices
                .extend([list[0] as u32, list[k] as u32, list[k + 1] as u32]);
        }
    }
    if mesh.indices.is_empty() {
        return Err(bad("no faces".into()));
    }
    Ok(mesh)
}
