//! Shapes: OBJ and PLY meshes, rectangles, cubes, spheres and disks, with their BSDF and area
//! emitter. Reads `<shape>` elements and mesh files; writes geometry into the builder.

use super::*;

impl Importer {
    /// An area emitter (a shape's child or a ref to one).
    pub(super) fn area_emitter(&mut self, e: &Rc<Elem>) -> Result<Option<Emission>> {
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

    /// The prototype of `<shape type="shapegroup" id="...">` (converted on first use): its child
    /// shapes, which appear only where `<shape type="instance">` places them.
    fn shape_group(&mut self, e: &Elem) -> Result<u32> {
        let id = e
            .attr("id")
            .ok_or_else(|| SceneError(format!("{}: a shapegroup needs an id", e.at())))?;
        if let Some(&k) = self.groups.get(id) {
            return Ok(k);
        }
        let k = self.builder.begin_prototype(id);
        self.groups.insert(id.to_string(), k);
        for c in &e.children {
            let c = self.resolve(c)?;
            match (c.tag.as_str(), c.attr("type")) {
                ("shape", Some("shapegroup" | "instance")) => {
                    return c.err("shapegroups and instances inside a shapegroup are not supported")
                }
                ("shape", _) => self.shape(&c)?,
                (other, _) => return c.err(format!("<{other}> inside a shapegroup: only shapes")),
            }
        }
        self.builder.end_prototype();
        Ok(k)
    }

    /// `<shape type="instance">`: a ref to a shapegroup, placed by its to_world.
    fn instance(&mut self, e: &Elem) -> Result<()> {
        let mut p = Params::new(e)?;
        let m = p.transform("to_world")?;
        let nested: Vec<Rc<Elem>> = p.nested.iter().map(|&c| c.clone()).collect();
        let [group] = nested.as_slice() else {
            return e.err("an instance holds exactly one <ref> to a shapegroup");
        };
        let target = self.resolve(group)?;
        if target.tag != "shape" || target.attr("type") != Some("shapegroup") {
            return group.err("an instance's ref must name a <shape type=\"shapegroup\">");
        }
        let proto = self.shape_group(&target)?;
        self.builder.add_instance(proto, m, &e.at())?;
        p.finish(&mut self.builder.warnings);
        Ok(())
    }

    pub(super) fn shape(&mut self, e: &Elem) -> Result<()> {
        let ty = e.required("type")?;
        match ty {
            "shapegroup" => return self.shape_group(e).map(|_| ()),
            "instance" => return self.instance(e),
            _ => {}
        }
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
                    smooth_missing_normals: true,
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
                        rectangle, cube, sphere, disk, shapegroup, instance)"
                ))
            }
        }
        p.finish(&mut self.builder.warnings);
        Ok(())
    }
}
