//! A guard in front of the parser against entity expansion bombs.
//!
//! roxmltree expands the internal entities of a `<!DOCTYPE>` while it parses. Its own guard
//! (at most 10 levels and 255 references inside one reference) stops the classic "billion
//! laughs", but not a document that references one large entity many times at the top level:
//! 400 kB of `&e;` can expand to gigabytes. So before parsing, [`expansion`] adds up what the
//! document's entity references would expand to (a scan of the internal subset and of the
//! `&name;` references, linear in the text), and [`super::load_bytes`] refuses a document whose
//! entities would add more than [`MAX_EXPANSION`] bytes beyond its own length. Documents
//! without a DOCTYPE, which is every COLLADA exporter's output, cost one look at their prolog.

use std::collections::HashMap;

/// Bytes that entity expansion may add to a document, beyond the document's own length.
pub const MAX_EXPANSION: u64 = 64 << 20;

/// Deepest entity nesting counted (roxmltree refuses more than 10).
const MAX_DEPTH: usize = 16;

/// Where the `<!DOCTYPE` starts (byte offset) and how many bytes the document's references to
/// its internal general entities would expand to (saturating); None without a DOCTYPE.
pub fn expansion(text: &str) -> Option<(usize, u64)> {
    let start = doctype(text)?;
    let b = text.as_bytes();
    let mut entities: HashMap<&str, &str> = HashMap::new();
    let mut i = start + "<!DOCTYPE".len();
    // The internal subset, if any, opens with '[' before the DOCTYPE's '>'.
    let mut in_subset = false;
    while i < b.len() {
        match b[i] {
            b'[' => {
                in_subset = true;
                i += 1;
                break;
            }
            b'>' => break,
            q @ (b'"' | b'\'') => i = skip_quoted(b, i, q),
            _ => i += 1,
        }
    }
    let mut body = i;
    if in_subset {
        while i < b.len() {
            if b[i] == b']' {
                body = i + 1;
                break;
            }
            // (Byte-wise: `i` may lie inside a multi-byte character of the subset.)
            if b[i..].starts_with(b"<!--") {
                i = find(b, i, b"-->").map_or(b.len(), |e| e + 3);
            } else if b[i..].starts_with(b"<!ENTITY") {
                i = declaration(text, i + "<!ENTITY".len(), &mut entities);
            } else if b[i] == b'<' {
                // another declaration or a processing instruction: to its '>', quotes skipped
                i += 1;
                while i < b.len() && b[i] != b'>' {
                    i = match b[i] {
                        q @ (b'"' | b'\'') => skip_quoted(b, i, q),
                        _ => i + 1,
                    };
                }
                i += 1;
            } else {
                i += 1;
            }
            body = i;
        }
    }
    if entities.is_empty() {
        return Some((start, 0));
    }
    let mut memo: HashMap<&str, u64> = HashMap::new();
    let mut total = 0u64;
    for name in references(&text[body.min(text.len())..]) {
        total = total.saturating_add(expanded(name, &entities, &mut memo, 0));
    }
    Some((start, total))
}

/// Offset of a `<!DOCTYPE` in the prolog (before the first element), if any.
fn doctype(text: &str) -> Option<usize> {
    let b = text.as_bytes();
    let mut at = 0;
    while let Some(lt) = text[at..].find('<') {
        let i = at + lt;
        match b.get(i + 1) {
            Some(b'?') => at = text[i..].find("?>").map(|e| i + e + 2)?,
            Some(b'!') if text[i..].starts_with("<!--") => {
                at = text[i..].find("-->").map(|e| i + e + 3)?
            }
            Some(b'!') if text[i..].starts_with("<!DOCTYPE") => return Some(i),
            _ => return None,
        }
    }
    None
}

/// The first index at or after `from` where `pattern` starts.
fn find(b: &[u8], from: usize, pattern: &[u8]) -> Option<usize> {
    b.get(from..)?
        .windows(pattern.len())
        .position(|w| w == pattern)
        .map(|p| from + p)
}

/// The index after the closing quote of the string opening at `i`.
fn skip_quoted(b: &[u8], i: usize, quote: u8) -> usize {
    b[i + 1..]
        .iter()
        .position(|&c| c == quote)
        .map_or(b.len(), |e| i + 1 + e + 1)
}

/// Reads `name "value"` of an `<!ENTITY` declaration from `i` (parameter and external entities
/// are skipped); returns the index after its `>`.
fn declaration<'t>(text: &'t str, mut i: usize, entities: &mut HashMap<&'t str, &'t str>) -> usize {
    let b = text.as_bytes();
    let skip_ws = |mut i: usize| {
        while i < b.len() && b[i].is_ascii_whitespace() {
            i += 1;
        }
        i
    };
    i = skip_ws(i);
    let parameter = b.get(i) == Some(&b'%');
    if parameter {
        i = skip_ws(i + 1);
    }
    let name_start = i;
    while i < b.len() && !b[i].is_ascii_whitespace() && !matches!(b[i], b'"' | b'\'' | b'>') {
        i += 1;
    }
    let name = &text[name_start..i];
    i = skip_ws(i);
    if let Some(&q @ (b'"' | b'\'')) = b.get(i) {
        let end = skip_quoted(b, i, q);
        // (An unterminated string runs to the end: no value.)
        let closed = end <= b.len() && end > i + 1 && b[end - 1] == q;
        if !parameter && !name.is_empty() && closed {
            let value = &text[i + 1..end - 1];
            // The first declaration of a name is binding (XML 1.0, 4.2).
            entities.entry(name).or_insert(value);
        }
        i = end;
    }
    while i < b.len() && b[i] != b'>' {
        i = match b[i] {
            q @ (b'"' | b'\'') => skip_quoted(b, i, q),
            _ => i + 1,
        };
    }
    i + 1
}

