//! Mutations of seed inputs: byte-level (bit flips, byte insertions and
//! deletions, truncations, splices, duplicated chunks, interesting values),
//! text-level (numeric tokens replaced with NaN / inf / huge / negative /
//! empty, lines duplicated, dropped and swapped, format tokens inserted) and
//! PNG-level (chunk contents changed with their CRC made right again, so
//! that the decoder gets past its checksum).

use crate::rng::Rng;

/// What a reader reads, which picks the mutations that go deep for it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Binary,
    Text,
    Png,
}

/// What numeric tokens of text inputs are replaced with.
pub const NUMBERS: &[&str] = &[
    "NaN",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "+inf",
    "infinity",
    "1e308",
    "1e309",
    "-1e309",
    "1e19",
    "-1e19",
    "1e300",
    "-1e300",
    "1.7976931348623157e308",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967295",
    "4294967296",
    "2147483648",
    "65536",
    "1000000000",
    "99999999999999999999999999",
    "-1",
    "-100",
    "0",
    "-0",
    "0.0",
    "1",
    "2",
    "3",
    "",
    "1e-320",
    "5e-324",
    "1e",
    "e5",
    "--1",
    ".",
    "0x10",
    "1_000",
    "1.5",
    "-0.5",
    "true",
    "null",
    "\"\"",
    "[]",
];

/// Little-endian f32 values written over scan numbers.
const FLOATS: &[f32] = &[
    f32::NAN,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::MAX,
    f32::MIN,
    f32::MIN_POSITIVE,
    1e-45,
    -0.0,
    0.0,
    1e30,
    -1e30,
    1e10,
];

/// Big-endian u32 values written over header fields (PNG sizes, lengths).
const WORDS: &[u32] = &[
    0,
    1,
    2,
    0x7f,
    0x80,
    0xff,
    0x100,
    0xffff,
    0x1_0000,
    16_384,
    16_385,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
];

const BYTES: &[u8] = &[0, 1, 0x7f, 0x80, 0xff, b'\n', b' ', b':', b'-', b'.', b'e'];

/// Applies 1..=4 stacked mutations to `input`. `seeds` are spliced from;
/// `dictionary` holds the format's tokens (keys, separators).
pub fn mutate(
    rng: &mut Rng,
    input: &mut Vec<u8>,
    kind: Kind,
    seeds: &[Vec<u8>],
    dictionary: &[Vec<u8>],
) {
    for _ in 0..rng.between(1, 4) {
        match kind {
            Kind::Png if rng.below(10) < 6 => {
                // A rebuilt image is well-formed: nothing is stacked on it.
                if png(rng, input) {
                    return;
                }
            }
            Kind::Text if rng.below(10) < 6 => {
                let op = rng.below(8);
                text(rng, input, op, dictionary)
            }
            _ => {
                let op = rng.below(11);
                binary(rng, input, op, seeds, dictionary)
            }
        }
    }
}

fn position(rng: &mut Rng, input: &[u8]) -> usize {
    rng.below(input.len() + 1)
}

/// A chunk length: mostly short, sometimes long.
fn span(rng: &mut Rng, max: usize) -> usize {
    if max == 0 {
        return 0;
    }
    if rng.one_in(8) {
        rng.between(1, max)
    } else {
        rng.between(1, max.min(16))
    }
}

