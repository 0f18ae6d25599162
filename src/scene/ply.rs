//! PLY meshes (ASCII and binary, through ply-rs-bw): vertex positions, optional normals and UVs,
//! and polygon faces triangulated as fans. Reads the PLY file (gzipped or not); returns an
//! object-space mesh. Elements are read into one fixed record type (`Record`), not ply-rs's
//! map per element, which took 2 s of the Stanford dragon's 3 s load.

use super::mesh::ObjectMesh;
use glam::{DVec3, Vec2, Vec3A};
use ply_rs_bw::parser::Parser;
use ply_rs_bw::ply::{Property, PropertyAccess, PropertyAccessResult};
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

/// One PLY element, vertex or face, holding only what the mesh needs (other properties, such
/// as a scan's confidence, are ignored).
#[derive(Default)]
struct Record {
    /// Which of x, y, z, nx, ny, nz, u, v were given (bit i for value i).
    given: u8,
    values: [f64; 8],
    indices: Option<Vec<i64>>,
}

impl Record {
    fn value(&self, i: usize) -> Option<f64> {
        (self.given & (1 << i) != 0).then_some(self.values[i])
    }
}

impl PropertyAccess for Record {
    fn new() -> Self {
        Record::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let slot = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            "nx" => 3,
            "ny" => 4,
            "nz" => 5,
            "u" | "s" | "texture_u" => 6,
            "v" | "t" | "texture_v" => 7,
            "vertex_indices" | "vertex_index" => {
                self.indices = index_list(&property);
                return PropertyAccessResult::Set;
            }
            _ => return PropertyAccessResult::Ignored,
        };
        if let Some(x) = scalar(&property) {
            self.values[slot] = x;
            self.given |= 1 << slot;
        }
        PropertyAccessResult::Set
    }
}

/// Loads `path`; `what` names the referring element in errors.
pub fn load_ply(path: &Path, what: &str) -> Result<ObjectMesh, String> {
    super::mesh::say_when_large(path, what);
    let bytes = super::mesh::read_mesh_file(path)
        .map_err(|e| format!("{what}: cannot read mesh '{}': {e}", path.display()))?;
    let mut reader = bytes.as_slice();
    let parser = Parser::<Record>::new();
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
    let mut mesh = ObjectMesh {
        positions: Vec::with_capacity(vertices.len()),
        ..ObjectMesh::default()
    };
    for (i, v) in vertices.iter().enumerate() {
        match (v.value(0), v.value(1), v.value(2)) {
            (Some(x), Some(y), Some(z)) => mesh.positions.push(DVec3::new(x, y, z)),
            _ => return Err(bad(format!("vertex {i} lacks a numeric x, y or z"))),
        }
    }
    let first = vertices.first();
    if first.is_some_and(|v| v.value(3).is_some()) {
        mesh.normals = vertices
            .iter()
            .map(|v| {
                Some(Vec3A::new(
                    v.value(3)? as f32,
                    v.value(4)? as f32,
                    v.value(5)? as f32,
                ))
            })
            .collect();
    }
    if first.is_some_and(|v| v.value(6).is_some()) {
        mesh.uvs = vertices
            .iter()
            .map(|v| Some(Vec2::new(v.value(6)? as f32, v.value(7)? as f32)))
            .collect();
    }
    let n = mesh.positions.len() as i64;
    let faces = ply.payload.get("face").map(|v| v.as_slice()).unwrap_or(&[]);
    mesh.indices.reserve(faces.len() * 3);
    for (fi, f) in faces.iter().enumerate() {
        let list = f
            .indices
            .as_ref()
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
