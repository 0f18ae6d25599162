//! Instancing: a mesh placed by `[[instances]]` (TOML) or `shapegroup` + `instance` (Mitsuba XML)
//! renders as the same mesh placed as a shape; lists and grids make the copies they say; bad
//! instance declarations are errors that name the file, the entry and what is wrong.

use crate::common;

use std::path::{Path, PathBuf};
use wavepath::bvh::NO_INSTANCE;
use wavepath::tools::metrics::errors;
use wavepath::{load_scene, render, Overrides, RenderOptions, Scene};

fn repo(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(p)
        .display()
        .to_string()
}

fn write(name: &str, text: &str) -> PathBuf {
    let p = common::scratch_dir("instancing").join(name);
    std::fs::write(&p, text).unwrap();
    p
}

const CAMERA: &str = r#"
[camera]
position = [278, 273, -800]
look_at = [278, 273, -799]
fov = 39.3
resolution = [64, 64]

[render]
spp = 64
max_depth = 5
"#;

const PLACE: &str =
    "{ scale = 0.8, rotate_axis = [0, 1, 0], rotate_degrees = 20, translate = [60, 0, -20] }";

/// The Cornell box's walls, and its blocks either as a shape or as one instance of a mesh.
fn cornell(instanced: bool) -> String {
    let walls = repo("scenes/cornell-box/walls.obj");
    let blocks = repo("scenes/cornell-box/blocks.obj");
    let blocks = if instanced {
        format!(
            "[meshes.blocks]\ntype = \"obj\"\nfile = \"{blocks}\"\n\n\
             [[instances]]\nmesh = \"blocks\"\ntransform = {PLACE}\n"
        )
    } else {
        format!("[[shapes]]\ntype = \"obj\"\nfile = \"{blocks}\"\ntransform = {PLACE}\n")
    };
    format!("{CAMERA}\n[[shapes]]\ntype = \"obj\"\nfile = \"{walls}\"\n\n{blocks}")
}

fn image(scene: &Scene) -> Vec<[f32; 3]> {
    let out = render(scene, &RenderOptions::default());
    assert!(out.complete(scene));
    out.film
        .pixels
        .iter()
        .map(|p| p.mean().map(|c| c as f32))
        .collect()
}

fn load(path: &Path, seed: u64) -> Scene {
    let o = Overrides {
        seed: Some(seed),
        ..Default::default()
    };
    load_scene(path, &o).unwrap_or_else(|e| panic!("{}", e.0))
}

#[test]
fn an_instanced_mesh_renders_as_the_same_mesh_placed_as_a_shape() {
    let flat_path = write("flat.toml", &cornell(false));
    let inst_path = write("instanced.toml", &cornell(true));
    let (flat, inst) = (load(&flat_path, 1), load(&inst_path, 1));
    assert!(inst.warnings.is_empty(), "{:?}", inst.warnings);
    assert_eq!(flat.primitive_count(), inst.primitive_count());
    assert_eq!((flat.instance_count(), inst.instance_count()), (0, 1));
    let blocks = inst.instanced_triangles();
    assert!(blocks >= 10, "{blocks} instanced triangles");
    // Same seed, same geometry up to rounding: the images differ only where a path's rounding
    // differs, far less than two seeds' images do.
    let a = image(&flat);
    let same_seed = errors(&image(&inst), &a).rel_mse;
    let other_seed = errors(&image(&load(&flat_path, 2)), &a).rel_mse;
    assert!(other_seed > 1e-3, "{other_seed}");
    assert!(
        same_seed < 0.02 * other_seed,
        "instanced against flat {same_seed:.3e}, two seeds {other_seed:.3e}"
    );
    // The camera rays that hit the instance meet the flat blocks at the same point and normal.
    let mut on_blocks = 0;
    for k in 0..64 * 64 {
        let film = glam::Vec2::new((k % 64) as f32 + 0.5, (k / 64) as f32 + 0.5);
        // Each scene has its own normalised frame: the same world ray in each.
        let (o, d) = inst.camera.ray(film, glam::Vec2::ZERO);
        let (fo, fd) = flat.camera.ray(film, glam::Vec2::ZERO);
        let (Some(hit), Some(flat_hit)) = (
            inst.accel.closest(o, d, f32::INFINITY),
            flat.accel.closest(fo, fd, f32::INFINITY),
        ) else {
            continue;
        };
        if hit.inst == NO_INSTANCE {
            continue;
        }
        on_blocks += 1;
        let (sp, flat_sp) = (inst.surface(&hit, o, d), flat.surface(&flat_hit, fo, fd));
        let world = |s: &Scene, p: glam::Vec3A| p.as_dvec3() / s.world_scale + s.world_center;
        let (a, b) = (world(&inst, sp.p), world(&flat, flat_sp.p));
        assert!((a - b).length() < 1e-3, "{a} against {b}");
        assert!(sp.n_geom.dot(flat_sp.n_geom) > 0.99999);
    }
    assert!(on_blocks > 400, "{on_blocks} pixels see the blocks");
}

