//! A batch's body read as it arrives: the top-level object's members and the elements
//! of its `candidates` array found by their byte ranges, following only strings and
//! brackets (a candidate's own syntax is checked when its worker parses it: a candidate
//! that is not JSON fails alone, as any bad candidate does). A 10,000-candidate body is about 12 MB; parsing it whole into
//! values after its last byte took longer than the first candidate's solve by two
//! orders of magnitude. Scanned while it arrives, the body is ready a few microseconds
//! after its last byte, and each candidate is parsed by the worker that solves it.
//!
//! Inside a candidate's brackets the body is taken 64 bytes at a time: its quotes,
//! backslashes and brackets found as bit masks by vector compares, strings masked out by
//! a prefix XOR of the quotes, and only the brackets outside strings followed one by one
//! (a block with a backslash goes byte by byte). That reads 2.4 GB/s where the byte loop
//! read 0.66 (BENCHMARKS.md): the body waiting in the socket when a client's last write
//! returns is taken a few milliseconds later.
//!
//! The scanner is an accelerator, not a second parser: it accepts only the plain shape
//! `{"key": value, ..., "candidates": [element, ...], ...}` and says [`Scan::Unusual`]
//! for anything else (a syntax error, a key it cannot read, nesting beyond serde's
//! limit), after which the caller parses the whole body the ordinary way, with its
//! error messages. What lies between the values is held to JSON's grammar exactly
//! (its whitespace is space, tab, line feed and carriage return; a form feed, a
//! vertical tab or a byte-order mark there makes the body not JSON, for the ordinary
//! parse to say so), and so is where each value ends: a string, a bracketed value or a
//! scalar's token, then only whitespace before the next separator. A candidate's own
//! text, inside those bounds, is its worker's to parse.

use std::ops::Range;

use super::json_text::is_json_whitespace;

/// Deeper nesting than serde_json's recursion limit is left to it to refuse.
const MAX_DEPTH: usize = 128;

/// What the scanner concluded so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scan {
    /// Every byte so far fits the plain shape.
    Plain,
    /// Not the plain shape: parse the whole body instead.
    Unusual,
}

/// The scanned body: the envelope without the candidates' elements (a small JSON
/// object with `"candidates": []` where the array was), and each element's range in the
/// body, in order.
#[derive(Debug, Clone, PartialEq)]
pub struct ScannedBatch {
    pub envelope: Vec<u8>,
    pub candidates: Vec<Range<usize>>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Expect {
    /// Whitespace, then `{`.
    Object,
    /// A key (`"`) or, right after `{`, the end `}`.
    KeyOrEnd,
    Key,
    Colon,
    /// A member's value (the candidates' `[` or any other value).
    Value,
    /// `,` or `}` after a member's value.
    MemberEnd,
    /// Inside the candidates' array: an element or, right after `[`, the end `]`.
    ElementOrEnd,
    Element,
    /// `,` or `]` after an element.
    ElementEnd,
    /// Only whitespace after the object.
    Done,
}

/// Where a value in progress started, and whose it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Inside {
    Member,
    Element,
}

/// The incremental scanner: fed the body as it grows, it resumes where it stopped.
#[derive(Debug)]
pub struct BatchScanner {
    position: usize,
    expect: Expect,
    state: Scan,
    /// Open brackets of the value in progress (below the object or the array).
    nesting: Nesting,
    /// Inside a string of the value in progress.
    in_string: bool,
    /// Just after a backslash in a string (of a key or a value).
    escaped: bool,
    /// The value in progress is a string or a bracketed value, closed: only
    /// whitespace or a separator may follow it.
    closed: bool,
    /// Where the 64-byte blocks may take over again from the byte loop, after a block
    /// with a backslash.
    bytewise_until: usize,
    /// The value in progress: whose, and where it started.
    value: Option<(Inside, usize)>,
    key: Range<usize>,
    /// The members other than `candidates`, as `"key": value` ranges.
    members: Vec<(Range<usize>, Range<usize>)>,
    /// Where `candidates` stood among the members (its placeholder goes there).
    candidates_at: Option<usize>,
    candidates: Vec<Range<usize>>,
}

impl Default for BatchScanner {
    fn default() -> Self {
        BatchScanner {
            position: 0,
            expect: Expect::Object,
            state: Scan::Plain,
            nesting: Nesting::default(),
            in_string: false,
            escaped: false,
            closed: false,
            bytewise_until: 0,
            value: None,
            key: 0..0,
            members: Vec::new(),
            candidates_at: None,
            candidates: Vec::new(),
        }
    }
}

/// The bytes [`BatchScanner::skip_block`] takes at once.
const BLOCK: usize = 64;

