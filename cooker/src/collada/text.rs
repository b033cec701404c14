//! The first step of the [`Parse`](crate::Stage::Parse) stage: bytes to text.

use crate::error::{CookError, Result};
use std::borrow::Cow;
use std::path::Path;

/// Decodes a `.dae` file: UTF-8 (BOM stripped) or UTF-16 LE/BE with BOM. Gzip, Git LFS
/// pointers and binary files are refused with a message that says what the file is.
pub fn decode<'a>(path: &Path, bytes: &'a [u8]) -> Result<Cow<'a, str>> {
    let fail = |message: String| CookError::Xml {
        file: path.to_path_buf(),
        line: 1,
        message,
    };
    if bytes.starts_with(&[0x1f, 0x8b]) {
        return Err(fail(
            "file is gzip-compressed, not XML (unpack it first)".into(),
        ));
    }
    if bytes.starts_with(b"version https://git-lfs") {
        return Err(fail(
            "file is a Git LFS pointer, not the COLLADA document".into(),
        ));
    }
    if bytes.is_empty() {
        return Err(fail("file is empty".into()));
    }
    let utf16 = |le: bool, body: &[u8]| -> Result<Cow<'a, str>> {
        let units: Vec<u16> = body
            .chunks_exact(2)
            .map(|c| {
                if le {
                    u16::from_le_bytes([c[0], c[1]])
                } else {
                    u16::from_be_bytes([c[0], c[1]])
                }
            })
            .collect();
        String::from_utf16(&units)
            .map(|s| Cow::Owned(strip_decl_encoding(s)))
            .map_err(|_| fail("invalid UTF-16".into()))
    };
    if let Some(body) = bytes.strip_prefix(&[0xff, 0xfe]) {
        return utf16(true, body);
    }
    if let Some(body) = bytes.strip_prefix(&[0xfe, 0xff]) {
        return utf16(false, body);
    }
    // UTF-16 without BOM: "<\0?\0" or "\0<\0?"
    if bytes.len() >= 4 && bytes[0] == b'<' && bytes[1] == 0 {
        return utf16(true, bytes);
    }
    if bytes.len() >= 4 && bytes[0] == 0 && bytes[1] == b'<' {
        return utf16(false, bytes);
    }
    let body = bytes.strip_prefix(&[0xef, 0xbb, 0xbf]).unwrap_or(bytes);
    match utf8(body) {
        Ok(s) => Ok(Cow::Borrowed(s)),
        Err(e) => {
            // Latin-1 files exist in the wild: decode bytes as code points, with a clear line.
            let line = body[..e.valid_up_to()]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1;
            if body[..body.len().min(512)].contains(&0) {
                return Err(CookError::Xml {
                    file: path.to_path_buf(),
                    line: line as u32,
                    message: "binary data, not XML text".into(),
                });
            }
            Ok(Cow::Owned(body.iter().map(|&b| b as char).collect()))
        }
    }
}

/// roxmltree reads only UTF-8 text; after decoding UTF-16 the declaration's
/// `encoding="UTF-16"` would be a lie, so it is dropped.
/// Documents at least this big are checked for UTF-8 in pieces on every core.
const PARALLEL_UTF8: usize = 4 << 20;

/// [`std::str::from_utf8`], on every core for a large document: it is cut into pieces just
/// before a byte that starts a character, and is valid when every piece is (a valid string is a
/// concatenation of whole characters). When one is not, the serial check finds the error.
fn utf8(bytes: &[u8]) -> std::result::Result<&str, std::str::Utf8Error> {
    use rayon::prelude::*;
    const PIECE: usize = 1 << 20;
    if bytes.len() < PARALLEL_UTF8 || rayon::current_num_threads() < 2 {
        return std::str::from_utf8(bytes);
    }
    let starts_char = |b: u8| (b as i8) >= -0x40;
    let start = |k: usize| {
        let mut at = (k * PIECE).min(bytes.len());
        while at < bytes.len() && !starts_char(bytes[at]) {
            at += 1;
        }
        at
    };
    let pieces = bytes.len().div_ceil(PIECE);
    let valid = (0..pieces).into_par_iter().all(|k| {
        let (from, to) = (if k == 0 { 0 } else { start(k) }, start(k + 1));
        from >= to || std::str::from_utf8(&bytes[from..to]).is_ok()
    });
    if valid {
        // SAFETY: the pieces are consecutive (each ends where the next starts) and cover
        // every byte, and each is valid UTF-8: a concatenation of valid UTF-8 strings is
        // valid UTF-8, which is what `from_utf8` checks.
        Ok(unsafe { std::str::from_utf8_unchecked(bytes) })
    } else {
        std::str::from_utf8(bytes)
    }
}

