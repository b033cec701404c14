//! The precision settings of the deferred techniques ([`GBufferSettings`]), defined once:
//! every entry point (`player render`, the `player` window, the `shadelab` command) takes the
//! same options ([`SettingsArgs`]), and each renderer reports the settings it actually used
//! ([`Renderer::settings_used`](super::Renderer::settings_used)).
//!
//! | setting | values | default | what it changes |
//! |---|---|---|---|
//! | [`NormalEncoding`] | `Octahedral16`, `Rgba8`, `Rgba16Float` | `Octahedral16` | the G-buffer normal: 4, 4 or 8 bytes per pixel |
//! | [`LightFormat`] | `Rgba16Float`, `Rgba32Float`, `Rg11b10Float` | `Rgba16Float` | each light buffer of deferred and inferred lighting: 8, 16 or 4 bytes per pixel |
//! | `inferred_scale` | 0.1 ..= 1.0 per axis | 0.7 | inferred lighting's G-buffer and light-buffer resolution |
//! | [`GridSettings`] `tile_size` | 4 ..= 256 pixels | 16 | clustered forward's screen tiles |
//! | [`GridSettings`] `slices` | 1 ..= 64 | 64 | clustered forward's exponential depth slices |
//! | [`GridSettings`] `cluster_budget` | 2 ..= 1024, even | 64 | lights one cluster holds (more are counted as overflow) |
//! | [`GridSettings`] `tile_budget` | 1 ..= 1024 | 1024 | lights one tile of tiled deferred holds (more are counted as overflow) |
//! | [`GridSettings`] `depth_prepass` | on, off | on | clustered forward draws opaque depth first |
//! | [`GridSettings`] `debug_view` | [`DebugView`]: `none`, `wireframe`, `boxes`, `light-heatmap`… | `none` | a debug view of [`super::debug`] instead of (or over) the picture; tiled and clustered techniques draw their heat map themselves |
//!
//! Clustered forward's defaults are justified in [its module doc](super::clustered_forward).
//!
//! - `Octahedral16` maps the unit normal to the octahedron's square and stores two 16-bit unorm
//!   values packed into an `R32Uint` texel (`pack2x16unorm`): the bits of `Rg16Unorm`, which
//!   needs the optional `TEXTURE_FORMAT_16BIT_NORM` feature, on every adapter. Angular error
//!   below 1e-4 rad.
//! - `Rgba8` stores `n·½ + ½` in `Rgba8Unorm`, the classic layout (angular error up to about
//!   0.5°, visible in tight highlights); `Rgba16Float` stores `n` as it is.
//! - `Rgba32Float` light buffers need `FLOAT32_BLENDABLE` (lights add by blending) and
//!   `Rg11b10Float` needs `RG11B10UFLOAT_RENDERABLE`. Without the feature the renderer falls
//!   back to `Rgba16Float` with a warning ([`GBufferSettings::resolved`]), which it hands to
//!   its caller to show ([`Renderer::fallbacks`](super::Renderer::fallbacks)).
//!
//! Every default layout stays within wgpu's default 32 bytes per sample of colour attachments
//! (counted by wgpu's table, where `Rgba8*` costs 8; see
//! [`attachment_cost`](super::gbuffer::attachment_cost)); so do all the settings'
//! combinations.

use std::fmt;
use std::str::FromStr;

use crate::gpu::Capabilities;
pub use crate::renderer::light_grid::DebugView;

/// The command-line options of the settings, the same on every entry point (`player render`,
/// the `player` window, `shadelab`): `#[command(flatten)]` them.
#[derive(Debug, Clone, clap::Args)]
pub struct SettingsArgs {
    /// Inferred lighting's G-buffer and light-buffer resolution per axis (0.1–1).
    #[arg(
        long,
        default_value_t = GBufferSettings::DEFAULT_INFERRED_SCALE,
        value_parser = parse_inferred_scale
    )]
    pub inferred_scale: f32,
    /// G-buffer normals of the deferred techniques.
    #[arg(long, default_value = "octahedral16", ignore_case = true)]
    pub gbuffer_normals: NormalEncoding,
    /// Light buffers of deferred and inferred lighting.
    #[arg(long, default_value = "rgba16f", ignore_case = true)]
    pub light_buffers: LightFormat,
    /// Leave a scene without point, spot or directional light unlit (by default it gets a
    /// headlight along the view, and an ambient of 0.1 when its own is black).
    #[arg(long)]
    pub no_headlight: bool,
    /// Clustered forward's screen tile size in pixels (4–256).
    #[arg(long, default_value_t = GridSettings::DEFAULT.tile_size,
          value_parser = clap::value_parser!(u32).range(4..=256))]
    pub cluster_tile: u32,
    /// Clustered forward's exponential depth slices (1–64).
    #[arg(long, default_value_t = GridSettings::DEFAULT.slices,
          value_parser = clap::value_parser!(u32).range(1..=64))]
    pub cluster_slices: u32,
    /// Lights one cluster holds (2–1024, rounded up to even); more are counted as overflow.
    #[arg(long, default_value_t = GridSettings::DEFAULT.cluster_budget,
          value_parser = clap::value_parser!(u32).range(2..=1024))]
    pub cluster_budget: u32,
    /// Lights one tile of tiled deferred holds (1–1024); more are counted as overflow.
    #[arg(long, default_value_t = GridSettings::DEFAULT.tile_budget,
          value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub tile_budget: u32,
    /// Clustered forward: draw the opaque depth first, then shade only the visible fragments
    /// (the default).
    #[arg(long, overrides_with = "no_depth_prepass")]
    pub depth_prepass: bool,
    /// Clustered forward without its depth pre-pass: every fragment that passes the depth test
    /// is shaded (and counted by the forward pass itself).
    #[arg(long, overrides_with = "depth_prepass")]
    pub no_depth_prepass: bool,
    /// A debug view instead of (or over) the lit picture; each technique refuses those it
    /// lacks and lists its own.
    #[arg(long, default_value = "none", ignore_case = true)]
    pub debug_view: DebugView,
}

