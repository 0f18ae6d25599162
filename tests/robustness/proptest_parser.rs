//! Property tests of the scene parser: arbitrary text and randomly corrupted valid scenes never
//! panic; they parse, or fail with a message naming the file; what parses renders finite.

use proptest::prelude::*;
use std::path::Path;
use wavepath::{parse_scene, render, Overrides, RenderOptions};

const VALID: &str = r#"
[camera]
position = [0, 0, -4]
look_at = [0, 0, 0]
fov = 40
resolution = [4, 4]

[render]
spp = 1
max_depth = 3

[background]
radiance = [1, 1, 1]

[materials.a]
type = "metallic_roughness"
albedo = [0.5, 0.5, 0.5]
roughness = 0.5
metalness = 0.5

[[shapes]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "a"

[[shapes]]
type = "quad"
corner = [-1, -1, 2]
edge1 = [2, 0, 0]
edge2 = [0, 2, 0]
emission = [5, 5, 5]
"#;

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<f64>().prop_map(|x| format!("{x:?}")),
        (-1e6f64..1e6).prop_map(|x| format!("{x}")),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        Just("0".to_string()),
        Just("-1".to_string()),
        Just("1e308".to_string()),
        Just("\"text\"".to_string()),
    ]
}

fn check(src: &str) {
    match parse_scene(src, "prop.toml", Path::new("."), &Overrides::default()) {
        Ok(scene) => {
            let out = render(&scene, &RenderOptions::default());
            assert_eq!(out.film.nonfinite(), 0, "non-finite samples for\n{src}");
        }
        Err(e) => assert!(
            e.0.contains("prop.toml"),
            "error without the file name: {e}"
        ),
    }
}

proptest! {
    // A fixed seed (the same cases every run) and room for rejected draws (the default cap of
    // 1,024 made the intersection properties, which reject a third of theirs, fail one run in ten).
    #![proptest_config(ProptestConfig {
        cases: 256,
        max_global_rejects: 1 << 20,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed),
        ..ProptestConfig::default()
    })]

    #[test]
    fn arbitrary_text_never_panics(s in "\\PC{0,400}") {
        let _ = parse_scene(&s, "prop.toml", Path::new("."), &Overrides::default());
    }

    #[test]
    fn corrupted_numbers_parse_or_fail_cleanly(which in 0usize..40, value in number()) {
        // Replace the which-th number of the valid scene.
        let mut count = 0;
        let mut out = String::new();
        let mut chars = VALID.chars().peekable();
        while let Some(c) = chars.next() {
            let starts = (c.is_ascii_digit() || c == '-') && !out.ends_with(|p: char| p.is_alphanumeric() || p == '_' || p == '.');
            if starts {
                let mut tok = c.to_string();
                while let Some(&d) = chars.peek() {
                    if d.is_ascii_digit() || d == '.' || d == 'e' || d == '-' { tok.push(d); chars.next(); } else { break; }
                }
                out += &if count == which { value.clone() } else { tok };
                count += 1;
            } else {
                out.push(c);
            }
        }
        check(&out);
    }

    #[test]
    fn dropped_lines_parse_or_fail_cleanly(drop in proptest::collection::vec(any::<bool>(), 40)) {
        let src: String = VALID.lines().zip(drop.iter().cycle()).filter(|(_, d)| !**d).map(|(l, _)| format!("{l}\n")).collect();
        check(&src);
    }
}
