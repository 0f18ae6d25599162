//! Values and parameters: numbers, vectors, `<transform>` operations and an object's named
//! parameters (`Params`), which reports the ones nothing read. Reads elements; writes values.

use super::*;

pub(super) fn numbers(e: &Elem, s: &str) -> Result<Vec<f64>> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or(()))
        .collect::<std::result::Result<Vec<f64>, ()>>()
        .or_else(|_| e.err(format!("'{s}' is not a list of finite numbers")))
}

pub(super) fn number(e: &Elem, k: &str) -> Result<f64> {
    let v = numbers(e, e.required(k)?)?;
    match v.as_slice() {
        [x] => Ok(*x),
        _ => e.err(format!("{k} must be one number")),
    }
}

/// A 3-vector from `value="x y z"` or attributes x, y, z (missing ones are `default`).
pub(super) fn vector3(e: &Elem, default: f64) -> Result<DVec3> {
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

pub(super) fn point_attr(e: &Elem, k: &str) -> Result<DVec3> {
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
pub(super) fn transform(e: &Elem) -> Result<DMat4> {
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
pub(super) enum Value {
    Number(f64),
    Bool(bool),
    Str(String),
    Rgb(DVec3),
    Point(DVec3),
    Transform(DMat4),
}

/// An object's named parameters; the ones no one asked for are reported when it is done.
pub(super) struct Params<'a> {
    pub(super) owner: &'a Elem,
    pub(super) values: BTreeMap<String, (Value, &'a Elem)>,
    /// Named child objects (textures and texture refs).
    pub(super) objects: BTreeMap<String, &'a Rc<Elem>>,
    /// Unnamed child objects (bsdf, emitter, film, sampler, rfilter, ref).
    pub(super) nested: Vec<&'a Rc<Elem>>,
    pub(super) used: HashSet<String>,
}

impl<'a> Params<'a> {
    pub(super) fn new(owner: &'a Elem) -> Result<Params<'a>> {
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

    pub(super) fn take(&mut self, k: &str) -> Option<(Value, &'a Elem)> {
        self.used.insert(k.to_string());
        self.values.get(k).cloned()
    }

    pub(super) fn number(&mut self, k: &str, default: f64) -> Result<f64> {
        match self.take(k) {
            None => Ok(default),
            Some((Value::Number(x), _)) => Ok(x),
            Some((_, e)) => e.err(format!("{k} must be a number")),
        }
    }

    pub(super) fn opt_number(&mut self, k: &str) -> Result<Option<f64>> {
        if self.values.contains_key(k) {
            self.number(k, 0.0).map(Some)
        } else {
            self.used.insert(k.to_string());
            Ok(None)
        }
    }

    pub(super) fn boolean(&mut self, k: &str, default: bool) -> Result<bool> {
        match self.take(k) {
            None => Ok(default),
            Some((Value::Bool(b), _)) => Ok(b),
            Some((_, e)) => e.err(format!("{k} must be a boolean")),
        }
    }

    pub(super) fn string(&mut self, k: &str) -> Result<Option<String>> {
        match self.take(k) {
            None => Ok(None),
            Some((Value::Str(s), _)) => Ok(Some(s)),
            Some((_, e)) => e.err(format!("{k} must be a string")),
        }
    }

    /// An RGB colour (from rgb, spectrum or a float).
    pub(super) fn rgb(&mut self, k: &str) -> Result<Option<(DVec3, &'a Elem)>> {
        match self.take(k) {
            None => Ok(None),
            Some((Value::Rgb(c), e)) => Ok(Some((c, e))),
            Some((Value::Number(x), e)) => Ok(Some((DVec3::splat(x), e))),
            Some((_, e)) => e.err(format!(
                "{k} must be a colour (<rgb>, <spectrum> or <float>)"
            )),
        }
    }

    pub(super) fn transform(&mut self, k: &str) -> Result<DMat4> {
        match self.take(k) {
            None => Ok(DMat4::IDENTITY),
            Some((Value::Transform(m), _)) => Ok(m),
            Some((_, e)) => e.err(format!("{k} must be a <transform>")),
        }
    }

    pub(super) fn point(&mut self, k: &str) -> Result<Option<DVec3>> {
        match self.take(k) {
            None => Ok(None),
            Some((Value::Point(v), _)) => Ok(Some(v)),
            Some((_, e)) => e.err(format!("{k} must be a <point> or <vector>")),
        }
    }

    pub(super) fn object(&mut self, k: &str) -> Option<&'a Rc<Elem>> {
        self.used.insert(k.to_string());
        self.objects.get(k).copied()
    }

    /// Parameters the importer does not read: one warning each (they do not change the image,
    /// or the caller would have refused them).
    pub(super) fn finish(self, warnings: &mut Vec<String>) {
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