/// `--inferred-scale`: a finite number within
/// [`MIN_INFERRED_SCALE`](GBufferSettings::MIN_INFERRED_SCALE)..=1 (clap names the option).
pub fn parse_inferred_scale(s: &str) -> Result<f32, String> {
    let range = format!("{}..=1", GBufferSettings::MIN_INFERRED_SCALE);
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("not a number; expected one within {range}"))?;
    if v.is_finite() && (GBufferSettings::MIN_INFERRED_SCALE..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("out of range; expected a number within {range}"))
    }
}

impl SettingsArgs {
    /// Whether docs/SHADING.md's headlight is allowed (`--no-headlight` not given).
    pub fn headlight(&self) -> bool {
        !self.no_headlight
    }

    /// The settings the options ask for (renderers clamp and fall back from there).
    pub fn settings(&self) -> GBufferSettings {
        GBufferSettings {
            normal_encoding: self.gbuffer_normals,
            light_format: self.light_buffers,
            inferred_scale: self.inferred_scale,
            grid: GridSettings {
                tile_size: self.cluster_tile,
                slices: self.cluster_slices,
                cluster_budget: self.cluster_budget,
                tile_budget: self.tile_budget,
                depth_prepass: !self.no_depth_prepass,
                debug_view: self.debug_view,
            },
        }
    }
}

/// The light grid's settings (tiled deferred and clustered forward; the others ignore them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GridSettings {
    /// Clustered forward's screen tile, pixels (tiled deferred's tiles are its 16 × 16
    /// workgroups).
    pub tile_size: u32,
    /// Clustered forward's depth slices.
    pub slices: u32,
    /// Lights one cluster holds.
    pub cluster_budget: u32,
    /// Lights one tile of tiled deferred holds (its list in workgroup memory has room for
    /// [`TILE_LIST`](super::tiled_deferred::TILE_LIST)).
    pub tile_budget: u32,
    /// Clustered forward draws the opaque depth first.
    pub depth_prepass: bool,
    /// The debug view shown ([`super::debug`]; the tiled and clustered techniques draw the
    /// heat map themselves).
    pub debug_view: DebugView,
}

impl GridSettings {
    pub const DEFAULT: GridSettings = GridSettings {
        tile_size: 16,
        slices: 64,
        cluster_budget: 64,
        tile_budget: 1024,
        depth_prepass: true,
        debug_view: DebugView::None,
    };

    /// The settings clamped to their ranges (the budget even).
    pub fn clamped(&self) -> GridSettings {
        GridSettings {
            tile_size: self.tile_size.clamp(4, 256),
            slices: self.slices.clamp(1, 64),
            cluster_budget: self.cluster_budget.clamp(2, 1024).next_multiple_of(2),
            tile_budget: self.tile_budget.clamp(1, 1024),
            ..*self
        }
    }
}

impl Default for GridSettings {
    fn default() -> Self {
        GridSettings::DEFAULT
    }
}

/// How the G-buffer stores normals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum NormalEncoding {
    /// Octahedral, 2 × 16-bit unorm packed in `R32Uint` (4 bytes per pixel).
    #[default]
    Octahedral16,
    /// `n·½ + ½` in `Rgba8Unorm` (4 bytes per pixel; 8 in wgpu's attachment table).
    Rgba8,
    /// `n` in `Rgba16Float` (8 bytes per pixel).
    Rgba16Float,
}

