//! Cook settings: everything besides the input files that changes what a pack holds.
//!
//! Settings are part of the cache key ([`crate::cache`]), through [`Settings::to_bytes`]: a
//! stable, versioned byte encoding, so that a pack cooked with one setting is never mistaken
//! for one cooked with another, and so that the key does not depend on how Rust lays out or
//! prints the type. Options that change only *how* the cooker runs (threads, logging) are not
//! settings and are not in the key.

use std::fmt;
use std::str::FromStr;

/// How hard the BC7 encoder searches (intel_tex_2 profiles). BC5 (normal maps) has no knob.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub enum TextureQuality {
    /// intel_tex_2 "fast" profile: a few modes, little refinement.
    Fast,
    /// intel_tex_2 "basic" profile: all modes, default refinement.
    #[default]
    Balanced,
    /// intel_tex_2 "slow" profile: all modes, extra refinement.
    Best,
}

impl TextureQuality {
    /// Every value, in the order of the command-line help.
    pub const ALL: [TextureQuality; 3] = [
        TextureQuality::Fast,
        TextureQuality::Balanced,
        TextureQuality::Best,
    ];

    /// The command-line name (`fast`, `balanced`, `best`).
    pub fn name(self) -> &'static str {
        match self {
            TextureQuality::Fast => "fast",
            TextureQuality::Balanced => "balanced",
            TextureQuality::Best => "best",
        }
    }

    /// The byte this value has in [`Settings::to_bytes`]. Never renumber.
    fn code(self) -> u8 {
        match self {
            TextureQuality::Fast => 1,
            TextureQuality::Balanced => 2,
            TextureQuality::Best => 3,
        }
    }
}

impl fmt::Display for TextureQuality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TextureQuality {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        TextureQuality::ALL
            .into_iter()
            .find(|q| q.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!("unknown texture quality \"{s}\" (expected fast, balanced or best)")
            })
    }
}

/// The settings of one cook.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Settings {
    pub texture_quality: TextureQuality,
}

impl Settings {
    /// Version of the encoding below; bump when a field is added or its meaning changes.
    const ENCODING: u8 = 1;

    /// Stable encoding for the cache key: a version byte, then one byte per field in declaration
    /// order. Independent of platform, Rust version and `Debug` output.
    pub fn to_bytes(&self) -> Vec<u8> {
        vec![Self::ENCODING, self.texture_quality.code()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoding_is_stable_and_distinct() {
        // These bytes are part of every cache key: changing them re-cooks every scene.
        let bytes: Vec<Vec<u8>> = TextureQuality::ALL
            .iter()
            .map(|&q| Settings { texture_quality: q }.to_bytes())
            .collect();
        assert_eq!(bytes, vec![vec![1, 1], vec![1, 2], vec![1, 3]]);
        assert_eq!(
            Settings::default().texture_quality,
            TextureQuality::Balanced
        );
    }

    #[test]
    fn names_round_trip() {
        for q in TextureQuality::ALL {
            assert_eq!(q.name().parse::<TextureQuality>().unwrap(), q);
        }
        assert_eq!(
            "BEST".parse::<TextureQuality>().unwrap(),
            TextureQuality::Best
        );
        assert!("ultra".parse::<TextureQuality>().is_err());
    }
}