fn strip_decl_encoding(s: String) -> String {
    if let Some(end) = s.find("?>") {
        if s.starts_with("<?xml") {
            let decl = &s[..end];
            if let Some(i) = decl.find("encoding") {
                let after = &decl[i..];
                let q = after.find(['"', '\'']);
                if let Some(q) = q {
                    let quote = after.as_bytes()[q] as char;
                    if let Some(q2) = after[q + 1..].find(quote) {
                        let cut_end = i + q + 1 + q2 + 1;
                        return format!("{}{}", &s[..i], &s[cut_end..]);
                    }
                }
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utf8_bom_and_utf16() {
        let p = Path::new("x.dae");
        assert_eq!(decode(p, b"\xef\xbb\xbf<a/>").unwrap(), "<a/>");
        let s = "<?xml version=\"1.0\" encoding=\"UTF-16\"?><a/>";
        let mut le = vec![0xff, 0xfe];
        le.extend(s.encode_utf16().flat_map(|u| u.to_le_bytes()));
        let d = decode(p, &le).unwrap();
        assert!(!d.contains("UTF-16") && d.ends_with("<a/>"), "{d}");
        roxmltree::Document::parse(&d).unwrap();
        let mut be = vec![0xfe, 0xff];
        be.extend(s.encode_utf16().flat_map(|u| u.to_be_bytes()));
        assert!(decode(p, &be).unwrap().ends_with("<a/>"));
    }

    #[test]
    fn large_documents_are_checked_in_pieces_with_the_serial_answer() {
        // Characters of 1 to 4 bytes, so that piece boundaries fall inside them.
        let text: String = "<a>é€𝄞x</a>\n".repeat((PARALLEL_UTF8 + 3 * (1 << 20)) / 16);
        assert!(text.len() > PARALLEL_UTF8);
        let bytes = text.as_bytes();
        assert_eq!(utf8(bytes).unwrap(), text);
        // One bad byte anywhere (here: in each of the first pieces, near a boundary, and the
        // last byte): the same error, at the same place, as the serial check.
        for at in [
            3,
            (1 << 20) - 1,
            1 << 20,
            (1 << 20) + 1,
            5 << 20,
            bytes.len() - 1,
        ] {
            for bad in [0xff, 0x80, 0xf0] {
                let mut b = bytes.to_vec();
                b[at] = bad;
                let serial = std::str::from_utf8(&b)
                    .map(|_| ())
                    .map_err(|e| e.valid_up_to());
                let pieces = utf8(&b).map(|_| ()).map_err(|e| e.valid_up_to());
                assert_eq!(pieces, serial, "byte {bad:#x} at {at}");
            }
        }
        // A document that ends inside a character.
        let cut = &bytes[..bytes.len() - 12];
        assert_eq!(
            utf8(cut).map_err(|e| e.valid_up_to()),
            std::str::from_utf8(cut).map_err(|e| e.valid_up_to())
        );
    }

    #[test]
    fn refuses_gzip_and_lfs() {
        let p = Path::new("x.dae");
        assert!(decode(p, &[0x1f, 0x8b, 8, 0])
            .unwrap_err()
            .to_string()
            .contains("gzip"));
        assert!(decode(p, b"version https://git-lfs.github.com/spec/v1\n")
            .unwrap_err()
            .to_string()
            .contains("LFS"));
    }
}
