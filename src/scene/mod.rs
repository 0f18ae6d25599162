//! The scene as the renderer sees it: primitives (triangles, then spheres), materials, emitters,
//! background, camera, settings and the BVH, plus the feature set the render plan is built from.
//! `SceneBuilder` collects geometry in f64 world units and, at `build`, moves it into a normalised
//! frame (centred, scaled by a power of two to unit size) so that offsets, BVH node epsilons and
//! error bounds behave the same at any scene scale or position.

pub mod camera;
pub mod environment;
pub mod file;
pub mod mesh;
pub mod mitsuba;
pub mod ply;

use crate::bvh::{Accel, BvhPrimitive, Hit, Instance, Instances, NO_INSTANCE};
use crate::geometry::{sphere_surface, triangle_double_area, triangle_surface, SurfacePoint};
use crate::lights::{DeltaLightDesc, Light, LightRef};
pub use crate::lights::{Emitter, EmitterShape, LightSet};
use crate::materials::texture::Texture;
use crate::materials::{Material, MaterialKind};
pub use camera::Camera;
pub use environment::{EnvSampling, Environment};
use glam::{DMat4, DVec3, Vec2, Vec3A};
use std::fmt;
use std::path::{Path, PathBuf};

pub use crate::settings::Overrides;
pub use crate::settings::{
    LightStrategy, RenderSettings, DEPTH_HARD_LIMIT, MAX_PIXELS, MAX_RESOLUTION,
};

/// Loads a scene file from disk: Mitsuba 3 XML when the name ends in `.xml`, else wavepath TOML.
pub fn load_scene(path: &Path, overrides: &Overrides) -> Result<Scene, SceneError> {
    // A folder, a device or a pipe (`/dev/zero`) is refused before it is read.
    if path.exists() && !path.is_file() {
        return Err(SceneError(format!(
            "{}: not a regular file (a folder, device or pipe)",
            path.display()
        )));
    }
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("xml"))
    {
        return mitsuba::load_mitsuba(path, overrides);
    }
    let src = std::fs::read_to_string(path).map_err(|e| {
        SceneError(format!(
            "{}: cannot read the scene file: {e}",
            path.display()
        ))
    })?;
    let base = path
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let src = src.strip_prefix('\u{feff}').unwrap_or(&src);
    let mut scene = file::parse_scene(src, &path.display().to_string(), &base, overrides)?;
    scene.inputs.insert(0, path.to_path_buf());
    Ok(scene)
}

/// Largest radiance (or reflectance) value accepted in a scene file.
pub const MAX_RADIANCE: f64 = 1e30;

pub(crate) fn radiance(v: [f64; 3], what: &str) -> Result<Vec3A, SceneError> {
    // Finite in f64 is not enough: the renderer works in f32 (max 3.4e38), and a radiance must
    // leave room for the products of shading (throughput / pdf), hence the 1e30 bound.
    if v.iter()
        .all(|x| x.is_finite() && *x >= 0.0 && *x <= MAX_RADIANCE)
    {
        Ok(Vec3A::new(v[0] as f32, v[1] as f32, v[2] as f32))
    } else {
        Err(SceneError(format!(
            "{what} must be finite, >= 0 and at most 1e30, got {v:?}"
        )))
    }
}

/// A reflectance: a radiance (finite, >= 0) that is also at most 1.
pub(crate) fn reflectance(v: [f64; 3], what: &str) -> Result<Vec3A, SceneError> {
    let a = radiance(v, what)?;
    if a.max_element() > 1.0 {
        return Err(SceneError(format!(
            "{what} {v:?} must be <= 1 (a surface cannot reflect more than it receives)"
        )));
    }
    Ok(a)
}

/// What the scene contains; the render plan runs only the work these call for.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Features {
    /// Emissive primitives exist: next-event estimation, shadow rays and MIS on emitter hits.
    pub emitters: bool,
    /// Point, spot or directional lights exist: next-event estimation and shadow rays (even with
    /// `--light-strategy bsdf-only`, since BSDF sampling cannot find them).
    pub delta_lights: bool,
    /// An environment (constant or map): escaped rays gather radiance, and it is a light for
    /// next-event estimation.
    pub environment: bool,
    /// Mirror or glass surfaces: delta bounces (MIS weight 1 on the next emitter hit).
    pub delta: bool,
    /// Microfacet lobes.
    pub glossy: bool,
    /// Refraction (glass): eta tracking for Russian roulette.
    pub transmission: bool,
    /// Image textures (UV interpolation on diffuse hits).
    pub textures: bool,
}

#[derive(Clone, Copy, Debug)]
pub struct CameraDesc {
    pub position: DVec3,
    pub look_at: DVec3,
    pub up: DVec3,
    pub fov_y_degrees: f64,
    /// Thin lens: radius of the aperture (0 = pinhole) and the distance of the plane in focus,
    /// both in world units along the view direction.
    pub aperture_radius: f64,
    pub focus_distance: f64,
    /// Camera rays start this far in front of the eye (measured along the view direction).
    pub near_clip: f64,
    /// Mirror the image left-right (a camera transform with a negative determinant).
    pub flip_x: bool,
    /// The pixel reconstruction filter.
    pub filter: crate::sampling::filter::FilterDesc,
    /// Camera rays see nothing beyond this distance along the view direction (infinity: no clip).
    pub far_clip: f64,
}

