//! Number lists parsed ahead, while roxmltree builds the DOM.
//!
//! roxmltree builds its tree on one thread, and a large document is mostly number lists, which
//! the lowering parses only once the tree exists: during the build the other cores have nothing
//! to do. [`parse_ahead`] runs beside the build on a thread of its own: it finds the start tags
//! of the elements whose text is a number list (`<float_array>`, `<int_array>`, `<p>`,
//! `<vcount>`, `<h>`) with a plain byte scan and parses each large text ([`AHEAD_BYTES`] or
//! more) with the lowering's own parsers ([`floats::parse_serial_until`]), until the tree is
//! built (a list under way then keeps the part parsed, and the lowering parses the rest). The lowering then takes a list from here ([`Ahead::take`]) when the element's text
//! is exactly the one parsed (the same bytes of the document: same start, same length),
//! and parses it itself otherwise.
//!
//! Nothing here decides what a list means: the scan only proposes texts. A text it misreads
//! (a `>` inside an attribute value, a comment or CDATA section inside the list, an entity)
//! is either not a text node of the tree or not the same bytes, and is never taken; a text
//! that does not parse is left to the lowering, which reports the error. So the cook is the
//! same with or without this, only sooner.

use std::collections::HashMap;
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

use super::floats::{self, Kind, Parsed};

/// Lists shorter than this are left to the lowering (they parse in a few milliseconds).
pub const AHEAD_BYTES: usize = 1 << 20;

/// Lists parsed ahead, by the byte range of their text in the document.
#[derive(Debug, Default)]
pub struct Ahead {
    /// Start → (length, the values of its first `done` bytes, `done`).
    lists: Mutex<HashMap<usize, (usize, Parsed, usize)>>,
}

impl Ahead {
    /// What was parsed of `text`, a slice of `document`, if anything: the values of its first
    /// bytes and how many (all of them, unless the tree was built first; [`floats::finish`]
    /// parses the rest). Each is taken once.
    pub fn take(&self, document: &str, text: &str) -> Option<(Parsed, usize)> {
        let start = (text.as_ptr() as usize).checked_sub(document.as_ptr() as usize)?;
        if start + text.len() > document.len() {
            return None;
        }
        let mut lists = self.lists.lock().unwrap_or_else(|e| e.into_inner());
        match lists.get(&start) {
            Some((len, ..)) if *len == text.len() => {
                lists.remove(&start).map(|(_, p, done)| (p, done))
            }
            _ => None,
        }
    }

    /// How many lists are held (for tests).
    pub fn len(&self) -> usize {
        self.lists.lock().map_or(0, |l| l.len())
    }

