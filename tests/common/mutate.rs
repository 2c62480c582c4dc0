//! Seeded mutations of test inputs: a small deterministic generator, and mutators for delimited
//! text (lab logs, run sheets), binary files and JSON (rig, case and campaign files). Each
//! mutator returns the mutated bytes and a one-line description of what it did, so that a
//! failure names the input exactly.

use serde_json::Value;

/// xorshift64*: a fixed sequence, so a failure names a reproducible iteration.
pub struct Rng(pub u64);

impl Rng {
    /// The generator of iteration `k` of `stream` under `seed`: iteration k is the same input
    /// whatever the number of iterations run, so one failing iteration can be rerun alone.
    pub fn for_iteration(seed: u64, stream: &str, k: u64) -> Rng {
        // FNV-1a of the stream name, then splitmix64 of the mix (never 0, which xorshift keeps).
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        for b in stream.bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        let mut z = seed ^ h ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        Rng((z ^ (z >> 31)) | 1)
    }

    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in 0..n (0 for n = 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    /// True one time in `n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    /// A length with a bias to small ones: 1..=max, log-uniform.
    pub fn small_len(&mut self, max: usize) -> usize {
        let bits = usize::BITS - max.max(1).leading_zeros();
        let cap = (1usize << self.below(bits as usize + 1)).min(max.max(1));
        1 + self.below(cap)
    }
}

/// Applies one to three of `op`'s mutations in a row; the description lists them.
fn stacked(
    input: &[u8],
    rng: &mut Rng,
    mut op: impl FnMut(&mut Vec<u8>, &mut Rng) -> String,
) -> (Vec<u8>, String) {
    let mut out = input.to_vec();
    let n = 1 + usize::from(rng.one_in(3)) + usize::from(rng.one_in(6));
    let what: Vec<String> = (0..n).map(|_| op(&mut out, rng)).collect();
    (out, what.join("; "))
}

/// Texts a number field may be replaced by: huge, negative, not a number, empty, not ASCII.
const NUMBER_REPLACEMENTS: &[&str] = &[
    "1e308",
    "1e309",
    "-1e308",
    "1.7976931348623157e308",
    "4.9e-324",
    "1e-400",
    "99999999999999999999999999999",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "9.3e18",
    "-9.3e18",
    "3e11",
    "NaN",
    "nan",
    "-NaN",
    "inf",
    "-Inf",
    "infinity",
    "",
    " ",
    "-0",
    "+0",
    "0",
    "-1",
    "1e",
    "e5",
    ".",
    "-",
    "+",
    "--1",
    "1.5.5",
    "1,5",
    "0x1F",
    "1_000",
    "1 000",
    "\u{FF11}\u{FF12}",
    "\u{0661}\u{0662}",
    "\u{00BD}",
    "1\u{00A0}5",
    "\u{2212}1",
    "1e-99999999999",
    "1e99999999999",
];

/// Byte ranges of number-like tokens in `text`: runs of digits, signs, points, commas and
/// exponents that hold a digit.
fn number_tokens(text: &[u8]) -> Vec<(usize, usize)> {
    let is_part = |b: u8| b.is_ascii_digit() || b"+-.,eE".contains(&b);
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if is_part(text[i]) {
            let start = i;
            while i < text.len() && is_part(text[i]) {
                i += 1;
            }
            if text[start..i].iter().any(u8::is_ascii_digit) {
                out.push((start, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of words (ASCII letters, digits, '_', '[', ']') that start with a letter.
fn word_tokens(text: &[u8]) -> Vec<(usize, usize)> {
    let is_part = |b: u8| b.is_ascii_alphanumeric() || b"_[]".contains(&b);
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        if text[i].is_ascii_alphabetic() {
            let start = i;
            while i < text.len() && is_part(text[i]) {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

/// Line ranges (start, end without the `\n`) of `text`.
fn line_ranges(text: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &b) in text.iter().enumerate() {
        if b == b'\n' {
            out.push((start, i));
            start = i + 1;
        }
    }
    if start < text.len() {
        out.push((start, text.len()));
    }
    out
}

/// A replacement for a number: one of the table, or very long digits, or the number negated or
/// scaled by a huge power of ten.
fn number_replacement(original: &[u8], rng: &mut Rng) -> Vec<u8> {
    match rng.below(8) {
        0 => {
            let n = 20 + rng.small_len(20_000);
            let mut v = b"1".to_vec();
            v.resize(n, b'7');
            v
        }
        1 => {
            let mut v = b"0.".to_vec();
            v.resize(2 + rng.small_len(20_000), b'3');
            v
        }
        2 => [b"-", original].concat(),
        3 => [original, b"e300"].concat(),
        4 => [original, original].concat(),
        _ => rng.pick(NUMBER_REPLACEMENTS).as_bytes().to_vec(),
    }
}

/// Separator changes: all of one to another, or on one line only.
const SEPARATOR_SWAPS: &[(&[u8], &[u8])] = &[
    (b"\t", b","),
    (b"\t", b";"),
    (b"\t", b" "),
    (b"\t", b"\t\t"),
    (b",", b"\t"),
    (b",", b";"),
    (b",", b"."),
    (b".", b","),
    (b";", b","),
    (b";", b"\t"),
    (b" ", b"\t"),
];

fn replace_all(bytes: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i..].starts_with(from) {
            out.extend_from_slice(to);
            i += from.len();
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    out
}

/// Invalid or awkward encodings to splice in.
const BAD_BYTES: &[&[u8]] = &[
    b"\xFF",
    b"\xFE\xFF",
    b"\xC3",
    b"\xE2\x82",
    b"\xC0\xAF",
    b"\xED\xA0\x80",
    b"\xF4\x90\x80\x80",
    b"\xB0",
    b"\xE9",
    b"\x80",
];

/// One mutation of delimited text.
fn text_op(b: &mut Vec<u8>, rng: &mut Rng) -> String {
    let len = b.len();
    let lines = line_ranges(b);
    let line = |rng: &mut Rng| lines.get(rng.below(lines.len())).copied().unwrap_or((0, 0));
    match rng.below(21) {
        20 => {
            // A wide row of distinct fields (a header of many columns), at one of the first lines.
            let at = lines.get(rng.below(lines.len().min(12))).map_or(0, |l| l.0);
            let n = rng.small_len(100_000);
            let sep = *rng.pick(&["\t", ",", ";"]);
            let row: Vec<String> = (0..n).map(|k| format!("c{k}")).collect();
            let row = row.join(sep) + "\n";
            b.splice(at..at, row.into_bytes());
            format!("a row of {n} distinct fields (separator {sep:?}) at {at}")
        }
        0 => {
            if len == 0 {
                return "flip in empty input".into();
            }
            let i = rng.below(len);
            let x = 1 + rng.below(255) as u8;
            b[i] ^= x;
            format!("flip byte {i} ^{x:02x}")
        }
        1 => {
            let i = rng.below(len + 1);
            let n = rng.small_len(16);
            let ins: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(i..i, ins);
            format!("insert {n} random bytes at {i}")
        }
        2 => {
            if len == 0 {
                return "delete in empty input".into();
            }
            let i = rng.below(len);
            let n = rng.small_len(256).min(len - i);
            b.drain(i..i + n);
            format!("delete {n} bytes at {i}")
        }
        3 => {
            let (s, e) = line(rng);
            let copy = [&b[s..e], b"\n"].concat();
            let most = ((2 << 20) / copy.len()).max(1);
            let times = if rng.one_in(4) {
                rng.small_len(500).min(most)
            } else {
                1
            };
            let all: Vec<u8> = copy.repeat(times);
            b.splice(s..s, all);
            format!("duplicate line at byte {s} x{times}")
        }
        4 => {
            let (s, e) = line(rng);
            let end = (e + 1).min(len);
            b.drain(s..end);
            format!("delete line at byte {s}")
        }
        5 => {
            if lines.len() < 2 {
                return "swap lines: fewer than 2".into();
            }
            let (i, j) = (rng.below(lines.len()), rng.below(lines.len()));
            let (i, j) = (i.min(j), i.max(j));
            if i == j {
                return "swap a line with itself".into();
            }
            let (a, c) = (lines[i], lines[j]);
            let mut out = b[..a.0].to_vec();
            out.extend_from_slice(&b[c.0..c.1]);
            out.extend_from_slice(&b[a.1..c.0]);
            out.extend_from_slice(&b[a.0..a.1]);
            out.extend_from_slice(&b[c.1..]);
            *b = out;
            format!("swap lines {} and {}", i + 1, j + 1)
        }
        6..=8 => {
            let tokens = number_tokens(b);
            if tokens.is_empty() {
                return "no number to replace".into();
            }
            let (s, e) = *rng.pick(&tokens);
            let new = number_replacement(&b[s..e], rng);
            let shown = String::from_utf8_lossy(&new[..new.len().min(24)]).into_owned();
            let what = format!(
                "number {:?} at byte {s} -> {:?}{}",
                String::from_utf8_lossy(&b[s..e]),
                shown,
                if new.len() > 24 {
                    format!(" ({} bytes)", new.len())
                } else {
                    String::new()
                }
            );
            b.splice(s..e, new);
            what
        }
        9 => {
            let (from, to) = *rng.pick(SEPARATOR_SWAPS);
            let desc = |x: &[u8]| format!("{:?}", String::from_utf8_lossy(x));
            if rng.one_in(2) {
                *b = replace_all(b, from, to);
                format!("every {} -> {}", desc(from), desc(to))
            } else {
                let (s, e) = line(rng);
                let new = replace_all(&b[s..e], from, to);
                b.splice(s..e, new);
                format!("{} -> {} on the line at byte {s}", desc(from), desc(to))
            }
        }
        10 => {
            let cut = match rng.below(3) {
                0 => rng.below(len + 1),
                1 => lines.last().map_or(0, |l| l.0 + rng.below(l.1 - l.0 + 1)),
                _ => lines.get(1 + rng.below(3)).map_or(len, |l| l.0),
            };
            b.truncate(cut);
            format!("cut at {cut}")
        }
        11 => {
            let what = match rng.below(4) {
                0 => {
                    let n = rng.small_len(4096);
                    let garbage: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                    b.extend_from_slice(&garbage);
                    format!("{n} random bytes")
                }
                1 => {
                    let n = rng.small_len(200_000);
                    b.extend(std::iter::repeat_n(b'9', n));
                    format!("a line of {n} digits")
                }
                2 => {
                    let (s, e) = lines.last().copied().unwrap_or((0, 0));
                    let row = [&b[s..e], b"\n"].concat();
                    let n = rng.small_len(1000).min(((2 << 20) / row.len()).max(1));
                    b.extend(row.repeat(n));
                    format!("the last line {n} more times")
                }
                _ => {
                    let n = rng.small_len(5000);
                    b.extend(std::iter::repeat_n(*rng.pick(b"\t,;\n\r "), n));
                    format!("{n} separators")
                }
            };
            format!("append {what}")
        }
        12 => match rng.below(6) {
            0 => {
                *b = replace_all(&replace_all(b, b"\r\n", b"\n"), b"\n", b"\r\n");
                "line endings CRLF".into()
            }
            1 => {
                *b = replace_all(b, b"\r\n", b"\n");
                "line endings LF".into()
            }
            2 => {
                *b = replace_all(&replace_all(b, b"\r\n", b"\n"), b"\n", b"\r");
                "line endings CR".into()
            }
            3 => {
                let mut out = Vec::with_capacity(b.len() + lines.len());
                for &x in b.iter() {
                    if x == b'\n' && rng.one_in(2) {
                        out.push(b'\r');
                    }
                    out.push(x);
                }
                *b = out;
                "line endings mixed LF and CRLF".into()
            }
            4 => {
                while b.last().is_some_and(|x| *x == b'\n' || *x == b'\r') {
                    b.pop();
                }
                "no final line ending".into()
            }
            _ => {
                let i = rng.below(len + 1);
                b.insert(i, b'\r');
                format!("CR inserted at {i}")
            }
        },
        13 => {
            let (bom, at): (&[u8], usize) = match rng.below(4) {
                0 => (b"\xEF\xBB\xBF", 0),
                1 => (b"\xEF\xBB\xBF\xEF\xBB\xBF", 0),
                2 => (b"\xFF\xFE", 0),
                _ => (b"\xEF\xBB\xBF", lines.get(1).map_or(0, |l| l.0)),
            };
            b.splice(at..at, bom.iter().copied());
            format!("BOM {bom:02x?} at {at}")
        }
        14 => {
            let i = rng.below(len + 1);
            let n = rng.small_len(8);
            b.splice(i..i, std::iter::repeat_n(0u8, n));
            format!("{n} NUL bytes at {i}")
        }
        15 => {
            let bad = *rng.pick(BAD_BYTES);
            let i = rng.below(len + 1);
            b.splice(i..i, bad.iter().copied());
            format!("bytes {bad:02x?} at {i}")
        }
        16 => {
            let (s, e) = line(rng);
            let field = *rng.pick(&[
                "abc",
                "#",
                "\"",
                "\"\"",
                "'",
                "\\",
                "NaN",
                "null",
                "\u{00E6}\u{00F8}\u{00E5}",
                "\u{1F30A}",
            ]);
            let at = s + rng.below(e - s + 1);
            b.splice(at..at, field.bytes());
            format!("text {field:?} at {at}")
        }
        17 => {
            let (s, _) = line(rng);
            let n = rng.small_len(300_000);
            let sep = *rng.pick(b"\t,;x");
            let long: Vec<u8> = (0..n).map(|k| if k % 7 == 6 { sep } else { b'1' }).collect();
            b.splice(s..s, long.into_iter().chain([b'\n']));
            format!("a line of {n} bytes (separator {:?}) at {s}", sep as char)
        }
        18 => {
            let (s, e) = line(rng);
            let text = &b[s..e];
            let seps: Vec<usize> = (0..text.len()).filter(|&i| b"\t,;".contains(&text[i])).collect();
            if seps.is_empty() {
                return "no field to add or drop".into();
            }
            let at = s + *rng.pick(&seps);
            if rng.one_in(2) {
                let sep = b[at];
                b.insert(at, sep);
                format!("extra field at {at}")
            } else {
                b.remove(at);
                format!("field separator at {at} removed")
            }
        }
        _ => {
            let words = word_tokens(b);
            if words.len() < 2 {
                return "no word to replace".into();
            }
            let (s, e) = *rng.pick(&words);
            let (s2, e2) = *rng.pick(&words);
            let new = b[s2..e2].to_vec();
            let what = format!(
                "word {:?} at {s} -> {:?}",
                String::from_utf8_lossy(&b[s..e]),
                String::from_utf8_lossy(&new)
            );
            b.splice(s..e, new);
            what
        }
    }
}

/// One to three mutations of delimited text: bytes, lines, numbers, separators, line endings,
/// encodings, truncation and garbage.
pub fn mutate_text(input: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    stacked(input, rng, text_op)
}

/// Values worth writing into an integer field of `width` bytes.
pub fn interesting_integer(width: usize, original: u64, file_len: usize, rng: &mut Rng) -> u64 {
    let max = if width >= 8 {
        u64::MAX
    } else {
        (1u64 << (8 * width)) - 1
    };
    let v = match rng.below(12) {
        0 => 0,
        1 => 1,
        2 => max,
        3 => max - 1,
        4 => max >> 1,
        5 => (max >> 1) + 1,
        6 => 1 << 32,
        7 => file_len as u64 + rng.below(64) as u64,
        8 => original.wrapping_add(1 + rng.below(16) as u64),
        9 => original.wrapping_sub(1 + rng.below(16) as u64),
        10 => original.wrapping_mul(2).wrapping_add(1),
        _ => 1 << (8 * width as u32 - 2).min(62),
    };
    v & max
}

/// One mutation of a binary file.
fn binary_op(b: &mut Vec<u8>, rng: &mut Rng) -> String {
    let len = b.len();
    if len == 0 {
        b.push(rng.next() as u8);
        return "one byte into an empty file".into();
    }
    match rng.below(8) {
        0 | 1 => {
            let mut what = Vec::new();
            for _ in 0..rng.small_len(4) {
                let i = rng.below(len);
                let x = 1 + rng.below(255) as u8;
                b[i] ^= x;
                what.push(format!("{i}^{x:02x}"));
            }
            format!("flip {}", what.join(","))
        }
        2 => {
            let i = rng.below(len);
            let v = *rng.pick(&[0x00, 0xFF, 0x7F, 0x80]);
            b[i] = v;
            format!("byte {i} = {v:02x}")
        }
        3 => {
            let width = *rng.pick(&[2, 4, 8]);
            if len < width {
                return "no room for an integer".into();
            }
            let i = rng.below(len - width + 1);
            let little = rng.one_in(2);
            let mut raw = [0u8; 8];
            raw[..width].copy_from_slice(&b[i..i + width]);
            if !little {
                raw[..width].reverse();
            }
            let v = interesting_integer(width, u64::from_le_bytes(raw), len, rng);
            let mut bytes = v.to_le_bytes()[..width].to_vec();
            if !little {
                bytes.reverse();
            }
            b[i..i + width].copy_from_slice(&bytes);
            format!(
                "u{} at {i} = {v} ({})",
                8 * width,
                if little { "LE" } else { "BE" }
            )
        }
        4 => {
            let i = rng.below(len + 1);
            let n = rng.small_len(64);
            let ins: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
            b.splice(i..i, ins);
            format!("insert {n} bytes at {i}")
        }
        5 => {
            let i = rng.below(len);
            let n = rng.small_len(1024).min(len - i);
            b.drain(i..i + n);
            format!("delete {n} bytes at {i}")
        }
        6 => {
            let cut = rng.below(len);
            b.truncate(cut);
            format!("cut at {cut}")
        }
        _ => {
            let i = rng.below(len);
            let n = rng.small_len(4096).min(len - i);
            let block = b[i..i + n].to_vec();
            let at = rng.below(len + 1);
            b.splice(at..at, block);
            format!("copy {n} bytes from {i} to {at}")
        }
    }
}

/// One to three mutations of a binary file: flips, interesting integers, inserts, deletes,
/// truncation, copied blocks.
pub fn mutate_binary(input: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    stacked(input, rng, binary_op)
}

/// JSON pointers of every node of `v`, the root ("") included.
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                pointers(
                    c,
                    format!("{at}/{}", k.replace('~', "~0").replace('/', "~1")),
                    out,
                );
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                pointers(c, format!("{at}/{i}"), out);
            }
        }
        _ => {}
    }
    out.push(at);
}

/// JSON numbers (and near-numbers) for a number field.
const JSON_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "-0.0",
    "1",
    "-1",
    "0.5",
    "1e308",
    "-1e308",
    "1e309",
    "1e-320",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "9223372036854775808",
    "18446744073709551615",
    "18446744073709551616",
    "-9223372036854775809",
    "123456789012345678901234567890",
    "1.0",
    "1E400",
];

/// Placeholders that the text pass replaces (a value too deep or too long to build as a tree).
const DEEP: &str = "\u{1}deep\u{1}";

/// A different value of another type (or the same type, extreme), with its description.
fn wrong_value(old: &Value, rng: &mut Rng) -> (Value, String) {
    let replacement = match rng.below(10) {
        0 => Value::Null,
        1 => Value::Bool(rng.one_in(2)),
        2 => Value::String(String::new()),
        3 => Value::String("x".repeat(rng.small_len(100_000))),
        4 => Value::Array(Vec::new()),
        5 => Value::Object(Default::default()),
        6 => Value::Array(vec![old.clone(), old.clone()]),
        7 => match old {
            Value::String(s) => Value::String(format!("{s}\u{0}\n\t\"")),
            Value::Array(a) => Value::Array(a.iter().rev().cloned().collect()),
            _ => Value::String(old.to_string()),
        },
        _ => {
            let text = *rng.pick(JSON_NUMBERS);
            serde_json::from_str(text).unwrap_or(Value::Null)
        }
    };
    let shown: String = replacement.to_string().chars().take(40).collect();
    (replacement, shown)
}

/// Writes `v` as JSON; the object at pointer `dup` (if any) gets its key `dup_key` twice, the
/// second time with `dup_value`.
fn write_json(v: &Value, at: &str, dup: Option<(&str, &str, &Value)>, pretty: bool, out: &mut String) {
    let nl = if pretty { "\n" } else { "" };
    match v {
        Value::Object(m) => {
            out.push('{');
            out.push_str(nl);
            let mut first = true;
            let mut entry = |k: &str, c: &Value, ptr: &str, out: &mut String| {
                if !first {
                    out.push(',');
                    out.push_str(nl);
                }
                first = false;
                out.push_str(&serde_json::to_string(k).unwrap());
                out.push(':');
                write_json(c, ptr, dup, pretty, out);
            };
            for (k, c) in m {
                let ptr = format!("{at}/{}", k.replace('~', "~0").replace('/', "~1"));
                entry(k, c, &ptr, out);
                if let Some((p, key, value)) = dup {
                    if p == at && key == k {
                        entry(k, value, &ptr, out);
                    }
                }
            }
            out.push_str(nl);
            out.push('}');
        }
        Value::Array(a) => {
            out.push('[');
            for (i, c) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_json(c, &format!("{at}/{i}"), dup, pretty, out);
            }
            out.push(']');
        }
        _ => out.push_str(&v.to_string()),
    }
}

/// One to three mutations of a JSON document: keys deleted, duplicated or renamed, values of
/// the wrong type, huge or extreme numbers, huge arrays, deep nesting; or text mutations of it
/// (truncation, bytes).
pub fn mutate_json(input: &[u8], rng: &mut Rng) -> (Vec<u8>, String) {
    let Ok(mut v) = serde_json::from_slice::<Value>(input) else {
        return mutate_text(input, rng);
    };
    if rng.one_in(4) {
        let (bytes, what) = mutate_text(input, rng);
        return (bytes, format!("text: {what}"));
    }
    let mut what = Vec::new();
    let mut dup: Option<(String, String, Value)> = None;
    let mut deep: Option<(usize, bool)> = None;
    let mut literal: Vec<(String, &str)> = Vec::new();
    let n = 1 + usize::from(rng.one_in(3)) + usize::from(rng.one_in(6));
    for _ in 0..n {
        let mut all = Vec::new();
        pointers(&v, String::new(), &mut all);
        let p = rng.pick(&all).clone();
        let objects: Vec<String> = all
            .iter()
            .filter(|q| v.pointer(q).is_some_and(Value::is_object))
            .cloned()
            .collect();
        let arrays: Vec<String> = all
            .iter()
            .filter(|q| {
                v.pointer(q)
                    .is_some_and(|x| x.as_array().is_some_and(|a| !a.is_empty()))
            })
            .cloned()
            .collect();
        let numbers: Vec<String> = all
            .iter()
            .filter(|q| v.pointer(q).is_some_and(Value::is_number))
            .cloned()
            .collect();
        match rng.below(9) {
            0 if !objects.is_empty() => {
                let o = rng.pick(&objects).clone();
                let m = v.pointer_mut(&o).and_then(Value::as_object_mut).unwrap();
                if let Some(k) = m.keys().nth(rng.below(m.len())).cloned() {
                    m.remove(&k);
                    what.push(format!("delete {o}/{k}"));
                }
            }
            1 if !objects.is_empty() && dup.is_none() => {
                let o = rng.pick(&objects).clone();
                let m = v.pointer(&o).and_then(Value::as_object).unwrap();
                if let Some((k, old)) = m.iter().nth(rng.below(m.len())) {
                    let value = if rng.one_in(2) {
                        old.clone()
                    } else {
                        wrong_value(old, rng).0
                    };
                    what.push(format!("duplicate key {o}/{k}"));
                    dup = Some((o, k.clone(), value));
                }
            }
            2 if !objects.is_empty() => {
                let o = rng.pick(&objects).clone();
                let m = v.pointer_mut(&o).and_then(Value::as_object_mut).unwrap();
                if let Some(k) = m.keys().nth(rng.below(m.len())).cloned() {
                    let value = m.remove(&k).unwrap();
                    let new = match rng.below(3) {
                        0 => k.to_uppercase(),
                        1 => format!("{k}_"),
                        _ => k.chars().rev().collect(),
                    };
                    what.push(format!("rename {o}/{k} to {new:?}"));
                    m.insert(new, value);
                }
            }
            3 | 4 if !numbers.is_empty() => {
                // Written as text after the tree (a Value cannot hold 1e309 or keep "1.0").
                let q = rng.pick(&numbers).clone();
                let text = *rng.pick(JSON_NUMBERS);
                let mark = format!("\u{1}number {}\u{1}", literal.len());
                *v.pointer_mut(&q).unwrap() = Value::String(mark.clone());
                literal.push((mark, text));
                what.push(format!("{q} = {text}"));
            }
            5 if !arrays.is_empty() => {
                let q = rng.pick(&arrays).clone();
                let a = v.pointer_mut(&q).and_then(Value::as_array_mut).unwrap();
                let item = a[rng.below(a.len())].clone();
                let item_len = item.to_string().len().max(1);
                let n = (*rng.pick(&[1000usize, 10_000, 100_000])).min((4 << 20) / item_len);
                a.resize(a.len() + n, item);
                what.push(format!("{q}: {n} more items"));
            }
            6 if deep.is_none() => {
                let depth = *rng.pick(&[16usize, 127, 128, 129, 1000, 100_000]);
                let array = rng.one_in(2);
                *v.pointer_mut(&p).unwrap() = Value::String(DEEP.into());
                what.push(format!(
                    "{p} nested {depth} deep in {}",
                    if array { "arrays" } else { "objects" }
                ));
                deep = Some((depth, array));
            }
            _ => {
                let old = v.pointer(&p).unwrap().clone();
                let (new, shown) = wrong_value(&old, rng);
                *v.pointer_mut(&p).unwrap() = new;
                what.push(format!("{p} = {shown}"));
            }
        }
    }
    let mut text = String::new();
    let dup_ref = dup.as_ref().map(|(o, k, val)| (o.as_str(), k.as_str(), val));
    write_json(&v, "", dup_ref, rng.one_in(2), &mut text);
    for (mark, text_value) in &literal {
        text = text.replace(&serde_json::to_string(mark).unwrap(), text_value);
    }
    if let Some((depth, array)) = deep {
        let (open, close) = if array { ("[", "]") } else { ("{\"a\":", "}") };
        let nested = format!("{}1{}", open.repeat(depth), close.repeat(depth));
        // One nested value, as the mutation says: an array grown by another mutation may hold
        // the marker many times, and nesting each copy 100 000 deep asked for tens of GB.
        text = text.replacen(&serde_json::to_string(DEEP).unwrap(), &nested, 1);
    }
    (text.into_bytes(), what.join("; "))
}
