//! Number lists of COLLADA text: `<float_array>`, `<int_array>`, `<p>`, `<vcount>`, `<h>`.
//!
//! This is the hot path of a large file: a 100 MB scene is mostly these lists. Floats go through
//! `fast-float2` (correctly rounded, no allocation); indices through a hand-rolled `u32` loop.
//! Texts longer than [`PARALLEL_BYTES`] are cut at whitespace into chunks of about
//! [`CHUNK_BYTES`] whose values are counted, then parsed, in parallel with rayon, each chunk
//! straight into its place in the one list (no per-chunk lists joined afterwards, so the peak
//! is the list itself); the result does not depend on the thread count.
//!
//! Accepted spellings: XML whitespace (and any other ASCII whitespace) between values; for
//! floats everything `fast-float2` reads (`1`, `-.5`, `1e-3`, `+2.`, `NaN`, `inf`, `Infinity`,
//! any case) plus the MSVC spellings some exporters print (`1.#INF`, `-1.#IND`, `1.#QNAN`), and
//! a decimal comma (`21,920870`, from exporters running under a European locale), which
//! [`Floats::decimal_commas`] counts so the caller can warn. Whether a NaN is acceptable is the
//! caller's decision. Anything else is a [`ParseError`] that says which value (counted from 0)
//! and shows the token.

use rayon::prelude::*;
use std::fmt;

/// Texts at least this long are parsed in parallel chunks.
pub const PARALLEL_BYTES: usize = 1 << 20;

/// Target size of one parallel chunk (it ends at the next whitespace).
pub const CHUNK_BYTES: usize = 256 << 10;

/// A token that is not a number of the expected kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ParseError {
    /// Which value of the list (0-based).
    pub index: usize,
    /// The offending token (truncated to 32 bytes).
    pub token: String,
    /// What was expected.
    pub expected: &'static str,
}

impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "value {} (\"{}\") is not {}",
            self.index, self.token, self.expected
        )
    }
}

impl std::error::Error for ParseError {}

/// A parsed float list.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Floats {
    pub values: Vec<f32>,
    /// How many values were written with a decimal comma.
    pub decimal_commas: usize,
}

/// Whitespace-separated `f32`s.
pub fn parse_f32s(text: &str) -> Result<Floats, ParseError> {
    parse_list::<F32s>(text.as_bytes()).map(|(values, decimal_commas)| Floats {
        values,
        decimal_commas,
    })
}

/// A list parsed ahead on one thread ([`super::ahead`]): the values that [`parse_f32s`],
/// [`parse_u32s`] or [`parse_i32s`] give for the same text.
#[derive(Debug, Clone, PartialEq)]
pub enum Parsed {
    F32(Floats),
    U32(Vec<u32>),
    I32(Vec<i32>),
}

impl Parsed {
    /// The parser that gave it.
    pub fn kind(&self) -> Kind {
        match self {
            Parsed::F32(_) => Kind::F32,
            Parsed::U32(_) => Kind::U32,
            Parsed::I32(_) => Kind::I32,
        }
    }
}

/// Which parser a list's element calls for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    F32,
    U32,
    I32,
}

/// Parses `text` as `kind` on this thread only, [`CHUNK_BYTES`] at a time, until `stop` is
/// set between two chunks: the values of the chunks read and how many bytes of `text` they
/// cover (all of it unless stopped; [`finish`] parses the rest). None when a value does not
/// parse (the caller then parses the text as usual, which reports the error). The values are
/// those of the parallel parse: chunks end at whitespace, so each token is read whole, once.
pub fn parse_serial_until(
    text: &str,
    kind: Kind,
    stop: &std::sync::atomic::AtomicBool,
) -> Option<(Parsed, usize)> {
    fn run<P: Parser>(
        bytes: &[u8],
        stop: &std::sync::atomic::AtomicBool,
    ) -> Option<(Vec<P::Value>, usize, usize)> {
        let mut out = Vec::new();
        let (mut lenient, mut done) = (0, 0);
        for (start, end) in split_at_whitespace(bytes, CHUNK_BYTES) {
            if stop.load(std::sync::atomic::Ordering::Relaxed) {
                break;
            }
            lenient += P::parse(&bytes[start..end], &mut out).ok()?;
            done = end;
        }
        out.shrink_to_fit();
        Some((out, lenient, done))
    }
    let bytes = text.as_bytes();
    Some(match kind {
        Kind::F32 => {
            let (values, decimal_commas, done) = run::<F32s>(bytes, stop)?;
            let floats = Floats {
                values,
                decimal_commas,
            };
            (Parsed::F32(floats), done)
        }
        Kind::U32 => {
            let (v, _, done) = run::<U32s>(bytes, stop)?;
            (Parsed::U32(v), done)
        }
        Kind::I32 => {
            let (v, _, done) = run::<I32s>(bytes, stop)?;
            (Parsed::I32(v), done)
        }
    })
}

