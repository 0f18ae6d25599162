//! Emitters outside shapes: the environment (constant, envmap) and point, spot and directional
//! lights. Reads `<emitter>` elements and maps; writes lights into the builder.

use super::*;

impl Importer {
    /// A point, spot or directional emitter. Mitsuba places them by `to_world` (origin and +z
    /// axis) unless `position` (point) or `direction` (directional) is given.
    pub(super) fn delta_light(&mut self, e: &Elem, ty: &str, mut p: Params) -> Result<()> {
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

    pub(super) fn environment(&mut self, e: &Elem, have_env: &mut bool) -> Result<()> {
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
