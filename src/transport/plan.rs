//! `RenderPlan`: what an integrator does for this scene (light sampling or not, the estimator
//! switches, depth and roulette limits), derived once from the scene's feature set and settings.

use crate::scene::{LightStrategy, Scene};

/// What the integrator does for this scene, derived once from its feature set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderPlan {
    /// Next-event estimation, shadow rays and MIS on emitter hits (the scene has a light:
    /// emitters or an environment).
    pub nee: bool,
    /// The scene has delta lights (sampled even when the strategy is `BsdfOnly`).
    pub delta_lights: bool,
    /// Escaped rays gather the environment (there is one).
    pub escaped: bool,
    pub env_sampling: crate::scene::EnvSampling,
    pub max_depth: u32,
    pub rr_start_depth: u32,
    /// A fixed Russian-roulette survival probability instead of the throughput rule.
    pub rr_survival: Option<f32>,
    /// Clamp each sample's luminance to this (biased; off by default).
    pub clamp: Option<f32>,
    pub seed: u64,
    pub sampler: crate::sampling::SamplerKind,
    /// How light sampling and BSDF-sampled emitter hits combine.
    pub light_strategy: LightStrategy,
    /// Shade grouped by material kind (one kernel per kind) rather than per path in queue order.
    pub split_by_material: bool,
    /// The diffuse and metallic-roughness groups are shaded in SIMD lanes
    /// (`wavefront::shade_lanes`).
    pub lane_shading: bool,
    /// The vector level the wavefront's hot stages run at.
    pub isa: crate::simd::Isa,
}

impl RenderPlan {
    pub fn new(scene: &Scene) -> RenderPlan {
        use crate::materials::MaterialKind;
        let kinds = scene.material_kinds();
        let lane_kinds = scene.settings.lane_shading
            && (kinds.contains(&MaterialKind::Diffuse)
                || kinds.contains(&MaterialKind::MetallicRoughness));
        RenderPlan {
            nee: !scene.lights.is_empty(),
            delta_lights: scene.features.delta_lights,
            escaped: scene.features.environment,
            env_sampling: scene.settings.env_sampling,
            max_depth: scene.settings.depth_limit(),
            rr_start_depth: scene.settings.rr_start_depth,
            rr_survival: scene.settings.rr_survival,
            clamp: scene.settings.clamp,
            seed: scene.settings.seed,
            sampler: scene.settings.sampler,
            light_strategy: scene.settings.light_strategy,
            // A scene with one material kind gains nothing from grouping, unless grouping is what
            // hands its hits to the lanes.
            split_by_material: scene.settings.split_by_material && (kinds.len() > 1 || lane_kinds),
            lane_shading: scene.settings.lane_shading,
            isa: crate::simd::Isa::active(),
        }
    }
}
