//! BSDFs and textures: Mitsuba's diffuse, conductors, dielectrics and plastics mapped onto
//! wavepath's materials (conductors by their complex index), named IORs, bitmap textures.
//! Reads `<bsdf>` and `<texture>` elements; writes materials and textures into the builder.

use super::*;

/// Mitsuba's named indices of refraction.
pub(super) const IORS: &[(&str, f64)] = &[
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

impl Importer {
    pub(super) fn ior(&self, p: &mut Params, k: &str, default: f64) -> Result<f64> {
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

    /// The microfacet distribution: `distribution` (Beckmann by default, as Mitsuba) and `alpha`
    /// or `alpha_u` and `alpha_v` (along the shading frame's s and t axes).
    pub(super) fn microfacet(&mut self, p: &mut Params, e: &Elem) -> Result<Microfacet> {
        let dist = p
            .string("distribution")?
            .unwrap_or_else(|| "beckmann".into());
        let Some(distribution) = Distribution::from_name(&dist) else {
            return e.err(format!(
                "unknown microfacet distribution '{dist}' (known: beckmann, ggx)"
            ));
        };
        p.boolean("sample_visible", true)?;
        let (au, av) = match (p.opt_number("alpha_u")?, p.opt_number("alpha_v")?) {
            (Some(u), Some(v)) => (u, v),
            (None, None) => {
                let a = p.number("alpha", 0.1)?;
                (a, a)
            }
            _ => return e.err("alpha_u and alpha_v come together"),
        };
        let mut checked = |a: f64| -> Result<f32> {
            if !(a.is_finite() && a >= 0.0) {
                return e.err(format!("alpha must be >= 0, got {a}"));
            }
            if a > 1.0 {
                self.warn(format!(
                    "{}: alpha {a} > 1 is clamped to 1 (wavepath's roughness range)",
                    e.at()
                ));
            }
            Ok(a.min(1.0) as f32)
        };
        let (ax, ay) = (checked(au)?, checked(av)?);
        Ok(Microfacet::new(distribution, ax, ay))
    }

    /// A conductor's Fresnel reflectance (a preset, "none" by default, or eta and k) and its
    /// `specular_reflectance` tint.
    pub(super) fn conductor(
        &mut self,
        p: &mut Params,
        e: &Elem,
    ) -> Result<(crate::materials::Reflectance, Vec3A)> {
        let preset = p.string("material")?;
        let eta = p.rgb("eta")?.map(|c| c.0.to_array());
        let k = p.rgb("k")?.map(|c| c.0.to_array());
        let reflectance = crate::materials::conductor::reflectance_of(preset.as_deref(), eta, k)
            .or_else(|msg| e.err(msg))?;
        let spec = p.rgb("specular_reflectance")?.map_or(DVec3::ONE, |c| c.0);
        Ok((
            reflectance,
            self.reflectance(spec, e, "specular_reflectance")?,
        ))
    }

    pub(super) fn bsdf(&mut self, r: &Rc<Elem>) -> Result<u32> {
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

    pub(super) fn bsdf_uncached(&mut self, e: &Elem) -> Result<u32> {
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
            "conductor" => {
                let (reflectance, tint) = self.conductor(&mut p, e)?;
                Material::Conductor {
                    reflectance,
                    tint,
                    microfacet: None,
                }
            }
            "roughconductor" => {
                let microfacet = self.microfacet(&mut p, e)?;
                let (reflectance, tint) = self.conductor(&mut p, e)?;
                Material::Conductor {
                    reflectance,
                    tint,
                    microfacet: Some(microfacet),
                }
            }
            "plastic" | "roughplastic" => {
                let microfacet = if ty == "plastic" {
                    Microfacet::ggx(0.0)
                } else {
                    self.microfacet(&mut p, e)?
                };
                if microfacet.alpha_x != microfacet.alpha_y {
                    return e.err(
                        "anisotropic roughness on a plastic is not supported (Mitsuba refuses \
                         it too)",
                    );
                }
                let eta =
                    self.ior(&mut p, "int_ior", 1.49)? / self.ior(&mut p, "ext_ior", 1.000277)?;
                if !(eta < 100.0 && (eta - 1.0).abs() > 1e-6) {
                    return e.err(format!(
                        "relative index {eta}: the coating's indices must differ (and their \
                         ratio be below 100)"
                    ));
                }
                let nonlinear = p.boolean("nonlinear", false)?;
                let tint = match p.rgb("specular_reflectance")? {
                    Some((c, ce)) => self.reflectance(c, ce, "specular_reflectance")?,
                    None => Vec3A::ONE,
                };
                let rho = match p.rgb("diffuse_reflectance")? {
                    Some((c, ce)) => self.reflectance(c, ce, "diffuse_reflectance")?,
                    None => Vec3A::splat(0.5),
                };
                // Mitsuba integrates the light under the coating differently for the two.
                let rule = if ty == "plastic" {
                    InternalReflectance::Integral
                } else {
                    InternalReflectance::TableMean
                };
                Material::Plastic(PlasticBsdf::new(
                    eta as f32, microfacet, rho, tint, nonlinear, rule,
                ))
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
                    Material::RoughDielectric {
                        ior: eta as f32,
                        microfacet: self.microfacet(&mut p, e)?,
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

    pub(super) fn texture(&mut self, t: &Rc<Elem>) -> Result<u32> {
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
}