/// The list of `text` from the part parsed ahead (`head`: the values of its first `done`
/// bytes, which end at whitespace, as [`parse_serial_until`] gives them) and the rest, parsed
/// as usual: the values, or the error (its index counted from the list's start), that the
/// whole text parsed at once gives.
pub fn finish(text: &str, head: Parsed, done: usize) -> Result<Parsed, ParseError> {
    let rest = &text[done..];
    let offset = |mut e: ParseError, n: usize| {
        e.index += n;
        e
    };
    Ok(match head {
        Parsed::F32(mut f) => {
            if !rest.is_empty() {
                let n = f.values.len();
                let more = parse_f32s(rest).map_err(|e| offset(e, n))?;
                f.values.extend_from_slice(&more.values);
                f.decimal_commas += more.decimal_commas;
            }
            Parsed::F32(f)
        }
        Parsed::U32(mut v) => {
            if !rest.is_empty() {
                let n = v.len();
                v.extend_from_slice(&parse_u32s(rest).map_err(|e| offset(e, n))?);
            }
            Parsed::U32(v)
        }
        Parsed::I32(mut v) => {
            if !rest.is_empty() {
                let n = v.len();
                v.extend_from_slice(&parse_i32s(rest).map_err(|e| offset(e, n))?);
            }
            Parsed::I32(v)
        }
    })
}

/// Whitespace-separated non-negative integers that fit in `u32` (indices, vertex counts).
pub fn parse_u32s(text: &str) -> Result<Vec<u32>, ParseError> {
    parse_list::<U32s>(text.as_bytes()).map(|(v, _)| v)
}

/// Whitespace-separated signed integers that fit in `i32` (`<int_array>`).
pub fn parse_i32s(text: &str) -> Result<Vec<i32>, ParseError> {
    parse_list::<I32s>(text.as_bytes()).map(|(v, _)| v)
}

/// Where a chunk failed: the offending token's byte range within the chunk and what was
/// expected.
type Failure = (usize, usize, &'static str);

/// Where a parser puts its values: a list it grows, or a slice of the final list that holds
/// exactly the values of one chunk.
trait Sink<T> {
    fn push(&mut self, value: T);
    fn reserve(&mut self, _additional: usize) {}
}

impl<T> Sink<T> for Vec<T> {
    #[inline(always)]
    fn push(&mut self, value: T) {
        Vec::push(self, value)
    }
    fn reserve(&mut self, additional: usize) {
        Vec::reserve(self, additional)
    }
}

/// A chunk's place in the final list, sized by [`count_tokens`]; a parser writes one value per
/// token, so it never pushes past the end (a value that would is dropped, and the length then
/// disagrees with the count).
struct Slot<'s, T> {
    slice: &'s mut [T],
    len: usize,
}

impl<T> Sink<T> for Slot<'_, T> {
    #[inline(always)]
    fn push(&mut self, value: T) {
        if let Some(slot) = self.slice.get_mut(self.len) {
            *slot = value;
        }
        self.len += 1;
    }
}

/// A chunk parser: puts the values of `bytes` into `out` and returns how many were read
/// leniently (decimal commas).
trait Parser {
    type Value: Copy + Default + Send + Sync;
    fn parse(bytes: &[u8], out: &mut impl Sink<Self::Value>) -> Result<usize, Failure>;
}

struct F32s;
struct U32s;
struct I32s;

impl Parser for F32s {
    type Value = f32;
    fn parse(bytes: &[u8], out: &mut impl Sink<f32>) -> Result<usize, Failure> {
        f32s_into(bytes, out)
    }
}

