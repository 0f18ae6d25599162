//! Render settings: what image a render computes (resolution, samples, depth, seed, estimator
//! switches). One type, `RenderSettings`, and one patch, `Overrides`: a scene file's `[render]`
//! table and the command line's flags are both an `Overrides`, applied in that order over the
//! defaults and then validated (`RenderSettings::apply`); sweeps set keys by name through the
//! same patch (`Overrides::set`). How a render executes (threads, wave size, integrator) is not a
//! setting: see `render::RenderOptions`. Reads patches; writes settings.

use crate::sampling::SamplerKind;
use crate::scene::EnvSampling;
use serde::{Deserialize, Serialize};

/// Render settings, after the scene file and command-line overrides are merged.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    /// Scattering events per path (pbrt's convention: 0 = emitters seen directly, 1 = direct light).
    /// `None` = no limit (Russian roulette alone ends paths).
    pub max_depth: Option<u32>,
    /// First depth at which Russian roulette may end a path.
    pub rr_start_depth: u32,
    /// Fixed Russian-roulette survival probability in (0, 1]; `None` = the throughput rule.
    pub rr_survival: Option<f32>,
    /// Luminance clamp per sample (> 0); `None` = no clamping.
    pub clamp: Option<f32>,
    pub seed: u64,
    pub light_strategy: LightStrategy,
    pub env_sampling: EnvSampling,
    pub sampler: crate::sampling::SamplerKind,
    /// Group hits by material kind in the shade stage (the default; off for measuring what it buys).
    pub split_by_material: bool,
    /// Shade the diffuse and metallic-roughness groups in SIMD lanes (the default; off for
    /// measuring what they buy).
    pub lane_shading: bool,
}

/// How direct light is estimated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "tools", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum LightStrategy {
    /// Light sampling and BSDF sampling combined by the power heuristic.
    #[default]
    Mis,
    /// Light sampling only (emitters hit by BSDF rays count only after delta bounces).
    LightOnly,
    /// BSDF sampling only (no shadow rays).
    BsdfOnly,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: 512,
            height: 512,
            spp: 16,
            max_depth: Some(7),
            rr_start_depth: 5,
            rr_survival: None,
            clamp: None,
            seed: 0,
            light_strategy: LightStrategy::Mis,
            env_sampling: EnvSampling::Alias,
            sampler: crate::sampling::SamplerKind::PaddedSobol,
            split_by_material: true,
            lane_shading: true,
        }
    }
}

/// Largest accepted image side and sample count; beyond these a render cannot finish or fit memory.
pub const MAX_RESOLUTION: u32 = 65_536;
pub const MAX_PIXELS: u64 = 1 << 28;
/// Depth cap that `None` (unlimited) still respects, so a path in a lossless box ends.
pub const DEPTH_HARD_LIMIT: u32 = 65_536;

impl RenderSettings {
    /// Refuses settings no render can honour, naming the field.
    pub fn validate(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "resolution {}x{} has a zero side",
                self.width, self.height
            ));
        }
        if self.width > MAX_RESOLUTION
            || self.height > MAX_RESOLUTION
            || (self.width as u64 * self.height as u64) > MAX_PIXELS
        {
            return Err(format!(
                "resolution {}x{} is too large (at most {MAX_RESOLUTION} per side and {MAX_PIXELS} pixels)",
                self.width, self.height
            ));
        }
        if self.spp == 0 {
            return Err("spp is 0: at least one sample per pixel is needed".into());
        }
        if let Some(d) = self.max_depth {
            if d > DEPTH_HARD_LIMIT {
                return Err(format!(
                    "max_depth {d} exceeds the limit {DEPTH_HARD_LIMIT} (use -1 for unlimited)"
                ));
            }
        }
        if let Some(p) = self.rr_survival {
            if !(p > 0.0 && p <= 1.0) {
                return Err(format!("rr_survival {p} must be in (0, 1]"));
            }
        }
        if let Some(c) = self.clamp {
            if !(c > 0.0 && c.is_finite()) {
                return Err(format!("clamp {c} must be a finite number > 0"));
            }
        }
        Ok(())
    }

    pub fn depth_limit(&self) -> u32 {
        self.max_depth.unwrap_or(DEPTH_HARD_LIMIT)
    }
}