fn binary(
    rng: &mut Rng,
    input: &mut Vec<u8>,
    op: usize,
    seeds: &[Vec<u8>],
    dictionary: &[Vec<u8>],
) {
    match op {
        // Bit flips.
        0 if !input.is_empty() => {
            for _ in 0..rng.between(1, 8) {
                let i = rng.below(input.len());
                input[i] ^= 1 << rng.below(8);
            }
        }
        // A byte set to an interesting or a random value.
        1 if !input.is_empty() => {
            let i = rng.below(input.len());
            input[i] = if rng.one_in(2) {
                *rng.pick(BYTES)
            } else {
                rng.byte()
            };
        }
        // Random bytes inserted.
        2 => {
            let at = position(rng, input);
            let n = span(rng, 64);
            let bytes = rng.bytes(n);
            input.splice(at..at, bytes);
        }
        // A range deleted.
        3 if !input.is_empty() => {
            let at = rng.below(input.len());
            let n = span(rng, input.len() - at);
            input.drain(at..at + n);
        }
        // Truncated.
        4 => {
            let at = position(rng, input);
            input.truncate(at);
        }
        // A chunk of a seed spliced in (inserted or written over).
        5 if !seeds.is_empty() => {
            let seed = rng.pick(seeds);
            if seed.is_empty() {
                return;
            }
            let from = rng.below(seed.len());
            let n = span(rng, seed.len() - from);
            let chunk = seed[from..from + n].to_vec();
            let at = position(rng, input);
            if rng.one_in(2) {
                input.splice(at..at, chunk);
            } else {
                let end = (at + n).min(input.len());
                input.splice(at..end, chunk);
            }
        }
        // A chunk of the input duplicated elsewhere in it.
        6 if !input.is_empty() => {
            let from = rng.below(input.len());
            let n = span(rng, input.len() - from);
            let chunk = input[from..from + n].to_vec();
            let at = position(rng, input);
            input.splice(at..at, chunk);
        }
        // A float written over an aligned word (scan numbers).
        7 if input.len() >= 4 => {
            let at = rng.below(input.len() / 4) * 4;
            input[at..at + 4].copy_from_slice(&rng.pick(FLOATS).to_le_bytes());
        }
        // A big-endian word written over (header fields).
        8 if input.len() >= 4 => {
            let at = rng.below(input.len() - 3);
            input[at..at + 4].copy_from_slice(&rng.pick(WORDS).to_be_bytes());
        }
        // A format token inserted.
        9 if !dictionary.is_empty() => {
            let token = rng.pick(dictionary).clone();
            let at = position(rng, input);
            input.splice(at..at, token);
        }
        // The whole input replaced by another seed's head and this one's tail
        // (a crossover).
        10 if !seeds.is_empty() => {
            let seed = rng.pick(seeds);
            let cut_seed = rng.below(seed.len() + 1);
            let cut_input = position(rng, input);
            let mut out = seed[..cut_seed].to_vec();
            out.extend_from_slice(&input[cut_input..]);
            *input = out;
        }
        _ => {}
    }
}

/// Byte ranges of the numeric tokens of a text (`-1.5e+03`, `42`).
fn numeric_tokens(input: &[u8]) -> Vec<(usize, usize)> {
    let mut tokens = Vec::new();
    let mut i = 0;
    while i < input.len() {
        let starts = input[i].is_ascii_digit()
            || (matches!(input[i], b'-' | b'+' | b'.')
                && input.get(i + 1).is_some_and(u8::is_ascii_digit));
        if starts && (i == 0 || !input[i - 1].is_ascii_alphanumeric()) {
            let start = i;
            i += 1;
            while i < input.len()
                && (input[i].is_ascii_digit()
                    || matches!(input[i], b'.' | b'e' | b'E')
                    || (matches!(input[i], b'-' | b'+') && matches!(input[i - 1], b'e' | b'E')))
            {
                i += 1;
            }
            tokens.push((start, i));
        } else {
            i += 1;
        }
    }
    tokens
}

