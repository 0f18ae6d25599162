//! The hostile-input suite: the `wavepath` binary run on bad scene files, meshes, maps, XML,
//! output paths and command lines, one table row per case. Every case asserts the exit status,
//! that nothing panicked or aborted, what the message names, that files which must survive are
//! byte-for-byte unchanged, and that no temporary file is left behind. Signals and a closed
//! stdout have their own tests below.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_wavepath");

/// A tiny scene that renders in milliseconds: a sphere under a constant sky.
const SCENE: &str = r#"[camera]
position = [0, 0, -4]
look_at = [0, 0, 0]
fov = 40
resolution = [8, 8]

[render]
spp = 1

[background]
radiance = [1, 1, 1]

[materials.white]
type = "diffuse"
albedo = [0.5, 0.5, 0.5]

[[shapes]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "white"
"#;

const CAMERA: &str = "[camera]\nposition = [0, 0, -4]\nlook_at = [0, 0, 0]\nfov = 40\nresolution = [8, 8]\n[render]\nspp = 1\n";

const TRIANGLE_OBJ: &str = "v -1 -1 0\nv 1 -1 0\nv 0 1 0\nf 1 2 3\n";

/// An XML scene header: sensor (8x8, 1 spp) and a constant sky.
const XML_HEAD: &str = r#"<scene version="3.0.0">
<sensor type="perspective"><float name="fov" value="40"/>
<transform name="to_world"><lookat origin="0,0,-4" target="0,0,0" up="0,1,0"/></transform>
<sampler type="independent"><integer name="sample_count" value="1"/></sampler>
<film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
</sensor>
<emitter type="constant"/>
"#;

fn xml(body: &str) -> Vec<u8> {
    format!("{XML_HEAD}{body}\n</scene>\n").into_bytes()
}

/// A scene with `extra` appended (more shapes, materials, ...).
fn scene_plus(extra: &str) -> Vec<u8> {
    format!("{SCENE}\n{extra}\n").into_bytes()
}

/// The scene with `from` replaced by `to` (to corrupt one value).
fn scene_with(from: &str, to: &str) -> Vec<u8> {
    assert!(SCENE.contains(from), "{from}");
    SCENE.replacen(from, to, 1).into_bytes()
}

/// A camera plus `body` (for scenes that need their own lights and shapes).
fn camera_plus(body: &str) -> Vec<u8> {
    format!("{CAMERA}\n{body}\n").into_bytes()
}

/// A small valid OpenEXR file: the map the scene tests use (written once, by the crate's writer).
fn exr_bytes() -> Vec<u8> {
    static BYTES: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    BYTES
        .get_or_init(|| {
            let dir = case_dir("exr");
            let p = dir.join("m.exr");
            exr::prelude::write_rgb_file(&p, 8, 4, |x, y| {
                (0.5 + x as f32 * 0.1, 0.2 + y as f32 * 0.1, 0.7)
            })
            .unwrap();
            let b = std::fs::read(&p).unwrap();
            std::fs::remove_dir_all(&dir).ok();
            b
        })
        .clone()
}

fn png_bytes() -> Vec<u8> {
    let mut v = Vec::new();
    let img = image::RgbImage::from_fn(4, 4, |x, y| {
        image::Rgb([(x * 60) as u8, (y * 60) as u8, 128])
    });
    img.write_to(&mut std::io::Cursor::new(&mut v), image::ImageFormat::Png)
        .unwrap();
    v
}

struct Case {
    name: String,
    files: Vec<(String, Vec<u8>)>,
    args: Vec<String>,
    ok: bool,
    says: Vec<String>,
    /// Strings stderr must not contain (parser internals, debug dumps).
    never: Vec<String>,
    keep: Vec<String>,
    makes: Vec<String>,
}

fn case(name: &str) -> Case {
    Case {
        name: name.into(),
        files: Vec::new(),
        args: Vec::new(),
        ok: false,
        says: Vec::new(),
        never: ["ParseError", "LineCol", "Error {", "Os {"]
            .map(String::from)
            .to_vec(),
        keep: Vec::new(),
        makes: Vec::new(),
    }
}

impl Case {
    fn file(mut self, name: &str, bytes: impl Into<Vec<u8>>) -> Case {
        self.files.push((name.into(), bytes.into()));
        self
    }
    /// A file that must be unchanged afterwards.
    fn kept(mut self, name: &str, bytes: impl Into<Vec<u8>>) -> Case {
        self.keep.push(name.into());
        self.file(name, bytes)
    }
    fn run(mut self, args: &str) -> Case {
        self.args = args.split_whitespace().map(String::from).collect();
        self
    }
    /// Arguments that contain spaces or are empty.
    fn run_args(mut self, args: &[&str]) -> Case {
        self.args = args.iter().map(|s| s.to_string()).collect();
        self
    }
    /// Expect failure, with every one of `says` in stderr.
    fn fails(mut self, says: &[&str]) -> Case {
        self.ok = false;
        self.says = says.iter().map(|s| s.to_string()).collect();
        self
    }
    /// Expect success, with every one of `says` in stderr.
    fn works(mut self, says: &[&str]) -> Case {
        self.ok = true;
        self.says = says.iter().map(|s| s.to_string()).collect();
        self
    }
    fn makes(mut self, file: &str) -> Case {
        self.makes.push(file.into());
        self
    }
}

fn case_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("wavepath-hostile-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn leftovers(dir: &Path) -> Vec<String> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let n = e.file_name().to_string_lossy().to_string();
        if n.contains(".tmp") || n.starts_with(".wavepath-probe") {
            v.push(n);
        }
        if e.path().is_dir() {
            v.extend(leftovers(&e.path()));
        }
    }
    v
}

/// Panics, aborts and stack overflows show as these exit statuses or messages.
fn crashed(out: &Output) -> Option<String> {
    let err = String::from_utf8_lossy(&out.stderr);
    if err.contains("panicked") || err.contains("stack overflow") || err.contains("RUST_BACKTRACE")
    {
        return Some("panicked".into());
    }
    match out.status.code() {
        None => Some(format!("killed by a signal ({:?})", out.status)),
        Some(101) => Some("exit code 101 (panic)".into()),
        Some(c) if c > 2 && c != 130 => Some(format!("unexpected exit code {c}")),
        _ => None,
    }
}

/// Runs every case; returns the failures, one line each.
fn check(cases: Vec<Case>, tag: &str) -> Vec<String> {
    let mut failures = Vec::new();
    for (i, c) in cases.into_iter().enumerate() {
        let dir = case_dir(&format!("{tag}-{i}"));
        for (name, bytes) in &c.files {
            let p = dir.join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, bytes).unwrap();
        }
        let out = Command::new(BIN)
            .args(&c.args)
            .current_dir(&dir)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        let mut problems = Vec::new();
        if let Some(why) = crashed(&out) {
            problems.push(why);
        }
        if out.status.success() != c.ok {
            problems.push(format!(
                "expected {}, got {:?}",
                if c.ok { "success" } else { "failure" },
                out.status.code()
            ));
        }
        for s in &c.says {
            if !err.contains(s.as_str()) {
                problems.push(format!("stderr lacks '{s}'"));
            }
        }
        for s in &c.never {
            if err.contains(s.as_str()) {
                problems.push(format!("stderr shows internals: '{s}'"));
            }
        }
        for k in &c.keep {
            let before = &c.files.iter().find(|(n, _)| n == k).unwrap().1;
            match std::fs::read(dir.join(k)) {
                Ok(now) if &now == before => {}
                Ok(_) => problems.push(format!("'{k}' was changed")),
                Err(e) => problems.push(format!("'{k}' is gone: {e}")),
            }
        }
        for m in &c.makes {
            if !dir.join(m).is_file() {
                problems.push(format!("'{m}' was not written"));
            }
        }
        let left = leftovers(&dir);
        if !left.is_empty() {
            problems.push(format!("left behind {left:?}"));
        }
        if !problems.is_empty() {
            failures.push(format!(
                "[{}] `wavepath {}`: {}\n    stderr: {}",
                c.name,
                c.args.join(" "),
                problems.join("; "),
                err.trim().replace('\n', "\n            ")
            ));
        }
        std::fs::remove_dir_all(&dir).ok();
    }
    failures
}