/// What a block did.
enum Block {
    /// The value goes on past it.
    Inside,
    /// The value's outermost bracket closed this many bytes into the block.
    Closed(usize),
    /// It holds a backslash: the byte loop takes it.
    Escapes,
    /// A bracket closed another kind, or the nesting went past [`MAX_DEPTH`].
    Mismatched,
}

/// A block's bytes of interest, bit i for byte i.
#[derive(Default)]
struct Masks {
    quote: u64,
    backslash: u64,
    open: u64,
    close: u64,
    /// `{` and `}` (the others of `open` and `close` are `[` and `]`).
    curly: u64,
}

impl Masks {
    /// SSE2, which every x86_64 has: 16 bytes compared at once, their results moved
    /// into a mask.
    #[cfg(target_arch = "x86_64")]
    fn of(block: &[u8; BLOCK]) -> Masks {
        use std::arch::x86_64::{
            __m128i, _mm_cmpeq_epi8, _mm_loadu_si128, _mm_movemask_epi8, _mm_or_si128,
            _mm_set1_epi8,
        };
        let mut masks = Masks::default();
        for (lane, bytes) in block.chunks_exact(16).enumerate() {
            let shift = 16 * lane;
            // SAFETY: SSE2 is part of every x86_64 target; the unaligned load reads the
            // 16 bytes of `bytes`.
            unsafe {
                let v = _mm_loadu_si128(bytes.as_ptr().cast::<__m128i>());
                let equal = |byte: u8| _mm_cmpeq_epi8(v, _mm_set1_epi8(byte as i8));
                let bits =
                    |compared: __m128i| u64::from(_mm_movemask_epi8(compared) as u16) << shift;
                let curly_open = equal(b'{');
                let curly_close = equal(b'}');
                masks.quote |= bits(equal(b'"'));
                masks.backslash |= bits(equal(b'\\'));
                masks.open |= bits(_mm_or_si128(equal(b'['), curly_open));
                masks.close |= bits(_mm_or_si128(equal(b']'), curly_close));
                masks.curly |= bits(_mm_or_si128(curly_open, curly_close));
            }
        }
        masks
    }

    /// Elsewhere, byte by byte.
    #[cfg(not(target_arch = "x86_64"))]
    fn of(block: &[u8; BLOCK]) -> Masks {
        let mut masks = Masks::default();
        for (at, &byte) in block.iter().enumerate() {
            let bit = 1u64 << at;
            let set = |mask: &mut u64, is: bool| *mask |= if is { bit } else { 0 };
            set(&mut masks.quote, byte == b'"');
            set(&mut masks.backslash, byte == b'\\');
            set(&mut masks.open, byte == b'[' || byte == b'{');
            set(&mut masks.close, byte == b']' || byte == b'}');
            set(&mut masks.curly, byte == b'{' || byte == b'}');
        }
        masks
    }
}

/// Bit i of the result: the XOR of bits 0..=i of `bits` (inside a string after an odd
/// number of quotes).
fn prefix_xor(mut bits: u64) -> u64 {
    bits ^= bits << 1;
    bits ^= bits << 2;
    bits ^= bits << 4;
    bits ^= bits << 8;
    bits ^= bits << 16;
    bits ^= bits << 32;
    bits
}

/// The open brackets of a value, innermost last: one bit each (set for `{`), at most
/// [`MAX_DEPTH`].
#[derive(Debug, Default, Clone, Copy)]
struct Nesting {
    kinds: u128,
    depth: usize,
}

impl Nesting {
    fn is_empty(&self) -> bool {
        self.depth == 0
    }

    /// False past [`MAX_DEPTH`].
    fn push(&mut self, curly: bool) -> bool {
        if self.depth >= MAX_DEPTH {
            return false;
        }
        self.kinds = self.kinds << 1 | u128::from(curly);
        self.depth += 1;
        true
    }

    /// False when nothing is open or the innermost bracket is of the other kind.
    fn pop(&mut self, curly: bool) -> bool {
        if self.depth == 0 || (self.kinds & 1 == 1) != curly {
            return false;
        }
        self.kinds >>= 1;
        self.depth -= 1;
        true
    }
}

/// What one byte outside a value did.
enum Step {
    /// It was taken.
    Taken,
    /// It starts a value: scanned again as the value's first byte.
    StartsValue,
    /// It does not fit the plain shape.
    Unusual,
}

/// The bytes of a scalar's token (a number, `true`, `false`, `null`, or a misspelling
/// of one, which its parse refuses): any other byte at a value's own level opens a
/// string or brackets, or ends the value.
const SCALAR: [bool; 256] =
    byte_table(b"0123456789+-.abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ");

/// What may end a value at its own level: JSON's whitespace, or the separator or
/// bracket of its container.
const VALUE_END: [bool; 256] = byte_table(b",]} \t\n\r");

