//! The [`Textures`](crate::Stage::Textures) stage: the images that the pack's materials use
//! become GPU-ready mip chains.
//!
//! 1. **requests** ([`requests`]): each distinct (image, [`Usage`]) pair that a material of the
//!    pack uses, in material order (emission, diffuse, specular, normal map). An image used
//!    both as a colour and as a normal map is cooked twice, once per usage.
//! 2. **decode** ([`decode`]): the `image` crate (PNG, JPEG, TGA, BMP) into RGBA8. A missing or
//!    undecodable file is a warning and a [`placeholder`] (a magenta and black checker for
//!    colour, a flat normal for normal maps, `placeholder: true`), never a failed scene.
//! 3. **mips** ([`color_mips`], [`normal_mips`]): a full chain down to 1×1, each side halved
//!    and rounded down (13×7 → 6×3 → 3×1 → 1×1). Each texel of the next level is the
//!    area-weighted average of the texels it covers: the 2×2 box for even sides, a 2–3 texel
//!    footprint with fractional weights for odd ones. Colour is filtered in linear light
//!    (sRGB → linear, average, → sRGB; alpha linearly, not premultiplied); normal maps are
//!    filtered as vectors and renormalised at every level, level 0 included.
//! 4. **compress** ([`compress`]): intel_tex_2. Colour → BC7 (sRGB), with the fast, basic or
//!    slow profile per [`TextureQuality`] (alpha profiles when any texel is not opaque);
//!    normal maps → BC5 from the X and Y channels (the player rebuilds Z).
//!
//! **Uncompressed packs.** With [`TextureEncoding::Rgba8`] (`--texture-format rgba8`) step 4
//! is skipped for every texture: colour is stored as `Rgba8Srgb`, normal maps as `Rgba8Unorm`
//! (the renormalised X, Y and Z; the player reads X and Y and rebuilds Z exactly as for BC5),
//! with the same mip chain.
//!
//! **Sizes.** BC formats need a level 0 whose sides are multiples of 4 (wgpu refuses others),
//! so a texture whose base is not (a 13×7 image, a 1×1 colour swatch) is stored uncompressed,
//! as `Rgba8Srgb` or `Rgba8Unorm`: the `format` field always tells the truth. In a BC texture,
//! levels whose sides are not multiples of 4 (6×2, 2×2, 1×1) are padded to whole 4×4 blocks by
//! repeating their last column and row, which is the GPU's physical size of that level: a
//! level of `w × h` texels holds `ceil(w/4)·ceil(h/4)` blocks of 16 bytes. `Mip::width` and
//! `height` are the logical sizes.
//!
//! Textures are cooked in parallel (rayon), and the big levels are filtered and compressed in
//! parallel strips; the bytes do not depend on the schedule.

use crate::scene::{Image, Scene};
use crate::settings::{Settings, TextureEncoding, TextureQuality};
use rayon::prelude::*;
use shadelab_format::{self as format, Blob, Mip, TextureFormat};
use std::collections::BTreeMap;
use std::path::Path;

/// How a texture is sampled, which decides its colour space and format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Usage {
    /// Diffuse, specular or emission colour: sRGB.
    Color,
    /// Tangent-space normal map: linear, X and Y kept.
    Normal,
}

/// The textures of a pack.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Cooked {
    pub textures: Vec<format::Texture>,
    /// (index into `Scene::images`, usage) → index into `textures`.
    pub index: BTreeMap<(usize, Usage), u32>,
    /// Missing or undecodable images (one line per image).
    pub warnings: Vec<String>,
    /// Where each texture came from ([`cook_cached`] only): one `--why` line per texture.
    pub why: Vec<String>,
    /// The texture cache keys of the textures that came through the cache (the manifest
    /// records them, for `cooker clean` and eviction).
    pub cache_keys: Vec<[u8; 32]>,
}

/// The distinct (image, usage) pairs of the given materials (indices into `scene.materials`),
/// in order of first use. References to images that do not exist are ignored.
pub fn requests(scene: &Scene, materials: &[usize]) -> Vec<(usize, Usage)> {
    let mut out: Vec<(usize, Usage)> = Vec::new();
    for m in materials.iter().filter_map(|&i| scene.materials.get(i)) {
        let slots = [m.emission, m.diffuse, m.specular]
            .into_iter()
            .filter_map(|s| s.texture)
            .map(|t| (t.image, Usage::Color))
            .chain(m.normal_map.map(|t| (t.image, Usage::Normal)));
        for r in slots {
            if r.0 < scene.images.len() && !out.contains(&r) {
                out.push(r);
            }
        }
    }
    out
}

/// Cooks the textures the given materials use, in parallel, with the texture settings of
/// `settings` (quality and format).
pub fn cook(scene: &Scene, materials: &[usize], settings: &Settings) -> Cooked {
    let requests = requests(scene, materials);
    let dir = scene.source.parent().unwrap_or(Path::new(""));
    let results: Vec<(format::Texture, Option<String>)> = requests
        .par_iter()
        .map(|&(image, usage)| cook_texture(&scene.images[image], usage, settings, dir))
        .collect();
    let mut out = Cooked::default();
    for (i, ((texture, warning), request)) in results.into_iter().zip(&requests).enumerate() {
        out.textures.push(texture);
        out.index.insert(*request, i as u32);
        if let Some(w) = warning {
            let w = format!("{}: {w}", scene.source.display());
            if !out.warnings.contains(&w) {
                out.warnings.push(w);
            }
        }
    }
    out
}