fn assert_all(cases: Vec<Case>, tag: &str, at_least: usize) {
    assert!(cases.len() >= at_least, "{} cases", cases.len());
    let failures = check(cases, tag);
    assert!(
        failures.is_empty(),
        "{} case(s) failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

const OLD: &[u8] = b"an older render that must survive";

#[test]
fn output_paths_are_checked_before_loading_and_never_destroy_files() {
    let cases = vec![
        case("unknown image extension")
            .file("s.toml", SCENE)
            .run("render s.toml -o out.jpg")
            .fails(&["-o 'out.jpg'", "unknown format", ".exr or .png"]),
        case("no extension")
            .file("s.toml", SCENE)
            .run("render s.toml -o out")
            .fails(&["-o 'out'", "unknown format"]),
        case("missing folder")
            .file("s.toml", SCENE)
            .run("render s.toml -o nowhere/out.exr")
            .fails(&["'nowhere'", "does not exist"]),
        case("output is a folder")
            .file("s.toml", SCENE)
            .file("d.exr/x", "x")
            .run("render s.toml -o d.exr")
            .fails(&["'d.exr'", "is a folder"]),
        case("empty output path")
            .file("s.toml", SCENE)
            .run_args(&["render", "s.toml", "-o", ""])
            .fails(&["-o"]),
        case("bad extension checked before a bad scene")
            .file("s.toml", "not toml [")
            .run("render s.toml -o out.tiff")
            .fails(&["unknown format"]),
        case("output is the texture the scene reads")
            .file(
                "s.toml",
                scene_plus("[materials.t]\ntype = \"diffuse\"\ntexture = \"tex.png\"\n[[shapes]]\ntype = \"obj\"\nfile = \"m.obj\"\nmaterial = \"t\"\n"),
            )
            .file("m.obj", TRIANGLE_OBJ)
            .kept("tex.png", png_bytes())
            .run("render s.toml -o tex.png")
            .fails(&["tex.png", "input file", "refusing to overwrite"]),
        case("output is the environment map the scene reads")
            .file("s.toml", camera_plus("[environment]\ntype = \"map\"\nfile = \"sky.exr\"\n"))
            .kept("sky.exr", exr_bytes())
            .run("render s.toml -o sky.exr")
            .fails(&["sky.exr", "input file"]),
        case("output is the environment map, by another spelling of the path")
            .file("s.toml", camera_plus("[environment]\ntype = \"map\"\nfile = \"maps/sky.exr\"\n"))
            .kept("maps/sky.exr", exr_bytes())
            .run("render s.toml -o ./maps/../maps/sky.exr")
            .fails(&["input file"]),
        case("output is the XML scene's envmap")
            .file("s.xml", "<scene version=\"3.0.0\"><sensor type=\"perspective\"><float name=\"fov\" value=\"40\"/><film type=\"hdrfilm\"><integer name=\"width\" value=\"8\"/><integer name=\"height\" value=\"8\"/></film></sensor><emitter type=\"envmap\"><string name=\"filename\" value=\"env.exr\"/></emitter><shape type=\"sphere\"/></scene>")
            .kept("env.exr", exr_bytes())
            .run("render s.xml -o env.exr")
            .fails(&["env.exr", "input file"]),
        case("a failed load leaves the old output")
            .file("s.toml", scene_with("radius = 1", "radius = -1"))
            .kept("out.exr", OLD)
            .run("render s.toml -o out.exr")
            .fails(&["radius"]),
        case("a bad argument leaves the old output")
            .file("s.toml", SCENE)
            .kept("out.exr", OLD)
            .run("render s.toml -o out.exr --spp 0")
            .fails(&["spp"]),
        case("a good render replaces the old output")
            .file("s.toml", SCENE)
            .file("out.exr", OLD)
            .run("render s.toml -o out.exr --quiet")
            .works(&["wrote out.exr"])
            .makes("out.exr"),
        case("png output")
            .file("s.toml", SCENE)
            .run("render s.toml -o out.PNG --quiet")
            .works(&["wrote out.PNG"])
            .makes("out.PNG"),
        case("trace into a missing folder")
            .file("s.toml", SCENE)
            .run("render s.toml -o out.exr --trace nowhere/t.json")
            .fails(&["--trace", "'nowhere'", "does not exist"]),
        case("trace with a wrong extension")
            .file("s.toml", SCENE)
            .run("render s.toml -o out.exr --trace t.txt")
            .fails(&["--trace", "unknown format", ".json"]),
        case("trace is written next to the image")
            .file("s.toml", SCENE)
            .run("render s.toml -o out.exr --trace t.json --quiet")
            .works(&["wrote t.json"])
            .makes("t.json"),
        case("bench json into a missing folder, before any render")
            .file("s.toml", SCENE)
            .run("bench s.toml --json nowhere/b.json --reps 1 --warmup 0")
            .fails(&["--json", "does not exist"]),
        case("bench csv with a wrong extension")
            .file("s.toml", SCENE)
            .run("bench s.toml --csv b.json --reps 1")
            .fails(&["--csv", "unknown format", ".csv"]),
        case("bench charts under a missing folder")
            .file("s.toml", SCENE)
            .run("bench s.toml --charts no/such/dir --reps 1")
            .fails(&["--charts", "does not exist"]),
        case("bench json replaces an old report")
            .file("s.json", OLD)
            .file("s.toml", SCENE)
            .run("bench s.toml --json s.json --reps 1 --warmup 0 --spp 1 --resolution 8x8 --no-megakernel")
            .works(&["wrote s.json"])
            .makes("s.json"),
        case("converge plot with a wrong extension")
            .file("s.toml", SCENE)
            .run("converge s.toml --plot p.png")
            .fails(&["--plot", ".svg"]),
        case("converge csv into a missing folder")
            .file("s.toml", SCENE)
            .run("converge s.toml --csv nowhere/c.csv")
            .fails(&["--csv", "does not exist"]),
    ];
    assert_all(cases, "out", 20);
}

#[test]
fn bad_command_lines_are_errors_that_name_the_argument() {
    let r = |args: &str, says: &[&str]| {
        case(args)
            .file("s.toml", SCENE)
            .run(&format!("render s.toml -o o.exr {args}"))
            .fails(says)
    };
    let cases = vec![
        r("--seed -1", &["--seed", "-1"]),
        r("--clamp -1", &["--clamp", "> 0"]),
        r("--clamp nan", &["--clamp"]),
        r("--clamp inf", &["--clamp"]),
        r("--exposure nan", &["--exposure", "finite"]),
        r("--exposure inf", &["--exposure", "finite"]),
        r("--rr-survival 0", &["--rr-survival", "(0, 1]"]),
        r("--rr-survival 1.5", &["--rr-survival"]),
        r("--spp 0", &["spp"]),
        r("--spp -3", &["--spp"]),
        r("--max-depth -2", &["max_depth -2"]),
        r("--max-depth 1000000", &["max_depth"]),
        r("--resolution 0x10", &["resolution"]),
        r("--resolution 10", &["--resolution", "WIDTHxHEIGHT"]),
        r("--resolution 100000x100000", &["too large"]),
        r("--wave-size 0", &["wave_size"]),
        r("--threads -1", &["--threads"]),
        r("--tonemap gamma", &["--tonemap"]),
        r("--sampler halton", &["--sampler"]),
        r("--integrator gpu", &["--integrator"]),
        r("--no-such-flag", &["--no-such-flag"]),
        case("missing scene file")
            .run("render nothing.toml -o o.exr")
            .fails(&["nothing.toml", "cannot read"]),
        case("scene is a folder")
            .file("dir.toml/x", "x")
            .run("render dir.toml -o o.exr")
            .fails(&["dir.toml"]),
        case("scene is a device")
            .run("render /dev/zero -o o.exr")
            .fails(&["/dev/zero", "not a regular file"]),
        case("xml include of a device")
            .file("s.xml", xml("<include filename=\"/dev/zero\"/>"))
            .run("render s.xml -o o.exr")
            .fails(&["/dev/zero", "not a regular file"]),
        case("xml scene missing")
            .run("render nothing.xml -o o.exr")
            .fails(&["nothing.xml"]),
        case("converge with max below start")
            .file("s.toml", SCENE)
            .run("converge s.toml --start-spp 64 --max-spp 8")
            .fails(&["--max-spp 8", "--start-spp 64"]),
        case("converge with zero reference spp")
            .file("s.toml", SCENE)
            .run("converge s.toml --ref-spp 0")
            .fails(&["--ref-spp"]),
        case("converge with a missing reference")
            .file("s.toml", SCENE)
            .run("converge s.toml --reference nope.exr --max-spp 1")
            .fails(&["nope.exr"]),
        case("converge with an unknown sweep key")
            .file("s.toml", SCENE)
            .run("converge s.toml --sweep colour=red --max-spp 1 --ref-spp 1")
            .fails(&["colour"]),
        case("bench with zero reps")
            .file("s.toml", SCENE)
            .run("bench s.toml --reps 0")
            .fails(&["--reps"]),
        case("bench with a zero wave size")
            .file("s.toml", SCENE)
            .run("bench s.toml --wave-size 0")
            .fails(&["--wave-size"]),
        case("bench finds the bad scene before rendering the good one")
            .file("good.toml", SCENE)
            .file("bad.toml", scene_with("fov = 40", "fov = 400"))
            .run("bench good.toml bad.toml --reps 50 --warmup 5 --spp 64 --resolution 512x512")
            .fails(&["bad.toml", "fov"]),
        case("diff with a PNG")
            .file("a.png", png_bytes())
            .file("b.exr", exr_bytes())
            .run("diff a.png b.exr")
            .fails(&["a.png", "not an OpenEXR image", "PNG"]),
        case("diff with an empty file")
            .file("a.exr", "")
            .file("b.exr", exr_bytes())
            .run("diff a.exr b.exr")
            .fails(&["a.exr", "empty"]),
        case("diff with a truncated EXR")
            .file("a.exr", exr_bytes()[..40].to_vec())
            .file("b.exr", exr_bytes())
            .run("diff a.exr b.exr")
            .fails(&["a.exr", "damaged"]),
        case("diff with a missing file")
            .file("b.exr", exr_bytes())
            .run("diff a.exr b.exr")
            .fails(&["a.exr"]),
        case("diff with block 0")
            .file("b.exr", exr_bytes())
            .run("diff b.exr b.exr --block 0")
            .fails(&["--block"]),
        case("diff of an image with itself")
            .file("b.exr", exr_bytes())
            .run("diff b.exr b.exr")
            .works(&[]),
    ];
    assert_all(cases, "cli", 35);
}

#[test]
fn bad_scene_files_name_the_file_the_element_and_the_line() {
    let s = |name: &str, from: &str, to: &str, says: &[&str]| {
        case(name)
            .file("s.toml", scene_with(from, to))
            .run("render s.toml -o o.exr")
            .fails(says)
    };
    let p = |name: &str, extra: &str, says: &[&str]| {
        case(name)
            .file("s.toml", scene_plus(extra))
            .run("render s.toml -o o.exr")
            .fails(says)
    };
    let cases = vec![
        case("not TOML").file("s.toml", "[camera\nfov = ").run("render s.toml -o o.exr").fails(&["s.toml", "line 1"]),
        s("fov as a word", "fov = 40", "fov = \"wide\"", &["s.toml", "line 4", "fov"]),
        s("fov 0", "fov = 40", "fov = 0", &["s.toml", "[camera]", "line 1", "fov"]),
        s("fov 180", "fov = 40", "fov = 180", &["[camera]", "fov"]),
        s("resolution zero", "resolution = [8, 8]", "resolution = [0, 8]", &["resolution"]),
        s("resolution negative", "resolution = [8, 8]", "resolution = [-8, 8]", &["s.toml", "line 5"]),
        s("unknown camera key", "fov = 40", "fov = 40\nzoom = 2", &["s.toml", "zoom"]),
        s("position not finite", "position = [0, 0, -4]", "position = [nan, 0, -4]", &["[camera]", "position"]),
        s("look_at equals position", "look_at = [0, 0, 0]", "look_at = [0, 0, -4]", &["[camera]", "line 1", "look_at"]),
        s("up parallel to the view", "fov = 40", "fov = 40\nup = [0, 0, 1]", &["[camera]", "line 1", "up"]),
        s("aperture without focus", "fov = 40", "fov = 40\naperture_radius = 0.1", &["[camera]", "focus_distance"]),
        s("tent filter of radius 0", "fov = 40", "fov = 40\nfilter = \"tent\"\nfilter_radius = 0", &["[camera]", "radius", "(0, 16]"]),
        s("gaussian filter with a NaN stddev", "fov = 40", "fov = 40\nfilter = \"gaussian\"\nfilter_stddev = nan", &["[camera]", "stddev"]),
        s("filter radius on the wrong filter", "fov = 40", "fov = 40\nfilter = \"gaussian\"\nfilter_radius = 1", &["[camera]", "filter_radius"]),
        s("unknown filter", "fov = 40", "fov = 40\nfilter = \"mitchell\"", &["[camera]", "mitchell"]),
        s("negative aperture", "fov = 40", "fov = 40\naperture_radius = -0.1\nfocus_distance = 2", &["[camera]", "aperture_radius"]),
        s("negative near clip", "fov = 40", "fov = 40\nnear_clip = -1", &["[camera]", "near_clip"]),
        s("spp 0 in the file", "spp = 1", "spp = 0", &["s.toml", "spp"]),
        s("max_depth -5 in the file", "spp = 1", "spp = 1\nmax_depth = -5", &["[render]", "max_depth -5"]),
        s("wave_size in the file (a render option, not a setting)", "spp = 1", "spp = 1\nwave_size = 4096", &["[render]", "wave_size"]),
        s("rr_survival 0 in the file", "spp = 1", "spp = 1\nrr_survival = 0.0", &["rr_survival"]),
        s("clamp negative in the file", "spp = 1", "spp = 1\nclamp = -1.0", &["clamp"]),
        s("unknown render key", "spp = 1", "spp = 1\nsamples = 4", &["samples"]),
        s("unknown material type", "type = \"diffuse\"", "type = \"velvet\"", &["s.toml", "velvet"]),
        s("albedo above 1", "albedo = [0.5, 0.5, 0.5]", "albedo = [1.5, 0.5, 0.5]", &["materials.white", "albedo", "<= 1"]),
        s("albedo negative", "albedo = [0.5, 0.5, 0.5]", "albedo = [-0.5, 0.5, 0.5]", &["materials.white", "albedo"]),
        s("albedo NaN", "albedo = [0.5, 0.5, 0.5]", "albedo = [nan, 0.5, 0.5]", &["materials.white", "albedo"]),
        s("albedo with two numbers", "albedo = [0.5, 0.5, 0.5]", "albedo = [0.5, 0.5]", &["s.toml", "line"]),
        s("unknown material reference", "material = \"white\"", "material = \"black\"", &["shapes[0]", "black"]),
        s("sphere radius 0", "radius = 1", "radius = 0", &["shapes[0]", "radius"]),
        s("sphere radius negative", "radius = 1", "radius = -1", &["shapes[0]", "radius"]),
        s("sphere radius infinite", "radius = 1", "radius = inf", &["shapes[0]", "radius"]),
        s("sphere center NaN", "center = [0, 0, 0]", "center = [0, nan, 0]", &["shapes[0]", "finite"]),
        s("unknown shape type", "type = \"sphere\"", "type = \"torus\"", &["s.toml", "torus"]),
        s("background negative", "radiance = [1, 1, 1]", "radiance = [-1, 1, 1]", &["[background]", "radiance"]),
        s("background huge", "radiance = [1, 1, 1]", "radiance = [1e31, 1, 1]", &["[background]", "1e30"]),
        p("metal roughness above 1", "[materials.m]\ntype = \"metallic_roughness\"\nalbedo = [1, 1, 1]\nroughness = 2\nmetalness = 1\n", &["materials.m", "roughness"]),
        p("conductor preset unknown", "[materials.m]\ntype = \"conductor\"\npreset = \"Unobtainium\"\n", &["materials.m", "Unobtainium", "Au"]),
        p("conductor eta without k", "[materials.m]\ntype = \"conductor\"\neta = [0.2, 0.9, 1.1]\n", &["materials.m", "eta and k"]),
        p("conductor negative k", "[materials.m]\ntype = \"conductor\"\neta = [0.2, 0.9, 1.1]\nk = [3, -1, 2]\n", &["materials.m", "k"]),
        p("conductor preset and eta", "[materials.m]\ntype = \"conductor\"\npreset = \"Au\"\neta = [1, 1, 1]\nk = [1, 1, 1]\n", &["materials.m", "not both"]),
        p("conductor alpha above 1", "[materials.m]\ntype = \"conductor\"\nalpha = 3\n", &["materials.m", "alpha", "[0, 1]"]),
        p("alpha_u without alpha_v", "[materials.m]\ntype = \"conductor\"\nalpha_u = 0.2\n", &["materials.m", "alpha_u and alpha_v"]),
        p("roughness and alphas", "[materials.m]\ntype = \"metallic_roughness\"\nalbedo = [1, 1, 1]\nroughness = 0.5\nalpha_u = 0.1\nalpha_v = 0.2\nmetalness = 0\n", &["materials.m", "not both"]),
        p("no roughness at all", "[materials.m]\ntype = \"rough_dielectric\"\nior = 1.5\n", &["materials.m", "roughness"]),
        p("alpha_v above 1", "[materials.m]\ntype = \"rough_dielectric\"\nior = 1.5\nalpha_u = 0.1\nalpha_v = 1.5\n", &["materials.m", "alpha_v", "[0, 1]"]),
        p("unknown distribution", "[materials.m]\ntype = \"conductor\"\nalpha = 0.1\ndistribution = \"phong\"\n", &["phong", "ggx", "beckmann"]),
        p("plastic of index 1", "[materials.m]\ntype = \"plastic\"\nior = 1\n", &["materials.m", "ior", "not 1"]),
        p("plastic diffuse above 1", "[materials.m]\ntype = \"plastic\"\ndiffuse = [1.5, 0.5, 0.5]\n", &["materials.m", "diffuse"]),
        p("metalness NaN", "[materials.m]\ntype = \"metallic_roughness\"\nalbedo = [1, 1, 1]\nroughness = 0.5\nmetalness = nan\n", &["materials.m", "metalness"]),
        p("ior 0", "[materials.g]\ntype = \"dielectric\"\nior = 0\n", &["materials.g", "ior"]),
        p("thin ior below 1", "[materials.g]\ntype = \"thin_dielectric\"\nior = 0.5\n", &["materials.g", "ior"]),
        p("rough glass ior huge", "[materials.g]\ntype = \"rough_dielectric\"\nior = 1e9\nroughness = 0.3\n", &["materials.g", "ior"]),
        p("mirror tint above 1", "[materials.g]\ntype = \"mirror\"\ntint = [2, 1, 1]\n", &["materials.g", "tint"]),
        p("emission negative", "[[shapes]]\ntype = \"sphere\"\ncenter = [3, 0, 0]\nradius = 1\nemission = [-1, 0, 0]\n", &["shapes[1]", "emission"]),
        p("emission above 1e30", "[[shapes]]\ntype = \"sphere\"\ncenter = [3, 0, 0]\nradius = 1\nemission = [1e31, 0, 0]\n", &["shapes[1]", "emission", "1e30"]),
        p("quad with no area", "[[shapes]]\ntype = \"quad\"\ncorner = [0, 0, 0]\nedge1 = [1, 0, 0]\nedge2 = [2, 0, 0]\nmaterial = \"white\"\n", &["shapes[1]", "no area"]),
        p("quad with an infinite corner", "[[shapes]]\ntype = \"quad\"\ncorner = [inf, 0, 0]\nedge1 = [1, 0, 0]\nedge2 = [0, 1, 0]\nmaterial = \"white\"\n", &["shapes[1]", "finite"]),
        p("quad without a material", "[[shapes]]\ntype = \"quad\"\ncorner = [0, 0, 0]\nedge1 = [1, 0, 0]\nedge2 = [0, 1, 0]\n", &["shapes[1]", "material"]),
        p("background and environment", "[environment]\ntype = \"constant\"\nradiance = [1, 1, 1]\n", &["[background]", "not both"]),
        p("transform scale 0", "[[shapes]]\ntype = \"obj\"\nfile = \"m.obj\"\ntransform = { scale = 0 }\n", &["shapes[1]", "scale"]),
        p("singular matrix", "[[shapes]]\ntype = \"obj\"\nfile = \"m.obj\"\ntransform = { matrix = [[1,0,0,0],[0,1,0,0],[0,0,0,0],[0,0,0,1]] }\n", &["shapes[1]", "invertible"]),
        p("rotation without degrees", "[[shapes]]\ntype = \"obj\"\nfile = \"m.obj\"\ntransform = { rotate_axis = [0, 1, 0] }\n", &["shapes[1]", "rotate_degrees"]),
        p("zero rotation axis", "[[shapes]]\ntype = \"obj\"\nfile = \"m.obj\"\ntransform = { rotate_axis = [0, 0, 0], rotate_degrees = 10 }\n", &["shapes[1]", "rotate_axis"]),
        case("a scene with no camera").file("s.toml", "[background]\nradiance = [1, 1, 1]\n").run("render s.toml -o o.exr").fails(&["s.toml", "camera"]),
        case("an empty scene file").file("s.toml", "").run("render s.toml -o o.exr").fails(&["s.toml", "camera"]),
        case("a binary scene file").file("s.toml", vec![0u8, 159, 146, 150, 255, 1, 2]).run("render s.toml -o o.exr").fails(&["s.toml"]),
    ];
    assert_all(cases, "toml", 45);
}

#[test]
fn bad_meshes_maps_and_textures_name_the_file() {
    let obj_scene =
        |file: &str| scene_plus(&format!("[[shapes]]\ntype = \"obj\"\nfile = \"{file}\"\n"));
    let ply_scene =
        |file: &str| scene_plus(&format!("[[shapes]]\ntype = \"ply\"\nfile = \"{file}\"\n"));
    let env_scene = |file: &str| {
        camera_plus(&format!("[environment]\ntype = \"map\"\nfile = \"{file}\"\n[[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"w\"\n[materials.w]\ntype = \"diffuse\"\n"))
    };
    let tex_scene = |file: &str| {
        scene_plus(&format!("[materials.t]\ntype = \"diffuse\"\ntexture = \"{file}\"\n[[shapes]]\ntype = \"obj\"\nfile = \"m.obj\"\nmaterial = \"t\"\n"))
    };
    let ply_head = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
    let r = "render s.toml -o o.exr";
    let cases = vec![
        case("obj missing").file("s.toml", obj_scene("none.obj")).run(r).fails(&["shapes[1]", "none.obj", "does not exist"]),
        case("obj is a folder").file("s.toml", obj_scene("d.obj")).file("d.obj/x", "x").run(r).fails(&["d.obj"]),
        case("obj face index out of range").file("s.toml", obj_scene("m.obj")).file("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").run(r).fails(&["m.obj", "line 4", "vertex 9"]),
        case("obj face index 0").file("s.toml", obj_scene("m.obj")).file("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n").run(r).fails(&["m.obj", "line 4"]),
        case("obj face index negative beyond").file("s.toml", obj_scene("m.obj")).file("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -1 -2 -7\n").run(r).fails(&["m.obj", "line 4"]),
        case("obj texture index out of range").file("s.toml", obj_scene("m.obj")).file("m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/5 3/1\n").run(r).fails(&["m.obj", "line 5", "texture coordinate 5"]),
        case("obj with NaN vertices").file("s.toml", obj_scene("m.obj")).file("m.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").run(r).works(&["m.obj", "NaN or infinite"]),
        case("obj with degenerate triangles").file("s.toml", obj_scene("m.obj")).file("m.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n").run(r).works(&["m.obj", "degenerate"]),
        case("empty obj").file("s.toml", obj_scene("m.obj")).file("m.obj", "# nothing\n").run(r).works(&["m.obj", "no usable triangles"]),
        case("missing MTL is a warning naming the line").file("s.toml", obj_scene("m.obj")).file("m.obj", format!("mtllib gone.mtl\nusemtl x\n{TRIANGLE_OBJ}")).run(r).works(&["m.obj", "line 1", "gone.mtl", "grey"]),
        case("MTL colour with two numbers").file("s.toml", obj_scene("m.obj")).file("m.obj", format!("mtllib m.mtl\nusemtl x\n{TRIANGLE_OBJ}")).file("m.mtl", "newmtl x\nKd 0.5 0.5\n").run(r).fails(&["m.mtl", "line 2", "Kd"]),
        case("MTL Ke above 1e30").file("s.toml", obj_scene("m.obj")).file("m.obj", format!("mtllib m.mtl\nusemtl x\n{TRIANGLE_OBJ}")).file("m.mtl", "newmtl x\nKd 0.5 0.5 0.5\nKe 1e31 1 1\n").run(r).fails(&["Ke", "1e30"]),
        case("MTL Kd negative").file("s.toml", obj_scene("m.obj")).file("m.obj", format!("mtllib m.mtl\nusemtl x\n{TRIANGLE_OBJ}")).file("m.mtl", "newmtl x\nKd -0.5 0.5 0.5\n").run(r).fails(&["'x'", "Kd"]),
        case("MTL texture missing").file("s.toml", obj_scene("m.obj")).file("m.obj", format!("mtllib m.mtl\nusemtl x\n{TRIANGLE_OBJ}")).file("m.mtl", "newmtl x\nKd 0.5 0.5 0.5\nmap_Kd gone.png\n").run(r).fails(&["map_Kd", "gone.png"]),
        case("ply in a TOML scene").file("s.toml", ply_scene("m.ply")).file("m.ply", format!("{ply_head}-1 -1 0\n1 -1 0\n0 1 0\n3 0 1 2\n")).run(r).works(&[]).makes("o.exr"),
        case("ply missing").file("s.toml", ply_scene("none.ply")).run(r).fails(&["shapes[1]", "none.ply"]),
        case("ply truncated").file("s.toml", ply_scene("m.ply")).file("m.ply", format!("{ply_head}-1 -1 0\n1 -1 0\n0 1\n")).run(r).fails(&["shapes[1]", "m.ply"]),
        case("ply face out of range").file("s.toml", ply_scene("m.ply")).file("m.ply", format!("{ply_head}-1 -1 0\n1 -1 0\n0 1 0\n3 0 1 7\n")).run(r).fails(&["m.ply", "face 0", "vertex 7"]),
        case("ply not a ply").file("s.toml", ply_scene("m.ply")).file("m.ply", "hello\n").run(r).fails(&["m.ply", "line 1", "magic number"]),
        case("ply header with a bad count").file("s.toml", ply_scene("m.ply")).file("m.ply", "ply\nformat ascii 1.0\nelement vertex abc\nend_header\n").run(r).fails(&["m.ply", "line 3", "element vertex abc"]),
        case("ply with an unknown property type").file("s.toml", ply_scene("m.ply")).file("m.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty blob x\nend_header\n1\n").run(r).fails(&["m.ply", "line 4", "property blob x"]),
        case("binary ply cut short").file("s.toml", ply_scene("m.ply")).file("m.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\nabc").run(r).fails(&["m.ply", "end of file"]),
        case("env map missing").file("s.toml", env_scene("none.exr")).run(r).fails(&["[environment]", "none.exr"]),
        case("env map empty").file("s.toml", env_scene("e.exr")).file("e.exr", "").run(r).fails(&["[environment]", "e.exr", "empty"]),
        case("env map truncated").file("s.toml", env_scene("e.exr")).file("e.exr", exr_bytes()[..60].to_vec()).run(r).fails(&["[environment]", "e.exr", "damaged"]),
        case("env map that is a PNG named .exr").file("s.toml", env_scene("e.exr")).file("e.exr", png_bytes()).run(r).fails(&["e.exr", "PNG"]),
        case("env map with an unknown extension").file("s.toml", env_scene("e.png")).file("e.png", png_bytes()).run(r).fails(&["e.png", ".exr or .hdr"]),
        case("env map corrupt hdr").file("s.toml", env_scene("e.hdr")).file("e.hdr", "#?RADIANCE\ngarbage").run(r).fails(&["e.hdr"]),
        case("env map filter unknown").file("s.toml", camera_plus("[environment]\ntype = \"map\"\nfile = \"m.exr\"\nfilter = \"cubic\"\n")).file("m.exr", exr_bytes()).run(r).fails(&["s.toml", "cubic"]),
        case("env map nearest filter").file("s.toml", camera_plus("[environment]\ntype = \"map\"\nfile = \"m.exr\"\nfilter = \"nearest\"\n")).file("m.exr", exr_bytes()).run(r).works(&[]).makes("o.exr"),
        case("env map scale 0").file("s.toml", camera_plus("[environment]\ntype = \"map\"\nfile = \"m.exr\"\nscale = 0\n")).file("m.exr", exr_bytes()).run(r).fails(&["[environment]", "scale"]),
        case("env map rotation NaN").file("s.toml", camera_plus("[environment]\ntype = \"map\"\nfile = \"m.exr\"\nrotation_degrees = nan\n")).file("m.exr", exr_bytes()).run(r).fails(&["[environment]", "rotation"]),
        case("sky too narrow").file("s.toml", camera_plus("[environment]\ntype = \"sky\"\nwidth = 4\n")).run(r).fails(&["[environment]", "width"]),
        case("point light with a negative intensity").file("s.toml", camera_plus("[[lights]]\ntype = \"point\"\nposition = [0, 2, 0]\nintensity = [1, -1, 1]\n")).run(r).fails(&["s.toml", "lights[0]", "point", "line 9", "intensity"]),
        case("point light at infinity").file("s.toml", camera_plus("[[lights]]\ntype = \"point\"\nposition = [0, inf, 0]\nintensity = [1, 1, 1]\n")).run(r).fails(&["s.toml", "lights[0]", "finite"]),
        case("spot light aimed at itself").file("s.toml", camera_plus("[[lights]]\ntype = \"spot\"\nposition = [0, 2, 0]\nlook_at = [0, 2, 0]\nintensity = [1, 1, 1]\n")).run(r).fails(&["s.toml", "lights[0]", "spot", "direction"]),
        case("spot light wider than a hemisphere").file("s.toml", camera_plus("[[lights]]\ntype = \"spot\"\nposition = [0, 2, 0]\nlook_at = [0, 0, 0]\nintensity = [1, 1, 1]\ncutoff_angle = 120\n")).run(r).fails(&["lights[0]", "cutoff_angle", "(0, 90]"]),
        case("spot beam wider than its cutoff").file("s.toml", camera_plus("[[lights]]\ntype = \"spot\"\nposition = [0, 2, 0]\nlook_at = [0, 0, 0]\nintensity = [1, 1, 1]\ncutoff_angle = 20\nbeam_width = 30\n")).run(r).fails(&["lights[0]", "beam_width"]),
        case("directional light with no direction").file("s.toml", camera_plus("[[lights]]\ntype = \"directional\"\ndirection = [0, 0, 0]\nirradiance = [1, 1, 1]\n")).run(r).fails(&["lights[0]", "directional", "direction"]),
        case("light of an unknown type").file("s.toml", camera_plus("[[lights]]\ntype = \"laser\"\n")).run(r).fails(&["s.toml", "laser"]),
        case("xml spot with a NaN cutoff").file("s.xml", xml("<emitter type=\"spot\"><float name=\"cutoff_angle\" value=\"nan\"/></emitter>")).run("render s.xml -o o.exr").fails(&["s.xml", "cutoff_angle", "finite"]),
        case("xml spot with a negative cutoff").file("s.xml", xml("<emitter type=\"spot\"><float name=\"cutoff_angle\" value=\"-3\"/></emitter>")).run("render s.xml -o o.exr").fails(&["s.xml", "line", "<emitter type=\"spot\">", "(0, 90]"]),
        case("xml point with a negative intensity").file("s.xml", xml("<emitter type=\"point\"><rgb name=\"intensity\" value=\"1, -2, 1\"/></emitter>")).run("render s.xml -o o.exr").fails(&["s.xml", "intensity"]),
        case("xml directional with a zero direction").file("s.xml", xml("<emitter type=\"directional\"><vector name=\"direction\" x=\"0\" y=\"0\" z=\"0\"/></emitter>")).run("render s.xml -o o.exr").fails(&["s.xml", "line", "direction"]),
        case("xml point light renders").file("s.xml", xml("<emitter type=\"point\"><point name=\"position\" x=\"0\" y=\"2\" z=\"-2\"/></emitter><shape type=\"sphere\"/>")).run("render s.xml -o o.exr").works(&[]).makes("o.exr"),
        case("sky with a sun wider than the sky").file("s.toml", camera_plus("[environment]\ntype = \"sky\"\nsun_angle_degrees = 400\nwidth = 16\n")).run(r).fails(&["[environment]", "sun_angle_degrees", "(0, 180]"]),
        case("near clip beyond everything").file("s.toml", scene_with("fov = 40", "fov = 40\nnear_clip = 1e30")).run(r).works(&["near_clip", "beyond all geometry"]),
        case("sky with no sun direction").file("s.toml", camera_plus("[environment]\ntype = \"sky\"\nsun_direction = [0, 0, 0]\nwidth = 16\n")).run(r).fails(&["[environment]", "sun_direction"]),
        case("sky with a negative sun").file("s.toml", camera_plus("[environment]\ntype = \"sky\"\nsun_radiance = [-1, 0, 0]\nwidth = 16\n")).run(r).fails(&["[environment]", "sun_radiance"]),
        case("texture missing").file("s.toml", tex_scene("none.png")).file("m.obj", TRIANGLE_OBJ).run(r).fails(&["materials.t", "none.png"]),
        case("texture corrupt").file("s.toml", tex_scene("t.png")).file("m.obj", TRIANGLE_OBJ).file("t.png", "not a png").run(r).fails(&["materials.t", "t.png"]),
        case("texture empty").file("s.toml", tex_scene("t.png")).file("m.obj", TRIANGLE_OBJ).file("t.png", "").run(r).fails(&["materials.t", "t.png"]),
    ];
    assert_all(cases, "mesh", 30);
}

#[test]
fn bad_mitsuba_xml_is_refused_by_file_and_line() {
    let r = "render s.xml -o o.exr";
    let nested = |n: usize| {
        xml(&format!(
            "<shape type=\"sphere\">{}<bsdf type=\"diffuse\"/>{}</shape>",
            "<bsdf type=\"twosided\">".repeat(n),
            "</bsdf>".repeat(n)
        ))
    };
    let cases = vec![
        case("malformed").file("s.xml", "<scene version=\"3.0.0\"><shape>").run(r).fails(&["s.xml", "malformed XML"]),
        case("wrong version").file("s.xml", "<scene version=\"0.6.0\"></scene>").run(r).fails(&["s.xml", "line 1", "0.6.0"]),
        case("sensor without a fov").file("s.xml", "<scene version=\"3.0.0\"><sensor type=\"perspective\"/><shape type=\"sphere\"/></scene>").run(r).fails(&["s.xml", "line 1", "<sensor", "fov"]),
        case("no sensor").file("s.xml", "<scene version=\"3.0.0\"><shape type=\"sphere\"/></scene>").run(r).fails(&["no <sensor>"]),
        case("bsdf that contains itself").file("s.xml", xml("<bsdf type=\"twosided\" id=\"a\"><ref id=\"a\"/></bsdf>\n<shape type=\"sphere\"><ref id=\"a\"/></shape>")).run(r).fails(&["s.xml", "line", "cycle", "a -> a"]),
        case("two bsdfs that contain each other").file("s.xml", xml("<bsdf type=\"twosided\" id=\"a\"><ref id=\"b\"/></bsdf>\n<bsdf type=\"twosided\" id=\"b\"><ref id=\"a\"/></bsdf>\n<shape type=\"sphere\"><ref id=\"a\"/></shape>")).run(r).fails(&["cycle", "a -> b -> a"]),
        case("a file that includes itself").file("s.xml", xml("<include filename=\"s.xml\"/>")).run(r).fails(&["s.xml", "cycle"]),
        case("two files that include each other").file("s.xml", xml("<include filename=\"t.xml\"/>")).file("t.xml", "<scene version=\"3.0.0\"><include filename=\"s.xml\"/></scene>").run(r).fails(&["t.xml", "cycle"]),
        case("include missing").file("s.xml", xml("<include filename=\"none.xml\"/>")).run(r).fails(&["s.xml", "none.xml"]),
        case("nesting 20000 deep").file("s.xml", nested(20_000)).run(r).fails(&["s.xml", "nest deeper than"]),
        case("nesting 300 deep").file("s.xml", nested(300)).run(r).fails(&["s.xml", "nest deeper than"]),
        case("nesting 200 deep works").file("s.xml", nested(200)).run(r).works(&[]).makes("o.exr"),
        case("unknown ref").file("s.xml", xml("<shape type=\"sphere\"><ref id=\"nope\"/></shape>")).run(r).fails(&["s.xml", "unknown id 'nope'"]),
        case("id used twice").file("s.xml", xml("<bsdf type=\"diffuse\" id=\"a\"/><bsdf type=\"diffuse\" id=\"a\"/>")).run(r).fails(&["id 'a' is used twice"]),
        case("undefined parameter").file("s.xml", xml("<shape type=\"sphere\"><float name=\"radius\" value=\"$r\"/></shape>")).run(r).fails(&["s.xml", "$r"]),
        case("participating media").file("s.xml", xml("<medium type=\"homogeneous\"/>")).run(r).fails(&["media"]),
        case("ply missing").file("s.xml", xml("<shape type=\"ply\"><string name=\"filename\" value=\"none.ply\"/></shape>")).run(r).fails(&["s.xml", "none.ply"]),
        case("ply corrupt names no parser internals").file("s.xml", xml("<shape type=\"ply\"><string name=\"filename\" value=\"m.ply\"/></shape>")).file("m.ply", "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\n").run(r).fails(&["m.ply"]),
        case("obj missing").file("s.xml", xml("<shape type=\"obj\"><string name=\"filename\" value=\"none.obj\"/></shape>")).run(r).fails(&["s.xml", "none.obj"]),
        case("envmap missing").file("s.xml", "<scene version=\"3.0.0\"><sensor type=\"perspective\"><float name=\"fov\" value=\"40\"/></sensor><emitter type=\"envmap\"><string name=\"filename\" value=\"none.exr\"/></emitter></scene>").run(r).fails(&["s.xml", "none.exr"]),
        case("radius negative").file("s.xml", xml("<shape type=\"sphere\"><float name=\"radius\" value=\"-1\"/></shape>")).run(r).fails(&["s.xml", "radius"]),
        case("a number that is not").file("s.xml", xml("<shape type=\"sphere\"><float name=\"radius\" value=\"big\"/></shape>")).run(r).fails(&["s.xml", "big"]),
        case("empty file").file("s.xml", "").run(r).fails(&["s.xml"]),
        case("a DTD").file("s.xml", "<!DOCTYPE x [<!ENTITY a \"aaaaaaaaaa\">]><scene version=\"3.0.0\"/>").run(r).fails(&["s.xml"]),
    ];
    assert_all(cases, "xml", 20);
}

#[test]
fn one_far_triangle_does_not_wipe_out_the_scene() {
    // A Cornell box with one extra triangle far away renders like the box alone: the scene's
    // normalising frame must not round the box to a point. The box's lights make every pixel
    // depend on its geometry, so a broken frame shows as a black or badly wrong image.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let box_scene = std::fs::read_to_string(root.join("scenes/cornell-box.toml")).unwrap();
    let dir = case_dir("far");
    for f in ["walls.obj", "blocks.obj", "cornell-box.mtl"] {
        std::fs::create_dir_all(dir.join("cornell-box")).unwrap();
        std::fs::copy(
            root.join("scenes/cornell-box").join(f),
            dir.join("cornell-box").join(f),
        )
        .unwrap();
    }
    std::fs::write(dir.join("box.toml"), &box_scene).unwrap();
    let render = |scene: &str, out: &str| -> Output {
        Command::new(BIN)
            .args([
                "render",
                scene,
                "-o",
                out,
                "--spp",
                "8",
                "--resolution",
                "32x32",
                "--quiet",
            ])
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    let reference = render("box.toml", "box.exr");
    assert!(reference.status.success());
    let (_, _, base) = wavepath::output::read_exr(&dir.join("box.exr")).unwrap();
    let base_mean: f64 = base.iter().map(|p| p[1] as f64).sum::<f64>() / base.len() as f64;
    for at in ["1e8", "1e12", "1e20", "1e38"] {
        let obj = format!("v {at} {at} {at}\nv {at} 0 {at}\nv 0 {at} {at}\nf 1 2 3\n");
        std::fs::write(dir.join("far.obj"), obj).unwrap();
        let scene = format!("{box_scene}\n[[shapes]]\ntype = \"obj\"\nfile = \"far.obj\"\n");
        std::fs::write(dir.join("far.toml"), scene).unwrap();
        let out = render("far.toml", "far.exr");
        assert!(
            out.status.success() && crashed(&out).is_none(),
            "{at}: {out:?}"
        );
        let (_, _, px) = wavepath::output::read_exr(&dir.join("far.exr")).unwrap();
        let mean: f64 = px.iter().map(|p| p[1] as f64).sum::<f64>() / px.len() as f64;
        // Same seed, same paths where nothing hits the far triangle: the means agree far
        // inside the 8-spp noise (a box rounded to a point is black or off by tens of percent).
        assert!(
            (mean / base_mean - 1.0).abs() < 0.01,
            "{at}: mean {mean} vs {base_mean}"
        );
        let err = String::from_utf8_lossy(&out.stderr);
        if at == "1e38" || at == "1e20" {
            assert!(
                err.contains("far.obj") && err.contains("skipped 1 triangle"),
                "{at}: {err}"
            );
        }
        assert!(
            !err.contains("walls.obj") && !err.contains("blocks.obj"),
            "{at}: {err}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn one_far_sphere_does_not_wipe_out_a_scene_of_spheres() {
    // The same for a scene without triangles: a sphere 1e9 away beside unit spheres.
    let dir = case_dir("far-sphere");
    let render = |extra: &str, out: &str| -> Vec<[f32; 3]> {
        std::fs::write(dir.join("s.toml"), scene_plus(extra)).unwrap();
        let o = Command::new(BIN)
            .args(["render", "s.toml", "-o", out, "--spp", "4", "--quiet"])
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(o.status.success() && crashed(&o).is_none(), "{o:?}");
        wavepath::output::read_exr(&dir.join(out)).unwrap().2
    };
    let near =
        "[[shapes]]\ntype = \"sphere\"\ncenter = [1.5, 0, 0]\nradius = 0.5\nmaterial = \"white\"\n";
    let alone = render(near, "a.exr");
    let far = format!("{near}[[shapes]]\ntype = \"sphere\"\ncenter = [1e9, 1e9, 1e9]\nradius = 1\nmaterial = \"white\"\n");
    let with_far = render(&far, "b.exr");
    let mean = |px: &[[f32; 3]]| px.iter().map(|p| p[1] as f64).sum::<f64>() / px.len() as f64;
    let (a, b) = (mean(&alone), mean(&with_far));
    assert!((b / a - 1.0).abs() < 0.01, "{b} vs {a}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn loading_is_linear_in_the_number_of_elements() {
    // 100,000 TOML spheres (about 6 MB) load in well under the 2 s the issue allows; a quadratic
    // loader took 12 s for 20,000. Measured as the load time the summary line prints.
    let mut s = String::from(SCENE);
    for i in 0..100_000 {
        s += &format!(
            "[[shapes]]\ntype = \"sphere\"\ncenter = [{}, {}, 5]\nradius = 0.3\nmaterial = \"white\"\n",
            i % 400,
            i / 400
        );
    }
    let dir = case_dir("linear");
    std::fs::write(dir.join("s.toml"), s).unwrap();
    let out = Command::new(BIN)
        .args(["render", "s.toml", "-o", "o.exr", "--quiet"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let ms: f64 = err
        .split("loaded in ")
        .nth(1)
        .and_then(|t| t.split(" ms").next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no load time in {err}"));
    assert!(err.contains("100001 primitives"), "{err}");
    // Generous for a loaded CI machine: linear loading takes ~1 s here, quadratic took minutes.
    assert!(ms < 6000.0, "loading 100,000 shapes took {ms} ms");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn xml_defaults_and_refs_load_in_linear_time() {
    // 20,000 <default>s, 20,000 shapes naming them and 20,000 ids: a quadratic substitution or
    // id table would take minutes; linear loading takes well under a second here.
    let mut body = String::new();
    for i in 0..20_000 {
        body += &format!("<default name=\"r{i}\" value=\"0.{}\"/>\n", 1 + i % 8);
    }
    body += XML_HEAD.trim_start_matches("<scene version=\"3.0.0\">");
    for i in 0..20_000 {
        body += &format!(
            "<bsdf type=\"diffuse\" id=\"m{i}\"/><shape type=\"sphere\"><point name=\"center\" x=\"{}\" y=\"{}\" z=\"5\"/><float name=\"radius\" value=\"$r{i}\"/><ref id=\"m{i}\"/></shape>\n",
            i % 200,
            i / 200
        );
    }
    let dir = case_dir("xml-linear");
    std::fs::write(
        dir.join("s.xml"),
        format!("<scene version=\"3.0.0\">{body}</scene>"),
    )
    .unwrap();
    let start = Instant::now();
    let out = Command::new(BIN)
        .args(["render", "s.xml", "-o", "o.exr", "--quiet"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && err.contains("20000 primitives"),
        "{err}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(10),
        "{:?}",
        start.elapsed()
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Starts a long render, waits until it is rendering (or `wait` has passed), sends `signal`.
fn render_and_signal(dir: &Path, scene: &str, signal: &str, wait: Duration, twice: bool) -> Output {
    let child = Command::new(BIN)
        .args(["render", scene, "-o", "out.exr", "--quiet"])
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id().to_string();
    std::thread::sleep(wait);
    let send = || {
        Command::new("kill")
            .args([&format!("-{signal}"), &pid])
            .stderr(Stdio::null())
            .status()
            .unwrap()
            .success()
    };
    assert!(send(), "the render exited before the first signal");
    if twice {
        // The render may already have written its image and exited: then there is no one to
        // signal, which is fine.
        std::thread::sleep(Duration::from_millis(50));
        send();
    }
    let start = Instant::now();
    let out = child.wait_with_output().unwrap();
    assert!(start.elapsed() < Duration::from_secs(60), "did not stop");
    out
}

#[test]
fn stop_signals_write_what_is_done_and_never_touch_the_output_while_loading() {
    let dir = case_dir("signals");
    let long = scene_with("spp = 1", "spp = 10000000")
        .into_iter()
        .collect::<Vec<u8>>();
    let long = String::from_utf8(long)
        .unwrap()
        .replace("[8, 8]", "[64, 64]");
    std::fs::write(dir.join("long.toml"), &long).unwrap();
    for signal in ["INT", "TERM", "HUP"] {
        std::fs::write(dir.join("out.exr"), OLD).unwrap();
        let out = render_and_signal(
            &dir,
            "long.toml",
            signal,
            Duration::from_millis(1500),
            false,
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{signal}: {err}");
        assert!(
            err.contains("stopping") && err.contains("wrote out.exr"),
            "{signal}: {err}"
        );
        let (w, h, px) = wavepath::output::read_exr(&dir.join("out.exr")).unwrap();
        assert_eq!((w, h), (64, 64), "{signal}");
        assert!(px.iter().all(|p| p[1] > 0.0), "{signal}: unrendered pixels");
        assert!(
            leftovers(&dir).is_empty(),
            "{signal}: {:?}",
            leftovers(&dir)
        );
    }
    // A stop while loading (a big procedural sky takes seconds to build) exits at once and
    // leaves the old output as it was.
    let sky = camera_plus("[environment]\ntype = \"sky\"\nwidth = 16384\n");
    std::fs::write(dir.join("sky.toml"), sky).unwrap();
    for signal in ["TERM", "INT"] {
        std::fs::write(dir.join("out.exr"), OLD).unwrap();
        let out = render_and_signal(&dir, "sky.toml", signal, Duration::from_millis(300), false);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{signal}: {err}");
        assert!(err.contains("while loading"), "{signal}: {err}");
        assert_eq!(std::fs::read(dir.join("out.exr")).unwrap(), OLD, "{signal}");
    }
    // A second signal exits at once, before the image is written.
    std::fs::write(dir.join("out.exr"), OLD).unwrap();
    let out = render_and_signal(&dir, "long.toml", "TERM", Duration::from_millis(1500), true);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(crashed(&out).is_none(), "{err}");
    let now = std::fs::read(dir.join("out.exr")).unwrap();
    // Either the old file or a complete new image, never a truncated one.
    assert!(now == OLD || wavepath::output::read_exr(&dir.join("out.exr")).is_ok());
    // Thousands of threads are capped, and a stop still works.
    std::fs::write(dir.join("out.exr"), OLD).unwrap();
    let child = Command::new(BIN)
        .args([
            "render",
            "long.toml",
            "-o",
            "out.exr",
            "--quiet",
            "--threads",
            "10000",
        ])
        .current_dir(&dir)
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("far above") && err.contains("wrote out.exr"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_closed_stdout_does_not_lose_the_image() {
    let dir = case_dir("stdout");
    std::fs::write(dir.join("s.toml"), SCENE).unwrap();
    let mut child = Command::new(BIN)
        .args(["render", "s.toml", "-o", "out.exr", "--quiet"])
        .current_dir(&dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // like `| true`: the reader is gone before anything is printed
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success() && crashed(&out).is_none(), "{out:?}");
    assert!(wavepath::output::read_exr(&dir.join("out.exr")).is_ok());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn converge_reference_cache_follows_the_scene_content() {
    // Edit the scene (10x emission) between two runs: the second must not reuse the first's
    // reference. The relMSE of a render against its own scene's reference stays small.
    let dir = case_dir("converge");
    let lit = |e: &str| {
        camera_plus(&format!("[materials.w]\ntype = \"diffuse\"\n[[shapes]]\ntype = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"w\"\n[[shapes]]\ntype = \"sphere\"\ncenter = [0, 3, -2]\nradius = 1\nemission = [{e}, {e}, {e}]\n"))
    };
    let run = || {
        let out = Command::new(BIN)
            .args([
                "converge",
                "s.toml",
                "--ref-spp",
                "64",
                "--start-spp",
                "16",
                "--max-spp",
                "16",
                "--resolution",
                "16x16",
            ])
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        let table = String::from_utf8_lossy(&out.stdout).to_string();
        let row = table.lines().nth(1).unwrap().to_string();
        let relmse: f64 = row.split(',').nth(4).unwrap().parse().unwrap();
        (relmse, String::from_utf8_lossy(&out.stderr).to_string())
    };
    std::fs::write(dir.join("s.toml"), lit("1")).unwrap();
    let (first, err1) = run();
    assert!(err1.contains("rendering 64 spp"), "{err1}");
    let (again, err2) = run();
    assert!(err2.contains("cached"), "{err2}");
    assert_eq!(first, again);
    std::fs::write(dir.join("s.toml"), lit("10")).unwrap();
    let (edited, err3) = run();
    assert!(
        err3.contains("rendering 64 spp"),
        "the edited scene reused the old reference: {err3}"
    );
    assert!(edited < 1.0 && first < 1.0, "{first} {edited}");
    std::fs::remove_dir_all(&dir).ok();
}
