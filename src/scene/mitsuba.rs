//! Mitsuba 3 XML scenes: the subset that published benchmark scenes use (scenes/README.md has the
//! table). Reads the XML file, its includes, meshes (OBJ, PLY), textures and environment maps;
//! writes a `SceneBuilder` and the render settings. Every message names the file, the line and the
//! element; whatever lies outside the subset is a warning when ignoring it leaves the image as
//! Mitsuba would render it, and an error otherwise.

use super::environment::{EnvFilter, EnvMap, RowLayout};
use crate::lights::DeltaLightDesc;
use super::file::{apply_overrides, depth_from, radiance, reflectance, Overrides};
use super::mesh::{add_placed_mesh, load_obj, load_placed_ply, ObjOptions, ObjectMesh, Placement};
use super::{
    CameraDesc, Emission, Environment, LineIndex, RenderSettings, Scene, SceneBuilder, SceneError,
};
use crate::materials::{texture::Texture, Material, MetallicRoughness};
use glam::{DMat3, DMat4, DVec3, Mat3A, Vec3A};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::rc::Rc;

type Result<T> = std::result::Result<T, SceneError>;

/// Deepest element nesting accepted (published scenes nest fewer than ten levels); deeper trees
/// are refused rather than recursed into.
pub const MAX_XML_DEPTH: u32 = 256;

/// One XML element with its origin, owned so that included files can be spliced in. Children are
/// shared (`Rc`): an id lookup or a ref hands out the element without copying its subtree.
#[derive(Clone, Debug)]
struct Elem {
    tag: String,
    attrs: Vec<(String, String)>,
    children: Vec<Rc<Elem>>,
    file: Rc<str>,
    line: u32,
}

impl Elem {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| a == k)
            .map(|(_, v)| v.as_str())
    }

    /// `file (line n) <tag type="t" name="n" id="i">` for messages.
    fn at(&self) -> String {
        let mut s = format!("{} (line {}): <{}", self.file, self.line, self.tag);
        for k in ["type", "name", "id"] {
            if let Some(v) = self.attr(k) {
                s.push_str(&format!(" {k}=\"{v}\""));
            }
        }
        s.push('>');
        s
    }

    fn err<T>(&self, msg: impl std::fmt::Display) -> Result<T> {
        Err(SceneError(format!("{}: {msg}", self.at())))
    }

    fn required(&self, k: &str) -> Result<&str> {
        match self.attr(k) {
            Some(v) => Ok(v),
            None => self.err(format!("missing attribute '{k}'")),
        }
    }
}

fn convert(node: roxmltree::Node, lines: &LineIndex, file: &Rc<str>, depth: u32) -> Result<Elem> {
    let line = lines.line(node.range().start);
    if depth > MAX_XML_DEPTH {
        return Err(SceneError(format!(
            "{file} (line {line}): <{}>: elements nest deeper than {MAX_XML_DEPTH} levels",
            node.tag_name().name()
        )));
    }
    let mut children = Vec::new();
    for c in node.children().filter(|c| c.is_element()) {
        children.push(Rc::new(convert(c, lines, file, depth + 1)?));
    }
    Ok(Elem {
        tag: node.tag_name().name().to_string(),
        attrs: node
            .attributes()
            .map(|a| (a.name().to_string(), a.value().to_string()))
            .collect(),
        children,
        file: file.clone(),
        line,
    })
}

/// Parses `path` and splices `<include>`d files into it (relative to the including file);
/// records every file read in `inputs`. `stack` holds the files whose includes are being read.
fn read_tree(path: &Path, stack: &[PathBuf], inputs: &mut Vec<PathBuf>) -> Result<Elem> {
    let depth = stack.len();
    let name: Rc<str> = path.display().to_string().into();
    inputs.push(path.to_path_buf());
    if path.exists() && !path.is_file() {
        return Err(SceneError(format!(
            "{name}: not a regular file (a folder, device or pipe)"
        )));
    }
    let text = std::fs::read_to_string(path)
        .map_err(|e| SceneError(format!("{name}: cannot read the scene file: {e}")))?;
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        nodes_limit: 1 << 24,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(&text, options)
        .map_err(|e| SceneError(format!("{name}: malformed XML: {e}")))?;
    let mut root = convert(doc.root_element(), &LineIndex::new(&text), &name, 0)?;
    if root.tag != "scene" {
        return root.err("the root element must be <scene>");
    }
    match root.attr("version") {
        Some(v) if v.starts_with("3.") => {}
        Some(v) => {
            return root.err(format!(
                "version \"{v}\" is not supported: wavepath reads Mitsuba 3 (version 3.x) scenes"
            ))
        }
        None => {
            return root.err("missing attribute 'version' (Mitsuba 3 scenes say version=\"3.x\")")
        }
    }
    let base = path.parent().unwrap_or(Path::new("."));
    let mut children = Vec::with_capacity(root.children.len());
    for c in std::mem::take(&mut root.children) {
        if c.tag == "include" {
            if depth >= 16 {
                return c.err("includes nest deeper than 16 (a cycle?)");
            }
            let f = c.required("filename")?;
            let target = base.join(f);
            if stack
                .iter()
                .chain([&path.to_path_buf()])
                .any(|p| same_file(p, &target))
            {
                return c.err(format!(
                    "'{f}' is already being read: the includes form a cycle"
                ));
            }
            let mut inner = stack.to_vec();
            inner.push(path.to_path_buf());
            let inc = read_tree(&target, &inner, inputs)
                .map_err(|e| SceneError(format!("{}: {}", c.at(), e.0)))?;
            children.extend(inc.children);
        } else {
            children.push(c);
        }
    }
    root.children = children;
    Ok(root)
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// `<default>` values by name, for `$name` substitution.
struct Defaults {
    values: HashMap<String, String>,
    longest: usize,
}

impl Defaults {
    fn new(params: &[(String, String)]) -> Defaults {
        Defaults {
            values: params.iter().cloned().collect(),
            longest: params.iter().map(|(k, _)| k.len()).max().unwrap_or(0),
        }
    }

    /// `text` with each `$name` replaced by the longest defined name that follows the `$` (one
    /// pass, so the work is linear in the text, whatever the number of defaults).
    fn apply(&self, text: &str) -> String {
        let mut out = String::with_capacity(text.len());
        let mut rest = text;
        while let Some(i) = rest.find('$') {
            out.push_str(&rest[..i]);
            let after = &rest[i + 1..];
            let found = (1..=self.longest.min(after.len()))
                .rev()
                .filter(|&n| after.is_char_boundary(n))
                .find_map(|n| self.values.get(&after[..n]).map(|v| (n, v)));
            match found {
                Some((n, v)) => {
                    out.push_str(v);
                    rest = &after[n..];
                }
                None => {
                    out.push('$');
                    rest = after;
                }
            }
        }
        out.push_str(rest);
        out
    }
}

/// Replaces `$name` in every attribute by the `<default>` values (longest names first).
fn substitute(e: &mut Elem, params: &Defaults) -> Result<()> {
    for (_, v) in e.attrs.iter_mut() {
        if v.contains('$') {
            *v = params.apply(v);
        }
    }
    if let Some((k, v)) = e.attrs.iter().find(|(_, v)| v.contains('$')) {
        return e.err(format!(
            "attribute {k}=\"{v}\" names a parameter that no <default> defines"
        ));
    }
    for c in &mut e.children {
        substitute(Rc::make_mut(c), params)?;
    }
    Ok(())
}

fn numbers(e: &Elem, s: &str) -> Result<Vec<f64>> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or(()))
        .collect::<std::result::Result<Vec<f64>, ()>>()
        .or_else(|_| e.err(format!("'{s}' is not a list of finite numbers")))
}

