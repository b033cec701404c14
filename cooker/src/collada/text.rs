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
    match std::str::from_utf8(body) {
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