/// The lane shading takes an instanced triangle's surface point from the instance's placement
/// (the scalar `Scene::surface`), as the scalar shading does: the same image, bit for bit.
#[test]
fn lane_shading_places_instanced_hits_as_the_scalar_shading_does() {
    let path = write("instanced-lanes.toml", &cornell(true));
    let bits = |lanes: bool| {
        let o = Overrides {
            spp: Some(4),
            lane_shading: Some(lanes),
            ..Default::default()
        };
        let scene = load_scene(&path, &o).unwrap_or_else(|e| panic!("{}", e.0));
        assert_eq!(scene.instance_count(), 1);
        common::film_bits(&render(&scene, &RenderOptions::default()).film)
    };
    assert!(bits(true) == bits(false), "lane and scalar shading differ");
}

#[test]
fn lists_and_grids_make_the_copies_they_declare() {
    let blocks = repo("scenes/cornell-box/blocks.obj");
    let walls = repo("scenes/cornell-box/walls.obj");
    let src = format!(
        "{CAMERA}\n[[shapes]]\ntype = \"obj\"\nfile = \"{walls}\"\n\n\
         [meshes.blocks]\ntype = \"obj\"\nfile = \"{blocks}\"\n\n\
         [[instances]]\nmesh = \"blocks\"\ntransform = {{ scale = 0.1 }}\n\
         transforms = [{{ translate = [100, 0, 100] }}, {{ translate = [300, 0, 100] }}]\n\n\
         [[instances]]\nmesh = \"blocks\"\ntransform = {{ scale = 0.05 }}\n\
         grid = {{ count = [3, 2, 4], spacing = [40, 60, 40], origin = [150, 0, 200], rotate_step_degrees = 15 }}\n"
    );
    let s = load(&write("copies.toml", &src), 1);
    assert_eq!(s.instance_count(), 2 + 3 * 2 * 4);
    let per_copy = load(&write("instanced.toml", &cornell(true)), 1).instanced_triangles();
    assert_eq!(s.instanced_triangles(), 26 * per_copy);
    // Unique geometry is stored once; the image holds the walls and 26 copies.
    let flat = load(&write("flat.toml", &cornell(false)), 1).primitive_count() as u64;
    assert_eq!(s.primitive_count() as u64, flat);
    assert_eq!(s.placed_primitives(), flat - per_copy + 26 * per_copy);
    let img = image(&s);
    assert!(img.iter().all(|p| p.iter().all(|c| c.is_finite())));
}

fn error_of(name: &str, src: &str) -> String {
    match load_scene(&write(name, src), &Overrides::default()) {
        Ok(_) => panic!("{name} loaded, but should have been refused"),
        Err(e) => e.0,
    }
}