/// [`cook`] through the texture cache ([`crate::texcache`]): each image file is read and
/// hashed, and a texture whose key has an entry (or is being encoded for another scene of the
/// build) is not encoded again. Images that cannot be read, or do not decode, take [`cook`]'s
/// way (a placeholder and a warning). The textures are the same as [`cook`]'s.
pub fn cook_cached(
    scene: &Scene,
    materials: &[usize],
    settings: &Settings,
    cache: &std::sync::Arc<crate::texcache::TextureCache>,
) -> Cooked {
    use crate::texcache;
    let requests = requests(scene, materials);
    let dir = scene.source.parent().unwrap_or(Path::new(""));
    // Read and hash every image, and start every request, before waiting on any: the
    // scene's textures encode side by side on the texture pool.
    let started: Vec<Option<(texcache::Pending, [u8; 32])>> = requests
        .par_iter()
        .map(|&(image, usage)| {
            let path = scene.images[image].path.as_ref()?;
            let bytes = read_regular(path).ok()?;
            let hash = *blake3::hash(&bytes).as_bytes();
            let ext = path
                .extension()
                .map(|e| e.to_string_lossy().into_owned())
                .unwrap_or_default();
            let key = texcache::key(&hash, &ext, usage, settings);
            let pending = cache.request(
                key,
                std::sync::Arc::new(bytes),
                path.clone(),
                usage,
                *settings,
            );
            Some((pending, key))
        })
        .collect();
    let mut out = Cooked::default();
    for (i, (start, &(image, usage))) in started.into_iter().zip(&requests).enumerate() {
        let img = &scene.images[image];
        let served = start.and_then(|(p, key)| Some((p.wait()?, key)));
        let texture = match served {
            Some(((encoded, origin), key)) => {
                let name = img
                    .path
                    .as_ref()
                    .map(|p| crate::cache::name_relative_to(dir, p))
                    .unwrap_or_else(|| img.uri.clone());
                out.why
                    .push(texcache::why_line(&name, usage, &key, &origin));
                out.cache_keys.push(key);
                encoded.texture(img)
            }
            None => {
                let (texture, warning) = cook_texture(img, usage, settings, dir);
                if let Some(w) = warning {
                    let w = format!("{}: {w}", scene.source.display());
                    if !out.warnings.contains(&w) {
                        out.warnings.push(w);
                    }
                }
                texture
            }
        };
        out.textures.push(texture);
        out.index.insert((image, usage), i as u32);
    }
    out
}

/// Reads a regular file (not a FIFO or a device, which would block or never end).
fn read_regular(path: &Path) -> std::io::Result<Vec<u8>> {
    match std::fs::metadata(path) {
        Ok(m) if !m.is_file() => Err(std::io::Error::other("not a regular file")),
        Err(e) => Err(e),
        Ok(_) => std::fs::read(path),
    }
}

/// Decodes an image file's bytes to RGBA8: the format from the content, else from `path`'s
/// extension, as [`decode`] reads a file.
pub fn decode_bytes(bytes: &[u8], path: &Path) -> Result<image::RgbaImage, String> {
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes));
    if let Ok(f) = image::ImageFormat::from_path(path) {
        reader.set_format(f);
    }
    let reader = reader.with_guessed_format().map_err(|e| e.to_string())?;
    let decoded = reader.decode().map_err(|e| e.to_string())?;
    if decoded.width() == 0 || decoded.height() == 0 {
        return Err("no texels".into());
    }
    Ok(decoded.to_rgba8())
}

/// Cooks one image for one usage; on failure, a placeholder and the warning why (naming the
/// file relative to `dir`, the `.dae`'s folder, so the pack does not depend on where the
/// project lives).
pub fn cook_texture(
    image: &Image,
    usage: Usage,
    settings: &Settings,
    dir: &Path,
) -> (format::Texture, Option<String>) {
    let texture = |width, height, format, mips, placeholder| format::Texture {
        name: image.id.clone(),
        uri: image.uri.clone(),
        width,
        height,
        format,
        mips,
        placeholder,
    };
    match decode(image, dir) {
        Ok(rgba) => {
            let (w, h) = rgba.dimensions();
            let (format, mips) = build(rgba.as_raw(), w, h, usage, settings);
            (texture(w, h, format, mips, false), None)
        }
        Err(reason) => {
            let (w, format, mips) = placeholder(usage);
            let warning = format!(
                "image \"{}\" ({}): {reason}; a placeholder stands in",
                image.id, image.uri
            );
            (texture(w, w, format, mips, true), Some(warning))
        }
    }
}

/// Reads and decodes an image file to RGBA8 (format from the content, else the extension).
/// Errors name the file relative to `dir` where it lies below it.
pub fn decode(image: &Image, dir: &Path) -> Result<image::RgbaImage, String> {
    let full = image
        .path
        .as_ref()
        .ok_or_else(|| "the URI does not name a local file".to_string())?;
    let path = crate::cache::name_relative_to(dir, full);
    let path = Path::new(&path);
    let full = full.as_path();
    // Only regular files: opening a FIFO blocks until someone writes to it, and a device such
    // as /dev/zero never ends.
    match std::fs::metadata(full) {
        Ok(m) if !m.is_file() => return Err(format!("{} is not a regular file", path.display())),
        _ => {}
    }
    let reader = image::ImageReader::open(full).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => format!("file not found: {}", path.display()),
        _ => format!("cannot read {}: {e}", path.display()),
    })?;
    let reader = reader
        .with_guessed_format()
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let decoded = reader
        .decode()
        .map_err(|e| format!("cannot decode {}: {e}", path.display()))?;
    if decoded.width() == 0 || decoded.height() == 0 {
        return Err(format!("{} has no texels", path.display()));
    }
    Ok(decoded.to_rgba8())
}

