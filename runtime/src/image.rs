//! The 8-bit RGBA image the player writes (headless frames, screenshots) and how two of them
//! are compared: mean and 99th-percentile differences in steps of 8 bits ([`compare`]), PSNR
//! ([`psnr`]), SSIM of the luma ([`ssim`]) and a difference image to look at
//! ([`difference`]).
//!
//! The image tests hold every technique to these measures (against the float64 reference of
//! the `shadelab-testkit` crate, or against forward shading), and the figures the technique
//! modules quote come from them.

use std::path::Path;

/// An 8-bit RGBA image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    /// Row-major RGBA8, top row first.
    pub rgba: Vec<u8>,
}

impl Image {
    /// Writes a PNG.
    pub fn save_png(&self, path: &Path) -> Result<(), ::image::ImageError> {
        ::image::save_buffer(
            path,
            &self.rgba,
            self.width,
            self.height,
            ::image::ColorType::Rgba8,
        )
    }

    /// Writes PNG to `path` whatever its extension (a temporary name, say).
    pub fn save_png_as(&self, path: &Path) -> Result<(), ::image::ImageError> {
        ::image::save_buffer_with_format(
            path,
            &self.rgba,
            self.width,
            self.height,
            ::image::ColorType::Rgba8,
            ::image::ImageFormat::Png,
        )
    }

    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = (y as usize * self.width as usize + x as usize) * 4;
        match self.rgba.get(i..i + 4) {
            Some(p) => [p[0], p[1], p[2], p[3]],
            None => [0; 4],
        }
    }
}

/// How far an image is from the expected one, in steps of 8 bits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Mean of |actual − expected| over every R, G and B sample.
    pub mean: f64,
    /// 99th percentile over pixels of the largest channel difference.
    pub p99: u8,
    pub max: u8,
    /// Pixels whose largest channel difference exceeds 2 steps.
    pub over_2: usize,
}

impl std::fmt::Display for Comparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "mean {:.3} steps, p99 {} steps, max {} steps, {} pixels over 2 steps",
            self.mean, self.p99, self.max, self.over_2
        )
    }
}

/// Compares two images of the same size (different sizes compare as maximally different).
pub fn compare(actual: &Image, expected: &Image) -> Comparison {
    if (actual.width, actual.height) != (expected.width, expected.height)
        || actual.rgba.len() != expected.rgba.len()
    {
        return Comparison {
            mean: 255.0,
            p99: 255,
            max: 255,
            over_2: usize::MAX,
        };
    }
    let mut sum = 0u64;
    let mut per_pixel = Vec::with_capacity(actual.rgba.len() / 4);
    for (a, e) in actual
        .rgba
        .chunks_exact(4)
        .zip(expected.rgba.chunks_exact(4))
    {
        let mut m = 0u8;
        for k in 0..3 {
            let d = a[k].abs_diff(e[k]);
            sum += d as u64;
            m = m.max(d);
        }
        per_pixel.push(m);
    }
    let n = per_pixel.len().max(1);
    let over_2 = per_pixel.iter().filter(|d| **d > 2).count();
    per_pixel.sort_unstable();
    let idx = ((n as f64 * 0.99).ceil() as usize).clamp(1, n) - 1;
    Comparison {
        mean: sum as f64 / (3 * n) as f64,
        p99: per_pixel.get(idx).copied().unwrap_or(0),
        max: per_pixel.last().copied().unwrap_or(0),
        over_2,
    }
}

/// |a − e| × 16 per channel, for looking at.
pub fn difference(actual: &Image, expected: &Image) -> Image {
    let rgba = actual
        .rgba
        .chunks_exact(4)
        .zip(expected.rgba.chunks_exact(4))
        .flat_map(|(a, e)| {
            let d = |k: usize| (a[k].abs_diff(e[k]) as u32 * 16).min(255) as u8;
            [d(0), d(1), d(2), 255]
        })
        .collect();
    Image {
        width: actual.width,
        height: actual.height,
        rgba,
    }
}