impl Parser for U32s {
    type Value = u32;
    fn parse(bytes: &[u8], out: &mut impl Sink<u32>) -> Result<usize, Failure> {
        u32s_into(bytes, out)
    }
}

impl Parser for I32s {
    type Value = i32;
    fn parse(bytes: &[u8], out: &mut impl Sink<i32>) -> Result<usize, Failure> {
        i32s_into(bytes, out)
    }
}

/// Whitespace-separated tokens in `bytes`: the number of values a chunk holds when it parses.
pub fn count_tokens(bytes: &[u8]) -> usize {
    // A token starts at a byte that is not a space after one that is (or at the start). Fixed
    // blocks of 64 bytes, each byte's test in a lane of its own and the block's last one carried
    // to the next, so that the compiler vectorises it: this pass reads every byte of every big
    // list once more before the parse.
    #[inline(always)]
    fn space(b: u8) -> u8 {
        u8::from(b == b' ')
            | u8::from(b == b'\n')
            | u8::from(b == b'\t')
            | u8::from(b == b'\r')
            | u8::from(b == 0x0c)
    }
    let mut count = 0usize;
    // Whether the byte before the next one is a space (the start counts as one).
    let mut after_space = 1u8;
    let mut blocks = bytes.chunks_exact(64);
    for block in blocks.by_ref() {
        let block: &[u8; 64] = block.try_into().expect("64-byte block");
        let mut spaces = [0u8; 64];
        for k in 0..64 {
            spaces[k] = space(block[k]);
        }
        let mut starts = u32::from((1 ^ spaces[0]) & after_space);
        for k in 1..64 {
            starts += u32::from((1 ^ spaces[k]) & spaces[k - 1]);
        }
        count += starts as usize;
        after_space = spaces[63];
    }
    for &b in blocks.remainder() {
        let s = space(b);
        count += usize::from((1 ^ s) & after_space);
        after_space = s;
    }
    count
}

fn parse_list<P: Parser>(bytes: &[u8]) -> Result<(Vec<P::Value>, usize), ParseError> {
    if bytes.len() < PARALLEL_BYTES {
        let mut out = Vec::new();
        return match P::parse(bytes, &mut out) {
            Ok(lenient) => Ok((out, lenient)),
            Err((start, end, expected)) => Err(error(bytes, start, end, expected, out.len())),
        };
    }
    let chunks = split_at_whitespace(bytes, CHUNK_BYTES);
    let counts: Vec<usize> = chunks
        .par_iter()
        .map(|&(start, end)| count_tokens(&bytes[start..end]))
        .collect();
    // Zeroed memory from the allocator: no page is touched before its values are written.
    let mut out = vec![P::Value::default(); counts.iter().sum()];
    let mut slots = Vec::with_capacity(chunks.len());
    let mut rest = out.as_mut_slice();
    for &n in &counts {
        let (slot, tail) = rest.split_at_mut(n);
        slots.push(slot);
        rest = tail;
    }
    // Per chunk: the values read (all of them, or those before the failure) and the outcome.
    let parsed: Vec<(usize, Result<usize, Failure>)> = chunks
        .par_iter()
        .zip(slots)
        .map(|(&(start, end), slice)| {
            let mut slot = Slot { slice, len: 0 };
            let result = P::parse(&bytes[start..end], &mut slot)
                .map_err(|(s, e, x)| (start + s, start + e, x));
            (slot.len, result)
        })
        .collect();
    let (mut total, mut lenient) = (0, 0);
    for ((values, result), &counted) in parsed.iter().zip(&counts) {
        match *result {
            Ok(n) => lenient += n,
            Err((start, end, expected)) => {
                return Err(error(bytes, start, end, expected, total + values))
            }
        }
        // One value per token, so only a bug could make these differ.
        assert_eq!(*values, counted, "values parsed against tokens counted");
        total += values;
    }
    Ok((out, lenient))
}

fn error(
    bytes: &[u8],
    start: usize,
    end: usize,
    expected: &'static str,
    index: usize,
) -> ParseError {
    let token = bytes.get(start..end.min(start + 32)).unwrap_or_default();
    ParseError {
        index,
        token: String::from_utf8_lossy(token).into_owned(),
        expected,
    }
}