/// The placeholder for a missing image: (side, format, mips). Colour: a 16×16 checker of 4×4
/// magenta and black cells, sRGB, so the gap is obvious on screen. Normal map: a flat normal
/// (0, 0, 1), 4×4, so lighting stays right.
pub fn placeholder(usage: Usage) -> (u32, TextureFormat, Vec<Mip>) {
    match usage {
        Usage::Color => {
            let side = 16u32;
            let mut rgba = Vec::with_capacity((side * side * 4) as usize);
            for y in 0..side {
                for x in 0..side {
                    let on = ((x / 4) + (y / 4)).is_multiple_of(2);
                    rgba.extend_from_slice(&if on {
                        [255, 0, 255, 255]
                    } else {
                        [0, 0, 0, 255]
                    });
                }
            }
            let mips = color_mips(&rgba, side, side)
                .into_iter()
                .map(Level::into_mip)
                .collect();
            (side, TextureFormat::Rgba8Srgb, mips)
        }
        Usage::Normal => {
            let side = 4u32;
            let rgba: Vec<u8> = [128u8, 128, 255, 255].repeat((side * side) as usize);
            let mips = normal_mips(&rgba, side, side)
                .into_iter()
                .map(Level::into_mip)
                .collect();
            (side, TextureFormat::Rgba8Unorm, mips)
        }
    }
}

/// Mips and format for decoded RGBA8 texels (see the module doc for the rules).
pub fn build(
    rgba: &[u8],
    w: u32,
    h: u32,
    usage: Usage,
    settings: &Settings,
) -> (TextureFormat, Vec<Mip>) {
    let levels = mips(rgba, w, h, usage);
    let block_aligned = w.is_multiple_of(4)
        && h.is_multiple_of(4)
        && settings.texture_format == TextureEncoding::Bc;
    let format = match (usage, block_aligned) {
        (Usage::Color, true) => TextureFormat::Bc7Srgb,
        (Usage::Normal, true) => TextureFormat::Bc5Unorm,
        (Usage::Color, false) => TextureFormat::Rgba8Srgb,
        (Usage::Normal, false) => TextureFormat::Rgba8Unorm,
    };
    if !block_aligned {
        return (format, levels.into_iter().map(Level::into_mip).collect());
    }
    let alpha = has_alpha(rgba);
    let mips = levels
        .iter()
        .zip(compress_chain(
            &levels,
            format,
            settings.texture_quality,
            alpha,
        ))
        .map(|(l, data)| Mip {
            width: l.width,
            height: l.height,
            data: Blob::from_bytes(&data),
        })
        .collect();
    (format, mips)
}

/// Whether any texel of RGBA8 texels is not opaque (BC7's alpha profiles), in parallel.
pub fn has_alpha(rgba: &[u8]) -> bool {
    rgba.par_chunks_exact(4).any(|t| t[3] != 255)
}

/// The full mip chain of decoded RGBA8 texels for a usage: [`color_mips`] or [`normal_mips`].
pub fn mips(rgba: &[u8], w: u32, h: u32, usage: Usage) -> Vec<Level> {
    match usage {
        Usage::Color => color_mips(rgba, w, h),
        Usage::Normal => normal_mips(rgba, w, h),
    }
}

/// One mip level as RGBA8 texels.
#[derive(Debug, Clone, PartialEq)]
pub struct Level {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Level {
    fn into_mip(self) -> Mip {
        Mip {
            width: self.width,
            height: self.height,
            data: Blob::from_bytes(&self.rgba),
        }
    }
}

/// Number of levels of a full chain: ⌊log2(max(w, h))⌋ + 1.
pub fn mip_count(w: u32, h: u32) -> u32 {
    32 - w.max(h).max(1).leading_zeros()
}

/// The sides of the next level: halved, rounded down, at least 1.
fn next_size(w: u32, h: u32) -> (u32, u32) {
    ((w / 2).max(1), (h / 2).max(1))
}

/// sRGB-encoded value in [0, 1] to linear.
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear value to sRGB-encoded, in [0, 1].
pub fn linear_to_srgb(l: f32) -> f32 {
    let l = l.clamp(0.0, 1.0);
    if l <= 0.003_130_8 {
        l * 12.92
    } else {
        1.055 * l.powf(1.0 / 2.4) - 0.055
    }
}

fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8
}