/// Inside brackets only quotes and brackets matter.
const NESTED_STRUCTURAL: [bool; 256] = byte_table(b"\"[]{}");

/// A lookup table, true at `bytes`.
const fn byte_table(bytes: &[u8]) -> [bool; 256] {
    let mut table = [false; 256];
    let mut index = 0;
    while index < bytes.len() {
        table[bytes[index] as usize] = true;
        index += 1;
    }
    table
}

impl BatchScanner {
    /// Scans the bytes of `body` not seen yet (`body` is the whole body so far).
    pub fn feed(&mut self, body: &[u8]) -> Scan {
        while self.state == Scan::Plain && self.position < body.len() {
            if self.value.is_some() {
                if !self.skip_value(body) {
                    self.state = Scan::Unusual;
                }
                continue;
            }
            match self.step(body, body[self.position]) {
                Step::Taken => self.position += 1,
                Step::StartsValue => {}
                Step::Unusual => self.state = Scan::Unusual,
            }
        }
        self.state
    }

    /// Candidates complete so far.
    pub fn candidates_found(&self) -> usize {
        self.candidates.len()
    }

    /// The scan of the whole `body`, or `None` when it is not the plain shape (or ends
    /// before its object does).
    pub fn finish(mut self, body: &[u8]) -> Option<ScannedBatch> {
        if self.feed(body) == Scan::Unusual || self.expect != Expect::Done {
            return None;
        }
        let mut envelope = Vec::with_capacity(256);
        envelope.push(b'{');
        let mut first = true;
        let mut separator = |envelope: &mut Vec<u8>| {
            if !std::mem::take(&mut first) {
                envelope.push(b',');
            }
        };
        for (index, (key, value)) in self.members.iter().enumerate() {
            if self.candidates_at == Some(index) {
                separator(&mut envelope);
                envelope.extend_from_slice(b"\"candidates\":[]");
            }
            separator(&mut envelope);
            envelope.extend_from_slice(&body[key.clone()]);
            envelope.push(b':');
            envelope.extend_from_slice(&body[value.clone()]);
        }
        if self.candidates_at == Some(self.members.len()) {
            separator(&mut envelope);
            envelope.extend_from_slice(b"\"candidates\":[]");
        }
        envelope.push(b'}');
        Some(ScannedBatch {
            envelope,
            candidates: self.candidates,
        })
    }

    /// One byte of the object's or the array's own structure.
    fn step(&mut self, body: &[u8], byte: u8) -> Step {
        if self.expect == Expect::Key {
            return self.in_key(body, byte);
        }
        if is_json_whitespace(byte) {
            return Step::Taken;
        }
        match (self.expect, byte) {
            (Expect::Object, b'{') => self.expect = Expect::KeyOrEnd,
            (Expect::KeyOrEnd, b'}') | (Expect::MemberEnd, b'}') => self.expect = Expect::Done,
            (Expect::KeyOrEnd, b'"') => self.start_key(),
            (Expect::MemberEnd, b',') => {
                // The next key must follow: `{"a": 1,}` is not JSON.
                self.expect = Expect::Key;
                self.key = usize::MAX..usize::MAX;
            }
            (Expect::Colon, b':') => self.expect = Expect::Value,
            (Expect::Value, b'[') if self.key_is_candidates(body) => {
                if self.candidates_at.is_some() {
                    // Given twice: serde says so.
                    return Step::Unusual;
                }
                self.candidates_at = Some(self.members.len());
                self.expect = Expect::ElementOrEnd;
            }
            (Expect::Value, _) => {
                if self.key_is_candidates(body) {
                    // Not an array: the ordinary parse words the error.
                    return Step::Unusual;
                }
                self.value = Some((Inside::Member, self.position));
                return Step::StartsValue;
            }
            (Expect::ElementOrEnd, b']') | (Expect::ElementEnd, b']') => {
                self.expect = Expect::MemberEnd;
            }
            (Expect::ElementEnd, b',') => self.expect = Expect::Element,
            (Expect::ElementOrEnd | Expect::Element, _) => {
                self.value = Some((Inside::Element, self.position));
                return Step::StartsValue;
            }
            _ => return Step::Unusual,
        }
        Step::Taken
    }

    fn start_key(&mut self) {
        self.expect = Expect::Key;
        self.key = self.position..self.position;
    }