#[test]
fn bad_instance_declarations_are_errors_naming_the_entry() {
    let blocks = repo("scenes/cornell-box/blocks.obj");
    let mesh = format!("[meshes.blocks]\ntype = \"obj\"\nfile = \"{blocks}\"\n");
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "unknown-mesh.toml",
            format!("{mesh}[[instances]]\nmesh = \"block\"\n"),
            "instances[0] (line 15): unknown mesh 'block' (defined under [meshes]: [\"blocks\"])",
        ),
        (
            "both.toml",
            format!(
                "{mesh}[[instances]]\nmesh = \"blocks\"\ntransforms = [{{ scale = 2 }}]\n\
                 grid = {{ count = [2, 1, 1], spacing = [1, 0, 0] }}\n"
            ),
            "instances[0] (line 15): give either transforms or grid, not both",
        ),
        (
            "empty-grid.toml",
            format!(
                "{mesh}[[instances]]\nmesh = \"blocks\"\ngrid = {{ count = [2, 0, 1], spacing = [1, 0, 0] }}\n"
            ),
            "makes 0 copies; it must make 1 to",
        ),
        (
            "singular.toml",
            format!(
                "{mesh}[[instances]]\nmesh = \"blocks\"\ntransforms = [{{ scale = [1, 0, 1] }}]\n"
            ),
            "instances[0] (line 15): transforms[0]: transform.scale must be finite and non-zero",
        ),
        (
            "nan-grid.toml",
            format!(
                "{mesh}[[instances]]\nmesh = \"blocks\"\ngrid = {{ count = [2, 1, 1], spacing = [nan, 0, 0] }}\n"
            ),
            "grid.spacing must be finite",
        ),
        (
            "emitter.toml",
            format!("{mesh}emission = [1, 1, 1]\n[[instances]]\nmesh = \"blocks\"\n"),
            "an instanced mesh cannot emit light",
        ),
        (
            "sphere.toml",
            "[meshes.ball]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"m\"\n\
             [materials.m]\ntype = \"diffuse\"\n"
                .to_string(),
            "meshes.ball (line 12): an instanced mesh is an obj or ply file",
        ),
        (
            "missing.toml",
            "[meshes.gone]\ntype = \"ply\"\nfile = \"no-such.ply\"\n[[instances]]\nmesh = \"gone\"\n"
                .to_string(),
            "no-such.ply",
        ),
    ];
    for (name, body, want) in cases {
        let e = error_of(name, &format!("{CAMERA}\n{body}"));
        assert!(e.contains(want), "{name}: {e:?} lacks {want:?}");
        assert!(e.contains(name), "{name}: {e:?} does not name the file");
    }
    // A mesh no instance places is a warning, not silently dropped.
    let s = load(
        &write(
            "unused.toml",
            &format!("{CAMERA}\n{mesh}[[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nemission = [1, 1, 1]\n"),
        ),
        1,
    );
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("mesh 'blocks' is defined but no instance places it")),
        "{:?}",
        s.warnings
    );
}

const XML_CAMERA: &str = r#"<sensor type="perspective"><float name="fov" value="40"/>
    <transform name="to_world"><lookat origin="0, 0, -6" target="0, 0, 0" up="0, 1, 0"/></transform>
    <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film></sensor>
    <emitter type="constant"><rgb name="radiance" value="1"/></emitter>"#;

fn xml(name: &str, body: &str) -> PathBuf {
    write(
        name,
        &format!("<scene version=\"3.0.0\">\n{XML_CAMERA}\n{body}\n</scene>\n"),
    )
}

#[test]
fn xml_shapegroups_are_placed_by_instances() {
    let ply = repo("tests/xml/tetra-binary.ply");
    let place = |x: f64| {
        format!(
            "<transform name=\"to_world\"><scale value=\"0.5\"/><rotate y=\"1\" angle=\"30\"/>\
             <translate x=\"{x}\" y=\"0.2\"/></transform>"
        )
    };
    let group = format!(
        "<shape type=\"shapegroup\" id=\"tetra\"><shape type=\"ply\">\
         <string name=\"filename\" value=\"{ply}\"/></shape></shape>"
    );
    let instances: String = [-1.5, 0.0, 1.5]
        .iter()
        .map(|&x| {
            format!(
                "<shape type=\"instance\"><ref id=\"tetra\"/>{}</shape>",
                place(x)
            )
        })
        .collect();
    let flat: String = [-1.5, 0.0, 1.5]
        .iter()
        .map(|&x| {
            format!(
                "<shape type=\"ply\"><string name=\"filename\" value=\"{ply}\"/>{}</shape>",
                place(x)
            )
        })
        .collect();
    let a = load(&xml("group.xml", &format!("{group}{instances}")), 1);
    let b = load(&xml("flat.xml", &flat), 1);
    assert!(a.warnings.is_empty(), "{:?}", a.warnings);
    assert_eq!(a.instance_count(), 3);
    assert_eq!(a.instanced_triangles(), b.primitive_count() as u64);
    assert_eq!(a.primitive_count() * 3, b.primitive_count());
    // Rays through each copy hit it where the flat copy is hit.
    let mut hits = 0;
    for k in 0..1600 {
        let (x, y) = (
            (k % 40) as f32 / 40.0 * 5.0 - 2.5,
            (k / 40) as f32 / 40.0 * 3.0 - 1.3,
        );
        let o = glam::DVec3::new(x as f64, y as f64, -6.0);
        let local = |s: &Scene| ((o - s.world_center) * s.world_scale).as_vec3a();
        let d = glam::Vec3A::Z;
        let ha = a.accel.closest(local(&a), d, f32::INFINITY);
        let hb = b.accel.closest(local(&b), d, f32::INFINITY);
        assert_eq!(ha.is_some(), hb.is_some(), "ray {k}");
        if let (Some(ha), Some(hb)) = (ha, hb) {
            hits += 1;
            let (ta, tb) = (ha.t as f64 / a.world_scale, hb.t as f64 / b.world_scale);
            assert!((ta - tb).abs() <= 1e-4 * tb, "ray {k}: {ta} against {tb}");
        }
    }
    assert!(hits > 30, "{hits} of 1600 rays hit the copies");
}