/// Mean SSIM of the luma (Rec. 601 weights on the 8-bit values) over 8 × 8 windows with a
/// stride of 4, with the usual constants (k1 = 0.01, k2 = 0.03, L = 255).
///
/// # Panics
/// When the images differ in size.
pub fn ssim(a: &Image, b: &Image) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let luma = |img: &Image| -> Vec<f64> {
        img.rgba
            .chunks_exact(4)
            .map(|p| 0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64)
            .collect()
    };
    let (la, lb) = (luma(a), luma(b));
    let (w, h) = (a.width as usize, a.height as usize);
    let (c1, c2) = ((0.01f64 * 255.0).powi(2), (0.03f64 * 255.0).powi(2));
    let (mut sum, mut count) = (0.0, 0usize);
    for y0 in (0..h.saturating_sub(7)).step_by(4) {
        for x0 in (0..w.saturating_sub(7)).step_by(4) {
            let (mut ma, mut mb) = (0.0, 0.0);
            for y in y0..y0 + 8 {
                for x in x0..x0 + 8 {
                    ma += la[y * w + x];
                    mb += lb[y * w + x];
                }
            }
            ma /= 64.0;
            mb /= 64.0;
            let (mut va, mut vb, mut cov) = (0.0, 0.0, 0.0);
            for y in y0..y0 + 8 {
                for x in x0..x0 + 8 {
                    let (da, db) = (la[y * w + x] - ma, lb[y * w + x] - mb);
                    va += da * da;
                    vb += db * db;
                    cov += da * db;
                }
            }
            va /= 63.0;
            vb /= 63.0;
            cov /= 63.0;
            sum += ((2.0 * ma * mb + c1) * (2.0 * cov + c2))
                / ((ma * ma + mb * mb + c1) * (va + vb + c2));
            count += 1;
        }
    }
    sum / count.max(1) as f64
}

/// PSNR of the RGB channels in dB (infinite for identical images).
pub fn psnr(a: &Image, b: &Image) -> f64 {
    shadelab_format::psnr_rgba8(&a.rgba, &b.rgba, 3)
}

/// Mean FLIP error of `test` against `reference` (NVIDIA's perceptual metric, through
/// `nv-flip`, as wgpu's own image tests use it): 0 for identical images, up to 1. Viewing
/// conditions: FLIP's default (0.7 m from a 0.7 m wide 4K monitor, 67 pixels per degree).
/// Images of different sizes score 1.
pub fn flip_mean(test: &Image, reference: &Image) -> f64 {
    if (test.width, test.height) != (reference.width, reference.height)
        || test.rgba.len() != reference.rgba.len()
        || test.width == 0
        || test.height == 0
    {
        return 1.0;
    }
    let rgb = |img: &Image| -> Vec<u8> {
        img.rgba
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect()
    };
    let r = nv_flip::FlipImageRgb8::with_data(reference.width, reference.height, &rgb(reference));
    let t = nv_flip::FlipImageRgb8::with_data(test.width, test.height, &rgb(test));
    let error = nv_flip::flip(r, t, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
    nv_flip::FlipPool::from_image(&error).mean() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compare_counts_steps() {
        let a = Image {
            width: 2,
            height: 1,
            rgba: vec![10, 10, 10, 255, 200, 0, 0, 255],
        };
        let mut b = a.clone();
        b.rgba[0] = 13;
        let c = compare(&a, &b);
        assert_eq!(c.max, 3);
        assert_eq!(c.over_2, 1);
        assert!((c.mean - 0.5).abs() < 1e-12);
    }

    #[test]
    fn identical_images_are_infinitely_close() {
        let a = Image {
            width: 8,
            height: 8,
            rgba: (0..256).map(|i| i as u8).collect(),
        };
        assert_eq!(psnr(&a, &a), f64::INFINITY);
        assert!((ssim(&a, &a) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn flip_is_zero_for_identical_images_and_grows_with_the_error() {
        let a = Image {
            width: 32,
            height: 32,
            rgba: (0..32 * 32 * 4).map(|i| (i % 251) as u8).collect(),
        };
        assert_eq!(flip_mean(&a, &a), 0.0);
        let mut small = a.clone();
        let mut large = a.clone();
        for (i, (s, l)) in small.rgba.iter_mut().zip(large.rgba.iter_mut()).enumerate() {
            if i % 4 != 3 {
                *s = s.saturating_add(4);
                *l = l.saturating_add(64);
            }
        }
        let (fs, fl) = (flip_mean(&small, &a), flip_mean(&large, &a));
        assert!(fs > 0.0 && fs < fl && fl <= 1.0, "{fs} {fl}");
        let other = Image {
            width: 16,
            height: 64,
            rgba: a.rgba.clone(),
        };
        assert_eq!(flip_mean(&other, &a), 1.0);
    }
}