/// The names of the `&name;` general entity references in `text` (not character references).
fn references(text: &str) -> impl Iterator<Item = &str> {
    text.split('&').skip(1).filter_map(|s| {
        let end = s.as_bytes().iter().take(256).position(|&c| c == b';')?;
        let name = &s[..end];
        (!name.is_empty() && !name.starts_with('#')).then_some(name)
    })
}

/// Bytes entity `name` expands to (references to unknown entities count 0: the parser refuses
/// them; a cycle counts 0 and the parser refuses it too).
fn expanded<'t>(
    name: &'t str,
    entities: &HashMap<&'t str, &'t str>,
    memo: &mut HashMap<&'t str, u64>,
    depth: usize,
) -> u64 {
    if let Some(&n) = memo.get(name) {
        return n;
    }
    if matches!(name, "lt" | "gt" | "amp" | "apos" | "quot") {
        return 1;
    }
    let Some(&value) = entities.get(name) else {
        return 0;
    };
    if depth >= MAX_DEPTH {
        return 0;
    }
    memo.insert(name, 0); // a cycle back to this entity counts 0
    let mut n = value.len() as u64;
    for r in references(value) {
        n = n.saturating_add(expanded(r, entities, memo, depth + 1));
    }
    memo.insert(name, n);
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_doctype_costs_nothing() {
        assert_eq!(
            expansion("<?xml version=\"1.0\"?><!-- c --><COLLADA>&amp;</COLLADA>"),
            None
        );
        assert_eq!(expansion("<COLLADA><!DOCTYPE x></COLLADA>"), None);
        assert_eq!(
            expansion("<!DOCTYPE COLLADA SYSTEM \"c.dtd\"><COLLADA/>"),
            Some((0, 0))
        );
    }

    #[test]
    fn references_are_counted_with_their_nesting() {
        let doc = "<?xml version=\"1.0\"?>\n<!DOCTYPE C [\n<!-- <!ENTITY no \"x\"> -->\
                   <!ENTITY a \"12345\"><!ENTITY b '&a;&a;-'><!ENTITY % p \"ignored\">\
                   <!ENTITY a \"second declaration ignored\"><!ELEMENT C ANY>]>\n\
                   <C x=\"&a;\">&b;&b;&#65;&lt;&unknown;</C>";
        let (at, n) = expansion(doc).unwrap();
        assert_eq!(at, doc.find("<!DOCTYPE").unwrap());
        // &a; is 5 bytes, &b; its own 7 (references included: the count is conservative)
        // plus two &a;; &#65; is a character reference, &lt; one byte, &unknown; nothing.
        assert_eq!(n, 5 + 2 * (7 + 10) + 1);
    }

    #[test]
    fn cycles_and_deep_chains_terminate() {
        let doc = "<!DOCTYPE C [<!ENTITY a \"&b;\"><!ENTITY b \"&a;x\">]><C>&a;</C>";
        assert!(expansion(doc).is_some());
        let mut decls = String::from("<!ENTITY e0 \"xxxxxxxxxx\">");
        for k in 1..40 {
            decls.push_str(&format!("<!ENTITY e{k} \"&e{};&e{};\">", k - 1, k - 1));
        }
        let doc = format!("<!DOCTYPE C [{decls}]><C>&e39;</C>");
        assert!(expansion(&doc).is_some());
    }

    #[test]
    fn multi_byte_characters_and_unterminated_strings() {
        // Found by the `collada` fuzz target: a non-ASCII character in the internal subset.
        let doc = "<!DOCTYPE C [ Í <!-- é --> <!ENTITY a \"é\"> ]><C>&a;&a;</C>";
        assert_eq!(expansion(doc).map(|e| e.1), Some(4));
        assert_eq!(
            expansion("<!DOCTYPE C [<!ENTITY a \"é").map(|e| e.1),
            Some(0)
        );
        assert_eq!(expansion("<!DOCTYPE C [<!ENTITY a 'x"), Some((0, 0)));
        assert!(expansion("<!DOCTYPE C [é").is_some());
    }

    #[test]
    fn wide_use_of_one_large_entity_is_counted() {
        let doc = format!(
            "<!DOCTYPE C [<!ENTITY big \"{}\">]><C>{}</C>",
            "x".repeat(1000),
            "&big;".repeat(1000)
        );
        assert_eq!(expansion(&doc).map(|e| e.1), Some(1_000_000));
    }
}