/// Per destination texel along one axis: first source texel, weights (summing to 1) and how
/// many of them are used. The footprint of texel x is `[x·src/dst, (x+1)·src/dst)`; since
/// `dst = max(1, ⌊src/2⌋)` it spans at most 4 source texels.
fn footprints(src: u32, dst: u32) -> Vec<(usize, [f32; 4], usize)> {
    let (s, d) = (src as f64, dst as f64);
    (0..dst)
        .map(|x| {
            let lo = x as f64 * s / d;
            let hi = (x + 1) as f64 * s / d;
            let first = lo.floor() as usize;
            let end = (hi.ceil() as usize).clamp(first + 1, src as usize);
            let n = (end - first).min(4);
            let mut w = [0f32; 4];
            for (i, wi) in w.iter_mut().enumerate().take(n) {
                let a = (first + i) as f64;
                *wi = ((hi.min(a + 1.0) - lo.max(a)) / (hi - lo)) as f32;
            }
            (first, w, n)
        })
        .collect()
}

/// The next level of a float image: each texel the area-weighted average of its footprint.
/// `fetch(x, y)` reads a source texel. Rows are computed in parallel.
fn downsample(
    w: u32,
    h: u32,
    fetch: impl Fn(usize, usize) -> [f32; 4] + Sync,
) -> (u32, u32, Vec<[f32; 4]>) {
    let (dw, dh) = next_size(w, h);
    let fx = footprints(w, dw);
    let fy = footprints(h, dh);
    let mut out = vec![[0f32; 4]; (dw * dh) as usize];
    out.par_chunks_mut(dw as usize)
        .zip(fy.par_iter())
        .for_each(|(row, &(y0, wy, ny))| {
            for (texel, &(x0, wx, nx)) in row.iter_mut().zip(&fx) {
                let mut acc = [0f32; 4];
                for (j, wj) in wy.iter().take(ny).enumerate() {
                    for (i, wi) in wx.iter().take(nx).enumerate() {
                        let t = fetch(x0 + i, y0 + j);
                        for (a, v) in acc.iter_mut().zip(t) {
                            *a += wi * wj * v;
                        }
                    }
                }
                *texel = acc;
            }
        });
    (dw, dh, out)
}

/// Mip chain of an sRGB colour image, filtered in linear light.
pub fn color_mips(rgba: &[u8], w: u32, h: u32) -> Vec<Level> {
    let lut: Vec<f32> = (0..256).map(|i| srgb_to_linear(i as f32 / 255.0)).collect();
    // Back to 8-bit sRGB, in parallel (three `powf` per texel: serial, this was a tenth of a
    // large texture's chain on one core).
    let encode = |w: u32, h: u32, lin: &[[f32; 4]]| {
        let mut rgba = vec![0u8; lin.len() * 4];
        rgba.par_chunks_mut(4)
            .zip(lin.par_iter())
            .for_each(|(o, t)| {
                o.copy_from_slice(&[
                    to_u8(linear_to_srgb(t[0])),
                    to_u8(linear_to_srgb(t[1])),
                    to_u8(linear_to_srgb(t[2])),
                    to_u8(t[3]),
                ])
            });
        Level {
            width: w,
            height: h,
            rgba,
        }
    };
    let mut levels = vec![Level {
        width: w,
        height: h,
        rgba: rgba.to_vec(),
    }];
    if w == 1 && h == 1 {
        return levels;
    }
    // Level 1 straight from the 8-bit texels (no float copy of level 0).
    let stride = w as usize;
    let (mut cw, mut ch, mut cur) = downsample(w, h, |x, y| {
        let t = &rgba[(y * stride + x) * 4..][..4];
        [
            lut[t[0] as usize],
            lut[t[1] as usize],
            lut[t[2] as usize],
            t[3] as f32 / 255.0,
        ]
    });
    loop {
        levels.push(encode(cw, ch, &cur));
        if cw == 1 && ch == 1 {
            return levels;
        }
        let src = &cur;
        let stride = cw as usize;
        let (nw, nh, next) = downsample(cw, ch, |x, y| src[y * stride + x]);
        (cw, ch, cur) = (nw, nh, next);
    }
}