#[test]
fn bad_xml_instances_are_errors_with_file_and_line() {
    let ply = repo("tests/xml/tetra-binary.ply");
    let cases = [
        (
            "no-id.xml",
            format!("<shape type=\"shapegroup\"><shape type=\"ply\"><string name=\"filename\" value=\"{ply}\"/></shape></shape>"),
            "(line 6): <shape type=\"shapegroup\">: a shapegroup needs an id",
        ),
        (
            "no-ref.xml",
            "<shape type=\"instance\"/>".to_string(),
            "(line 6): <shape type=\"instance\">: an instance holds exactly one <ref> to a shapegroup",
        ),
        (
            "not-a-group.xml",
            "<bsdf type=\"diffuse\" id=\"d\"/><shape type=\"instance\"><ref id=\"d\"/></shape>".to_string(),
            "an instance's ref must name a <shape type=\"shapegroup\">",
        ),
        (
            "nested.xml",
            "<shape type=\"shapegroup\" id=\"g\"><shape type=\"shapegroup\" id=\"h\"/></shape>\
             <shape type=\"instance\"><ref id=\"g\"/></shape>"
                .to_string(),
            "shapegroups and instances inside a shapegroup are not supported",
        ),
        (
            "sphere-group.xml",
            "<shape type=\"shapegroup\" id=\"g\"><shape type=\"sphere\"/></shape>\
             <shape type=\"instance\"><ref id=\"g\"/></shape>"
                .to_string(),
            "instanced meshes hold triangles only, not spheres",
        ),
    ];
    for (name, body, want) in cases {
        let e = match load_scene(&xml(name, &body), &Overrides::default()) {
            Ok(_) => panic!("{name} loaded"),
            Err(e) => e.0,
        };
        assert!(e.contains(want), "{name}: {e:?} lacks {want:?}");
        assert!(e.contains(name), "{name}: {e:?} does not name the file");
    }
}

#[test]
fn the_shipped_field_places_over_10_to_the_8_triangles_in_little_memory() {
    let o = Overrides {
        spp: Some(1),
        width: Some(32),
        height: Some(18),
        ..Default::default()
    };
    let s = load_scene(Path::new("scenes/dragon-field.toml"), &o).unwrap();
    assert!(
        s.placed_primitives() >= 100_000_000,
        "{}",
        s.placed_primitives()
    );
    assert_eq!(s.instance_count(), 121);
    // The BVH and triangles of both levels: one dragon's worth (60 bytes per unique triangle).
    let bytes = s.accel.bytes() as f64;
    assert!(
        bytes < 64.0 * s.primitive_count() as f64 + 1e5,
        "{bytes} bytes"
    );
    let out = render(&s, &RenderOptions::default());
    assert_eq!(out.film.nonfinite(), 0);
    let img: Vec<[f64; 3]> = out.film.pixels.iter().map(|p| p.mean()).collect();
    // The dragons are in the picture: some camera rays end on an instance.
    let mut on_dragons = 0;
    for k in 0..32 * 18 {
        let film = glam::Vec2::new((k % 32) as f32 + 0.5, (k / 32) as f32 + 0.5);
        let (o, d) = s.camera.ray(film, glam::Vec2::ZERO);
        on_dragons += s
            .accel
            .closest(o, d, f32::INFINITY)
            .is_some_and(|h| h.inst != NO_INSTANCE) as usize;
    }
    assert!(on_dragons > 50, "{on_dragons} of 576 pixels see a dragon");
    assert!(img
        .iter()
        .all(|p| p.iter().all(|c| c.is_finite() && *c >= 0.0)));
}