fn number(e: &Elem, k: &str) -> Result<f64> {
    let v = numbers(e, e.required(k)?)?;
    match v.as_slice() {
        [x] => Ok(*x),
        _ => e.err(format!("{k} must be one number")),
    }
}

/// A 3-vector from `value="x y z"` or attributes x, y, z (missing ones are `default`).
fn vector3(e: &Elem, default: f64) -> Result<DVec3> {
    if let Some(v) = e.attr("value") {
        let n = numbers(e, v)?;
        return match n.as_slice() {
            [x] => Ok(DVec3::splat(*x)),
            [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
            _ => e.err("value must be one or three numbers"),
        };
    }
    let c = |k| e.attr(k).map(|_| number(e, k)).unwrap_or(Ok(default));
    Ok(DVec3::new(c("x")?, c("y")?, c("z")?))
}

fn point_attr(e: &Elem, k: &str) -> Result<DVec3> {
    match numbers(e, e.required(k)?)?.as_slice() {
        [x, y, z] => Ok(DVec3::new(*x, *y, *z)),
        _ => e.err(format!("{k} must be three numbers")),
    }
}

/// Mitsuba's look-at frame: columns (left, up, dir, origin), left = up x dir.
pub fn look_at(origin: DVec3, target: DVec3, up: DVec3) -> Option<DMat4> {
    let dir = (target - origin).normalize_or_zero();
    let left = up.cross(dir).normalize_or_zero();
    if dir == DVec3::ZERO || left == DVec3::ZERO {
        return None;
    }
    let new_up = dir.cross(left);
    Some(DMat4::from_cols(
        left.extend(0.0),
        new_up.extend(0.0),
        dir.extend(0.0),
        origin.extend(1.0),
    ))
}

/// A `<transform>`: each operation is applied after the ones before it (M = op * M).
fn transform(e: &Elem) -> Result<DMat4> {
    let mut m = DMat4::IDENTITY;
    for op in &e.children {
        let t = match op.tag.as_str() {
            "translate" => DMat4::from_translation(vector3(op, 0.0)?),
            "scale" => {
                let s = vector3(op, 1.0)?;
                if s.x * s.y * s.z == 0.0 {
                    return op.err("scale must not be zero");
                }
                DMat4::from_scale(s)
            }
            "rotate" => {
                let axis = match op.attr("axis") {
                    Some(_) => point_attr(op, "axis")?,
                    None => vector3(op, 0.0)?,
                };
                if axis.length() == 0.0 {
                    return op.err("rotation axis is zero");
                }
                DMat4::from_axis_angle(axis.normalize(), number(op, "angle")?.to_radians())
            }
            "matrix" => {
                let v = numbers(op, op.required("value")?)?;
                match v.len() {
                    16 => DMat4::from_cols_slice(&v).transpose(),
                    9 => DMat4::from_mat3(DMat3::from_cols_slice(&v).transpose()),
                    n => return op.err(format!("matrix needs 16 (or 9) numbers, got {n}")),
                }
            }
            "lookat" => {
                let up = match op.attr("up") {
                    Some(_) => point_attr(op, "up")?,
                    None => DVec3::Y,
                };
                look_at(point_attr(op, "origin")?, point_attr(op, "target")?, up).ok_or_else(
                    || {
                        SceneError(format!(
                            "{}: origin equals target, or up is parallel to the view",
                            op.at()
                        ))
                    },
                )?
            }
            other => return op.err(format!("unknown transform operation <{other}>")),
        };
        m = t * m;
    }
    if !m.is_finite() || m.determinant().abs() < 1e-300 {
        return e.err("the transform is not finite and invertible");
    }
    Ok(m)
}

#[derive(Clone, Debug)]
enum Value {
    Number(f64),
    Bool(bool),
    Str(String),
    Rgb(DVec3),
    Point(DVec3),
    Transform(DMat4),
}

/// An object's named parameters; the ones no one asked for are reported when it is done.
struct Params<'a> {
    owner: &'a Elem,
    values: BTreeMap<String, (Value, &'a Elem)>,
    /// Named child objects (textures and texture refs).
    objects: BTreeMap<String, &'a Rc<Elem>>,
    /// Unnamed child objects (bsdf, emitter, film, sampler, rfilter, ref).
    nested: Vec<&'a Rc<Elem>>,
    used: HashSet<String>,
}

impl<'a> Params<'a> {
    fn new(owner: &'a Elem) -> Result<Params<'a>> {
        let mut p = Params {
            owner,
            values: BTreeMap::new(),
            objects: BTreeMap::new(),
            nested: Vec::new(),
            used: HashSet::new(),
        };
        for c in &owner.children {
            let name = c.attr("name").map(str::to_string);
            let value = match c.tag.as_str() {
                "float" | "integer" => Value::Number(number(c, "value")?),
                "boolean" => match c.required("value")? {
                    "true" => Value::Bool(true),
                    "false" => Value::Bool(false),
                    v => return c.err(format!("boolean value must be true or false, got '{v}'")),
                },
                "string" => Value::Str(c.required("value")?.to_string()),
                "rgb" => Value::Rgb(vector3(c, 0.0)?),
                "spectrum" => {
                    let v = c.required("value")?;
                    if v.contains(':') {
                        return c.err(
                            "spectra given as wavelength:value pairs are not supported \
                            (wavepath renders RGB); use <rgb> or one number",
                        );
                    }
                    match numbers(c, v)?.as_slice() {
                        [x] => Value::Rgb(DVec3::splat(*x)),
                        _ => return c.err("a spectrum must be one number (a constant)"),
                    }
                }
                "point" | "vector" => Value::Point(vector3(c, 0.0)?),
                "transform" => Value::Transform(transform(c)?),
                "texture" | "ref" if name.is_some() => {
                    p.objects.insert(name.unwrap(), c);
                    continue;
                }
                _ => {
                    p.nested.push(c);
                    continue;
                }
            };
            match name {
                Some(n) => {
                    p.values.insert(n, (value, c));
                }
                None => return c.err("a parameter needs a 'name'"),
            }
        }
        Ok(p)
    }

    fn take(&mut self, k: &str) -> Option<(Value, &'a Elem)> {
        self.used.insert(k.to_string());
        self.values.get(k).cloned()
    }

    fn number(&mut self, k: &str, default: f64) -> Result<f64> {
        match self.take(k) {
            None => Ok(default),
            Some((Value::Number(x), _)) => Ok(x),
            Some((_, e)) => e.err(format!("{k} must be a number")),
        }
    }

    fn opt_number(&mut self, k: &str) -> Result<Option<f64>> {
        if self.values.contains_key(k) {
            self.number(k, 0.0).map(Some)
        } else {
            self.used.insert(k.to_string());
            Ok(None)
        }
    }

    fn boolean(&mut self, k: &str, default: bool) -> Result<bool> {
        match self.take(k) {
            None => Ok(default),
            Some((Value::Bool(b), _)) => Ok(b),
            Some((_, e)) => e.err(format!("{k} must be a boolean")),
        }
    }

    fn string(&mut self, k: &str) -> Result<Option<String>> {
        match self.take(k) {
            None => Ok(None),
            Some((Value::Str(s), _)) => Ok(Some(s)),
            Some((_, e)) => e.err(format!("{k} must be a string")),
        }
    }

    /// An RGB colour (from rgb, spectrum or a float).
    fn rgb(&mut self, k: &str) -> Result<Option<(DVec3, &'a Elem)>> {
        match self.take(k) {
            None => Ok(None),
            Some((Value::Rgb(c), e)) => Ok(Some((c, e))),
            Some((Value::Number(x), e)) => Ok(Some((DVec3::splat(x), e))),
            Some((_, e)) => e.err(format!(
                "{k} must be a colour (<rgb>, <spectrum> or <float>)"
            )),
        }
    }

    fn transform(&mut self, k: &str) -> Result<DMat4> {
        match self.take(k) {
            None => Ok(DMat4::IDENTITY),
            Some((Value::Transform(m), _)) => Ok(m),
            Some((_, e)) => e.err(format!("{k} must be a <transform>")),
        }
    }

    fn point(&mut self, k: &str) -> Result<Option<DVec3>> {
        match self.take(k) {
            None => Ok(None),
            Some((Value::Point(v), _)) => Ok(Some(v)),
            Some((_, e)) => e.err(format!("{k} must be a <point> or <vector>")),
        }
    }

    fn object(&mut self, k: &str) -> Option<&'a Rc<Elem>> {
        self.used.insert(k.to_string());
        self.objects.get(k).copied()
    }

    /// Parameters the importer does not read: one warning each (they do not change the image,
    /// or the caller would have refused them).
    fn finish(self, warnings: &mut Vec<String>) {
        for (k, (_, e)) in &self.values {
            if !self.used.contains(k) {
                warnings.push(format!(
                    "{}: parameter '{k}' of {} is not supported and was ignored",
                    e.at(),
                    self.owner.at()
                ));
            }
        }
        for (k, e) in &self.objects {
            if !self.used.contains(k) {
                warnings.push(format!(
                    "{}: '{k}' is not supported and was ignored",
                    e.at()
                ));
            }
        }
    }
}

/// RGB complex index of refraction (eta, k) of Mitsuba's conductor presets, at about 650, 550
/// and 450 nm (from the same measured data Mitsuba tabulates).
const CONDUCTORS: &[(&str, [f64; 3], [f64; 3])] = &[
    ("Ag", [0.155, 0.117, 0.138], [4.283, 3.362, 2.378]),
    ("Al", [1.657, 0.880, 0.521], [9.224, 6.270, 4.837]),
    ("Au", [0.143, 0.374, 1.442], [3.983, 2.386, 1.603]),
    ("Cu", [0.200, 0.924, 1.102], [3.912, 2.452, 2.142]),
    ("Cr", [3.180, 3.180, 2.010], [3.300, 3.330, 3.040]),
    ("Hg", [2.390, 1.740, 1.170], [5.470, 4.660, 3.800]),
    ("Ni", [2.030, 1.850, 1.690], [3.830, 3.420, 3.010]),
    ("Pt", [2.380, 2.070, 1.800], [4.260, 3.710, 3.130]),
    ("W", [3.580, 3.490, 3.300], [2.800, 2.700, 2.500]),
];

/// Mitsuba's named indices of refraction.
const IORS: &[(&str, f64)] = &[
    ("vacuum", 1.0),
    ("helium", 1.000036),
    ("hydrogen", 1.000132),
    ("air", 1.000277),
    ("carbon dioxide", 1.00045),
    ("water", 1.3330),
    ("acetone", 1.36),
    ("ethanol", 1.361),
    ("carbon tetrachloride", 1.461),
    ("glycerol", 1.4729),
    ("benzene", 1.501),
    ("silicone oil", 1.52045),
    ("bromine", 1.661),
    ("water ice", 1.31),
    ("fused quartz", 1.458),
    ("pyrex", 1.470),
    ("acrylic glass", 1.49),
    ("polypropylene", 1.49),
    ("bk7", 1.5046),
    ("sodium chloride", 1.544),
    ("amber", 1.55),
    ("pet", 1.5750),
    ("diamond", 2.419),
];

/// Normal-incidence reflectance of a conductor with complex index eta + i k.
fn conductor_f0(eta: DVec3, k: DVec3) -> DVec3 {
    let f = |n: f64, k: f64| ((n - 1.0).powi(2) + k * k) / ((n + 1.0).powi(2) + k * k);
    DVec3::new(f(eta.x, k.x), f(eta.y, k.y), f(eta.z, k.z))
}

/// Hemispherical average of the dielectric Fresnel reflectance seen from inside a medium of
/// relative index `eta` (> 1), total internal reflection included (Mitsuba's fdr_int).
fn internal_diffuse_fresnel(eta: f64) -> f64 {
    let steps = 4096;
    let mut sum = 0.0;
    for i in 0..steps {
        let mu = (i as f64 + 0.5) / steps as f64;
        sum += crate::materials::specular::fresnel_dielectric(mu as f32, 1.0 / eta as f32) as f64
            * 2.0
            * mu;
    }
    sum / steps as f64
}

struct Importer {
    base: PathBuf,
    ids: HashMap<String, Rc<Elem>>,
    /// Ids of the BSDFs being converted (a ref back to one of them is a cycle).
    in_progress: Vec<String>,
    materials: HashMap<String, u32>,
    builder: SceneBuilder,
    overrides: Overrides,
    warned: HashSet<String>,
}

impl Importer {
    fn warn(&mut self, msg: String) {
        if self.warned.insert(msg.clone()) {
            self.builder.warnings.push(msg);
        }
    }

    fn resolve(&self, r: &Rc<Elem>) -> Result<Rc<Elem>> {
        if r.tag != "ref" {
            return Ok(r.clone());
        }
        let id = r.required("id")?;
        self.ids.get(id).cloned().ok_or_else(|| {
            SceneError(format!(
                "{}: unknown id '{id}' (no element has id=\"{id}\")",
                r.at()
            ))
        })
    }

    fn colour(&self, c: DVec3, e: &Elem, what: &str) -> Result<Vec3A> {
        radiance(c.to_array(), &format!("{}: {what}", e.at()))
    }

    fn reflectance(&self, c: DVec3, e: &Elem, what: &str) -> Result<Vec3A> {
        reflectance(c.to_array(), &format!("{}: {what}", e.at()))
    }

    fn ior(&self, p: &mut Params, k: &str, default: f64) -> Result<f64> {
        match p.take(k) {
            None => Ok(default),
            Some((Value::Number(x), e)) => {
                if x.is_finite() && x > 0.0 {
                    Ok(x)
                } else {
                    e.err(format!("{k} must be > 0"))
                }
            }
            Some((Value::Str(s), e)) => IORS
                .iter()
                .find(|(n, _)| n.eq_ignore_ascii_case(&s))
                .map(|(_, x)| *x)
                .ok_or_else(|| {
                    SceneError(format!(
                        "{}: unknown material '{s}' (known: {})",
                        e.at(),
                        IORS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                    ))
                }),
            Some((_, e)) => e.err(format!("{k} must be a number or a material name")),
        }
    }

    /// Microfacet roughness: alpha (or the mean of alpha_u, alpha_v), and the distribution.
    fn alpha(&mut self, p: &mut Params, e: &Elem) -> Result<f64> {
        let dist = p
            .string("distribution")?
            .unwrap_or_else(|| "beckmann".into());
        match dist.as_str() {
            "ggx" => {}
            "beckmann" => self.warn(format!(
                "{}: the Beckmann distribution is rendered as GGX with the \
                    same alpha (wavepath has GGX only); highlights get longer \
                    tails",
                e.at()
            )),
            d => return e.err(format!("unknown microfacet distribution '{d}'")),
        }
        p.boolean("sample_visible", true)?;
        let alpha = match (p.opt_number("alpha_u")?, p.opt_number("alpha_v")?) {
            (Some(u), Some(v)) => {
                if (u - v).abs() > 1e-6 * u.max(v) {
                    self.warn(format!(
                        "{}: anisotropic roughness (alpha_u {u}, alpha_v {v}) is \
                        rendered isotropic with alpha = sqrt(alpha_u alpha_v)",
                        e.at()
                    ));
                }
                (u * v).sqrt()
            }
            (None, None) => p.number("alpha", 0.1)?,
            _ => return e.err("alpha_u and alpha_v come together"),
        };
        if !(alpha.is_finite() && alpha >= 0.0) {
            return e.err(format!("alpha must be >= 0, got {alpha}"));
        }
        if alpha > 1.0 {
            self.warn(format!(
                "{}: alpha {alpha} > 1 is clamped to 1 (wavepath's roughness range)",
                e.at()
            ));
        }
        Ok(alpha.min(1.0))
    }

    /// Conductor F0 from `material`, or `eta` / `k`, times `specular_reflectance`.
    fn conductor(&mut self, p: &mut Params, e: &Elem) -> Result<Vec3A> {
        let preset = p.string("material")?;
        let eta = p.rgb("eta")?;
        let k = p.rgb("k")?;
        let f0 = match (eta, k) {
            (Some((eta, _)), Some((k, _))) => conductor_f0(eta, k),
            (None, None) => match preset.as_deref().unwrap_or("none") {
                "none" => DVec3::ONE,
                name => match CONDUCTORS.iter().find(|(n, ..)| *n == name) {
                    Some((_, eta, k)) => conductor_f0(DVec3::from(*eta), DVec3::from(*k)),
                    None => {
                        return e.err(format!(
                            "unknown conductor material '{name}' (known: none, {})",
                            CONDUCTORS
                                .iter()
                                .map(|c| c.0)
                                .collect::<Vec<_>>()
                                .join(", ")
                        ))
                    }
                },
            },
            _ => return e.err("eta and k come together"),
        };
        let spec = p.rgb("specular_reflectance")?.map_or(DVec3::ONE, |c| c.0);
        self.reflectance(f0 * spec, e, "conductor reflectance")
    }

    fn bsdf(&mut self, r: &Rc<Elem>) -> Result<u32> {
        let e = self.resolve(r)?;
        if e.tag != "bsdf" {
            return e.err("expected a <bsdf>");
        }
        if let Some(id) = e.attr("id") {
            if let Some(&m) = self.materials.get(id) {
                return Ok(m);
            }
            if self.in_progress.iter().any(|p| p == id) {
                let chain = self.in_progress.join(" -> ");
                return r.err(format!(
                    "reference cycle: bsdf '{id}' contains itself ({chain} -> {id})"
                ));
            }
            self.in_progress.push(id.to_string());
        }
        let m = self.bsdf_uncached(&e);
        if e.attr("id").is_some() {
            self.in_progress.pop();
        }
        let m = m?;
        if let Some(id) = e.attr("id") {
            self.materials.insert(id.to_string(), m);
        }
        Ok(m)
    }

    fn bsdf_uncached(&mut self, e: &Elem) -> Result<u32> {
        let ty = e.required("type")?;
        let mut p = Params::new(e)?;
        let material = match ty {
            "twosided" => {
                let m = match p.nested.as_slice() {
                    [one] => self.bsdf(one)?,
                    _ => {
                        return e.err(
                            "twosided with a different BSDF per side is not supported (it \
                        needs exactly one nested <bsdf>)",
                        )
                    }
                };
                p.finish(&mut self.builder.warnings);
                return Ok(m);
            }
            "diffuse" => {
                let texture = match p.object("reflectance") {
                    Some(t) => Some(self.texture(t)?),
                    None => None,
                };
                let albedo = match p.rgb("reflectance")? {
                    Some((c, ce)) => self.reflectance(c, ce, "reflectance")?,
                    None => Vec3A::splat(0.5),
                };
                Material::Diffuse { albedo, texture }
            }
            "conductor" => Material::Mirror {
                tint: self.conductor(&mut p, e)?,
            },
            "roughconductor" => {
                let alpha = self.alpha(&mut p, e)?;
                Material::MetallicRoughness(MetallicRoughness {
                    albedo: self.conductor(&mut p, e)?,
                    roughness: alpha.sqrt() as f32,
                    metalness: 1.0,
                })
            }
            "plastic" | "roughplastic" => {
                let alpha = if ty == "plastic" {
                    0.0
                } else {
                    self.alpha(&mut p, e)?
                };
                let eta =
                    self.ior(&mut p, "int_ior", 1.49)? / self.ior(&mut p, "ext_ior", 1.000277)?;
                if !(1.4..=1.6).contains(&eta) {
                    return e.err(format!(
                        "relative index {eta:.3}: wavepath's coating has F0 = 0.04 \
                        (index 1.5); only indices in [1.4, 1.6] map faithfully"
                    ));
                }
                if p.boolean("nonlinear", false)? {
                    return e.err("nonlinear = true is not supported");
                }
                if let Some((s, se)) = p.rgb("specular_reflectance")? {
                    if (s - DVec3::ONE).abs().max_element() > 1e-6 {
                        return se.err("specular_reflectance other than 1 is not supported");
                    }
                }
                let rho = match p.rgb("diffuse_reflectance")? {
                    Some((c, ce)) => self.reflectance(c, ce, "diffuse_reflectance")?,
                    None => Vec3A::splat(0.5),
                };
                // Mitsuba's coated diffuse: rho / (1 - fdr_int) / eta^2 behind the two Fresnel
                // transmissions; wavepath's diffuse lobe has the transmissions, so the albedo
                // carries the rest.
                let gain = 1.0 / ((1.0 - internal_diffuse_fresnel(eta)) * eta * eta);
                let albedo = rho * gain as f32;
                if albedo.max_element() > 1.0 {
                    self.warn(format!(
                        "{}: diffuse_reflectance {rho} needs an albedo of {albedo} \
                        behind the coating; clamped to 1",
                        e.at()
                    ));
                }
                Material::MetallicRoughness(MetallicRoughness {
                    albedo: albedo.min(Vec3A::ONE),
                    roughness: alpha.sqrt() as f32,
                    metalness: 0.0,
                })
            }
            "dielectric" | "thindielectric" | "roughdielectric" => {
                let eta =
                    self.ior(&mut p, "int_ior", 1.5046)? / self.ior(&mut p, "ext_ior", 1.000277)?;
                for k in ["specular_reflectance", "specular_transmittance"] {
                    if let Some((s, se)) = p.rgb(k)? {
                        if (s - DVec3::ONE).abs().max_element() > 1e-6 {
                            return se.err(format!("{k} other than 1 is not supported"));
                        }
                    }
                }
                if !(eta < 100.0) {
                    return e.err(format!("relative index {eta} must be < 100"));
                }
                if ty == "roughdielectric" {
                    let alpha = self.alpha(&mut p, e)?;
                    Material::RoughDielectric {
                        ior: eta as f32,
                        roughness: alpha.sqrt() as f32,
                    }
                } else if ty == "thindielectric" {
                    if !(eta >= 1.0) {
                        return e.err(format!(
                            "a thin sheet needs int_ior >= ext_ior (relative index {eta})"
                        ));
                    }
                    Material::ThinDielectric { ior: eta as f32 }
                } else {
                    Material::Dielectric { ior: eta as f32 }
                }
            }
            other => {
                return e.err(format!(
                    "BSDF type '{other}' is not supported (supported: diffuse, \
                        twosided, conductor, roughconductor, plastic, roughplastic, \
                        dielectric, thindielectric, roughdielectric)"
                ))
            }
        };
        p.finish(&mut self.builder.warnings);
        Ok(self.builder.add_material(material))
    }

    fn texture(&mut self, t: &Rc<Elem>) -> Result<u32> {
        let t = self.resolve(t)?;
        if t.tag != "texture" || t.attr("type") != Some("bitmap") {
            return t.err("only <texture type=\"bitmap\"> is supported");
        }
        let mut p = Params::new(&t)?;
        let file = p
            .string("filename")?
            .ok_or_else(|| SceneError(format!("{}: needs a filename", t.at())))?;
        if p.boolean("raw", false)? {
            return t.err("raw = true (linear 8-bit textures) is not supported");
        }
        if let Some(f) = p.string("filter_type")? {
            if f != "bilinear" {
                self.warn(format!(
                    "{}: filter_type '{f}' is rendered bilinear",
                    t.at()
                ));
            }
        }
        if let Some(w) = p.string("wrap_mode")? {
            if w != "repeat" {
                return t.err(format!("wrap_mode '{w}' is not supported (repeat only)"));
            }
        }
        if p.transform("to_uv")? != DMat4::IDENTITY {
            return t.err("to_uv is not supported");
        }
        p.finish(&mut self.builder.warnings);
        self.builder.inputs.push(self.base.join(&file));
        let tex = Texture::load(&self.base.join(&file), &t.at()).map_err(SceneError)?;
        Ok(self.builder.add_texture(tex))
    }

    /// An area emitter (a shape's child or a ref to one).
    fn area_emitter(&mut self, e: &Rc<Elem>) -> Result<Option<Emission>> {
        let e = self.resolve(e)?;
        if e.attr("type") != Some("area") {
            return e.err("a shape's emitter must be type=\"area\"");
        }
        let mut p = Params::new(&e)?;
        if p.object("radiance").is_some() {
            return e.err("textured radiance is not supported");
        }
        let r = match p.rgb("radiance")? {
            Some((c, ce)) => self.colour(c, ce, "radiance")?,
            None => return e.err("needs a radiance"),
        };
        p.finish(&mut self.builder.warnings);
        Ok((!self.overrides.no_area_lights).then_some(Emission {
            radiance: r,
            two_sided: false,
        }))
    }

    fn shape(&mut self, e: &Elem) -> Result<()> {
        let ty = e.required("type")?;
        let mut p = Params::new(e)?;
        let ctx = e.at();
        let mut material = None;
        let mut emission = None;
        let nested: Vec<Rc<Elem>> = p.nested.iter().map(|&c| c.clone()).collect();
        for c in &nested {
            let target = self.resolve(c)?;
            match target.tag.as_str() {
                "bsdf" if material.is_none() => material = Some(self.bsdf(&target)?),
                "emitter" if emission.is_none() => emission = Some(self.area_emitter(&target)?),
                "bsdf" | "emitter" => {
                    return c.err(format!("a shape has at most one <{}>", target.tag))
                }
                other => return c.err(format!("<{other}> inside a shape is not supported")),
            }
        }
        let emission = emission.flatten();
        // Mitsuba's default BSDF: diffuse with reflectance 0.5.
        let material = match material {
            Some(m) => m,
            None => self.builder.add_material(Material::Diffuse {
                albedo: Vec3A::splat(0.5),
                texture: None,
            }),
        };
        let m = p.transform("to_world")?;
        let flip = p.boolean("flip_normals", false)?;
        let mirrored = m.determinant() < 0.0;
        match ty {
            "obj" | "ply" => {
                let file = p
                    .string("filename")?
                    .ok_or_else(|| SceneError(format!("{ctx}: needs a filename")))?;
                let place = Placement {
                    face_normals: p.boolean("face_normals", false)?,
                    flip_winding: flip,
                    ..Placement::at(m)
                };
                let path = self.base.join(&file);
                if ty == "obj" {
                    let opts = ObjOptions {
                        context: &ctx,
                        place,
                        material: Some(material),
                        emission,
                        two_sided: false,
                        no_emission: true,
                    };
                    load_obj(&mut self.builder, &path, &opts)?;
                } else {
                    load_placed_ply(&mut self.builder, &path, &ctx, &place, material, emission)?;
                }
            }
            "rectangle" => {
                // [-1, 1]^2 in the z = 0 plane; its normal is to_world's normal transform of +z,
                // which a mirroring transform turns against the edges' cross product.
                let corner = m.transform_point3(DVec3::new(-1.0, -1.0, 0.0));
                let (mut e1, mut e2) = (
                    m.transform_vector3(DVec3::new(2.0, 0.0, 0.0)),
                    m.transform_vector3(DVec3::new(0.0, 2.0, 0.0)),
                );
                if mirrored != flip {
                    std::mem::swap(&mut e1, &mut e2);
                }
                self.builder
                    .add_quad(&ctx, corner, e1, e2, material, emission)?;
            }
            "cube" => {
                // [-1, 1]^3 with outward winding on each face (vertex bits: x = 1, y = 2, z = 4).
                let faces = [
                    [0, 4, 6, 2], // -x
                    [1, 3, 7, 5], // +x
                    [0, 1, 5, 4], // -y
                    [2, 6, 7, 3], // +y
                    [0, 2, 3, 1], // -z
                    [4, 5, 7, 6], // +z
                ];
                let cube = ObjectMesh {
                    positions: (0..8)
                        .map(|i| {
                            let c = |b: i32| if i & b != 0 { 1.0 } else { -1.0 };
                            DVec3::new(c(1), c(2), c(4))
                        })
                        .collect(),
                    indices: faces
                        .iter()
                        .flat_map(|f| [f[0], f[1], f[2], f[0], f[2], f[3]])
                        .collect(),
                    ..Default::default()
                };
                let place = Placement {
                    flip_winding: flip,
                    ..Placement::at(m)
                };
                let kept =
                    add_placed_mesh(&mut self.builder, &ctx, &cube, &place, material, emission)?;
                if kept != 12 {
                    return e.err("the cube is too thin to represent");
                }
            }
            "sphere" => {
                if flip {
                    return e.err(
                        "flip_normals on a sphere (an inward-facing sphere) is not \
                        supported",
                    );
                }
                let center = match p.take("center") {
                    Some((Value::Point(c), _)) => c,
                    None => DVec3::ZERO,
                    Some((_, ce)) => return ce.err("center must be a <point>"),
                };
                let radius = p.number("radius", 1.0)?;
                let lin = DMat3::from_mat4(m);
                let s = lin.col(0).length();
                let ortho = (lin.transpose() * lin - DMat3::IDENTITY * (s * s))
                    .to_cols_array()
                    .iter()
                    .all(|x| x.abs() <= 1e-6 * s * s);
                if !ortho {
                    return e.err(
                        "a sphere's to_world must be a similarity (rotation, uniform \
                        scale, translation)",
                    );
                }
                self.builder.add_sphere(
                    &ctx,
                    m.transform_point3(center),
                    radius * s,
                    material,
                    emission,
                )?;
            }
            "disk" => {
                // The unit disk in z = 0, as a fan of 256 triangles (area within 0.01%); like the
                // rectangle, its normal is to_world's normal transform of +z.
                const SEGMENTS: usize = 256;
                let disk = ObjectMesh {
                    positions: std::iter::once(DVec3::ZERO)
                        .chain((0..SEGMENTS).map(|i| {
                            let a = i as f64 * std::f64::consts::TAU / SEGMENTS as f64;
                            DVec3::new(a.cos(), a.sin(), 0.0)
                        }))
                        .collect(),
                    indices: (0..SEGMENTS)
                        .flat_map(|i| [0, 1 + i as u32, 1 + ((i + 1) % SEGMENTS) as u32])
                        .collect(),
                    ..Default::default()
                };
                let place = Placement {
                    flip_winding: mirrored != flip,
                    ..Placement::at(m)
                };
                add_placed_mesh(&mut self.builder, &ctx, &disk, &place, material, emission)?;
            }
            other => {
                return e.err(format!(
                    "shape type '{other}' is not supported (supported: obj, ply, \
                        rectangle, cube, sphere, disk)"
                ))
            }
        }
        p.finish(&mut self.builder.warnings);
        Ok(())
    }

    /// A point, spot or directional emitter. Mitsuba places them by `to_world` (origin and +z
    /// axis) unless `position` (point) or `direction` (directional) is given.
    fn delta_light(&mut self, e: &Elem, ty: &str, mut p: Params) -> Result<()> {
        let m = p.transform("to_world")?;
        let origin = m.transform_point3(DVec3::ZERO);
        let axis = m.transform_vector3(DVec3::Z);
        let colour = |me: &Self, p: &mut Params, k: &str| -> Result<Vec3A> {
            match p.rgb(k)? {
                Some((c, ce)) => me.colour(c, ce, k),
                None => Ok(Vec3A::ONE),
            }
        };
        let desc = match ty {
            "point" => DeltaLightDesc::Point {
                position: p.point("position")?.unwrap_or(origin),
                intensity: colour(self, &mut p, "intensity")?,
            },
            "spot" => {
                let cutoff = p.number("cutoff_angle", 20.0)?;
                DeltaLightDesc::Spot {
                    position: origin,
                    axis,
                    intensity: colour(self, &mut p, "intensity")?,
                    cutoff_degrees: cutoff,
                    beam_width_degrees: p.number("beam_width", cutoff * 0.75)?,
                }
            }
            _ => DeltaLightDesc::Directional {
                direction: p.point("direction")?.unwrap_or(axis),
                irradiance: colour(self, &mut p, "irradiance")?,
            },
        };
        self.builder.add_light(desc).or_else(|msg| e.err(msg))?;
        p.finish(&mut self.builder.warnings);
        Ok(())
    }

    fn environment(&mut self, e: &Elem, have_env: &mut bool) -> Result<()> {
        let ty = e.required("type")?;
        let mut p = Params::new(e)?;
        if ty == "area" {
            if e.attr("id").is_none() {
                self.warn(format!(
                    "{}: an area emitter outside a shape lights nothing; ignored",
                    e.at()
                ));
            }
            return Ok(());
        }
        if matches!(ty, "point" | "spot" | "directional") {
            return self.delta_light(e, ty, p);
        }
        if *have_env {
            return e.err("a second environment emitter (wavepath has one environment)");
        }
        *have_env = true;
        let skip = self.overrides.no_environment;
        match ty {
            "constant" => {
                let r = match p.rgb("radiance")? {
                    Some((c, ce)) => self.colour(c, ce, "radiance")?,
                    None => Vec3A::ONE,
                };
                if !skip {
                    self.builder.set_background(r);
                }
            }
            "envmap" => {
                let file = p
                    .string("filename")?
                    .ok_or_else(|| SceneError(format!("{}: needs a filename", e.at())))?;
                let scale = p.number("scale", 1.0)?;
                if !(scale.is_finite() && scale > 0.0) {
                    return e.err(format!("scale must be > 0, got {scale}"));
                }
                let m = p.transform("to_world")?;
                let r = DMat3::from_mat4(m);
                if (r.transpose() * r - DMat3::IDENTITY)
                    .to_cols_array()
                    .iter()
                    .any(|x| x.abs() > 1e-4)
                {
                    return e.err("an envmap's to_world must be a rotation");
                }
                if !skip {
                    self.builder.inputs.push(self.base.join(&file));
                    let mut map = EnvMap::load(
                        &self.base.join(&file),
                        scale as f32,
                        0.0,
                        &e.at(),
                        &mut self.builder.warnings,
                    )
                    .map_err(SceneError)?;
                    // Mitsuba looks up (u, v) = (atan2(x, -z) / 2pi, acos(y) / pi) of the local
                    // direction; wavepath's map uses atan2(x, z): mirror z after undoing to_world.
                    let mirror = DMat3::from_diagonal(DVec3::new(1.0, 1.0, -1.0));
                    map.set_frame(Mat3A::from((mirror * r.transpose()).as_mat3()));
                    // Mitsuba 3 puts the first and last rows on the poles and interpolates.
                    map.set_lookup(EnvFilter::Bilinear, RowLayout::Poles, &e.at())
                        .map_err(SceneError)?;
                    self.builder
                        .set_environment(Environment::Map(Box::new(map)));
                }
            }
            other => {
                return e.err(format!(
                    "emitter type '{other}' is not supported (supported: area on \
                        shapes, envmap, constant, point, spot, directional)"
                ))
            }
        }
        p.finish(&mut self.builder.warnings);
        Ok(())
    }
}

/// The sensor: camera, resolution, samples per pixel and seed.
fn sensor(
    e: &Elem,
    s: &mut RenderSettings,
    warnings: &mut Vec<String>,
) -> Result<(CameraDesc, f64, String)> {
    let ty = e.required("type")?;
    if ty != "perspective" && ty != "thinlens" {
        return e.err(format!(
            "sensor type '{ty}' is not supported (perspective, thinlens)"
        ));
    }
    let mut p = Params::new(e)?;
    let mut width = 768u32;
    let mut height = 576u32;
    for c in p.nested.clone() {
        let mut q = Params::new(c)?;
        match c.tag.as_str() {
            "film" => {
                if c.attr("type") != Some("hdrfilm") {
                    return c.err("only hdrfilm is supported");
                }
                let dim = |q: &mut Params, k: &str, d: f64| -> Result<u32> {
                    let v = q.number(k, d)?;
                    if v >= 1.0 && v <= super::MAX_RESOLUTION as f64 && v.fract() == 0.0 {
                        Ok(v as u32)
                    } else {
                        c.err(format!(
                            "{k} must be a whole number in 1..={}",
                            super::MAX_RESOLUTION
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
                    match f.attr("type") {
                        Some("box") => {}
                        Some(t) if f.tag == "rfilter" => warnings.push(format!(
                            "{}: reconstruction filter '{t}' is rendered as a box filter \
                                (one uniform sample per pixel); the image is slightly \
                                sharper and its noise differs",
                            f.at()
                        )),
                        _ => return f.err("unexpected element in a film"),
                    }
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
                        "{}: sampler '{}' is replaced by wavepath's own (independent \
                            by default, --sampler sobol); the expected image is the same",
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
        ..CameraDesc::pinhole(origin, origin + forward, up, fov_y)
    };
    Ok((camera, far_clip, e.at()))
}

fn integrator(e: &Elem, s: &mut RenderSettings, warnings: &mut Vec<String>) -> Result<()> {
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
                d => depth_from(d - 1, &e.at())?,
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

/// Loads a Mitsuba 3 XML scene.
pub fn load_mitsuba(path: &Path, overrides: &Overrides) -> Result<Scene> {
    let name = path.display().to_string();
    let mut inputs = Vec::new();
    let mut root = read_tree(path, &[], &mut inputs)?;
    let mut params: Vec<(String, String)> = Vec::new();
    for d in root.children.iter().filter(|c| c.tag == "default") {
        let k = d.required("name")?.to_string();
        let v = d.required("value")?.to_string();
        if !params.iter().any(|(n, _)| *n == k) {
            params.push((k, v));
        }
    }
    params.sort_by_key(|(k, _)| std::cmp::Reverse(k.len()));
    substitute(&mut root, &Defaults::new(&params))?;

    let mut im = Importer {
        base: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
        ids: HashMap::new(),
        in_progress: Vec::new(),
        materials: HashMap::new(),
        builder: SceneBuilder::new(),
        overrides: overrides.clone(),
        warned: HashSet::new(),
    };
    fn collect_ids(e: &Elem, ids: &mut HashMap<String, Rc<Elem>>) -> Result<()> {
        for c in &e.children {
            if c.tag != "ref" {
                if let Some(id) = c.attr("id") {
                    if ids.insert(id.to_string(), c.clone()).is_some() {
                        return c.err(format!("id '{id}' is used twice"));
                    }
                }
            }
            collect_ids(c, ids)?;
        }
        Ok(())
    }
    im.builder.inputs = inputs;
    collect_ids(&root, &mut im.ids)?;

    let mut s = RenderSettings::default();
    let mut camera = None;
    let mut warnings = Vec::new();
    let mut have_env = false;
    for c in &root.children {
        match c.tag.as_str() {
            "default" => {}
            "integrator" => integrator(c, &mut s, &mut warnings)?,
            "sensor" => {
                if camera.is_some() {
                    warnings.push(format!(
                        "{}: a second sensor is ignored (wavepath renders the first)",
                        c.at()
                    ));
                } else {
                    camera = Some(sensor(c, &mut s, &mut warnings)?);
                }
            }
            // Declarations: used through refs.
            "bsdf" | "texture" => {
                if c.attr("id").is_none() {
                    warnings.push(format!(
                        "{}: has no id, so nothing can use it; ignored",
                        c.at()
                    ));
                }
            }
            "shape" => im.shape(c)?,
            "emitter" => im.environment(c, &mut have_env)?,
            "medium" | "phase" => return c.err("participating media are not supported"),
            other => warnings.push(format!(
                "{}: <{other}> is not supported and was ignored",
                c.at()
            )),
        }
    }
    let (camera, far_clip, sensor_at) =
        camera.ok_or_else(|| SceneError(format!("{name}: the scene has no <sensor>")))?;
    apply_overrides(&mut s, overrides, &name)?;
    im.builder.warnings.splice(0..0, warnings);
    let mut scene = im
        .builder
        .build(camera, s)
        .map_err(|e| SceneError(format!("{name}: {}", e.0)))?;
    // wavepath does not clip far geometry; say so where Mitsuba would.
    let o = scene.camera.origin;
    let farthest = scene
        .tri_verts
        .iter()
        .flatten()
        .map(|v| (*v - o).length())
        .chain(scene.spheres.iter().map(|(c, r)| (*c - o).length() + r))
        .fold(0.0f32, f32::max) as f64
        / scene.world_scale;
    if farthest > far_clip {
        scene.warnings.push(format!(
            "{sensor_at}: far_clip {far_clip} is nearer than the farthest \
                geometry ({farthest:.4}); wavepath does not clip, so \
                geometry Mitsuba would cut off is visible"
        ));
    }
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn elem(xml: &str) -> Elem {
        let doc = roxmltree::Document::parse(xml).unwrap();
        convert(
            doc.root_element(),
            &LineIndex::new(xml),
            &Rc::from("t.xml"),
            0,
        )
        .unwrap()
    }

    fn close(a: DMat4, b: DMat4) -> bool {
        a.abs_diff_eq(b, 1e-12)
    }

    #[test]
    fn defaults_substitute_the_longest_name_in_one_pass() {
        let d = Defaults::new(&[
            ("ab".into(), "LONG".into()),
            ("a".into(), "short".into()),
            ("v".into(), "$a".into()),
        ]);
        assert_eq!(d.apply("$ab $a $abc x$a$ab"), "LONG short LONGc xshortLONG");
        // A value is not substituted again, and an unknown name is left for the error.
        assert_eq!(d.apply("$v"), "$a");
        assert_eq!(d.apply("$zz $"), "$zz $");
        assert_eq!(d.apply("é$aé"), "éshorté");
    }

    #[test]
    fn transform_operations_compose_left_to_right_as_mitsuba_defines() {
        // translate then rotate: the rotation also turns the translation.
        let m = transform(&elem(
            r#"<transform name="to_world"><translate x="1"/><rotate y="1" angle="90"/></transform>"#,
        ))
        .unwrap();
        let p = m.transform_point3(DVec3::ZERO);
        assert!(p.abs_diff_eq(DVec3::new(0.0, 0.0, -1.0), 1e-12), "{p}");
        let expect = DMat4::from_axis_angle(DVec3::Y, 90f64.to_radians())
            * DMat4::from_translation(DVec3::X);
        assert!(close(m, expect));
        // scale: missing components are 1; a single value is uniform.
        let s = transform(&elem(r#"<transform><scale x="2"/></transform>"#)).unwrap();
        assert!(close(s, DMat4::from_scale(DVec3::new(2.0, 1.0, 1.0))));
        let s = transform(&elem(r#"<transform><scale value="3"/></transform>"#)).unwrap();
        assert!(close(s, DMat4::from_scale(DVec3::splat(3.0))));
        // matrix is row-major.
        let t = transform(&elem(
            r#"<transform><matrix value="1 0 0 5  0 1 0 6  0 0 1 7  0 0 0 1"/></transform>"#,
        ))
        .unwrap();
        assert!(close(t, DMat4::from_translation(DVec3::new(5.0, 6.0, 7.0))));
        // rotate with axis="..." and x/y/z agree.
        let a = transform(&elem(
            r#"<transform><rotate axis="0, 0, 2" angle="30"/></transform>"#,
        ))
        .unwrap();
        let b = transform(&elem(
            r#"<transform><rotate z="1" angle="30"/></transform>"#,
        ))
        .unwrap();
        assert!(close(a, b));
    }

    #[test]
    fn look_at_is_left_up_dir_origin() {
        let m = transform(&elem(
            r#"<transform><lookat origin="1, 2, 3" target="1, 2, 4" up="0, 1, 0"/></transform>"#,
        ))
        .unwrap();
        // Looking down +z with +y up: left is +x (up x dir).
        assert!(m.transform_vector3(DVec3::Z).abs_diff_eq(DVec3::Z, 1e-12));
        assert!(m.transform_vector3(DVec3::X).abs_diff_eq(DVec3::X, 1e-12));
        assert!(m
            .transform_point3(DVec3::ZERO)
            .abs_diff_eq(DVec3::new(1.0, 2.0, 3.0), 1e-12));
        assert!(transform(&elem(
            r#"<transform><lookat origin="0,0,0" target="0,1,0" up="0,1,0"/></transform>"#
        ))
        .is_err());
    }

    #[test]
    fn bad_transforms_are_refused_by_line() {
        for bad in [
            r#"<transform><scale x="0"/></transform>"#,
            r#"<transform><matrix value="1 2 3"/></transform>"#,
            r#"<transform><translate x="nan"/></transform>"#,
            r#"<transform><shear x="1"/></transform>"#,
        ] {
            let e = transform(&elem(bad)).unwrap_err().0;
            assert!(e.contains("t.xml (line 1)"), "{e}");
        }
    }

    #[test]
    fn conductor_reflectance_and_coating_constants() {
        // eta 1.5, k 0: the dielectric F0 of 0.04.
        let f = conductor_f0(DVec3::splat(1.5), DVec3::ZERO);
        assert!((f.x - 0.04).abs() < 1e-12);
        // Mitsuba's fdr_int for eta 1.5 is about 0.596 (d'Eon's fit).
        let fdr = internal_diffuse_fresnel(1.5);
        assert!((fdr - 0.596).abs() < 0.005, "{fdr}");
    }
}