/// Cuts `bytes` into ranges of about `target` bytes, each ending at a whitespace byte or at the
/// end, so that no token straddles two ranges.
pub fn split_at_whitespace(bytes: &[u8], target: usize) -> Vec<(usize, usize)> {
    let target = target.max(1);
    let mut out = Vec::with_capacity(bytes.len() / target + 1);
    let mut start = 0;
    while start < bytes.len() {
        let mut end = (start + target).min(bytes.len());
        while end < bytes.len() && !is_space(bytes[end]) {
            end += 1;
        }
        out.push((start, end));
        start = end;
    }
    out
}

#[inline(always)]
fn is_space(b: u8) -> bool {
    b.is_ascii_whitespace()
}

/// End of the token starting at `start`.
#[inline]
fn token_end(bytes: &[u8], start: usize) -> usize {
    let mut end = start;
    while end < bytes.len() && !is_space(bytes[end]) {
        end += 1;
    }
    end
}

fn f32s_into(bytes: &[u8], out: &mut impl Sink<f32>) -> Result<usize, Failure> {
    const EXPECTED: &str = "a number";
    out.reserve(bytes.len() / 8);
    let mut i = 0;
    let n = bytes.len();
    let mut commas = 0;
    loop {
        while i < n && is_space(bytes[i]) {
            i += 1;
        }
        if i >= n {
            return Ok(commas);
        }
        let rest = &bytes[i..];
        match fast_float2::parse_partial::<f32, _>(rest) {
            Ok((value, len)) if rest.get(len).is_none_or(|&b| is_space(b)) => {
                out.push(value);
                i += len;
            }
            _ => {
                let end = token_end(bytes, i);
                let token = &bytes[i..end];
                if let Some(value) = msvc_special(token) {
                    out.push(value);
                } else if let Some(value) = decimal_comma(token) {
                    out.push(value);
                    commas += 1;
                } else {
                    return Err((i, end, EXPECTED));
                }
                i = end;
            }
        }
    }
}

/// The MSVC runtime's spellings: `1.#INF`, `-1.#INF00`, `-1.#IND`, `1.#QNAN`, `1.#SNAN`.
fn msvc_special(token: &[u8]) -> Option<f32> {
    let hash = token.iter().position(|&b| b == b'#')?;
    let (mantissa, special) = token.split_at(hash);
    if !mantissa.iter().any(u8::is_ascii_digit)
        || !mantissa
            .iter()
            .all(|&b| b.is_ascii_digit() || b == b'.' || b == b'-' || b == b'+')
    {
        return None;
    }
    let special = special.get(1..)?.to_ascii_uppercase();
    let word: Vec<u8> = special
        .iter()
        .copied()
        .take_while(u8::is_ascii_alphabetic)
        .collect();
    if !special[word.len()..].iter().all(u8::is_ascii_digit) {
        return None;
    }
    let negative = mantissa.first() == Some(&b'-');
    match word.as_slice() {
        b"INF" if negative => Some(f32::NEG_INFINITY),
        b"INF" => Some(f32::INFINITY),
        b"IND" | b"QNAN" | b"SNAN" | b"NAN" => Some(f32::NAN),
        _ => None,
    }
}

/// One number of COLLADA text outside the lists (a scalar element, an attribute, a key of an
/// animation source): what Rust's `f32` parser reads, or the same with a decimal comma
/// ([`decimal_comma`]; FBX COLLADA writes `0,5` in some locales).
pub fn parse_number(token: &str) -> Option<f32> {
    token
        .parse()
        .ok()
        .or_else(|| decimal_comma(token.as_bytes()))
}

