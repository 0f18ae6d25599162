//! Mitsuba 3 XML scenes: the subset that published benchmark scenes use (scenes/README.md has the
//! table). Reads the XML file, its includes, meshes (OBJ, PLY), textures and environment maps;
//! writes a `SceneBuilder` and the render settings. Every message names the file, the line and the
//! element; whatever lies outside the subset is a warning when ignoring it leaves the image as
//! Mitsuba would render it, and an error otherwise. By concern: `xml` (tree, includes,
//! defaults), `params` (values, transforms, parameters), `bsdf`, `shape`, `emitter`, `sensor`.

mod bsdf;
mod emitter;
mod params;
mod sensor;
mod shape;
mod xml;

use super::environment::{EnvFilter, EnvMap, RowLayout};
use super::mesh::{add_placed_mesh, load_obj, load_placed_ply, ObjOptions, ObjectMesh, Placement};
use super::{radiance, reflectance, Overrides};
use super::{
    CameraDesc, Emission, Environment, LineIndex, RenderSettings, Scene, SceneBuilder, SceneError,
};
use crate::lights::DeltaLightDesc;
use crate::materials::plastic::InternalReflectance;
use crate::materials::{texture::Texture, Distribution, Material, Microfacet, PlasticBsdf};
use crate::settings::depth_from;
use glam::{DMat3, DMat4, DVec3, Mat3A, Vec3A};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::rc::Rc;

type Result<T> = std::result::Result<T, SceneError>;
pub use params::look_at;
use params::*;
use sensor::*;
use xml::*;

struct Importer {
    base: PathBuf,
    ids: HashMap<String, Rc<Elem>>,
    /// Ids of the BSDFs being converted (a ref back to one of them is a cycle).
    in_progress: Vec<String>,
    materials: HashMap<String, u32>,
    /// Prototype ids of the shapegroups converted so far, by id.
    groups: HashMap<String, u32>,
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
        groups: HashMap::new(),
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
    let camera = camera.ok_or_else(|| SceneError(format!("{name}: the scene has no <sensor>")))?;
    s.apply(overrides, &name).map_err(SceneError)?;
    im.builder.warnings.splice(0..0, warnings);
    let scene = im
        .builder
        .build(camera, s)
        .map_err(|e| SceneError(format!("{name}: {}", e.0)))?;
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
}
