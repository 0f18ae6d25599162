//! The same scene and seed give the same image, bit for bit, on any thread count and wave size.

use crate::common;

use std::path::Path;
use wavepath::sampling::SamplerKind;
use wavepath::{load_scene, render, Overrides, RenderOptions};

fn film_bits(sampler: SamplerKind, threads: usize, wave_size: usize, seed: u64) -> Vec<u64> {
    let o = Overrides {
        sampler: Some(sampler),
        spp: Some(4),
        width: Some(48),
        height: Some(48),
        seed: Some(seed),
        ..Default::default()
    };
    let scene = load_scene(Path::new("scenes/cornell-box.toml"), &o).unwrap();
    let opts = RenderOptions {
        threads,
        wave_size,
        ..Default::default()
    };
    common::film_bits(&render(&scene, &opts).film)
}

#[test]
fn identical_for_threads_and_wave_sizes() {
    for s in [
        SamplerKind::Independent,
        SamplerKind::PaddedSobol,
        SamplerKind::Sobol,
    ] {
        let reference = film_bits(s, 1, 4096, 5);
        assert_eq!(reference, film_bits(s, 2, 4096, 5), "{s:?}: 1 vs 2 threads");
        assert_eq!(
            reference,
            film_bits(s, 2, 333, 5),
            "{s:?}: wave 4096 vs 333"
        );
        assert_eq!(reference, film_bits(s, 1, 64, 5), "{s:?}: wave 4096 vs 64");
        assert_ne!(
            reference,
            film_bits(s, 1, 4096, 6),
            "{s:?}: a different seed must change the image"
        );
    }
}

/// Every vector level this CPU runs gives the same image bit for bit (the lane operations are the
/// scalar tests' IEEE operations; no level contracts or reorders arithmetic), on a triangle
/// scene, a sphere scene and a sky-lit one; a level the CPU lacks is refused before rendering.
#[test]
fn identical_for_every_vector_level() {
    use wavepath::simd::Isa;
    let levels: Vec<Isa> = Isa::ALL.into_iter().filter(|l| l.supported()).collect();
    for scene_file in [
        "scenes/cornell-box.toml",
        "scenes/cornell-spheres.toml",
        "scenes/sun-sky.toml",
    ] {
        let o = Overrides {
            spp: Some(2),
            width: Some(40),
            height: Some(32),
            ..Default::default()
        };
        let scene = load_scene(Path::new(scene_file), &o).unwrap();
        let bits = |isa: Isa| {
            let out = render(
                &scene,
                &RenderOptions {
                    isa: Some(isa),
                    wave_size: 500,
                    ..Default::default()
                },
            );
            assert_eq!(out.isa, Some(isa));
            assert!(out
                .summary()
                .contains(&format!("{} ({} lanes)", isa.name(), isa.width())));
            common::film_bits(&out.film)
        };
        let reference = bits(levels[0]);
        for &isa in &levels[1..] {
            assert_eq!(
                reference,
                bits(isa),
                "{scene_file}: {:?} vs {:?}",
                levels[0],
                isa
            );
        }
    }
    for isa in Isa::ALL.into_iter().filter(|l| !l.supported()) {
        let opts = RenderOptions {
            isa: Some(isa),
            ..Default::default()
        };
        let e = opts.validate().unwrap_err();
        assert!(e.contains("not supported by this CPU"), "{e}");
    }
}

/// The diffuse and metallic-roughness groups shaded in SIMD lanes (`wavefront::shade_lanes`)
/// leave every path with the bits the scalar shading gives it: the same image, at every vector
/// level, for every light strategy and two samplers, on scenes whose lights take each of the
/// lanes' routes (triangle emitters in lanes; sphere emitters, point, spot and directional lights
/// and the sky sampled by the scalar code), textured and constant albedo, metallic-roughness
/// from rough dielectric to polished metal (material-showcase, sun-sky), and both of the sky's
/// sides.
#[test]
fn lane_shading_gives_the_scalar_image() {
    use wavepath::scene::LightStrategy;
    use wavepath::simd::Isa;
    let levels: Vec<Isa> = Isa::ALL.into_iter().filter(|l| l.supported()).collect();
    for scene_file in [
        "scenes/cornell-box.toml",
        "scenes/cornell-spheres.toml",
        "scenes/assignment.toml",
        "scenes/sun-sky.toml",
        "scenes/material-showcase.toml",
        "tests/xml/delta-lights.xml",
    ] {
        for strategy in [
            LightStrategy::Mis,
            LightStrategy::LightOnly,
            LightStrategy::BsdfOnly,
        ] {
            for sampler in [SamplerKind::PaddedSobol, SamplerKind::Independent] {
                let bits = |lanes: bool, isa: Isa| {
                    let o = Overrides {
                        spp: Some(2),
                        width: Some(32),
                        height: Some(24),
                        light_strategy: Some(strategy),
                        sampler: Some(sampler),
                        lane_shading: Some(lanes),
                        ..Default::default()
                    };
                    let scene = load_scene(Path::new(scene_file), &o).unwrap();
                    let kinds = scene.material_kinds();
                    use wavepath::materials::MaterialKind;
                    assert!(kinds.contains(&MaterialKind::Diffuse));
                    if scene_file.contains("showcase") || scene_file.contains("sun-sky") {
                        assert!(kinds.contains(&MaterialKind::MetallicRoughness));
                    }
                    let opts = RenderOptions {
                        isa: Some(isa),
                        wave_size: 300,
                        ..Default::default()
                    };
                    common::film_bits(&render(&scene, &opts).film)
                };
                let scalar = bits(false, levels[0]);
                for &isa in &levels {
                    assert!(
                        scalar == bits(true, isa),
                        "{scene_file}, {strategy:?}, {sampler:?}, {isa:?}: lanes differ"
                    );
                }
            }
        }
    }
}