/// The decimal-comma rule, for the lists and for [`parse_number`] alike: `21,920870` is read as
/// `21.920870` when it has exactly one comma, no point, and is a float once the comma is a
/// point (digits, signs and an exponent only: not `nan,` or `inf,`; at most 64 bytes).
pub fn decimal_comma(token: &[u8]) -> Option<f32> {
    let mut buf = [0u8; 64];
    let text = buf.get_mut(..token.len())?;
    if token.iter().filter(|&&b| b == b',').count() != 1 {
        return None;
    }
    for (d, &s) in text.iter_mut().zip(token) {
        *d = if s == b',' { b'.' } else { s };
    }
    // Only digits, signs, the point and an exponent: not `nan,` or `inf,`.
    if !text
        .iter()
        .all(|&b| b.is_ascii_digit() || matches!(b, b'.' | b'-' | b'+' | b'e' | b'E'))
    {
        return None;
    }
    fast_float2::parse::<f32, _>(&*text).ok()
}

fn u32s_into(bytes: &[u8], out: &mut impl Sink<u32>) -> Result<usize, Failure> {
    const EXPECTED: &str = "an index (a whole number from 0 to 4294967295)";
    out.reserve(bytes.len() / 4);
    let n = bytes.len();
    let mut i = 0;
    while i < n {
        let b = bytes[i];
        let digit = b.wrapping_sub(b'0');
        if digit < 10 {
            let start = i;
            let mut value = u64::from(digit);
            i += 1;
            while i < n {
                let d = bytes[i].wrapping_sub(b'0');
                if d >= 10 {
                    break;
                }
                value = value * 10 + u64::from(d);
                if value > u64::from(u32::MAX) {
                    return Err((start, token_end(bytes, start), EXPECTED));
                }
                i += 1;
            }
            if i < n && !is_space(bytes[i]) {
                return Err((start, token_end(bytes, start), EXPECTED));
            }
            out.push(value as u32);
        } else if is_space(b) {
            i += 1;
        } else {
            return Err((i, token_end(bytes, i), EXPECTED));
        }
    }
    Ok(0)
}