    /// A key's string: from its opening quote to its closing one.
    fn in_key(&mut self, body: &[u8], byte: u8) -> Step {
        if self.key.start == usize::MAX {
            // After a comma: whitespace, then the key's quote.
            if is_json_whitespace(byte) {
                return Step::Taken;
            }
            if byte != b'"' {
                return Step::Unusual;
            }
            self.start_key();
            return Step::Taken;
        }
        if self.escaped {
            self.escaped = false;
        } else if byte == b'\\' {
            self.escaped = true;
        } else if byte == b'"' && self.position > self.key.start {
            self.key.end = self.position + 1;
            // The key must be a JSON string (control characters, bad escapes).
            if serde_json::from_slice::<String>(&body[self.key.clone()]).is_err() {
                return Step::Unusual;
            }
            self.expect = Expect::Colon;
        }
        Step::Taken
    }

    fn key_is_candidates(&self, body: &[u8]) -> bool {
        serde_json::from_slice::<String>(&body[self.key.clone()])
            .is_ok_and(|key| key == "candidates")
    }

    /// A value in progress, from `position` to where it ends at its own level (left at
    /// that byte, which is its container's) or to the end of what came so far. Only
    /// its strings and brackets are followed, and at its own level where it ends: its
    /// own syntax is checked by whoever parses it (a candidate's worker, the envelope's
    /// parse). False when it cannot be a JSON value's text whatever its syntax inside
    /// (a byte no value starts with, something but whitespace or a separator after it,
    /// mismatched or too deep brackets).
    fn skip_value(&mut self, body: &[u8]) -> bool {
        let Some((_, start)) = self.value else {
            return false;
        };
        let mut at = self.position;
        while at < body.len() {
            if self.in_string {
                if self.escaped {
                    self.escaped = false;
                    at += 1;
                    continue;
                }
                match memchr::memchr2(b'"', b'\\', &body[at..]) {
                    None => at = body.len(),
                    Some(offset) => {
                        at += offset;
                        if body[at] == b'\\' {
                            self.escaped = true;
                        } else {
                            self.in_string = false;
                            self.closed = self.nesting.is_empty();
                        }
                        at += 1;
                    }
                }
                continue;
            }
            if self.nesting.is_empty() {
                // The value's own level: a scalar's token runs to the first byte not of
                // one; a string or brackets, once closed, end where they close.
                if !self.closed {
                    match body[at..]
                        .iter()
                        .position(|&byte| !SCALAR[usize::from(byte)])
                    {
                        None => {
                            at = body.len();
                            continue;
                        }
                        Some(offset) => at += offset,
                    }
                }
                let byte = body[at];
                if VALUE_END[usize::from(byte)] {
                    self.position = at;
                    return self.end_value();
                }
                if at != start {
                    // `{}x`, `"a"\u{c}`, `1"b"`: no JSON value's text.
                    return false;
                }
                match byte {
                    b'"' => self.in_string = true,
                    b'[' | b'{' => {
                        self.nesting.push(byte == b'{');
                    }
                    // A form feed, a vertical tab, a byte-order mark, `:`...
                    _ => return false,
                }
                at += 1;
                continue;
            }
            // Inside brackets, 64 bytes at a time while they hold no backslash.
            if at >= self.bytewise_until
                && let Some(block) = body
                    .get(at..at + BLOCK)
                    .and_then(|block| block.try_into().ok())
            {
                match self.skip_block(block) {
                    Block::Inside => {
                        at += BLOCK;
                        continue;
                    }
                    Block::Closed(offset) => {
                        at += offset;
                        continue;
                    }
                    // The byte loop takes this block, without trying it again at
                    // each byte.
                    Block::Escapes => self.bytewise_until = at + BLOCK,
                    Block::Mismatched => return false,
                }
            }
            // Most of a candidate is numbers and separators: skip to the next byte
            // that matters in one tight loop.
            match body[at..]
                .iter()
                .position(|&byte| NESTED_STRUCTURAL[usize::from(byte)])
            {
                None => {
                    at = body.len();
                    continue;
                }
                Some(offset) => at += offset,
            }
            let byte = body[at];
            let taken = match byte {
                b'"' => {
                    self.in_string = true;
                    true
                }
                b'[' | b'{' => self.nesting.push(byte == b'{'),
                _ => {
                    let popped = self.nesting.pop(byte == b'}');
                    self.closed = self.nesting.is_empty();
                    popped
                }
            };
            // Past the deepest nesting allowed, or closing another kind of bracket.
            if !taken {
                return false;
            }
            at += 1;
        }
        self.position = at;
        true
    }