/// A unit vector, or +Z when the average cancelled out.
fn renormalise(v: [f32; 3]) -> [f32; 3] {
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l.is_finite() && l > 1e-6 {
        [v[0] / l, v[1] / l, v[2] / l]
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// Mip chain of a tangent-space normal map (RGB = XYZ · 0.5 + 0.5), filtered as vectors and
/// renormalised per level. Alpha is set to 255.
pub fn normal_mips(rgba: &[u8], w: u32, h: u32) -> Vec<Level> {
    let unpack = |c: u8| c as f32 / 255.0 * 2.0 - 1.0;
    let pack = |n: [f32; 3]| {
        [
            to_u8(n[0] * 0.5 + 0.5),
            to_u8(n[1] * 0.5 + 0.5),
            to_u8(n[2] * 0.5 + 0.5),
            255,
        ]
    };
    let level0: Vec<[f32; 4]> = rgba
        .par_chunks_exact(4)
        .map(|t| {
            let n = renormalise([unpack(t[0]), unpack(t[1]), unpack(t[2])]);
            [n[0], n[1], n[2], 1.0]
        })
        .collect();
    let encode = |w: u32, h: u32, v: &[[f32; 4]]| {
        let mut rgba = vec![0u8; v.len() * 4];
        rgba.par_chunks_mut(4)
            .zip(v.par_iter())
            .for_each(|(o, t)| o.copy_from_slice(&pack([t[0], t[1], t[2]])));
        Level {
            width: w,
            height: h,
            rgba,
        }
    };
    let mut levels = vec![encode(w, h, &level0)];
    let (mut cw, mut ch, mut cur) = (w, h, level0);
    while cw > 1 || ch > 1 {
        let src = &cur;
        let stride = cw as usize;
        let (nw, nh, mut next) = downsample(cw, ch, |x, y| src[y * stride + x]);
        next.par_iter_mut().for_each(|t| {
            let n = renormalise([t[0], t[1], t[2]]);
            *t = [n[0], n[1], n[2], 1.0];
        });
        levels.push(encode(nw, nh, &next));
        (cw, ch, cur) = (nw, nh, next);
    }
    levels
}

/// Rows of 4×4 blocks compressed per parallel task. Small enough that the tail of a level
/// (and the small levels) do not leave a core idle: a 2048-texel-wide level makes 128 tasks of
/// 2 048 blocks.
pub const STRIP_BLOCK_ROWS: usize = 4;

/// Compresses one level to BC7 or BC5, padding it to whole 4×4 blocks by edge repetition.
/// `alpha`: use BC7's alpha profiles. Output: `ceil(w/4)·ceil(h/4)` blocks of 16 bytes, rows of
/// blocks top to bottom.
pub fn compress(
    level: &Level,
    format: TextureFormat,
    quality: TextureQuality,
    alpha: bool,
) -> Vec<u8> {
    compress_chain(std::slice::from_ref(level), format, quality, alpha)
        .pop()
        .unwrap_or_default()
}

/// A level padded to whole 4×4 blocks by edge repetition, with 2 (BC5: X, Y) or 4 channels.
fn pad(level: &Level, channels: usize) -> (usize, Vec<u8>) {
    let (w, h) = (level.width as usize, level.height as usize);
    let (pw, ph) = (w.div_ceil(4) * 4, h.div_ceil(4) * 4);
    let mut padded = vec![0u8; pw * ph * channels];
    padded
        .par_chunks_mut(pw * channels)
        .enumerate()
        .for_each(|(y, row)| {
            let sy = y.min(h - 1);
            for x in 0..pw {
                let sx = x.min(w - 1);
                let t = &level.rgba[(sy * w + sx) * 4..][..4];
                row[x * channels..][..channels].copy_from_slice(&t[..channels]);
            }
        });
    (pw, padded)
}

/// [`compress`] for every level of a chain at once: the strips of [`STRIP_BLOCK_ROWS`] block
/// rows of all levels are one parallel loop, so no level waits for the previous one to finish
/// and one texture keeps every thread of the pool busy to its end. The bytes are those of
/// [`compress`] per level, whatever the thread count.
pub fn compress_chain(
    levels: &[Level],
    format: TextureFormat,
    quality: TextureQuality,
    alpha: bool,
) -> Vec<Vec<u8>> {
    let channels = if format == TextureFormat::Bc5Unorm {
        2
    } else {
        4
    };
    let settings = match (quality, alpha) {
        (TextureQuality::Fast, false) => intel_tex_2::bc7::opaque_fast_settings(),
        (TextureQuality::Balanced, false) => intel_tex_2::bc7::opaque_basic_settings(),
        (TextureQuality::Best, false) => intel_tex_2::bc7::opaque_slow_settings(),
        (TextureQuality::Fast, true) => intel_tex_2::bc7::alpha_fast_settings(),
        (TextureQuality::Balanced, true) => intel_tex_2::bc7::alpha_basic_settings(),
        (TextureQuality::Best, true) => intel_tex_2::bc7::alpha_slow_settings(),
    };
    let padded: Vec<(usize, Vec<u8>)> = levels.iter().map(|l| pad(l, channels)).collect();
    let mut out: Vec<Vec<u8>> = levels
        .iter()
        .map(|l| vec![0u8; (l.width as usize).div_ceil(4) * (l.height as usize).div_ceil(4) * 16])
        .collect();
    // (source strip, destination strip, padded width), biggest levels first.
    let mut tasks: Vec<(&[u8], &mut [u8], usize)> = Vec::new();
    for ((pw, src), dst) in padded.iter().zip(out.iter_mut()) {
        let blocks_x = pw / 4;
        let strip_in = STRIP_BLOCK_ROWS * 4 * pw * channels;
        let strip_out = STRIP_BLOCK_ROWS * blocks_x * 16;
        tasks.extend(
            src.chunks(strip_in)
                .zip(dst.chunks_mut(strip_out))
                .map(|(s, d)| (s, d, *pw)),
        );
    }
    tasks.into_par_iter().for_each(|(src, dst, pw)| {
        let rows = (src.len() / (pw * channels)) as u32;
        if format == TextureFormat::Bc5Unorm {
            let surface = intel_tex_2::RgSurface {
                data: src,
                width: pw as u32,
                height: rows,
                stride: (pw * 2) as u32,
            };
            intel_tex_2::bc5::compress_blocks_into(&surface, dst);
        } else {
            let surface = intel_tex_2::RgbaSurface {
                data: src,
                width: pw as u32,
                height: rows,
                stride: (pw * 4) as u32,
            };
            intel_tex_2::bc7::compress_blocks_into(&settings, &surface, dst);
        }
    });
    out
}

/// Decodes BC7 or BC5 blocks as [`compress`] lays them out (`ceil(w/4)·ceil(h/4)` blocks, rows
/// of blocks top to bottom) back to `w × h` RGBA8 texels, dropping the padding. BC5 gives
/// (X, Y, 0, 255). With the `bcdec_rs` decoder; for the quality report and the tests.
///
/// # Panics
/// When `format` is not BC7 or BC5, or `data` is shorter than the blocks of `w × h`.
pub fn decompress(data: &[u8], w: u32, h: u32, format: TextureFormat) -> Vec<u8> {
    let (w, h) = (w as usize, h as usize);
    let blocks_x = w.div_ceil(4);
    let mut out = vec![0u8; w * h * 4];
    let mut block = [0u8; 64];
    let mut rg = [0u8; 32];
    for (i, src) in data
        .chunks_exact(16)
        .take(blocks_x * h.div_ceil(4))
        .enumerate()
    {
        let (bx, by) = (i % blocks_x * 4, i / blocks_x * 4);
        match format {
            TextureFormat::Bc7Srgb => bcdec_rs::bc7(src, &mut block, 16),
            TextureFormat::Bc5Unorm => {
                bcdec_rs::bc5(src, &mut rg, 8, false);
                for (t, v) in block.chunks_exact_mut(4).zip(rg.chunks_exact(2)) {
                    t.copy_from_slice(&[v[0], v[1], 0, 255]);
                }
            }
            other => panic!("decompress: {other:?} is not a BC format"),
        }
        for y in 0..4.min(h - by) {
            for x in 0..4.min(w - bx) {
                let dst = ((by + y) * w + bx + x) * 4;
                out[dst..dst + 4].copy_from_slice(&block[(y * 4 + x) * 4..][..4]);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Slot, TextureRef};
    use std::path::PathBuf;

    fn fast() -> Settings {
        Settings {
            texture_quality: TextureQuality::Fast,
            ..Settings::default()
        }
    }

    fn solid(w: u32, h: u32, t: [u8; 4]) -> Vec<u8> {
        t.repeat((w * h) as usize)
    }

    #[test]
    fn mip_chain_of_13_by_7() {
        let levels = color_mips(&solid(13, 7, [10, 20, 30, 255]), 13, 7);
        let sizes: Vec<(u32, u32)> = levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, vec![(13, 7), (6, 3), (3, 1), (1, 1)]);
        assert_eq!(mip_count(13, 7), 4);
        assert_eq!(mip_count(1, 1), 1);
        assert_eq!(mip_count(1024, 16), 11);
        // A constant image stays constant at every level (weights sum to one).
        for l in &levels {
            assert_eq!(l.rgba.len() as u32, l.width * l.height * 4);
            assert!(
                l.rgba.chunks_exact(4).all(|t| t == [10, 20, 30, 255]),
                "{l:?}"
            );
        }
        // Not block aligned: stored uncompressed, and the format says so.
        let (format, mips) = build(&solid(13, 7, [1, 2, 3, 255]), 13, 7, Usage::Color, &fast());
        assert_eq!(format, TextureFormat::Rgba8Srgb);
        assert_eq!(mips.len(), 4);
        assert_eq!(mips[1].data.len, 6 * 3 * 4);
    }

    #[test]
    fn colour_is_filtered_in_linear_light() {
        // A 2×2 black/white checker averages to linear 0.5, which is sRGB 188, not 128.
        let checker = [
            0, 0, 0, 255, 255, 255, 255, 255, 255, 255, 255, 255, 0, 0, 0, 255,
        ];
        let levels = color_mips(&checker, 2, 2);
        assert_eq!(levels.len(), 2);
        assert_eq!(levels[1].rgba, vec![188, 188, 188, 255]);
        // Alpha is linear: half transparent averages to 128.
        let alpha = [0, 0, 0, 0, 0, 0, 0, 255, 0, 0, 0, 255, 0, 0, 0, 0];
        assert_eq!(color_mips(&alpha, 2, 2)[1].rgba[3], 128);
    }

    #[test]
    fn odd_sides_use_area_weights() {
        // 3×1 → 1×1: each texel weighs a third (in linear light).
        let row = [255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255];
        let l = &color_mips(&row, 3, 1)[1];
        let third = to_u8(linear_to_srgb(1.0 / 3.0));
        assert_eq!(l.rgba, vec![third, third, third, 255]);
        let f = footprints(13, 6);
        assert_eq!(f.len(), 6);
        for (_, w, n) in &f {
            assert!((w[..*n].iter().sum::<f32>() - 1.0).abs() < 1e-6);
        }
        assert_eq!(f.last().unwrap().0 + f.last().unwrap().2, 13);
    }

    #[test]
    fn normal_maps_are_renormalised_per_level() {
        // Two opposite tilts average to straight up, renormalised to unit length.
        let tilt = |x: f32| {
            [
                to_u8(x * 0.5 + 0.5),
                128,
                to_u8((1.0 - x * x).sqrt() * 0.5 + 0.5),
                255,
            ]
        };
        let mut rgba = Vec::new();
        for i in 0..16u32 {
            rgba.extend_from_slice(&tilt(if i.is_multiple_of(2) { 0.6 } else { -0.6 }));
        }
        let levels = normal_mips(&rgba, 4, 4);
        assert_eq!(levels.len(), 3);
        for t in levels[2].rgba.chunks_exact(4) {
            let n: Vec<f32> = t[..3]
                .iter()
                .map(|&c| c as f32 / 255.0 * 2.0 - 1.0)
                .collect();
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 0.02 && n[2] > 0.99, "{n:?}");
        }
    }

    #[test]
    fn bc7_and_bc5_sizes() {
        let img = solid(20, 8, [200, 100, 50, 255]);
        let (format, mips) = build(&img, 20, 8, Usage::Color, &fast());
        assert_eq!(format, TextureFormat::Bc7Srgb);
        let sizes: Vec<(u32, u32, u32)> = mips
            .iter()
            .map(|m| (m.width, m.height, m.data.len))
            .collect();
        // 20×8: 5×2 blocks; 10×4: 3×1; 5×2: 2×1; 2×1: 1; 1×1: 1 (padded to whole blocks).
        assert_eq!(
            sizes,
            vec![
                (20, 8, 160),
                (10, 4, 48),
                (5, 2, 32),
                (2, 1, 16),
                (1, 1, 16)
            ]
        );
        let (format, mips) = build(
            &solid(8, 8, [128, 128, 255, 255]),
            8,
            8,
            Usage::Normal,
            &Settings {
                texture_quality: TextureQuality::Best,
                ..Settings::default()
            },
        );
        assert_eq!(format, TextureFormat::Bc5Unorm);
        let sizes: Vec<u32> = mips.iter().map(|m| m.data.len).collect();
        assert_eq!(sizes, vec![64, 16, 16, 16]);
    }

    #[test]
    fn rgba8_format_stores_the_same_chain_uncompressed() {
        let rgba8 = Settings {
            texture_format: TextureEncoding::Rgba8,
            ..Settings::default()
        };
        let mut img = Vec::new();
        for i in 0..(16 * 8u32) {
            img.extend_from_slice(&[(i * 2) as u8, (i * 5 % 256) as u8, 77, 255]);
        }
        let (bc_format, bc) = build(&img, 16, 8, Usage::Color, &fast());
        let (format, mips) = build(&img, 16, 8, Usage::Color, &rgba8);
        assert_eq!(bc_format, TextureFormat::Bc7Srgb);
        assert_eq!(format, TextureFormat::Rgba8Srgb);
        assert_eq!(mips.len(), bc.len());
        let levels = color_mips(&img, 16, 8);
        for ((m, b), l) in mips.iter().zip(&bc).zip(&levels) {
            assert_eq!((m.width, m.height), (b.width, b.height));
            assert_eq!(m.data.to_bytes(), l.rgba);
        }
        let (format, mips) = build(&img, 16, 8, Usage::Normal, &rgba8);
        assert_eq!(format, TextureFormat::Rgba8Unorm);
        assert_eq!(mips[0].data.to_bytes(), normal_mips(&img, 16, 8)[0].rgba);
    }

    /// Decodes one BC4 block (half of a BC5 block) to its 16 values.
    fn bc4_decode(block: &[u8]) -> Vec<u8> {
        let (r0, r1) = (block[0] as u32, block[1] as u32);
        let palette: Vec<u32> = if r0 > r1 {
            (0..8)
                .map(|i| match i {
                    0 => r0,
                    1 => r1,
                    i => ((8 - i) * r0 + (i - 1) * r1) / 7,
                })
                .collect()
        } else {
            (0..8)
                .map(|i| match i {
                    0 => r0,
                    1 => r1,
                    6 => 0,
                    7 => 255,
                    i => ((6 - i) * r0 + (i - 1) * r1) / 5,
                })
                .collect()
        };
        let mut bits = 0u64;
        for (k, &b) in block[2..8].iter().enumerate() {
            bits |= (b as u64) << (8 * k);
        }
        (0..16)
            .map(|t| palette[((bits >> (3 * t)) & 7) as usize] as u8)
            .collect()
    }

    #[test]
    fn bc5_keeps_x_and_y() {
        let mut rgba = Vec::new();
        // Two values per channel, in different patterns: both are endpoints, so exact.
        for i in 0..16u8 {
            let x = if i.is_multiple_of(2) { 40 } else { 200 };
            let y = if i < 8 { 10 } else { 250 };
            rgba.extend_from_slice(&[x, y, 0, 255]);
        }
        let bc5 = compress(
            &Level {
                width: 4,
                height: 4,
                rgba: rgba.clone(),
            },
            TextureFormat::Bc5Unorm,
            TextureQuality::Fast,
            false,
        );
        assert_eq!(bc5.len(), 16);
        let (x, y) = (bc4_decode(&bc5[..8]), bc4_decode(&bc5[8..]));
        for t in 0..16 {
            assert!(
                (x[t] as i32 - rgba[t * 4] as i32).abs() <= 1,
                "x {t}: {x:?}"
            );
            assert!(
                (y[t] as i32 - rgba[t * 4 + 1] as i32).abs() <= 1,
                "y {t}: {y:?}"
            );
        }
    }

    #[test]
    fn decompress_undoes_compress_closely() {
        // A 6×5 level (padded to 8×8): BC7 of a smooth ramp comes back within a few steps, and
        // BC5's two channels exactly where they take only their endpoint values.
        let (w, h) = (6u32, 5u32);
        let mut rgba = Vec::new();
        for y in 0..h {
            for x in 0..w {
                rgba.extend_from_slice(&[(x * 40) as u8, (y * 50) as u8, 90, 255]);
            }
        }
        let level = Level {
            width: w,
            height: h,
            rgba: rgba.clone(),
        };
        let bc7 = compress(&level, TextureFormat::Bc7Srgb, TextureQuality::Best, false);
        let back = decompress(&bc7, w, h, TextureFormat::Bc7Srgb);
        assert_eq!(back.len(), rgba.len());
        for (a, b) in back.iter().zip(&rgba) {
            assert!(a.abs_diff(*b) <= 8, "{back:?} vs {rgba:?}");
        }
        let two: Vec<u8> = (0..w * h)
            .flat_map(|i| [if i % 2 == 0 { 30 } else { 220 }, 100, 0, 255])
            .collect();
        let bc5 = compress(
            &Level {
                width: w,
                height: h,
                rgba: two.clone(),
            },
            TextureFormat::Bc5Unorm,
            TextureQuality::Fast,
            false,
        );
        let back = decompress(&bc5, w, h, TextureFormat::Bc5Unorm);
        for (a, b) in back.chunks_exact(4).zip(two.chunks_exact(4)) {
            assert!(
                a[0].abs_diff(b[0]) <= 1 && a[1].abs_diff(b[1]) <= 1,
                "{a:?} {b:?}"
            );
            assert_eq!(a[2..], [0, 255]);
        }
    }

    #[test]
    fn bc7_is_deterministic_per_quality() {
        let mut rgba = Vec::new();
        for i in 0..64u32 {
            rgba.extend_from_slice(&[(i * 4) as u8, (255 - i * 3) as u8, (i * 7 % 256) as u8, 255]);
        }
        let level = Level {
            width: 8,
            height: 8,
            rgba,
        };
        let out: Vec<Vec<u8>> = TextureQuality::ALL
            .iter()
            .map(|&q| compress(&level, TextureFormat::Bc7Srgb, q, false))
            .collect();
        for (q, bytes) in TextureQuality::ALL.iter().zip(&out) {
            assert_eq!(bytes.len(), 64);
            assert_eq!(*bytes, compress(&level, TextureFormat::Bc7Srgb, *q, false));
        }
    }

    fn scene_with(images: Vec<Image>) -> Scene {
        let tex = |i| Some(TextureRef { image: i });
        Scene {
            source: "s.dae".into(),
            images,
            materials: vec![
                Material {
                    id: "a".into(),
                    diffuse: Slot {
                        color: [1.0; 4],
                        texture: tex(0),
                    },
                    specular: Slot {
                        color: [1.0; 4],
                        texture: tex(0),
                    },
                    normal_map: tex(0),
                    ..Material::fallback()
                },
                Material {
                    id: "b".into(),
                    emission: Slot {
                        color: [1.0; 4],
                        texture: tex(1),
                    },
                    ..Material::fallback()
                },
            ],
            ..Scene::default()
        }
    }

    #[test]
    fn missing_file_is_a_placeholder_and_a_warning() {
        let missing = Image {
            id: "gone".into(),
            uri: "gone.png".into(),
            path: Some(PathBuf::from("/nonexistent/gone.png")),
        };
        let (t, w) = cook_texture(&missing, Usage::Color, &fast(), Path::new(""));
        assert!(t.placeholder);
        assert_eq!(
            (t.width, t.height, t.format),
            (16, 16, TextureFormat::Rgba8Srgb)
        );
        assert_eq!(t.mips.len(), 5);
        let w = w.unwrap();
        assert!(w.contains("gone") && w.contains("not found"), "{w}");
        let (n, _) = cook_texture(&missing, Usage::Normal, &fast(), Path::new(""));
        assert_eq!(n.format, TextureFormat::Rgba8Unorm);
        assert_eq!(n.mips[0].data.to_bytes()[..4], [128, 128, 255, 255]);
    }

    #[test]
    fn undecodable_file_is_a_placeholder() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.png");
        std::fs::write(&path, b"not a png at all").unwrap();
        let img = Image {
            id: "bad".into(),
            uri: "bad.png".into(),
            path: Some(path),
        };
        let (t, w) = cook_texture(&img, Usage::Color, &fast(), dir.path());
        assert!(t.placeholder);
        let w = w.unwrap();
        assert!(w.contains("cannot decode bad.png:"), "{w}");
    }

    #[test]
    fn each_image_usage_pair_once_in_material_order() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.png");
        image::RgbaImage::from_pixel(8, 8, image::Rgba([10, 20, 30, 255]))
            .save(&path)
            .unwrap();
        let scene = scene_with(vec![
            Image {
                id: "t".into(),
                uri: "t.png".into(),
                path: Some(path),
            },
            Image {
                id: "m".into(),
                uri: "m.png".into(),
                path: None,
            },
        ]);
        assert_eq!(
            requests(&scene, &[0, 1]),
            vec![(0, Usage::Color), (0, Usage::Normal), (1, Usage::Color)]
        );
        assert_eq!(requests(&scene, &[1]), vec![(1, Usage::Color)]);
        let cooked = cook(&scene, &[0, 1], &fast());
        assert_eq!(cooked.textures.len(), 3);
        assert_eq!(cooked.textures[0].format, TextureFormat::Bc7Srgb);
        assert_eq!(cooked.textures[1].format, TextureFormat::Bc5Unorm);
        assert!(cooked.textures[2].placeholder);
        assert_eq!(cooked.index[&(1, Usage::Color)], 2);
        assert_eq!(cooked.warnings.len(), 1);
        assert!(
            cooked.warnings[0].starts_with("s.dae: image \"m\""),
            "{:?}",
            cooked.warnings
        );
    }
}