fn i32s_into(bytes: &[u8], out: &mut impl Sink<i32>) -> Result<usize, Failure> {
    const EXPECTED: &str = "a whole number that fits in 32 bits";
    let n = bytes.len();
    let mut i = 0;
    loop {
        while i < n && is_space(bytes[i]) {
            i += 1;
        }
        if i >= n {
            return Ok(0);
        }
        let start = i;
        let negative = bytes[i] == b'-';
        if negative || bytes[i] == b'+' {
            i += 1;
        }
        let digits = i;
        let mut value: i64 = 0;
        while i < n && bytes[i].is_ascii_digit() {
            value = value * 10 + i64::from(bytes[i] - b'0');
            if value > i64::from(u32::MAX) {
                return Err((start, token_end(bytes, start), EXPECTED));
            }
            i += 1;
        }
        if i == digits || (i < n && !is_space(bytes[i])) {
            return Err((start, token_end(bytes, start), EXPECTED));
        }
        let value = if negative { -value } else { value };
        match i32::try_from(value) {
            Ok(v) => out.push(v),
            Err(_) => return Err((start, i, EXPECTED)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn floats(text: &str) -> Vec<f32> {
        let f = parse_f32s(text).unwrap();
        assert_eq!(f.decimal_commas, 0);
        f.values
    }

    #[test]
    fn floats_in_every_spelling() {
        let v = floats("  1 -2.5\n\t3e2 +.25 1. -0 ");
        assert_eq!(v, vec![1.0, -2.5, 300.0, 0.25, 1.0, -0.0]);
        assert!(v[5].is_sign_negative());
        let v = floats("NaN nan INF -inf Infinity 1.#INF -1.#INF00 -1.#IND 1.#QNAN");
        assert_eq!(v.len(), 9);
        assert!(v[0].is_nan() && v[1].is_nan());
        assert_eq!(
            &v[2..7],
            &[
                f32::INFINITY,
                f32::NEG_INFINITY,
                f32::INFINITY,
                f32::INFINITY,
                f32::NEG_INFINITY
            ]
        );
        assert!(v[7].is_nan() && v[8].is_nan());
        assert_eq!(floats(""), Vec::<f32>::new());
        assert_eq!(floats(" \n "), Vec::<f32>::new());
    }

    #[test]
    fn token_count_matches_a_plain_count_at_every_length_and_alignment() {
        // Every kind of whitespace, runs of it, tokens across the 64-byte blocks, and texts that
        // start and end either way.
        let alphabet = b" \t\n\r\x0c1a.-";
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for len in 0..300usize {
            for _ in 0..8 {
                let text: Vec<u8> = (0..len)
                    .map(|_| {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        alphabet[(state % alphabet.len() as u64) as usize]
                    })
                    .collect();
                let plain = text
                    .split(|b| b.is_ascii_whitespace())
                    .filter(|t| !t.is_empty())
                    .count();
                assert_eq!(
                    count_tokens(&text),
                    plain,
                    "{:?}",
                    String::from_utf8_lossy(&text)
                );
            }
        }
    }

    #[test]
    fn decimal_commas_are_read_and_counted() {
        let f = parse_f32s("0,000000 21,920870 -1,5e2 3").unwrap();
        assert_eq!(f.values, vec![0.0, 21.92087, -150.0, 3.0]);
        assert_eq!(f.decimal_commas, 3);
    }

    #[test]
    fn float_errors_name_the_value() {
        let e = parse_f32s("1 2 3,5,6 4").unwrap_err();
        assert_eq!((e.index, e.token.as_str()), (2, "3,5,6"));
        assert_eq!(parse_f32s("1 nan,5").unwrap_err().index, 1);
        let e = parse_f32s("1 abc").unwrap_err();
        assert_eq!((e.index, e.token.as_str()), (1, "abc"));
        let e = parse_f32s("1.#XYZ").unwrap_err();
        assert_eq!(e.index, 0);
        let e = parse_f32s("#INF").unwrap_err();
        assert_eq!(e.token, "#INF");
    }

    #[test]
    fn indices() {
        assert_eq!(
            parse_u32s("0 1\n22\t333 4294967295").unwrap(),
            vec![0, 1, 22, 333, u32::MAX]
        );
        let e = parse_u32s("1 4294967296").unwrap_err();
        assert_eq!((e.index, e.token.as_str()), (1, "4294967296"));
        let e = parse_u32s("1 -2").unwrap_err();
        assert_eq!((e.index, e.token.as_str()), (1, "-2"));
        let e = parse_u32s("1 2x 3").unwrap_err();
        assert_eq!((e.index, e.token.as_str()), (1, "2x"));
        let e = parse_u32s("99999999999999999999999999").unwrap_err();
        assert_eq!(e.index, 0);
        assert_eq!(
            parse_i32s("-5 +3 0 2147483647 -2147483648").unwrap(),
            vec![-5, 3, 0, i32::MAX, i32::MIN]
        );
        assert_eq!(parse_i32s("2147483648").unwrap_err().index, 0);
        assert_eq!(parse_i32s("1 - 2").unwrap_err().index, 1);
    }

    #[test]
    fn chunks_end_at_whitespace_and_cover_everything() {
        let text = b"12 345 6 7890 1";
        for target in 1..text.len() + 2 {
            let chunks = split_at_whitespace(text, target);
            assert_eq!(chunks.first().map(|c| c.0), Some(0));
            assert_eq!(chunks.last().map(|c| c.1), Some(text.len()));
            for w in chunks.windows(2) {
                assert_eq!(w[0].1, w[1].0);
                assert!(is_space(text[w[0].1]));
            }
        }
    }

    #[test]
    fn parallel_parse_matches_serial() {
        // Over PARALLEL_BYTES, so the chunked path runs.
        let n = 300_000usize;
        let text: String = (0..n).map(|i| format!("{}.{} ", i % 1000, i % 7)).collect();
        assert!(text.len() > PARALLEL_BYTES);
        let v = floats(&text);
        assert_eq!(v.len(), n);
        for (i, x) in v.iter().enumerate() {
            let expected: f32 = format!("{}.{}", i % 1000, i % 7).parse().unwrap();
            assert_eq!(*x, expected);
        }
        let text: String = (0..n).map(|i| format!("{i}\n")).collect();
        let v = parse_u32s(&text).unwrap();
        assert_eq!(v, (0..n as u32).collect::<Vec<_>>());
        // An error deep in a later chunk reports its global index.
        let mut bad: String = (0..n).map(|i| format!("{i} ")).collect();
        bad.push_str("oops 1 2");
        let e = parse_u32s(&bad).unwrap_err();
        assert_eq!((e.index, e.token.as_str()), (n, "oops"));
    }
}