impl CameraDesc {
    /// A pinhole camera with no near clip.
    pub fn pinhole(position: DVec3, look_at: DVec3, up: DVec3, fov_y_degrees: f64) -> CameraDesc {
        CameraDesc {
            position,
            look_at,
            up,
            fov_y_degrees,
            aperture_radius: 0.0,
            focus_distance: 1.0,
            near_clip: 0.0,
            flip_x: false,
            filter: crate::sampling::filter::FilterDesc::Box,
            far_clip: f64::INFINITY,
        }
    }
}

/// A scene error: what is wrong and where (file, element, line where known).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError(pub String);

/// Line numbers of byte offsets in a text, by binary search over the line starts, so that naming
/// the line of every element of a file stays linear in its size.
pub(crate) struct LineIndex(Vec<usize>);

impl LineIndex {
    pub(crate) fn new(text: &str) -> LineIndex {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        LineIndex(starts)
    }

    /// The 1-based line holding byte `offset`.
    pub(crate) fn line(&self, offset: usize) -> u32 {
        self.0.partition_point(|&s| s <= offset) as u32
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SceneError {}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Emission {
    pub radiance: Vec3A,
    pub two_sided: bool,
}

/// Collects a scene in world units; `build` validates, normalises and builds the BVH.
#[derive(Default)]
pub struct SceneBuilder {
    tris: Vec<[DVec3; 3]>,
    tri_normals: Vec<Option<[Vec3A; 3]>>,
    tri_uvs: Vec<[Vec2; 3]>,
    tri_material: Vec<u32>,
    tri_emission: Vec<Option<Emission>>,
    /// Index into `sources` of the file or shape each triangle came from (for warnings).
    tri_source: Vec<u32>,
    sources: Vec<String>,
    spheres: Vec<(DVec3, f64, u32, Option<Emission>)>,
    materials: Vec<Material>,
    material_ids: std::collections::HashMap<String, u32>,
    textures: Vec<Texture>,
    environment: Option<Environment>,
    delta_lights: Vec<DeltaLightDesc>,
    /// Per triangle: 0 for the scene's own, k + 1 for prototype k (a mesh only instances place).
    tri_group: Vec<u32>,
    /// The group `add_mesh` adds to now.
    current_group: u32,
    /// Prototype names, by prototype id.
    protos: Vec<String>,
    /// (prototype, world from object, where it was declared).
    instances: Vec<(u32, DMat4, String)>,
    pub warnings: Vec<String>,
    /// Every file the scene was read from (scene file, includes, meshes, MTLs, textures, maps).
    pub inputs: Vec<std::path::PathBuf>,
}

/// The triangles of one prototype, split off the builder's lists at build.
#[derive(Default)]
struct ProtoTris {
    tris: Vec<[DVec3; 3]>,
    normals: Vec<Option<[Vec3A; 3]>>,
    uvs: Vec<[Vec2; 3]>,
    material: Vec<u32>,
}

impl SceneBuilder {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a material, or returns the id of an identical one (hashed, so adding stays O(1)).
    pub fn add_material(&mut self, m: Material) -> u32 {
        let key = format!("{m:?}");
        if let Some(&i) = self.material_ids.get(&key) {
            return i;
        }
        self.materials.push(m);
        let id = (self.materials.len() - 1) as u32;
        self.material_ids.insert(key, id);
        id
    }

    pub fn add_texture(&mut self, t: Texture) -> u32 {
        self.textures.push(t);
        (self.textures.len() - 1) as u32
    }

    /// A constant background radiance (black = none).
    pub fn set_background(&mut self, radiance: Vec3A) {
        self.environment =
            (radiance.max_element() > 0.0).then_some(Environment::Constant(radiance));
    }

    pub fn set_environment(&mut self, env: Environment) {
        self.environment = Some(env);
    }

    /// Starts prototype `name`: the meshes added until `end_prototype` belong to it and appear
    /// only where `add_instance` places it. Returns its id.
    pub fn begin_prototype(&mut self, name: &str) -> u32 {
        self.protos.push(name.to_string());
        self.current_group = self.protos.len() as u32;
        self.current_group - 1
    }

    pub fn end_prototype(&mut self) {
        self.current_group = 0;
    }

    /// Places prototype `proto` with `world_from_object` (finite and invertible; `ctx` names the
    /// declaration in errors).
    pub fn add_instance(
        &mut self,
        proto: u32,
        world_from_object: DMat4,
        ctx: &str,
    ) -> Result<(), SceneError> {
        if !(world_from_object.is_finite() && world_from_object.determinant().abs() > 1e-300) {
            return Err(SceneError(format!(
                "{ctx}: the instance's transform must be finite and invertible"
            )));
        }
        self.instances
            .push((proto, world_from_object, ctx.to_string()));
        Ok(())
    }

    /// Adds a point, spot or directional light; the error says what is wrong with it.
    pub fn add_light(&mut self, light: DeltaLightDesc) -> Result<(), String> {
        light.check()?;
        self.delta_lights.push(light);
        Ok(())
    }

    /// Adds an indexed triangle mesh. Triangles with non-finite or repeated vertices, or zero
    /// area, are skipped and counted in one warning naming `source`. Non-finite or zero vertex
    /// normals fall back to the face normal. Returns the number of triangles kept.
    pub fn add_mesh(
        &mut self,
        source: &str,
        positions: &[DVec3],
        indices: &[u32],
        normals: Option<&[Vec3A]>,
        uvs: Option<&[Vec2]>,
        material: u32,
        emission: Option<Emission>,
    ) -> Result<usize, SceneError> {
        if indices.len() % 3 != 0 {
            return Err(SceneError(format!(
                "{source}: index count {} is not a multiple of 3",
                indices.len()
            )));
        }
        let (mut non_finite, mut degenerate, mut kept) = (0usize, 0usize, 0usize);
        if self.current_group != 0 && emission.is_some() {
            return Err(SceneError(format!(
                "{source}: an instanced mesh cannot emit light (area lights are sampled per \
                 triangle of the scene): place the emitter as a shape of its own"
            )));
        }
        let source_id = match self.sources.last() {
            Some(s) if s == source => self.sources.len() as u32 - 1,
            _ => {
                self.sources.push(source.to_string());
                self.sources.len() as u32 - 1
            }
        };
        for (ti, tri) in indices.chunks_exact(3).enumerate() {
            let mut v = [DVec3::ZERO; 3];
            for k in 0..3 {
                let i = tri[k] as usize;
                if i >= positions.len() {
                    return Err(SceneError(format!(
                        "{source}: triangle {ti} refers to vertex {i}, but the mesh has {} vertices",
                        positions.len()
                    )));
                }
                v[k] = positions[i];
            }
            if !v.iter().all(|p| p.is_finite()) {
                non_finite += 1;
                continue;
            }
            // Degenerate = zero area or collinear, relative to the triangle's own size: its
            // position does not matter, since it is moved to the normalised frame in f64 first.
            let area2 = (v[1] - v[0]).cross(v[2] - v[0]).length();
            let longest2 = (v[1] - v[0])
                .length_squared()
                .max((v[2] - v[1]).length_squared())
                .max((v[0] - v[2]).length_squared());
            if !(area2 > longest2 * 1e-12) {
                degenerate += 1;
                continue;
            }
            let n = normals.and_then(|ns| {
                let vn = [
                    ns.get(tri[0] as usize)?,
                    ns.get(tri[1] as usize)?,
                    ns.get(tri[2] as usize)?,
                ];
                vn.iter()
                    .all(|n| n.is_finite() && n.length_squared() > 0.0)
                    .then(|| [vn[0].normalize(), vn[1].normalize(), vn[2].normalize()])
            });
            self.tris.push(v);
            self.tri_normals.push(n);
            let uv = uvs.and_then(|t| {
                Some([
                    *t.get(tri[0] as usize)?,
                    *t.get(tri[1] as usize)?,
                    *t.get(tri[2] as usize)?,
                ])
            });
            self.tri_uvs.push(
                uv.filter(|uv| uv.iter().all(|x| x.is_finite()))
                    .unwrap_or([Vec2::ZERO; 3]),
            );
            self.tri_material.push(material);
            self.tri_emission.push(emission);
            self.tri_source.push(source_id);
            self.tri_group.push(self.current_group);
            kept += 1;
        }
        if non_finite > 0 {
            self.warnings.push(format!(
                "{source}: skipped {non_finite} triangle(s) with NaN or infinite coordinates"
            ));
        }
        if degenerate > 0 {
            self.warnings.push(format!(
                "{source}: skipped {degenerate} degenerate (zero-area or collinear) triangle(s)"
            ));
        }
        Ok(kept)
    }

    /// A parallelogram corner, corner + edge1, corner + edge1 + edge2, corner + edge2; its normal is
    /// edge1 x edge2 (the side a one-sided emitter lights). UVs run 0 -> 1 along edge1 and edge2.
    pub fn add_quad(
        &mut self,
        source: &str,
        corner: DVec3,
        edge1: DVec3,
        edge2: DVec3,
        material: u32,
        emission: Option<Emission>,
    ) -> Result<(), SceneError> {
        let p = [
            corner,
            corner + edge1,
            corner + edge1 + edge2,
            corner + edge2,
        ];
        if !p.iter().all(|x| x.is_finite()) {
            return Err(SceneError(format!(
                "{source}: corner and edges must be finite"
            )));
        }
        if edge1.cross(edge2).length() <= 0.0 {
            return Err(SceneError(format!(
                "{source}: edge1 and edge2 are parallel or zero: the quad has no area"
            )));
        }
        let uv = [
            Vec2::new(0.0, 0.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(0.0, 1.0),
        ];
        let kept = self.add_mesh(
            source,
            &p,
            &[0, 1, 2, 0, 2, 3],
            None,
            Some(&uv),
            material,
            emission,
        )?;
        if kept != 2 {
            return Err(SceneError(format!(
                "{source}: the quad is too thin to represent"
            )));
        }
        Ok(())
    }

    pub fn add_sphere(
        &mut self,
        source: &str,
        center: DVec3,
        radius: f64,
        material: u32,
        emission: Option<Emission>,
    ) -> Result<(), SceneError> {
        if self.current_group != 0 {
            return Err(SceneError(format!(
                "{source}: instanced meshes hold triangles only, not spheres"
            )));
        }
        if !center.is_finite() {
            return Err(SceneError(format!("{source}: center must be finite")));
        }
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(SceneError(format!(
                "{source}: radius must be a finite number > 0, got {radius}"
            )));
        }
        self.spheres.push((center, radius, material, emission));
        Ok(())
    }

    pub fn build(
        mut self,
        camera: CameraDesc,
        settings: RenderSettings,
    ) -> Result<Scene, SceneError> {
        settings.validate().map_err(SceneError)?;
        validate_camera(&camera, "camera")?;
        let protos = self.split_prototypes();
        let proto_bounds: Vec<(DVec3, DVec3)> = protos
            .iter()
            .map(|p| {
                let lo = p
                    .tris
                    .iter()
                    .flatten()
                    .fold(DVec3::INFINITY, |a, &b| a.min(b));
                let hi = p
                    .tris
                    .iter()
                    .flatten()
                    .fold(DVec3::NEG_INFINITY, |a, &b| a.max(b));
                (lo, hi)
            })
            .collect();
        let instance_bounds: Vec<(DVec3, DVec3)> = self
            .instances
            .iter()
            .filter(|(k, ..)| !protos[*k as usize].tris.is_empty())
            .map(|(k, m, _)| transformed_box(proto_bounds[*k as usize], m))
            .collect();
        let (frame, scene_lo, scene_hi) = self.normalising_frame(&instance_bounds);
        let (center, scale) = (frame.center, frame.scale);
        let to_local = |p: DVec3| frame.to_local(p);

        let n_tris = self.tris.len();
        let mut tri_verts = Vec::with_capacity(n_tris);
        let mut tri_normals = Vec::with_capacity(n_tris);
        // Whether any triangle has vertex normals (else `tri_normals` is dropped below).
        let mut smooth = false;
        let mut tri_uvs = Vec::with_capacity(n_tris);
        let mut prims = Vec::with_capacity(n_tris + self.spheres.len());
        let mut prim_material = Vec::with_capacity(n_tris + self.spheres.len());
        let mut prim_emitter = Vec::with_capacity(n_tris + self.spheres.len());
        let mut emitters = Vec::new();
        let mut dropped_after_rounding = vec![0usize; self.sources.len()];
        let mut zero_power = 0;
        for (i, t) in self.tris.iter().enumerate() {
            let v = [to_local(t[0]), to_local(t[1]), to_local(t[2])];
            if !representable(&v) {
                dropped_after_rounding[self.tri_source[i] as usize] += 1;
                continue;
            }
            let n_face = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
            tri_verts.push(v);
            smooth |= self.tri_normals[i].is_some();
            tri_normals.push(self.tri_normals[i].unwrap_or([n_face; 3]));
            tri_uvs.push(self.tri_uvs[i]);
            prims.push(BvhPrimitive::Triangle(v));
            prim_material.push(self.tri_material[i]);
            prim_emitter.push(push_emitter(
                &mut emitters,
                &mut zero_power,
                EmitterShape::Triangle(v),
                self.tri_emission[i],
            ));
        }
        let n_own = tri_verts.len();
        let mut ids: Vec<u32> = (0..n_own as u32).collect();
        let mut proto_accels = Vec::with_capacity(protos.len());
        let mut proto_frames = Vec::with_capacity(protos.len());
        let mut proto_boxes = Vec::with_capacity(protos.len());
        for (k, p) in protos.iter().enumerate() {
            let (lo, hi) = proto_bounds[k];
            let f = Frame::fitting(lo, hi, (lo + hi) * 0.5);
            let (mut proto_prims, mut proto_ids) = (Vec::new(), Vec::new());
            let mut dropped = 0;
            let mut bounds = obvhs::aabb::Aabb::empty();
            for (i, t) in p.tris.iter().enumerate() {
                let v = [f.to_local(t[0]), f.to_local(t[1]), f.to_local(t[2])];
                if !representable(&v) {
                    dropped += 1;
                    continue;
                }
                let n_face = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
                proto_ids.push(tri_verts.len() as u32);
                tri_verts.push(v);
                smooth |= p.normals[i].is_some();
                tri_normals.push(p.normals[i].unwrap_or([n_face; 3]));
                tri_uvs.push(p.uvs[i]);
                proto_prims.push(BvhPrimitive::Triangle(v));
                prim_material.push(p.material[i]);
                prim_emitter.push(NO_EMITTER);
                for x in v {
                    bounds.extend(x);
                }
            }
            if dropped > 0 {
                self.warnings.push(format!(
                    "mesh '{}': skipped {dropped} triangle(s) too small to represent in f32",
                    self.protos[k]
                ));
            }
            let accel =
                std::panic::catch_unwind(|| Accel::build_with_ids(&proto_prims, &proto_ids))
                    .map_err(|_| {
                        SceneError(format!(
                            "the BVH builder failed on mesh '{}' ({} triangles)",
                            self.protos[k],
                            proto_prims.len()
                        ))
                    })?;
            proto_accels.push(accel);
            proto_frames.push(f);
            proto_boxes.push(bounds);
        }
        let mut placed = Vec::with_capacity(self.instances.len());
        let mut used = vec![false; protos.len()];
        for (k, world_from_object, ctx) in &self.instances {
            let k = *k as usize;
            used[k] = true;
            let scene_from_object =
                frame.matrix() * *world_from_object * proto_frames[k].matrix().inverse();
            match Instance::new(scene_from_object, k as u32) {
                Some(i) => placed.push(i),
                None => {
                    return Err(SceneError(format!(
                        "{ctx}: the instance's transform cannot be represented in f32 beside \
                         the rest of the scene"
                    )))
                }
            }
        }
        for (k, name) in self.protos.iter().enumerate() {
            if !used[k] {
                self.warnings.push(format!(
                    "mesh '{name}' is defined but no instance places it"
                ));
            }
        }
        for (source, &n) in self.sources.iter().zip(&dropped_after_rounding) {
            if n > 0 {
                self.warnings.push(format!(
                    "{source}: skipped {n} triangle(s) too small or too far away to represent in \
                     f32 beside the rest of the scene"
                ));
            }
        }
        let mut spheres = Vec::with_capacity(self.spheres.len());
        let mut far_spheres = 0;
        for &(c, r, material, emission) in &self.spheres {
            let (c, r) = (to_local(c), (r * scale) as f32);
            if !(r > 0.0 && r.is_finite()) {
                return Err(SceneError(format!(
                    "sphere of radius {r} cannot be represented in f32"
                )));
            }
            if !(c.is_finite() && c.abs().max_element() + r <= MAX_LOCAL_COORDINATE) {
                far_spheres += 1;
                continue;
            }
            spheres.push((c, r));
            ids.push(tri_verts.len() as u32 + spheres.len() as u32 - 1);
            prims.push(BvhPrimitive::Sphere {
                center: c,
                radius: r,
            });
            prim_material.push(material);
            prim_emitter.push(push_emitter(
                &mut emitters,
                &mut zero_power,
                EmitterShape::Sphere {
                    center: c,
                    radius: r,
                },
                emission,
            ));
        }
        if far_spheres > 0 {
            self.warnings.push(format!(
                "skipped {far_spheres} sphere(s) too far away to represent in f32 beside the rest of the scene"
            ));
        }
        if zero_power > 0 {
            self.warnings.push(format!(
                "{zero_power} emissive primitive(s) have zero power and are not lights"
            ));
        }
        if self.materials.is_empty() {
            self.materials.push(Material::Diffuse {
                albedo: Vec3A::ZERO,
                texture: None,
            });
        }
        let prim_kind: Vec<MaterialKind> = prim_material
            .iter()
            .map(|&m| self.materials[m as usize].kind())
            .collect();
        let mut kinds_used = [false; MaterialKind::COUNT];
        let mut textured = false;
        for &m in &prim_material {
            let mat = &self.materials[m as usize];
            kinds_used[mat.kind() as usize] = true;
            textured |= matches!(
                mat,
                Material::Diffuse {
                    texture: Some(_),
                    ..
                }
            );
        }
        let bounding_radius = (frame.radius * scale).max(1e-3);
        let mut delta_lights = Vec::with_capacity(self.delta_lights.len());
        for (i, d) in self.delta_lights.iter().enumerate() {
            let placed = d
                .place(to_local, scale)
                .map(|l| (l, l.power(bounding_radius)))
                .filter(|(_, power)| power.is_finite());
            match placed {
                Some((l, power)) if power > 0.0 => delta_lights.push(l),
                Some(_) => self.warnings.push(format!(
                    "light {} ({d:?}) has zero power and is not a light",
                    i + 1
                )),
                None => {
                    return Err(SceneError(format!(
                        "light {} ({d:?}) cannot be represented in f32 beside the rest of the \
                         scene (too far away, or too intense)",
                        i + 1
                    )))
                }
            }
        }
        let environment_power = self.environment.as_ref().map(|e| e.power(bounding_radius));
        let lights = LightSet::new(emitters, delta_lights, bounding_radius, environment_power);
        let used = |flag: fn(MaterialKind) -> bool| {
            MaterialKind::ALL
                .iter()
                .any(|&k| kinds_used[k as usize] && flag(k))
        };
        let features = Features {
            emitters: !lights.emitters.is_empty(),
            delta_lights: !lights.delta.is_empty(),
            environment: self.environment.is_some(),
            delta: used(MaterialKind::delta),
            glossy: used(MaterialKind::glossy),
            transmission: used(MaterialKind::transmission),
            textures: textured,
        };
        if prims.is_empty() && self.instances.is_empty() {
            self.warnings.push("the scene has no geometry".into());
        }
        if !features.emitters && !features.environment && !features.delta_lights {
            self.warnings.push("the scene has no light (no emitter and a black background): the image will be black".into());
        }
        // obvhs indexes out of bounds on some extreme inputs; that is an error, not a crash.
        let accel =
            std::panic::catch_unwind(|| Accel::build_with_ids(&prims, &ids)).map_err(|_| {
                SceneError(format!(
                    "the BVH builder failed on this scene's {} primitive(s) (extreme coordinates?)",
                    prims.len()
                ))
            })?;
        let accel = if placed.is_empty() {
            accel
        } else {
            accel.with_instances(Instances::build(placed, proto_accels, &proto_boxes))
        };
        // A near clip plane beyond every primitive leaves only the background: say so.
        if camera.near_clip > 0.0 && !prims.is_empty() {
            let farthest = (0..8)
                .map(|i| {
                    let corner = DVec3::new(
                        if i & 1 == 0 { scene_lo.x } else { scene_hi.x },
                        if i & 2 == 0 { scene_lo.y } else { scene_hi.y },
                        if i & 4 == 0 { scene_lo.z } else { scene_hi.z },
                    );
                    (corner - camera.position).length()
                })
                .fold(0.0, f64::max);
            if camera.near_clip >= farthest {
                self.warnings.push(format!(
                    "camera: near_clip {} is beyond all geometry (at most {farthest:.4} away): \
                     only the background is visible",
                    camera.near_clip
                ));
            }
        }
        let mut cam = Camera::look_at(
            to_local(camera.position),
            to_local(camera.position) + to_f32(camera.look_at - camera.position).normalize(),
            to_f32(camera.up),
            camera.fov_y_degrees as f32,
            settings.width,
            settings.height,
        );
        cam.set_lens(
            (camera.aperture_radius * scale) as f32,
            (camera.focus_distance * scale) as f32,
            (camera.near_clip * scale) as f32,
            camera.flip_x,
        );
        cam.filter = crate::sampling::filter::PixelFilter::new(camera.filter);
        cam.far_clip = (camera.far_clip * scale) as f32;
        if !smooth {
            tri_normals = Vec::new();
        }
        // What shading reads per hit, at random: on huge pages where large (fewer TLB misses).
        use crate::memory::on_huge_pages;
        Ok(Scene {
            camera: cam,
            settings,
            materials: self.materials,
            tri_verts: on_huge_pages(tri_verts),
            tri_normals: on_huge_pages(tri_normals),
            tri_uvs: on_huge_pages(tri_uvs),
            textures: self.textures,
            spheres,
            prim_material: on_huge_pages(prim_material),
            prim_kind: on_huge_pages(prim_kind),
            prim_emitter: on_huge_pages(prim_emitter),
            lights,
            environment: self.environment,
            accel,
            features,
            world_center: center,
            world_scale: scale,
            warnings: self.warnings,
            inputs: self.inputs,
        })
    }
}

/// The normalised frame: local = (world - center) * scale, scale a power of two.
#[derive(Clone, Copy, Debug)]
struct Frame {
    center: DVec3,
    scale: f64,
    /// Radius (world units) of the region the frame was fitted to.
    radius: f64,
}

impl Frame {
    /// Centred on the box [lo, hi], scaled by the power of two nearest to 1 / its extent.
    fn fitting(lo: DVec3, hi: DVec3, center: DVec3) -> Frame {
        if lo.x.partial_cmp(&hi.x).is_none_or(|o| o.is_gt()) {
            return Frame {
                center: DVec3::ZERO,
                scale: 1.0,
                radius: 1.0,
            };
        }
        let extent = (hi - lo).max_element();
        let scale = if extent > 0.0 {
            (2.0f64).powi(-(extent.log2().round() as i32))
        } else {
            1.0
        };
        Frame {
            center,
            scale,
            radius: (hi - lo).length() * 0.5,
        }
    }

    fn to_local(self, p: DVec3) -> Vec3A {
        let q = (p - self.center) * self.scale;
        Vec3A::new(q.x as f32, q.y as f32, q.z as f32)
    }

    /// `to_local` as a matrix (in f64).
    fn matrix(self) -> DMat4 {
        DMat4::from_scale(DVec3::splat(self.scale)) * DMat4::from_translation(-self.center)
    }
}

/// The box around box `b` placed by `m`.
fn transformed_box(b: (DVec3, DVec3), m: &DMat4) -> (DVec3, DVec3) {
    let mut out = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for k in 0..8 {
        let c = DVec3::new(
            if k & 1 == 0 { b.0.x } else { b.1.x },
            if k & 2 == 0 { b.0.y } else { b.1.y },
            if k & 4 == 0 { b.0.z } else { b.1.z },
        );
        let p = m.transform_point3(c);
        out = (out.0.min(p), out.1.max(p));
    }
    out
}

/// Smallest primitive size (longest edge, radius) the normalised frame should produce.
const MIN_LOCAL_SIZE: f64 = 1.0 / (1u64 << 24) as f64;

/// Largest coordinate (in the normalised frame, where the scene's bulk has size ~1) a primitive
/// may have: the squared length of a cross product of two edges (a coordinate to the fourth
/// power), which normalising a face normal forms, stays finite in f32.
const MAX_LOCAL_COORDINATE: f32 = (1u64 << 30) as f32;

/// A triangle the f32 intersection and shading code can use: finite and within
/// `MAX_LOCAL_COORDINATE`, with a non-zero area and a normal that normalises.
fn representable(v: &[Vec3A; 3]) -> bool {
    v.iter()
        .all(|p| p.is_finite() && p.abs().max_element() <= MAX_LOCAL_COORDINATE)
        && triangle_double_area(v) > 0.0
        && (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero() != Vec3A::ZERO
}

/// The `q`-quantile of `v` (reorders `v`).
fn quantile(v: &mut [f64], q: f64) -> f64 {
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

impl SceneBuilder {
    /// Moves the prototypes' triangles out of the builder's lists (which keep the scene's own).
    fn split_prototypes(&mut self) -> Vec<ProtoTris> {
        let mut protos: Vec<ProtoTris> = (0..self.protos.len())
            .map(|_| ProtoTris::default())
            .collect();
        if self.protos.is_empty() {
            return protos;
        }
        let mut w = 0;
        for r in 0..self.tris.len() {
            let g = self.tri_group[r];
            if g == 0 {
                self.tris.swap(w, r);
                self.tri_normals.swap(w, r);
                self.tri_uvs.swap(w, r);
                self.tri_material.swap(w, r);
                self.tri_emission.swap(w, r);
                self.tri_source.swap(w, r);
                w += 1;
            } else {
                let p = &mut protos[g as usize - 1];
                p.tris.push(self.tris[r]);
                p.normals.push(self.tri_normals[r]);
                p.uvs.push(self.tri_uvs[r]);
                p.material.push(self.tri_material[r]);
            }
        }
        self.tris.truncate(w);
        self.tri_normals.truncate(w);
        self.tri_uvs.truncate(w);
        self.tri_material.truncate(w);
        self.tri_emission.truncate(w);
        self.tri_source.truncate(w);
        self.tri_group.clear();
        protos
    }

    /// How many primitives `frame` would lose to f32 rounding or represent poorly: with a
    /// rounding step (one ulp of the largest local coordinate) above 2^-13 of the longest edge
    /// or radius, so that hit points, normals and ray offsets are off by a visible fraction of
    /// the primitive; or smaller than `MIN_LOCAL_SIZE`, where the renderer's unit-scale
    /// tolerances (BVH node padding, offsets) are no longer small beside it.
    fn poorly_represented_in(&self, frame: &Frame) -> usize {
        let spheres = self
            .spheres
            .iter()
            .filter(|(c, r, ..)| {
                let local = frame.to_local(*c);
                let radius = r * frame.scale;
                !(local.is_finite() && radius.is_finite() && radius > MIN_LOCAL_SIZE)
                    || local.abs().max_element() as f64 * f32::EPSILON as f64
                        > radius * (2.0f64).powi(-13)
            })
            .count();
        spheres
            + self
                .tris
                .iter()
                .filter(|t| {
                    let v = t.map(|p| frame.to_local(p));
                    if !representable(&v) {
                        return true;
                    }
                    let magnitude = v.iter().map(|p| p.abs().max_element()).fold(0.0, f32::max);
                    let edge = ((t[1] - t[0]).length_squared())
                        .max((t[2] - t[1]).length_squared())
                        .max((t[0] - t[2]).length_squared())
                        .sqrt()
                        * frame.scale;
                    edge < MIN_LOCAL_SIZE
                        || magnitude as f64 * f32::EPSILON as f64 > edge * (2.0f64).powi(-13)
                })
                .count()
    }

    /// The frame the scene is normalised into. The default centres the bounding box and scales
    /// its extent to about 1, which keeps a scene's numbers the same at any scale or offset. One
    /// far-away triangle would make that box huge and round everything else to a point, so when
    /// the box frame represents primitives poorly, frames fitted to the bulk of the geometry (its
    /// inter-quartile box, or twice the median absolute deviation around the median; centred or at
    /// the origin) are tried and the one that represents the most primitives well is kept.
    /// Returns the frame and the scene's bounding box (world units).
    fn normalising_frame(&self, instance_bounds: &[(DVec3, DVec3)]) -> (Frame, DVec3, DVec3) {
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for (a, b) in instance_bounds {
            lo = lo.min(*a);
            hi = hi.max(*b);
        }
        for t in &self.tris {
            for p in t {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        for (c, r, ..) in &self.spheres {
            lo = lo.min(*c - *r);
            hi = hi.max(*c + *r);
        }
        let bbox = Frame::fitting(lo, hi, (lo + hi) * 0.5);
        let lost = self.poorly_represented_in(&bbox);
        if lost == 0 {
            return (bbox, lo, hi);
        }
        let points: Vec<DVec3> = self
            .tris
            .iter()
            .flatten()
            .copied()
            .chain(self.spheres.iter().map(|s| s.0))
            .collect();
        // Robust boxes of the bulk: the inter-quartile box, and the box of twice the median
        // absolute deviation around the median (which tolerates up to half the points far away).
        let (mut q_lo, mut q_hi) = (DVec3::ZERO, DVec3::ZERO);
        let (mut median, mut spread) = (DVec3::ZERO, DVec3::ZERO);
        let mut axis: Vec<f64> = Vec::with_capacity(points.len());
        for k in 0..3 {
            axis.clear();
            axis.extend(points.iter().map(|p| p[k]));
            q_lo[k] = quantile(&mut axis, 0.25);
            q_hi[k] = quantile(&mut axis, 0.75);
            median[k] = quantile(&mut axis, 0.5);
            for x in axis.iter_mut() {
                *x = (*x - median[k]).abs();
            }
            spread[k] = 2.0 * quantile(&mut axis, 0.5);
        }
        let mut candidates = Vec::new();
        for (a, b, c) in [
            (q_lo, q_hi, (q_lo + q_hi) * 0.5),
            (median - spread, median + spread, median),
        ] {
            if a.x <= b.x && (b - a).max_element() > 0.0 {
                let f = Frame::fitting(a, b, c);
                candidates.extend([
                    f,
                    Frame {
                        center: DVec3::ZERO,
                        ..f
                    },
                ]);
            }
        }
        let best = candidates
            .into_iter()
            .map(|f| (self.poorly_represented_in(&f), f))
            .fold((lost, bbox), |best, c| if c.0 < best.0 { c } else { best })
            .1;
        (best, lo, hi)
    }
}

fn to_f32(v: DVec3) -> Vec3A {
    Vec3A::new(v.x as f32, v.y as f32, v.z as f32)
}

fn push_emitter(
    emitters: &mut Vec<Emitter>,
    zero_power: &mut usize,
    shape: EmitterShape,
    emission: Option<Emission>,
) -> u32 {
    match emission {
        Some(e) if e.radiance.max_element() > 0.0 => {
            let em = Emitter::new(shape, e.radiance, e.two_sided);
            let power = em.power(0.0);
            if !(power > 0.0 && power.is_finite()) {
                *zero_power += 1;
                return NO_EMITTER;
            }
            emitters.push(em);
            (emitters.len() - 1) as u32
        }
        _ => NO_EMITTER,
    }
}

/// Refuses a camera no render can use; `ctx` names it in the message.
pub(crate) fn validate_camera(c: &CameraDesc, ctx: &str) -> Result<(), SceneError> {
    c.filter
        .check()
        .map_err(|e| SceneError(format!("{ctx}: {e}")))?;
    if !(c.far_clip > c.near_clip.max(0.0)) {
        return Err(SceneError(format!(
            "{ctx}: far_clip {} must be beyond near_clip {}",
            c.far_clip, c.near_clip
        )));
    }
    if !(c.position.is_finite() && c.look_at.is_finite() && c.up.is_finite()) {
        return Err(SceneError(format!(
            "{ctx}: position, look_at and up must be finite"
        )));
    }
    let forward = c.look_at - c.position;
    if forward.length() == 0.0 {
        return Err(SceneError(format!(
            "{ctx}: look_at equals position, so there is no view direction"
        )));
    }
    if forward.normalize().cross(c.up.normalize_or_zero()).length() < 1e-6 {
        return Err(SceneError(format!(
            "{ctx}: up is zero or parallel to the view direction"
        )));
    }
    if !(c.aperture_radius.is_finite() && c.aperture_radius >= 0.0) {
        return Err(SceneError(format!(
            "{ctx}: aperture_radius must be a finite number >= 0, got {}",
            c.aperture_radius
        )));
    }
    if c.aperture_radius > 0.0 && !(c.focus_distance.is_finite() && c.focus_distance > 0.0) {
        return Err(SceneError(format!(
            "{ctx}: focus_distance must be a finite number > 0, got {}",
            c.focus_distance
        )));
    }
    if !(c.near_clip.is_finite() && c.near_clip >= 0.0) {
        return Err(SceneError(format!(
            "{ctx}: near_clip must be a finite number >= 0, got {}",
            c.near_clip
        )));
    }
    if !(c.fov_y_degrees > 0.0 && c.fov_y_degrees < 180.0) {
        return Err(SceneError(format!(
            "{ctx}: fov must be in (0, 180) degrees, got {}",
            c.fov_y_degrees
        )));
    }
    Ok(())
}

pub const NO_EMITTER: u32 = u32::MAX;

pub struct Scene {
    pub camera: Camera,
    pub settings: RenderSettings,
    pub materials: Vec<Material>,
    /// Triangle vertices and vertex normals in the normalised frame; primitive id = index.
    pub tri_verts: Vec<[Vec3A; 3]>,
    /// Empty where no mesh of the scene has vertex normals: every triangle is then shaded flat
    /// (shading normal = geometric normal) and no normal is stored or read.
    pub tri_normals: Vec<[Vec3A; 3]>,
    /// Texture coordinates per triangle vertex (zero where the mesh has none).
    pub tri_uvs: Vec<[Vec2; 3]>,
    pub textures: Vec<Texture>,
    /// Spheres (centre, radius); primitive id = tri_verts.len() + index.
    pub spheres: Vec<(Vec3A, f32)>,
    pub prim_material: Vec<u32>,
    /// The material kind of each primitive (the shade stage's grouping key).
    pub prim_kind: Vec<MaterialKind>,
    pub prim_emitter: Vec<u32>,
    pub lights: LightSet,
    pub environment: Option<Environment>,
    pub accel: Accel,
    pub features: Features,
    /// The normalising frame: local = (world - world_center) * world_scale.
    pub world_center: DVec3,
    pub world_scale: f64,
    pub warnings: Vec<String>,
    /// Every file the scene was read from, so that no output overwrites one of them.
    pub inputs: Vec<std::path::PathBuf>,
}

impl fmt::Debug for Scene {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Scene")
            .field("primitives", &self.primitive_count())
            .field("emitters", &self.lights.emitters.len())
            .field("features", &self.features)
            .field("settings", &self.settings)
            .finish()
    }
}

impl Scene {
    /// The surface point of a closest hit of the ray (origin, unit dir).
    #[inline(always)]
    pub fn surface(&self, hit: &Hit, origin: Vec3A, dir: Vec3A) -> SurfacePoint {
        let prim = hit.prim as usize;
        if prim < self.tri_verts.len() {
            let sp = triangle_surface(
                &self.tri_verts[prim],
                self.tri_normals.get(prim),
                hit.b1,
                hit.b2,
            );
            match self.accel.instances() {
                Some(set) if hit.inst != NO_INSTANCE => set.get(hit.inst).place(sp),
                _ => sp,
            }
        } else {
            let (c, r) = self.spheres[prim - self.tri_verts.len()];
            sphere_surface(c, r, origin + dir * hit.t)
        }
    }

    /// Material kinds that some primitive uses, in kind order.
    pub fn material_kinds(&self) -> Vec<MaterialKind> {
        let mut used = [false; MaterialKind::COUNT];
        for &k in &self.prim_kind {
            used[k as usize] = true;
        }
        MaterialKind::ALL
            .iter()
            .copied()
            .filter(|k| used[*k as usize])
            .collect()
    }

    #[inline(always)]
    pub fn prim_kind(&self, prim: u32) -> MaterialKind {
        self.prim_kind[prim as usize]
    }

    /// Interpolated texture coordinates of a hit (zero on spheres).
    #[inline(always)]
    pub fn uv(&self, hit: &Hit) -> Vec2 {
        match self.tri_uvs.get(hit.prim as usize) {
            Some(t) => t[0] * (1.0 - hit.b1 - hit.b2) + t[1] * hit.b1 + t[2] * hit.b2,
            None => Vec2::ZERO,
        }
    }

    /// The light of pick index `i` (see `LightSet`).
    #[inline(always)]
    pub fn light(&self, i: usize) -> LightRef<'_> {
        self.lights.get(i, self.environment.as_ref())
    }

    /// Distinct primitives (each prototype triangle counted once).
    pub fn primitive_count(&self) -> usize {
        self.prim_material.len()
    }

    /// Triangles the instances place (0 without instances).
    pub fn instanced_triangles(&self) -> u64 {
        self.accel.instances().map_or(0, |i| i.instanced_triangles)
    }

    /// Primitives in the image: the scene's own and every instance's triangles.
    pub fn placed_primitives(&self) -> u64 {
        let prototypes = self
            .accel
            .instances()
            .map_or(0, |i| i.prototype_triangles());
        (self.primitive_count() - prototypes) as u64 + self.instanced_triangles()
    }

    /// Instances in the scene.
    pub fn instance_count(&self) -> usize {
        self.accel.instances().map_or(0, |i| i.len())
    }
}
