//! Alpha test (cutout) or not: what the alpha channel of a material's diffuse texture says.
//!
//! Exporters write cutouts (leaves, fences, decals) as a colour texture whose alpha is 0 where
//! the surface has a hole and 255 elsewhere, and they mark it in different ways or not at all:
//! Maya and the COLLADA conformance suite put the same texture in `<transparent
//! opaque="A_ONE">`, Blender's and Max's exporters only the diffuse texture (with
//! `<transparency>` 0 or 1, which the material lowering reads as opaque), SketchUp both.
//! A texture in `<transparent>` cannot be represented per texel (the pack has one opacity per
//! material, see `collada/material.rs`), so the rule looks at the diffuse texture's texels
//! only:
//!
//! A material is **alpha-tested** ([`material_features::ALPHA_TEST`]) when it is otherwise
//! opaque (opacity 1) and its diffuse texture is a [`AlphaKind::Cutout`]:
//! - at least one texel is below [`ALPHA_CUTOFF`] (a hole) and at least one is at or above it
//!   (something is drawn), and
//! - at most [`MAX_SOFT_FRACTION`] of the texels have a fractional alpha, strictly between
//!   [`SOFT_LOW`] and [`SOFT_HIGH`] (anti-aliased edges of a cutout, and BC7's rounding near
//!   them, are tolerated; a gradient is not).
//!
//! A texture with more fractional alpha is [`AlphaKind::Blend`] and keeps today's rule: its
//! alpha multiplies the opacity of a transparent material (drawn blended, back to front) and
//! is ignored on an opaque one. The player discards the fragments of an alpha-tested material
//! whose sampled diffuse alpha is below [`ALPHA_CUTOFF`] in every opaque pass (forward and
//! clustered forward, their depth pre-pass, every G-buffer and material pass); they are never
//! blended. The texels judged are those of the cooked level 0 (BC7 decoded), so the rule sees
//! what the GPU samples.
//!
//! [`material_features::ALPHA_TEST`]: shadelab_format::material_features::ALPHA_TEST
//! [`ALPHA_CUTOFF`]: shadelab_format::material_features::ALPHA_CUTOFF

use shadelab_format::{material_features::ALPHA_CUTOFF, Texture, TextureFormat};

/// Alpha (0–255) above which, and [`SOFT_HIGH`] below which, a texel is "fractional".
pub const SOFT_LOW: u8 = 13;
/// See [`SOFT_LOW`]: 5 % and 95 %.
pub const SOFT_HIGH: u8 = 242;
/// The largest fraction of fractional texels a cutout may have.
pub const MAX_SOFT_FRACTION: f64 = 0.05;

/// What a colour texture's alpha channel holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlphaKind {
    /// Every texel at or above the cutoff and nothing to cut (opaque, or nearly).
    Opaque,
    /// Holes and solid texels, (nearly) nothing between: alpha-tested.
    Cutout,
    /// Fractional alpha, or only texels below the cutoff: not alpha-tested.
    Blend,
}

/// Classifies alpha values (see the module doc).
pub fn classify(alpha: impl Iterator<Item = u8>) -> AlphaKind {
    let cutoff = (ALPHA_CUTOFF * 255.0).round() as u8;
    let (mut total, mut below, mut soft) = (0u64, 0u64, 0u64);
    for a in alpha {
        total += 1;
        below += u64::from(a < cutoff);
        soft += u64::from(a > SOFT_LOW && a < SOFT_HIGH);
    }
    if below == 0 {
        AlphaKind::Opaque
    } else if below == total || soft as f64 > MAX_SOFT_FRACTION * total as f64 {
        AlphaKind::Blend
    } else {
        AlphaKind::Cutout
    }
}

/// The alpha kind of a cooked colour texture's level 0 (a placeholder is opaque).
pub fn of_texture(t: &Texture) -> AlphaKind {
    let Some(level) = t.mips.first() else {
        return AlphaKind::Opaque;
    };
    if t.placeholder {
        return AlphaKind::Opaque;
    }
    let bytes = &level.data.to_bytes();
    match t.format {
        TextureFormat::Rgba8Srgb | TextureFormat::Rgba8Unorm => {
            classify(bytes.chunks_exact(4).map(|texel| texel[3]))
        }
        TextureFormat::Bc7Srgb => {
            let rgba = crate::textures::decompress(bytes, level.width, level.height, t.format);
            classify(rgba.chunks_exact(4).map(|texel| texel[3]))
        }
        // Two-channel normal maps have no alpha.
        TextureFormat::Bc5Unorm => AlphaKind::Opaque,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binary_alpha_is_a_cutout_and_gradients_are_not() {
        let cut = [0u8, 255, 255, 0].repeat(25);
        assert_eq!(classify(cut.iter().copied()), AlphaKind::Cutout);
        // 4 % anti-aliased edge texels: still a cutout; 10 %: blended.
        let mut edge = [0u8, 255].repeat(48);
        edge.extend([128u8; 4]);
        assert_eq!(classify(edge.iter().copied()), AlphaKind::Cutout);
        edge.extend([128u8; 6]);
        assert_eq!(classify(edge.iter().copied()), AlphaKind::Blend);
        let gradient: Vec<u8> = (0..=255).collect();
        assert_eq!(classify(gradient.into_iter()), AlphaKind::Blend);
        assert_eq!(classify([255u8; 16].into_iter()), AlphaKind::Opaque);
        // Nearly opaque texels (above the cutoff) cut nothing.
        assert_eq!(classify([250u8, 255].into_iter()), AlphaKind::Opaque);
        // Nothing at or above the cutoff: the object would vanish, so no alpha test.
        assert_eq!(classify([0u8; 16].into_iter()), AlphaKind::Blend);
    }
}