/// Changes to the settings, from a scene file's `[render]` table or the command line (the same
/// keys in both; `width`, `height` and the two light switches only on the command line).
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[cfg_attr(feature = "tools", derive(clap::Args))]
#[serde(deny_unknown_fields)]
pub struct Overrides {
    /// Samples per pixel.
    #[cfg_attr(feature = "tools", arg(long))]
    pub spp: Option<u32>,
    /// Scattering events per path (pbrt convention; Mitsuba's max_depth minus 1); -1 = unlimited.
    #[cfg_attr(feature = "tools", arg(long, allow_hyphen_values = true))]
    pub max_depth: Option<i64>,
    #[serde(skip)]
    #[cfg_attr(feature = "tools", arg(long))]
    pub width: Option<u32>,
    #[serde(skip)]
    #[cfg_attr(feature = "tools", arg(long))]
    pub height: Option<u32>,
    #[cfg_attr(feature = "tools", arg(long))]
    pub seed: Option<u64>,
    /// Depth from which Russian roulette may end paths.
    #[cfg_attr(feature = "tools", arg(long))]
    pub rr_start_depth: Option<u32>,
    /// Fixed Russian-roulette survival probability (default: the throughput rule).
    #[cfg_attr(feature = "tools", arg(long, value_parser = probability))]
    pub rr_survival: Option<f32>,
    /// Clamp each sample's luminance (biased: trades fireflies for energy).
    #[cfg_attr(feature = "tools", arg(long, value_parser = positive))]
    pub clamp: Option<f32>,
    /// How direct light is estimated.
    #[cfg_attr(feature = "tools", arg(long, value_enum))]
    pub light_strategy: Option<LightStrategy>,
    /// How next-event estimation samples the environment.
    #[cfg_attr(feature = "tools", arg(long, value_enum))]
    pub env_sampling: Option<EnvSampling>,
    /// Random numbers: padded (0,2)-sequences (the default), independent, or Owen-scrambled Sobol.
    #[cfg_attr(feature = "tools", arg(long, value_enum))]
    pub sampler: Option<SamplerKind>,
    /// Group hits by material kind in the shade stage (`--no-material-split` turns it off, to
    /// measure what the grouping buys).
    #[cfg_attr(
        feature = "tools",
        arg(
            long = "no-material-split",
            num_args = 0,
            default_missing_value = "false"
        )
    )]
    pub split_by_material: Option<bool>,
    /// Shade the diffuse and metallic-roughness groups in SIMD lanes (`--scalar-shading` turns
    /// them off, to measure what the lanes buy; the image is the same).
    #[cfg_attr(
        feature = "tools",
        arg(long = "scalar-shading", num_args = 0, default_missing_value = "false")
    )]
    pub lane_shading: Option<bool>,
    /// Render without the scene's emitters (environment and point, spot, directional lights only).
    #[serde(skip)]
    #[cfg_attr(feature = "tools", arg(long))]
    pub no_area_lights: bool,
    /// Render without the scene's environment / background.
    #[serde(skip)]
    #[cfg_attr(feature = "tools", arg(long))]
    pub no_environment: bool,
}

impl Overrides {
    /// Sets `key` (a `[render]` key) from its text, as a scene file would: numbers, booleans and
    /// names (`light-only` or `light_only`). `throughput` (for rr_survival) and `none` (for clamp)
    /// remove the override, leaving the scene file's value or the default.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), String> {
        let mut table = toml::Table::try_from(&*self).map_err(|e| e.to_string())?;
        let v = value.trim();
        match (key, v) {
            ("rr_survival", "throughput") | ("clamp", "none") => {
                table.remove(key);
            }
            _ => {
                let parsed = toml::from_str::<toml::Table>(&format!("v = {v}"))
                    .ok()
                    .and_then(|mut t| t.remove("v"))
                    .unwrap_or_else(|| toml::Value::String(v.replace('-', "_")));
                table.insert(key.to_string(), parsed);
            }
        }
        let mut next: Overrides = table
            .try_into()
            .map_err(|e: toml::de::Error| format!("{key}={value}: {}", e.message()))?;
        (next.width, next.height) = (self.width, self.height);
        (next.no_area_lights, next.no_environment) = (self.no_area_lights, self.no_environment);
        *self = next;
        Ok(())
    }
}

