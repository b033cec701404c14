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
///
/// **The default is [`TextureQuality::Fast`]**, chosen from time against PSNR (`cooker
/// textures`, docs/BENCHMARKS.md "Texture encoding", issue 14): `balanced` takes 2.1–3.8× the
/// encode time of `fast` for +0.1 to +2.3 dB (+0.8 dB on the mean of the bundled textures,
/// +0.1 dB on a 2048² colour map), `best` 7–11× for +0.2 to +6 dB, and every BC7 texture measured is
/// above 48 dB at `fast`: less error than the render's own settings (the comparison's accuracy
/// table: its techniques' defaults are 46–62 dB from the reference, BC7 as cooked 56.7 dB). The
/// quality is in the cache key: `balanced` and `best` remain for a final build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub enum TextureQuality {
    /// intel_tex_2 "fast" profile: a few modes, little refinement. The default.
    #[default]
    Fast,
    /// intel_tex_2 "basic" profile: all modes, default refinement.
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

/// How textures are stored in the pack.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub enum TextureEncoding {
    /// Block-compressed: colour as BC7 (sRGB), normal maps as BC5 (X and Y). Textures whose
    /// level 0 is not a multiple of 4 on both sides are stored as RGBA8 anyway.
    #[default]
    Bc,
    /// Every texture uncompressed: colour as `Rgba8Srgb`, normal maps as `Rgba8Unorm` (the
    /// renormalised X, Y, Z; the player reads X and Y and rebuilds Z, as for BC5). Same mip
    /// chain as [`TextureEncoding::Bc`]; four times the bytes of BC7 and BC5.
    Rgba8,
}

impl TextureEncoding {
    /// Every value, in the order of the command-line help.
    pub const ALL: [TextureEncoding; 2] = [TextureEncoding::Bc, TextureEncoding::Rgba8];

    /// The command-line name (`bc`, `rgba8`).
    pub fn name(self) -> &'static str {
        match self {
            TextureEncoding::Bc => "bc",
            TextureEncoding::Rgba8 => "rgba8",
        }
    }

    /// The byte this value has in [`Settings::to_bytes`]. Never renumber.
    fn code(self) -> u8 {
        match self {
            TextureEncoding::Bc => 1,
            TextureEncoding::Rgba8 => 2,
        }
    }
}

impl fmt::Display for TextureEncoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TextureEncoding {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        TextureEncoding::ALL
            .into_iter()
            .find(|q| q.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown texture format \"{s}\" (expected bc or rgba8)"))
    }
}

/// Which of meshoptimizer's vertex cache optimisers orders a mesh's triangles
/// (`--vertex-cache`).
///
/// **The default is [`VertexCache::Fifo`]**, chosen from cook time against the vertex shading
/// it saves (docs/BENCHMARKS.md, "The vertex cache optimiser", issue 14): on the 100 MB grid the
/// table optimiser's step takes about twice the FIFO one's (0.15 s more of a 1.5 s cook), and
/// meshoptimizer's own cache models rate the two within 3 % of each other on the corpus
/// (transformed vertices per triangle: FIFO 1.1 % fewer on a 16-entry FIFO, 0.9 % more on the
/// AMD model, 2.9 % more on the NVIDIA model). `table` remains for a final build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub enum VertexCache {
    /// `meshopt_optimizeVertexCacheFifo` for a 16-entry FIFO (Sander, Nehab and Barczak's
    /// Tipsify): linear and fast. The default.
    #[default]
    Fifo,
    /// `meshopt_optimizeVertexCache`: the adaptive table-scored optimiser, a few per cent fewer
    /// vertex shader runs on the hardware models that favour it, twice the time.
    Table,
}

impl VertexCache {
    /// Every value, in the order of the command-line help.
    pub const ALL: [VertexCache; 2] = [VertexCache::Fifo, VertexCache::Table];

    /// The command-line name (`fifo`, `table`).
    pub fn name(self) -> &'static str {
        match self {
            VertexCache::Fifo => "fifo",
            VertexCache::Table => "table",
        }
    }

    /// The byte this value has in [`Settings::to_bytes`]. Never renumber.
    fn code(self) -> u8 {
        match self {
            VertexCache::Fifo => 1,
            VertexCache::Table => 2,
        }
    }
}

impl fmt::Display for VertexCache {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for VertexCache {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        VertexCache::ALL
            .into_iter()
            .find(|q| q.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!("unknown vertex cache optimiser \"{s}\" (expected fifo or table)")
            })
    }
}

/// The settings of one cook.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Settings {
    pub texture_quality: TextureQuality,
    /// BC7/BC5 or uncompressed RGBA8 (`--texture-format`).
    pub texture_format: TextureEncoding,
    /// The triangle order's optimiser (`--vertex-cache`): every mesh depends on it.
    pub vertex_cache: VertexCache,
}

impl Settings {
    /// Version of the encoding below; bump when a field's meaning changes. Version 1 had no
    /// vertex cache byte (its packs were ordered by the table optimiser).
    const ENCODING: u8 = 2;