    /// 64 bytes of a value inside its brackets, outside a string or inside one (not
    /// just after a backslash): its quotes and brackets found as bit masks, strings
    /// masked out by a prefix XOR of the quotes, only the brackets outside strings
    /// followed one by one. A block with a backslash is left to the byte loop.
    fn skip_block(&mut self, block: &[u8; BLOCK]) -> Block {
        let masks = Masks::of(block);
        if masks.backslash != 0 {
            return Block::Escapes;
        }
        // Bit i set: byte i is inside a string (its opening quote included).
        let carry = if self.in_string { u64::MAX } else { 0 };
        let in_string = prefix_xor(masks.quote) ^ carry;
        let mut brackets = (masks.open | masks.close) & !in_string;
        while brackets != 0 {
            let at = brackets.trailing_zeros();
            brackets &= brackets - 1;
            let curly = masks.curly >> at & 1 == 1;
            if masks.open >> at & 1 == 1 {
                if !self.nesting.push(curly) {
                    return Block::Mismatched;
                }
            } else {
                if !self.nesting.pop(curly) {
                    return Block::Mismatched;
                }
                if self.nesting.is_empty() {
                    // Its last bracket: what follows is the byte loop's (a separator
                    // ends the value there).
                    self.in_string = false;
                    self.closed = true;
                    return Block::Closed(at as usize + 1);
                }
            }
        }
        self.in_string = in_string >> 63 == 1;
        Block::Inside
    }

    /// The value in progress ended just before `position`.
    fn end_value(&mut self) -> bool {
        let Some((inside, start)) = self.value.take() else {
            return false;
        };
        let range = start..self.position;
        self.closed = false;
        // `[1,]`: a separator where a value should be.
        if range.is_empty() {
            return false;
        }
        match inside {
            Inside::Member => {
                self.members.push((self.key.clone(), range));
                self.expect = Expect::MemberEnd;
            }
            Inside::Element => {
                self.candidates.push(range);
                self.expect = Expect::ElementEnd;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The body fed in pieces of every size gives the same scan as fed whole.
    fn scan_in_pieces(body: &[u8], piece: usize) -> Option<ScannedBatch> {
        let mut scanner = BatchScanner::default();
        let mut end = 0;
        while end < body.len() {
            end = (end + piece).min(body.len());
            scanner.feed(&body[..end]);
        }
        scanner.finish(body)
    }

    fn scan(body: &str) -> Option<ScannedBatch> {
        let whole = scan_in_pieces(body.as_bytes(), body.len().max(1));
        for piece in [1, 2, 3, 7] {
            assert_eq!(
                scan_in_pieces(body.as_bytes(), piece),
                whole,
                "{body} by {piece}"
            );
        }
        whole
    }

    fn texts<'a>(body: &'a str, scanned: &ScannedBatch) -> Vec<&'a str> {
        scanned
            .candidates
            .iter()
            .map(|range| &body[range.clone()])
            .collect()
    }

    #[test]
    fn elements_and_members_are_found_in_any_order() {
        let body = r#" { "solver" : {"method": "exact", "x": [1, {"]": "}"}]},
            "candidates": [ {"contacts": [1, 2]} ,"s\"]", 3.5e2,[[]], null ] ,
            "rank_by": "norm" } "#;
        let scanned = scan(body).expect("plain");
        assert_eq!(
            texts(body, &scanned),
            [
                r#"{"contacts": [1, 2]}"#,
                r#""s\"]""#,
                "3.5e2",
                "[[]]",
                "null"
            ]
        );
        let envelope: serde_json::Value =
            serde_json::from_slice(&scanned.envelope).expect("the envelope is JSON");
        let want: serde_json::Value = serde_json::json!({
            "solver": {"method": "exact", "x": [1, {"]": "}"}]},
            "candidates": [],
            "rank_by": "norm",
        });
        assert_eq!(envelope, want);
        // Its members keep their order (a duplicate key stays a duplicate for serde).
        let text = String::from_utf8(scanned.envelope).expect("UTF-8");
        assert!(text.find("solver") < text.find("candidates"));
        assert!(text.find("candidates") < text.find("rank_by"));
    }