/// Byte ranges of the lines of a text, newline included.
fn lines(input: &[u8]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (i, &b) in input.iter().enumerate() {
        if b == b'\n' {
            out.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < input.len() {
        out.push((start, input.len()));
    }
    out
}

fn text(rng: &mut Rng, input: &mut Vec<u8>, op: usize, dictionary: &[Vec<u8>]) {
    match op {
        // A numeric token replaced (weighted: the most telling mutation).
        0..=2 => {
            let tokens = numeric_tokens(input);
            if tokens.is_empty() {
                return;
            }
            let (a, b) = *rng.pick(&tokens);
            let with: Vec<u8> = if rng.one_in(4) {
                // A random number of random size.
                let digits = rng.between(1, 30);
                (0..digits).map(|_| b'0' + rng.below(10) as u8).collect()
            } else {
                rng.pick(NUMBERS).as_bytes().to_vec()
            };
            input.splice(a..b, with);
        }
        // A line duplicated (once or many times).
        3 => {
            let lines = lines(input);
            if lines.is_empty() {
                return;
            }
            let (a, b) = *rng.pick(&lines);
            let mut line = input[a..b].to_vec();
            if !line.ends_with(b"\n") {
                line.push(b'\n');
            }
            let times = if rng.one_in(8) { rng.between(2, 64) } else { 1 };
            let at = if rng.one_in(2) {
                b
            } else {
                position(rng, input)
            };
            let chunk: Vec<u8> = line.repeat(times);
            input.splice(at..at, chunk);
        }
        // A line dropped.
        4 => {
            let lines = lines(input);
            if lines.is_empty() {
                return;
            }
            let (a, b) = *rng.pick(&lines);
            input.drain(a..b);
        }
        // Two lines swapped.
        5 => {
            let lines = lines(input);
            if lines.len() < 2 {
                return;
            }
            let i = rng.below(lines.len() - 1);
            let (a, m) = lines[i];
            let (_, b) = lines[i + 1];
            let (first, second) = (input[a..m].to_vec(), input[m..b].to_vec());
            let mut swapped = second;
            if !swapped.ends_with(b"\n") {
                swapped.push(b'\n');
            }
            swapped.extend_from_slice(&first);
            input.splice(a..b, swapped);
        }
        // A format token at a token boundary.
        6 => {
            if dictionary.is_empty() {
                return;
            }
            let token = rng.pick(dictionary).clone();
            let boundaries: Vec<usize> = (0..=input.len())
                .filter(|&i| i == 0 || i == input.len() || input[i - 1].is_ascii_whitespace())
                .collect();
            let at = *rng.pick(&boundaries);
            input.splice(at..at, token);
        }
        // Whitespace changed, or odd characters put in.
        _ => {
            let odd: &[&[u8]] = &[
                b"\t",
                b"\r\n",
                b"\r",
                b"",
                b"  ",
                "\u{a0}".as_bytes(),
                "\u{feff}".as_bytes(),
                "\u{1F600}".as_bytes(),
                "\u{0663}".as_bytes(),
                b"\xff",
                b"\xc3",
                b"\0",
            ];
            let with = rng.pick(odd).to_vec();
            let spaces: Vec<usize> = (0..input.len())
                .filter(|&i| input[i].is_ascii_whitespace())
                .collect();
            if spaces.is_empty() || rng.one_in(3) {
                let at = position(rng, input);
                input.splice(at..at, with);
            } else {
                let at = *rng.pick(&spaces);
                input.splice(at..at + 1, with);
            }
        }
    }
}

/// CRC-32 (ISO-HDLC, as PNG uses it).
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xedb8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// The chunks of a PNG: (start of the length field, data length), for
/// chunks that are whole.
fn png_chunks(input: &[u8]) -> Vec<(usize, usize)> {
    let mut chunks = Vec::new();
    let mut at = 8;
    while at + 12 <= input.len() {
        let len = u32::from_be_bytes(input[at..at + 4].try_into().unwrap()) as usize;
        if at + 12 + len > input.len() {
            break;
        }
        chunks.push((at, len));
        at += 12 + len;
    }
    chunks
}

fn fix_crc(input: &mut [u8], at: usize, len: usize) {
    let crc = crc32(&input[at + 4..at + 8 + len]);
    input[at + 8 + len..at + 12 + len].copy_from_slice(&crc.to_be_bytes());
}

/// One PNG-level mutation; true when the image was rebuilt.
fn png(rng: &mut Rng, input: &mut Vec<u8>) -> bool {
    if rng.one_in(2) {
        if let Some(rebuilt) = rebuild_png(rng, input) {
            *input = rebuilt;
            return true;
        }
    }
    let chunks = png_chunks(input);
    if chunks.is_empty() {
        return false;
    }
    let (at, len) = *rng.pick(&chunks);
    match rng.below(4) {
        // Data bytes changed, CRC made right.
        0 | 1 if len > 0 => {
            for _ in 0..rng.between(1, 4) {
                let i = at + 8 + rng.below(len);
                input[i] = if rng.one_in(2) {
                    rng.byte()
                } else {
                    input[i] ^ (1 << rng.below(8))
                };
            }
            if len >= 4 && rng.one_in(3) {
                let i = at + 8 + rng.below(len - 3);
                input[i..i + 4].copy_from_slice(&rng.pick(WORDS).to_be_bytes());
            }
            fix_crc(input, at, len);
        }
        // A chunk duplicated.
        2 => {
            let chunk = input[at..at + 12 + len].to_vec();
            let (to, _) = *rng.pick(&chunks);
            input.splice(to..to, chunk);
        }
        // A chunk dropped.
        _ => {
            input.drain(at..at + 12 + len);
        }
    }
    false
}

/// Adler-32, the zlib stream's checksum.
fn adler32(bytes: &[u8]) -> u32 {
    let (mut a, mut b) = (1u32, 0u32);
    for &x in bytes {
        a = (a + u32::from(x)) % 65_521;
        b = (b + a) % 65_521;
    }
    (b << 16) | a
}

/// A zlib stream of stored (uncompressed) deflate blocks.
fn zlib_stored(data: &[u8], good_checksum: bool) -> Vec<u8> {
    let mut out = vec![0x78, 0x01];
    let blocks: Vec<&[u8]> = if data.is_empty() {
        vec![&[]]
    } else {
        data.chunks(65_535).collect()
    };
    for (i, block) in blocks.iter().enumerate() {
        out.push(u8::from(i + 1 == blocks.len()));
        let len = block.len() as u16;
        out.extend_from_slice(&len.to_le_bytes());
        out.extend_from_slice(&(!len).to_le_bytes());
        out.extend_from_slice(block);
    }
    let checksum = adler32(data) ^ u32::from(!good_checksum);
    out.extend_from_slice(&checksum.to_be_bytes());
    out
}

fn chunk(kind: &[u8; 4], data: &[u8]) -> Vec<u8> {
    let mut out = (data.len() as u32).to_be_bytes().to_vec();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32(&out[4..]);
    out.extend_from_slice(&crc.to_be_bytes());
    out
}

/// A PNG rebuilt from a seed's header: the header's fields sometimes
/// changed (size, bit depth, colour type, interlacing), and image data of
/// about the right length (random filter bytes, random or flat pixels) in
/// a well-formed zlib stream, so that the decoder gets to its unfiltering
/// and size checks instead of stopping at a checksum.
fn rebuild_png(rng: &mut Rng, seed: &[u8]) -> Option<Vec<u8>> {
    let (at, len) = *png_chunks(seed).first()?;
    if len != 13 || &seed[at + 4..at + 8] != b"IHDR" {
        return None;
    }
    let mut ihdr: [u8; 13] = seed[at + 8..at + 21].try_into().ok()?;
    if rng.one_in(3) {
        match rng.below(6) {
            0 => ihdr[0..4].copy_from_slice(&rng.pick(WORDS).to_be_bytes()),
            1 => ihdr[4..8].copy_from_slice(&rng.pick(WORDS).to_be_bytes()),
            2 => ihdr[8] = *rng.pick(&[0, 1, 2, 3, 4, 8, 16, 32, 255]),
            3 => ihdr[9] = *rng.pick(&[0, 1, 2, 3, 4, 5, 6, 7, 255]),
            4 => ihdr[12] = *rng.pick(&[0, 1, 2]),
            _ => {
                // A small size of its own.
                ihdr[0..4].copy_from_slice(&(rng.between(1, 70) as u32).to_be_bytes());
                ihdr[4..8].copy_from_slice(&(rng.between(1, 70) as u32).to_be_bytes());
            }
        }
    }
    let width = u64::from(u32::from_be_bytes(ihdr[0..4].try_into().ok()?));
    let height = u64::from(u32::from_be_bytes(ihdr[4..8].try_into().ok()?));
    let channels = match ihdr[9] {
        0 | 3 => 1,
        2 => 3,
        4 => 2,
        6 => 4,
        _ => 1,
    };
    let row = (width * channels * u64::from(ihdr[8]).max(1)).div_ceil(8) + 1;
    // At most 64 kB of image data: enough for the seeds' sizes, a short
    // stream for the huge ones.
    let expected = row.saturating_mul(height).min(1 << 16) as usize;
    let n = match rng.below(4) {
        0 => expected.saturating_sub(rng.below(8)),
        1 => expected + rng.below(8),
        _ => expected,
    };
    // Random bytes, small values (class indices, palette entries) or one
    // value throughout.
    let mut data: Vec<u8> = match rng.below(3) {
        0 => rng.bytes(n),
        1 => (0..n).map(|_| rng.below(3) as u8).collect(),
        _ => vec![rng.below(4) as u8 * if rng.one_in(2) { 1 } else { 85 }; n],
    };
    // Filter bytes: all "none" (so that small values stay what they are),
    // or any of the five per row, now and then an invalid one.
    let row = row as usize;
    let unfiltered = rng.one_in(2);
    for (i, b) in data.iter_mut().enumerate() {
        if row > 0 && i % row == 0 {
            *b = match (unfiltered, rng.one_in(16)) {
                (_, true) => rng.byte(),
                (true, false) => 0,
                (false, false) => rng.below(5) as u8,
            };
        }
    }
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    out.extend(chunk(b"IHDR", &ihdr));
    if ihdr[9] == 3 || rng.one_in(8) {
        let entries = rng.between(0, 257);
        let n = entries * 3 + usize::from(rng.one_in(8));
        out.extend(chunk(b"PLTE", &rng.bytes(n)));
    }
    if rng.one_in(8) {
        let n = rng.below(10);
        out.extend(chunk(b"tRNS", &rng.bytes(n)));
    }
    let stream = zlib_stored(&data, !rng.one_in(8));
    let parts = rng.between(1, 3);
    let size = stream.len().div_ceil(parts).max(1);
    for piece in stream.chunks(size) {
        out.extend(chunk(b"IDAT", piece));
    }
    if !rng.one_in(8) {
        out.extend(chunk(b"IEND", &[]));
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_numbers_and_lines() {
        let text = b"P0: 7.2e+02 -1 x2 .5\nT: 3";
        let tokens: Vec<&[u8]> = numeric_tokens(text)
            .iter()
            .map(|&(a, b)| &text[a..b])
            .collect();
        assert_eq!(tokens, [&b"7.2e+02"[..], b"-1", b".5", b"3"]);
        assert_eq!(lines(text).len(), 2);
        assert_eq!(crc32(b"IEND"), 0xae42_6082);
    }

    #[test]
    fn mutations_are_seeded() {
        let seeds = vec![b"P0: 1 2 3\nTr: 4 5 6\n".to_vec()];
        let run = |seed| {
            let mut rng = Rng::new(seed);
            let mut input = seeds[0].clone();
            for _ in 0..50 {
                mutate(&mut rng, &mut input, Kind::Text, &seeds, &[b"P1:".to_vec()]);
            }
            input
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }
}