    /// Stable encoding for the cache key: a version byte, then the texture quality's, the
    /// texture format's and the vertex cache optimiser's bytes. Independent of platform, Rust
    /// version and `Debug` output.
    pub fn to_bytes(&self) -> Vec<u8> {
        vec![
            Self::ENCODING,
            self.texture_quality.code(),
            self.texture_format.code(),
            self.vertex_cache.code(),
        ]
    }

    /// These settings with the texture ones at their defaults: what keys a document without
    /// images, which no texture setting can change.
    pub fn without_textures(&self) -> Settings {
        Settings {
            vertex_cache: self.vertex_cache,
            ..Settings::default()
        }
    }

    /// The settings whose [`Settings::to_bytes`] are `bytes` (None for bytes no version of it
    /// wrote): how `cooker clean` keys a recorded cook again. Version 1's bytes (two, or three
    /// with a non-default format) read as the table optimiser, which cooked them.
    pub fn from_bytes(bytes: &[u8]) -> Option<Settings> {
        let quality = |c: u8| TextureQuality::ALL.into_iter().find(|q| q.code() == c);
        let format = |c: u8| TextureEncoding::ALL.into_iter().find(|f| f.code() == c);
        let vertex_cache = |c: u8| VertexCache::ALL.into_iter().find(|v| v.code() == c);
        match *bytes {
            [1, q] => Some(Settings {
                texture_quality: quality(q)?,
                texture_format: TextureEncoding::Bc,
                vertex_cache: VertexCache::Table,
            }),
            [1, q, f] if f != TextureEncoding::Bc.code() => Some(Settings {
                texture_quality: quality(q)?,
                texture_format: format(f)?,
                vertex_cache: VertexCache::Table,
            }),
            [Self::ENCODING, q, f, v] => Some(Settings {
                texture_quality: quality(q)?,
                texture_format: format(f)?,
                vertex_cache: vertex_cache(v)?,
            }),
            _ => None,
        }
    }

    /// The cache variant these settings cook: packs of one source with different variants
    /// coexist in a cache folder (each has its own manifest record, and a re-cook replaces only
    /// the pack of its own variant). `None` for BC textures (the records written before the
    /// variant existed), `Some("rgba8")` for uncompressed ones. The texture quality is not a
    /// variant, nor is the vertex cache optimiser: cooking with another replaces the pack.
    pub fn variant(&self) -> Option<&'static str> {
        match self.texture_format {
            TextureEncoding::Bc => None,
            f => Some(f.name()),
        }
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
            .map(|&q| {
                Settings {
                    texture_quality: q,
                    ..Settings::default()
                }
                .to_bytes()
            })
            .collect();
        assert_eq!(
            bytes,
            vec![vec![2, 1, 1, 1], vec![2, 2, 1, 1], vec![2, 3, 1, 1]]
        );
        assert_eq!(Settings::default().texture_quality, TextureQuality::Fast);
        assert_eq!(Settings::default().texture_format, TextureEncoding::Bc);
        assert_eq!(Settings::default().vertex_cache, VertexCache::Fifo);
        let other = Settings {
            texture_format: TextureEncoding::Rgba8,
            vertex_cache: VertexCache::Table,
            ..Settings::default()
        };
        assert_eq!(other.to_bytes(), vec![2, 1, 2, 2]);
        assert_eq!(
            other.without_textures(),
            Settings {
                vertex_cache: VertexCache::Table,
                ..Settings::default()
            }
        );
        let mut all = std::collections::HashSet::new();
        for q in TextureQuality::ALL {
            for f in TextureEncoding::ALL {
                for v in VertexCache::ALL {
                    let s = Settings {
                        texture_quality: q,
                        texture_format: f,
                        vertex_cache: v,
                    };
                    assert_eq!(Settings::from_bytes(&s.to_bytes()), Some(s));
                    assert!(all.insert(s.to_bytes()));
                }
            }
        }
        // Version 1's records: the table optimiser cooked them.
        let v1 = Settings::from_bytes(&[1, 2]).unwrap();
        assert_eq!(
            (v1.texture_quality, v1.texture_format, v1.vertex_cache),
            (
                TextureQuality::Balanced,
                TextureEncoding::Bc,
                VertexCache::Table
            )
        );
        assert_eq!(
            Settings::from_bytes(&[1, 1, 2]).unwrap().texture_format,
            TextureEncoding::Rgba8
        );
        assert_eq!(Settings::from_bytes(&[1, 2, 1]), None);
        assert_eq!(Settings::from_bytes(&[2, 2]), None);
        assert_eq!(Settings::from_bytes(&[2, 1, 1, 3]), None);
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
        for f in TextureEncoding::ALL {
            assert_eq!(f.name().parse::<TextureEncoding>().unwrap(), f);
        }
        assert!("bc1".parse::<TextureEncoding>().is_err());
        for v in VertexCache::ALL {
            assert_eq!(v.name().parse::<VertexCache>().unwrap(), v);
        }
        assert!("forsyth".parse::<VertexCache>().is_err());
    }
}