    #[test]
    fn an_empty_array_a_missing_one_and_escaped_keys() {
        let scanned = scan(r#"{"candidates": []}"#).expect("plain");
        assert!(scanned.candidates.is_empty());
        assert_eq!(scanned.envelope, br#"{"candidates":[]}"#);
        let scanned = scan(r#"{"forces": true}"#).expect("plain");
        assert_eq!(scanned.envelope, br#"{"forces":true}"#);
        assert_eq!(scan("{}").expect("plain").envelope, b"{}");
        // An escaped key is read as serde reads it.
        let scanned = scan(r#"{"candid\u0061tes": [1]}"#).expect("plain");
        assert_eq!(scanned.candidates.len(), 1);
    }

    #[test]
    fn anything_but_the_plain_shape_is_left_to_the_ordinary_parse() {
        for body in [
            "",
            "[]",
            r#"{"candidates": [1,]}"#,
            r#"{"candidates": [1 2]}"#,
            r#"{"candidates": [1], }"#,
            r#"{"candidates": [{"a": 1]]}"#,
            r#"{"candidates": {"a": 1}}"#,
            r#"{"candidates": [1], "candidates": [2]}"#,
            r#"{"candidates": [1]} x"#,
            r#"{"candidates": [1]"#,
            r#"{"a" 1}"#,
            r#"{"a": 1 "b": 2}"#,
            r#"{"a": [1}"#,
            "{\"a\u{1}\": 1}",
            r#"{,}"#,
        ] {
            assert_eq!(scan(body), None, "{body}");
        }
        let deep = format!(
            r#"{{"candidates": [{}{}]}}"#,
            "[".repeat(200),
            "]".repeat(200)
        );
        assert_eq!(scan(&deep), None);
    }

    #[test]
    fn an_elements_own_syntax_is_left_to_its_parse() {
        let body = r#"{"candidates": [{"a": }, tru, {"b": [1,,2]}]}"#;
        let scanned = scan(body).expect("plain");
        assert_eq!(
            texts(body, &scanned),
            [r#"{"a": }"#, "tru", r#"{"b": [1,,2]}"#]
        );
    }

    #[test]
    fn what_it_accepts_serde_reads_the_same() {
        let body =
            r#"{"loads": [{"force": [0, 0, -1]}], "candidates": [{"a": [1, "b"]}, {"c": {}}]}"#;
        let scanned = scan(body).expect("plain");
        let whole: serde_json::Value = serde_json::from_str(body).expect("JSON");
        let elements: Vec<serde_json::Value> = texts(body, &scanned)
            .iter()
            .map(|text| serde_json::from_str(text).expect("an element"))
            .collect();
        assert_eq!(whole["candidates"].as_array().expect("an array"), &elements);
        let envelope: serde_json::Value = serde_json::from_slice(&scanned.envelope).expect("JSON");
        assert_eq!(envelope["loads"], whole["loads"]);
    }

    /// Long elements (past the 64-byte blocks), with brackets and escapes in their
    /// strings and nesting across block edges, are found as serde finds them, fed whole
    /// or in pieces of any size.
    #[test]
    fn long_elements_are_found_across_blocks() {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, TestRunner};
        let leaf = prop_oneof![
            // Eighths: exact in binary, so they read back as written.
            (-8000i64..8000).prop_map(|x| serde_json::json!(x as f64 / 8.0)),
            "[\\[\\]{}\"\\\\a-z ]{0,40}".prop_map(serde_json::Value::String),
            Just(serde_json::Value::Null),
        ];
        let value = leaf.prop_recursive(6, 96, 8, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..8).prop_map(serde_json::Value::Array),
                prop::collection::btree_map("[a-z\\]\\[\"]{1,12}", inner, 0..6)
                    .prop_map(|map| serde_json::Value::Object(map.into_iter().collect())),
            ]
        });
        let body = (
            prop::collection::vec(value, 0..12),
            any::<bool>(),
            1usize..200,
        );
        let mut runner = TestRunner::new(Config::with_cases(256));
        runner
            .run(&body, |(elements, pretty, piece)| {
                let whole = serde_json::json!({"rank_by": "norm", "candidates": elements});
                let text = if pretty {
                    serde_json::to_vec_pretty(&whole)
                } else {
                    serde_json::to_vec(&whole)
                }
                .expect("JSON");
                let scanned = scan_in_pieces(&text, text.len()).expect("plain");
                prop_assert_eq!(&scan_in_pieces(&text, piece), &Some(scanned.clone()));
                let found: Vec<serde_json::Value> = scanned
                    .candidates
                    .iter()
                    .map(|range| serde_json::from_slice(&text[range.clone()]).expect("element"))
                    .collect();
                prop_assert_eq!(&found, &elements);
                Ok(())
            })
            .expect("every body scans as serde parses it");
    }

    /// A JSON-like text to scan: values whose strings hold raw fragments (escapes
    /// among them, paired or lone surrogates), with a gap between every two tokens
    /// that may be JSON's whitespace or not (a form feed, a vertical tab, a byte-order
    /// mark).
    #[derive(Debug, Clone)]
    enum Tree {
        Number(i64),
        Text(Vec<&'static str>),
        Null,
        Array(Vec<Tree>),
        Object(Vec<(Vec<&'static str>, Tree)>),
    }

    /// A string's fragments: plain text, brackets and quotes, escapes, and the strings
    /// serde_json reads differently from its grammar check (lone surrogates) or not at
    /// all (a raw form feed), with raw bytes JSON allows in a string (a byte-order mark,
    /// a vertical tab is not: a control character).
    fn fragment() -> impl proptest::strategy::Strategy<Value = &'static str> {
        use proptest::prelude::*;
        prop_oneof![
            12 => prop::sample::select(vec!["a", "zz", " ", "]", "[", "{", "}", ",", ":"]),
            6 => prop::sample::select(vec![r#"\""#, r"\\", r"\n", r"\/", r"\u0041", r"\u00e9"]),
            3 => prop::sample::select(vec![r"\ud83d\ude00", r"\uDBFF\uDFFF", "\u{feff}"]),
            1 => prop::sample::select(vec![
                r"\ud800",
                r"\udc00",
                r"\ud800\u0041",
                r"\ud800\n",
                "\u{c}",
                "\u{b}",
            ]),
        ]
    }

    fn tree() -> impl proptest::strategy::Strategy<Value = Tree> {
        use proptest::prelude::*;
        let leaf = prop_oneof![
            (-8000i64..8000).prop_map(Tree::Number),
            prop::collection::vec(fragment(), 0..6).prop_map(Tree::Text),
            Just(Tree::Null),
        ];
        leaf.prop_recursive(4, 48, 6, |inner| {
            prop_oneof![
                prop::collection::vec(inner.clone(), 0..6).prop_map(Tree::Array),
                prop::collection::vec((prop::collection::vec(fragment(), 1..4), inner), 0..4)
                    .prop_map(Tree::Object),
            ]
        })
    }

    /// Writes the gaps between tokens from `gaps` in turn: mostly nothing or JSON's
    /// whitespace, rarely a byte JSON does not take there.
    struct Writer<'a> {
        text: Vec<u8>,
        gaps: &'a [u8],
        next: usize,
    }

    impl Writer<'_> {
        fn gap(&mut self) {
            let choice = self.gaps.get(self.next).copied().unwrap_or(0);
            self.next += 1;
            let gap: &[u8] = match choice {
                0..=159 => b"",
                160..=199 => b" ",
                200..=219 => b"\n\t",
                220..=239 => b"\r\n  ",
                240..=245 => b"\x0c",
                246..=250 => b"\x0b",
                _ => "\u{feff}".as_bytes(),
            };
            self.text.extend_from_slice(gap);
        }

        fn token(&mut self, token: &[u8]) {
            self.text.extend_from_slice(token);
            self.gap();
        }

        fn string(&mut self, fragments: &[&str]) {
            self.text.push(b'"');
            for fragment in fragments {
                self.text.extend_from_slice(fragment.as_bytes());
            }
            self.token(b"\"");
        }

        fn value(&mut self, tree: &Tree) {
            match tree {
                Tree::Number(eighths) => {
                    self.token(format!("{}", *eighths as f64 / 8.0).as_bytes())
                }
                Tree::Text(fragments) => self.string(fragments),
                Tree::Null => self.token(b"null"),
                Tree::Array(elements) => {
                    self.token(b"[");
                    for (index, element) in elements.iter().enumerate() {
                        if index > 0 {
                            self.token(b",");
                        }
                        self.value(element);
                    }
                    self.token(b"]");
                }
                Tree::Object(members) => {
                    self.token(b"{");
                    for (index, (key, value)) in members.iter().enumerate() {
                        if index > 0 {
                            self.token(b",");
                        }
                        self.string(key);
                        self.token(b":");
                        self.value(value);
                    }
                    self.token(b"}");
                }
            }
        }
    }

    /// The scanner against serde_json on bodies with form feeds, vertical tabs and
    /// byte-order marks between tokens, and surrogate escapes (paired, lone high, lone
    /// low) and raw control characters in keys and values, fed whole or in pieces.
    /// Whatever it takes as the plain shape is JSON as serde_json reads it into values,
    /// with the same candidates and members, but for a candidate's or a member's own
    /// text: then that element fails its own parse, or the envelope the server's check
    /// of it (and the server parses the whole body the ordinary way). Every body that
    /// is JSON of the plain shape it takes.
    #[test]
    fn it_takes_what_serde_reads_as_json_and_nothing_else() {
        use proptest::prelude::*;
        use proptest::test_runner::{Config, TestRunner};
        let body = (
            tree(),
            prop::collection::vec(tree(), 0..6),
            prop::collection::vec(fragment(), 1..3),
            prop::collection::vec(any::<u8>(), 0..400),
            any::<bool>(),
            1usize..64,
        );
        let mut runner = TestRunner::new(Config::with_cases(2048));
        // Bodies taken as the plain shape and not, counted (the runner's closure is `Fn`).
        let plain = [std::cell::Cell::new(0usize), std::cell::Cell::new(0usize)];
        runner
            .run(&body, |(solver, elements, key, gaps, clean, piece)| {
                // Half the bodies keep every gap JSON's whitespace.
                let gaps: Vec<u8> = if clean {
                    gaps.iter().map(|gap| gap % 240).collect()
                } else {
                    gaps
                };
                let mut writer = Writer {
                    text: Vec::new(),
                    gaps: &gaps,
                    next: 0,
                };
                writer.gap();
                writer.token(b"{");
                writer.string(&["solver"]);
                writer.token(b":");
                writer.value(&solver);
                writer.token(b",");
                writer.string(&["candidates"]);
                writer.token(b":");
                writer.value(&Tree::Array(elements));
                writer.token(b",");
                // Another member, its key of any fragments ("x" first: no duplicate).
                let key: Vec<&str> = std::iter::once("x").chain(key).collect();
                writer.string(&key);
                writer.token(b":");
                writer.token(b"1");
                writer.token(b"}");
                let text = writer.text;

                let scanned = scan_in_pieces(&text, text.len());
                prop_assert_eq!(&scan_in_pieces(&text, piece), &scanned);
                let whole = serde_json::from_slice::<serde_json::Value>(&text);
                let kind = &plain[usize::from(scanned.is_some())];
                kind.set(kind.get() + 1);
                let Some(scanned) = scanned else {
                    prop_assert!(
                        whole.is_err(),
                        "JSON not taken: {}",
                        String::from_utf8_lossy(&text)
                    );
                    return Ok(());
                };
                let found: Vec<_> = scanned
                    .candidates
                    .iter()
                    .map(|range| serde_json::from_slice::<serde_json::Value>(&text[range.clone()]))
                    .collect();
                let envelope_is_json = crate::parse::wording::not_json(&scanned.envelope).is_none();
                match whole {
                    Ok(mut whole) => {
                        prop_assert!(envelope_is_json);
                        let found: Vec<serde_json::Value> = found
                            .into_iter()
                            .map(|element| element.expect("an element of JSON"))
                            .collect();
                        prop_assert_eq!(&whole["candidates"], &serde_json::Value::Array(found));
                        whole["candidates"] = serde_json::json!([]);
                        let envelope: serde_json::Value =
                            serde_json::from_slice(&scanned.envelope).expect("JSON");
                        prop_assert_eq!(envelope, whole);
                    }
                    Err(_) => prop_assert!(
                        !envelope_is_json || found.iter().any(Result::is_err),
                        "not JSON, taken whole: {}",
                        String::from_utf8_lossy(&text)
                    ),
                }
                Ok(())
            })
            .expect("the scanner takes what serde_json reads, and only that");
        // Both kinds were tried often.
        assert!(plain.iter().all(|count| count.get() > 200), "{plain:?}");
    }

    /// The repro bodies of round 3: a form feed before the object; a lone surrogate
    /// escape as a key. Neither is the plain shape.
    #[test]
    fn a_form_feed_and_a_lone_surrogate_key_are_not_the_plain_shape() {
        let candidate = r#"{"contacts": [], "load": {"force": [0, 0, -1]}}"#;
        for body in [
            format!("\u{c}{{\"candidates\": [{candidate}]}}"),
            format!("{{\u{c}\"candidates\": [{candidate}]}}"),
            format!("{{\"candidates\"\u{c}: [{candidate}]}}"),
            format!("{{\"candidates\": [\u{c}{candidate}]}}"),
            format!("{{\"candidates\": [{candidate}\u{c}]}}"),
            format!("{{\"candidates\": [{candidate}, 1\u{c}]}}"),
            format!("{{\"candidates\": [{candidate}]}}\u{c}"),
            format!("{{\"candidates\": [{candidate}]\u{b}}}"),
            format!("\u{feff}{{\"candidates\": [{candidate}]}}"),
            "{\"candidates\": [\"a\"\u{feff}]}".to_owned(),
            format!("{{\"\\ud800\": 1, \"candidates\": [{candidate}]}}"),
            format!("{{\"\\udc00\": 1, \"candidates\": [{candidate}]}}"),
        ] {
            assert_eq!(scan(&body), None, "{body:?}");
            assert!(serde_json::from_str::<serde_json::Value>(&body).is_err());
        }
        // Inside a string, a byte-order mark is a character, and paired escapes one.
        let body = format!("{{\"\\ud83d\\ude00\u{feff}\": 1, \"candidates\": [{candidate}]}}");
        assert_eq!(scan(&body).expect("plain").candidates.len(), 1);
    }

    /// A mismatched or too deep bracket inside a long element is refused in the blocks
    /// as in the byte loop.
    #[test]
    fn mismatches_in_long_elements_are_refused() {
        let padding = format!("[{}]", vec!["1.0"; 40].join(","));
        for element in [
            format!("{{\"a\": [{padding}}}]}}"),
            format!("[{padding}, {{\"b\": {padding}]]"),
            format!("{}{padding}{}", "[".repeat(130), "]".repeat(130)),
        ] {
            let body = format!("{{\"candidates\": [{element}]}}");
            assert_eq!(scan(&body), None, "{body}");
        }
    }
}