    /// Whether no list is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The parser for an element name, if its text is a number list.
fn kind_of(name: &[u8]) -> Option<Kind> {
    match name {
        b"float_array" => Some(Kind::F32),
        b"int_array" => Some(Kind::I32),
        b"p" | b"vcount" | b"h" => Some(Kind::U32),
        _ => None,
    }
}

/// Scans `document` in order for number lists of at least [`AHEAD_BYTES`] and parses them on
/// this thread, until `stop` is set (checked between chunks of a list, so it returns within a
/// chunk's parse of being told).
/// The text of each list parsed is given back (`dom::release`) when it lies in `mapped`, as the
/// lowering gives back the lists it parses: the tree is built past it by then (it reads faster
/// than a list parses), and a page read again is only faulted in again.
pub fn parse_ahead(document: &str, mapped: Option<&memmap2::Mmap>, stop: &AtomicBool) -> Ahead {
    use std::sync::atomic::Ordering;
    let bytes = document.as_bytes();
    let mut lists = HashMap::new();
    let mut at = 0;
    while !stop.load(Ordering::Relaxed) {
        let Some(open) = memchr::memchr(b'<', &bytes[at..]).map(|i| at + i) else {
            break;
        };
        let name_start = open + 1;
        let name_end = bytes[name_start..]
            .iter()
            .position(|&b| !(b.is_ascii_alphanumeric() || b == b'_'))
            .map_or(bytes.len(), |i| name_start + i);
        at = name_end;
        let Some(kind) = kind_of(&bytes[name_start..name_end]) else {
            continue;
        };
        let Some(close) = memchr::memchr(b'>', &bytes[name_end..]).map(|i| name_end + i) else {
            break;
        };
        if bytes[close - 1] == b'/' {
            at = close;
            continue;
        }
        let start = close + 1;
        let end = memchr::memchr(b'<', &bytes[start..]).map_or(bytes.len(), |i| start + i);
        at = end;
        let text = &document[start..end];
        if text.len() < AHEAD_BYTES || memchr::memchr(b'&', text.as_bytes()).is_some() {
            continue;
        }
        if let Some((parsed, done)) = floats::parse_serial_until(text, kind, stop) {
            if done > 0 {
                super::dom::release(mapped, &text[..done]);
                lists.insert(start, (text.len(), parsed, done));
            }
        }
    }
    Ahead {
        lists: Mutex::new(lists),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A float list of about `bytes` bytes.
    fn floats_text(bytes: usize) -> String {
        let mut s = String::new();
        let mut k = 0u32;
        while s.len() < bytes {
            s.push_str(&format!("{}.{} ", k % 1000, k % 7));
            k += 1;
        }
        s
    }

    #[test]
    fn large_lists_are_parsed_as_the_lowering_would_and_taken_once() {
        let floats = floats_text(AHEAD_BYTES + 10);
        let ints: String = (0..300_000u32).map(|i| format!("{i} ")).collect();
        let doc = format!(
            "<a><float_array id=\"x\" count=\"3\">{floats}</float_array>\
             <p>{ints}</p><p>1 2 3</p><int_array/><vcount>{ints}&amp;</vcount></a>"
        );
        let ahead = parse_ahead(&doc, None, &AtomicBool::new(false));
        // The float list and the first <p>; not the short <p>, the empty element or the list
        // with an entity.
        assert_eq!(ahead.len(), 2);
        let at = doc.find(&floats).unwrap();
        let text = &doc[at..at + floats.len()];
        assert_eq!(
            ahead.take(&doc, text),
            Some((Parsed::F32(floats::parse_f32s(text).unwrap()), text.len()))
        );
        assert_eq!(ahead.take(&doc, text), None, "taken once");
        // Only the very bytes parsed: a shorter slice at the same start is not it.
        let at = doc.find(&ints).unwrap();
        assert_eq!(ahead.take(&doc, &doc[at..at + ints.len() - 1]), None);
        let text = &doc[at..at + ints.len()];
        assert_eq!(
            ahead.take(&doc, text),
            Some((Parsed::U32(floats::parse_u32s(text).unwrap()), text.len()))
        );
        assert!(ahead.is_empty());
        // A copy of the text elsewhere is not the document's.
        let copy = floats.clone();
        assert_eq!(ahead.take(&doc, &copy), None);
    }

    #[test]
    fn a_list_that_does_not_parse_is_left_to_the_lowering_and_stop_stops() {
        let mut bad = floats_text(AHEAD_BYTES + 10);
        bad.push_str("x1 ");
        let doc = format!("<float_array>{bad}</float_array>");
        assert!(parse_ahead(&doc, None, &AtomicBool::new(false)).is_empty());
        let good = format!(
            "<float_array>{}</float_array>",
            floats_text(AHEAD_BYTES + 10)
        );
        assert!(parse_ahead(&good, None, &AtomicBool::new(true)).is_empty());
        assert_eq!(parse_ahead(&good, None, &AtomicBool::new(false)).len(), 1);
    }

    #[test]
    fn a_list_stopped_part_way_is_finished_with_the_values_and_errors_of_a_whole_parse() {
        let text = floats_text(3 * floats::CHUNK_BYTES);
        // Stopped after its first chunk: a head that ends at whitespace.
        let stop = AtomicBool::new(false);
        let chunks = floats::split_at_whitespace(text.as_bytes(), floats::CHUNK_BYTES);
        let (head, done) = {
            let first = &text[..chunks[0].1];
            let (p, d) = floats::parse_serial_until(first, Kind::F32, &stop).unwrap();
            assert_eq!(d, first.len());
            (p, d)
        };
        assert!(done > 0 && done < text.len());
        assert_eq!(
            floats::finish(&text, head.clone(), done).unwrap(),
            Parsed::F32(floats::parse_f32s(&text).unwrap())
        );
        // An error after the head is the whole parse's error.
        let bad = format!("{text} 1 x 2");
        assert_eq!(
            floats::finish(&bad, head, done).unwrap_err(),
            floats::parse_f32s(&bad).unwrap_err()
        );
        let ints: String = (0..200_000u32).map(|i| format!("{i} ")).collect();
        let bad = format!("{ints}4294967296");
        let (head, done) = floats::parse_serial_until(&ints, Kind::U32, &stop).unwrap();
        assert_eq!(
            floats::finish(&bad, head, done).unwrap_err(),
            floats::parse_u32s(&bad).unwrap_err()
        );
    }
}