/// A depth limit given as scattering events, -1 = unlimited; `ctx` names the source.
pub fn depth_from(v: i64, ctx: &str) -> Result<Option<u32>, String> {
    match v {
        -1 => Ok(None),
        d if d >= 0 && d <= DEPTH_HARD_LIMIT as i64 => Ok(Some(d as u32)),
        d => Err(format!(
            "{ctx}: max_depth {d} must be -1 (unlimited) or in 0..={DEPTH_HARD_LIMIT}"
        )),
    }
}

impl RenderSettings {
    /// Applies `o` over these settings, then validates them; `ctx` names the source in messages.
    pub fn apply(&mut self, o: &Overrides, ctx: &str) -> Result<(), String> {
        let s = self;
        if let Some(d) = o.max_depth {
            s.max_depth = depth_from(d, ctx)?;
        }
        s.spp = o.spp.unwrap_or(s.spp);
        s.width = o.width.unwrap_or(s.width);
        s.height = o.height.unwrap_or(s.height);
        s.seed = o.seed.unwrap_or(s.seed);
        s.rr_start_depth = o.rr_start_depth.unwrap_or(s.rr_start_depth);
        s.rr_survival = o.rr_survival.or(s.rr_survival);
        s.clamp = o.clamp.or(s.clamp);
        s.light_strategy = o.light_strategy.unwrap_or(s.light_strategy);
        s.env_sampling = o.env_sampling.unwrap_or(s.env_sampling);
        s.sampler = o.sampler.unwrap_or(s.sampler);
        s.split_by_material = o.split_by_material.unwrap_or(s.split_by_material);
        s.lane_shading = o.lane_shading.unwrap_or(s.lane_shading);
        s.validate().map_err(|e| format!("{ctx}: {e}"))
    }
}

/// A finite number (a command-line value parser).
pub fn finite(s: &str) -> Result<f32, String> {
    match s.parse::<f32>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("'{s}' is not a finite number")),
    }
}

/// A finite number > 0.
pub fn positive(s: &str) -> Result<f32, String> {
    match finite(s) {
        Ok(v) if v > 0.0 => Ok(v),
        _ => Err(format!("'{s}' must be a finite number > 0")),
    }
}

/// A probability in (0, 1].
pub fn probability(s: &str) -> Result<f32, String> {
    match finite(s) {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(format!("'{s}' must be a probability in (0, 1]")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_set_by_name_apply_in_order_and_are_validated() {
        let mut o = Overrides::default();
        o.set("spp", "32").unwrap();
        o.set("light_strategy", "light-only").unwrap();
        o.set("sampler", "sobol").unwrap();
        o.set("rr_survival", "0.5").unwrap();
        o.set("max_depth", "-1").unwrap();
        o.width = Some(64);
        o.set("clamp", "4").unwrap();
        o.set("clamp", "none").unwrap();
        let mut s = RenderSettings::default();
        s.apply(&o, "test").unwrap();
        assert_eq!((s.spp, s.width, s.max_depth), (32, 64, None));
        assert_eq!(s.light_strategy, LightStrategy::LightOnly);
        assert_eq!(s.sampler, SamplerKind::Sobol);
        assert_eq!((s.rr_survival, s.clamp), (Some(0.5), None));
        // A later patch wins; the result is validated.
        let later = Overrides {
            spp: Some(0),
            ..Default::default()
        };
        assert!(s
            .clone()
            .apply(&later, "cli")
            .unwrap_err()
            .contains("spp is 0"));
        let e = Overrides::default().set("sppp", "3").unwrap_err();
        assert!(e.contains("sppp"), "{e}");
        let e = Overrides::default().set("sampler", "halton").unwrap_err();
        assert!(e.contains("halton"), "{e}");
        let e = Overrides::default()
            .set("rr_survival", "1.5")
            .map(|_| ())
            .and_then(|_| {
                let mut o = Overrides::default();
                o.set("rr_survival", "1.5")?;
                RenderSettings::default().apply(&o, "sweep")
            });
        assert!(e.unwrap_err().contains("rr_survival 1.5"));
    }
}