impl NormalEncoding {
    pub const ALL: [NormalEncoding; 3] = [
        NormalEncoding::Octahedral16,
        NormalEncoding::Rgba8,
        NormalEncoding::Rgba16Float,
    ];

    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            NormalEncoding::Octahedral16 => wgpu::TextureFormat::R32Uint,
            NormalEncoding::Rgba8 => wgpu::TextureFormat::Rgba8Unorm,
            NormalEncoding::Rgba16Float => wgpu::TextureFormat::Rgba16Float,
        }
    }

    /// The WGSL define that selects the encoding (`shaders/gbuffer.inc.wgsl`).
    pub fn define(self) -> &'static str {
        match self {
            NormalEncoding::Octahedral16 => "NORMAL_OCT16",
            NormalEncoding::Rgba8 => "NORMAL_RGBA8",
            NormalEncoding::Rgba16Float => "NORMAL_RGBA16F",
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            NormalEncoding::Octahedral16 => "octahedral16",
            NormalEncoding::Rgba8 => "rgba8",
            NormalEncoding::Rgba16Float => "rgba16f",
        }
    }

    /// The sample type the shaders read it with.
    pub fn sample_type(self) -> wgpu::TextureSampleType {
        match self {
            NormalEncoding::Octahedral16 => wgpu::TextureSampleType::Uint,
            _ => wgpu::TextureSampleType::Float { filterable: false },
        }
    }
}

/// The format of deferred and inferred lighting's two light buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LightFormat {
    #[default]
    Rgba16Float,
    /// Needs `FLOAT32_BLENDABLE`.
    Rgba32Float,
    /// Needs `RG11B10UFLOAT_RENDERABLE`.
    Rg11b10Float,
}

impl LightFormat {
    pub const ALL: [LightFormat; 3] = [
        LightFormat::Rgba16Float,
        LightFormat::Rgba32Float,
        LightFormat::Rg11b10Float,
    ];

    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            LightFormat::Rgba16Float => wgpu::TextureFormat::Rgba16Float,
            LightFormat::Rgba32Float => wgpu::TextureFormat::Rgba32Float,
            LightFormat::Rg11b10Float => wgpu::TextureFormat::Rg11b10Ufloat,
        }
    }

    /// The optional feature this format needs as an additively blended target.
    pub fn required_feature(self) -> Option<(wgpu::Features, &'static str)> {
        match self {
            LightFormat::Rgba16Float => None,
            LightFormat::Rgba32Float => {
                Some((wgpu::Features::FLOAT32_BLENDABLE, "FLOAT32_BLENDABLE"))
            }
            LightFormat::Rg11b10Float => Some((
                wgpu::Features::RG11B10UFLOAT_RENDERABLE,
                "RG11B10UFLOAT_RENDERABLE",
            )),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            LightFormat::Rgba16Float => "rgba16f",
            LightFormat::Rgba32Float => "rgba32f",
            LightFormat::Rg11b10Float => "rg11b10f",
        }
    }
}

impl fmt::Display for NormalEncoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl fmt::Display for LightFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

// The options list these values in `--help` and in their errors.
impl clap::ValueEnum for NormalEncoding {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }
    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()))
    }
}

impl clap::ValueEnum for LightFormat {
    fn value_variants<'a>() -> &'a [Self] {
        &Self::ALL
    }
    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        Some(clap::builder::PossibleValue::new(self.name()))
    }
}

/// An unknown setting value.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} {value:?}; known: {known}")]
pub struct UnknownSetting {
    pub what: &'static str,
    pub value: String,
    pub known: &'static str,
}

impl FromStr for NormalEncoding {
    type Err = UnknownSetting;
    fn from_str(s: &str) -> Result<Self, UnknownSetting> {
        NormalEncoding::ALL
            .into_iter()
            .find(|e| e.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownSetting {
                what: "normal encoding",
                value: s.to_string(),
                known: "octahedral16, rgba8, rgba16f",
            })
    }
}

impl FromStr for LightFormat {
    type Err = UnknownSetting;
    fn from_str(s: &str) -> Result<Self, UnknownSetting> {
        LightFormat::ALL
            .into_iter()
            .find(|e| e.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownSetting {
                what: "light-buffer format",
                value: s.to_string(),
                known: "rgba16f, rgba32f, rg11b10f",
            })
    }
}

/// The precision knobs of the deferred techniques (forward shading ignores them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GBufferSettings {
    pub normal_encoding: NormalEncoding,
    pub light_format: LightFormat,
    /// Inferred lighting's resolution per axis, as a fraction of the output; clamped to
    /// [`MIN_INFERRED_SCALE`](Self::MIN_INFERRED_SCALE)..=1 (anything not finite: the default).
    pub inferred_scale: f32,
    /// The light grid of tiled deferred and clustered forward.
    pub grid: GridSettings,
}

impl Default for GBufferSettings {
    fn default() -> Self {
        GBufferSettings {
            normal_encoding: NormalEncoding::default(),
            light_format: LightFormat::default(),
            inferred_scale: Self::DEFAULT_INFERRED_SCALE,
            grid: GridSettings::DEFAULT,
        }
    }
}

impl GBufferSettings {
    pub const DEFAULT_INFERRED_SCALE: f32 = 0.7;
    pub const MIN_INFERRED_SCALE: f32 = 0.1;

    /// The inferred scale actually used.
    pub fn inferred_scale(&self) -> f32 {
        if self.inferred_scale.is_finite() {
            self.inferred_scale.clamp(Self::MIN_INFERRED_SCALE, 1.0)
        } else {
            Self::DEFAULT_INFERRED_SCALE
        }
    }

    /// The size of inferred lighting's buffers for an output of `width` × `height` (each axis
    /// scaled and rounded, at least 1).
    pub fn scaled_size(&self, width: u32, height: u32) -> (u32, u32) {
        let s = self.inferred_scale() as f64;
        let f = |v: u32| ((v.max(1) as f64 * s).round() as u32).clamp(1, v.max(1));
        (f(width), f(height))
    }

    /// The settings this device can run: a light format whose feature is missing falls back
    /// to `Rgba16Float`, and the reason is returned (and should be shown).
    pub fn resolved(&self, caps: &Capabilities) -> (GBufferSettings, Vec<String>) {
        let mut out = *self;
        let mut warnings = Vec::new();
        if let Some((feature, name)) = self.light_format.required_feature() {
            if !caps.features.contains(feature) {
                warnings.push(format!(
                    "light-buffer format {} needs the {name} feature, which this adapter lacks: \
                     using {} instead",
                    self.light_format,
                    LightFormat::Rgba16Float
                ));
                out.light_format = LightFormat::Rgba16Float;
            }
        }
        out.inferred_scale = self.inferred_scale();
        out.grid = self.grid.clamped();
        (out, warnings)
    }

    /// One line for reports.
    pub fn line(&self) -> String {
        format!(
            "normals {}, light buffers {}, inferred scale {}",
            self.normal_encoding,
            self.light_format,
            self.inferred_scale()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_parse_and_clamp() {
        assert_eq!(
            "OCTAHEDRAL16".parse::<NormalEncoding>().unwrap(),
            NormalEncoding::Octahedral16
        );
        assert_eq!(
            "rg11b10f".parse::<LightFormat>().unwrap(),
            LightFormat::Rg11b10Float
        );
        let e = "rgb8".parse::<LightFormat>().unwrap_err().to_string();
        assert!(e.contains("rgb8") && e.contains("rgba16f"), "{e}");
        let mut s = GBufferSettings::default();
        assert_eq!(s.scaled_size(320, 180), (224, 126));
        s.inferred_scale = f32::NAN;
        assert_eq!(s.inferred_scale(), 0.7);
        s.inferred_scale = 5.0;
        assert_eq!(s.scaled_size(320, 180), (320, 180));
        s.inferred_scale = 0.0;
        assert_eq!(s.scaled_size(320, 180), (32, 18));
        assert_eq!(s.scaled_size(1, 1), (1, 1));
    }

    #[test]
    fn the_inferred_scale_option_takes_0_1_to_1_only() {
        for ok in ["0.1", "0.7", "1"] {
            assert!(parse_inferred_scale(ok).is_ok(), "{ok}");
        }
        for bad in ["5", "0.01", "0", "-1", "nan", "inf", "x"] {
            let e = parse_inferred_scale(bad).unwrap_err();
            assert!(e.contains("0.1..=1"), "{bad}: {e}");
        }
    }

    #[test]
    fn missing_features_fall_back_to_rgba16f_with_a_warning() {
        let caps = |features| Capabilities {
            features,
            missing: wgpu::Features::empty(),
            timestamp_period_ns: 1.0,
            limits: wgpu::Limits::default(),
        };
        for l in [LightFormat::Rgba32Float, LightFormat::Rg11b10Float] {
            let s = GBufferSettings {
                light_format: l,
                inferred_scale: 9.0,
                ..GBufferSettings::default()
            };
            let (r, w) = s.resolved(&caps(wgpu::Features::empty()));
            assert_eq!(r.light_format, LightFormat::Rgba16Float);
            assert_eq!(r.inferred_scale, 1.0);
            assert_eq!(w.len(), 1);
            assert!(
                w[0].contains(l.name()) && w[0].contains("rgba16f"),
                "{}",
                w[0]
            );
            let (feature, _) = l.required_feature().unwrap();
            let (r, w) = s.resolved(&caps(feature));
            assert_eq!((r.light_format, w.len()), (l, 0));
        }
    }
}
