//! ArUco / AprilTag dictionaries, bit-identical to OpenCV's predefined ones.
//!
//! The code tables are data generated from OpenCV itself (`tools/fixtures/dictionaries.py`, see
//! `crates/vision/data/dictionaries/PROVENANCE.md`), compiled in with `include_str!` and parsed
//! lazily, once per dictionary, on first use.
//!
//! # Bit convention
//! A marker of `n × n` inner cells is a code of `n²` bits, row-major from the top-left cell; cell
//! `(row, col)` is bit `n² − 1 − (row·n + col)` (the top-left cell is the most significant bit) and
//! a set bit is a white cell. This is the bit order of OpenCV's `bytesList` concatenated
//! big-endian.
//!
//! # Rotations
//! OpenCV stores each marker in four rotations; rotation `r` is the stored marker turned `r`
//! quarter turns counter-clockwise as seen in the image (x right, y down):
//! `rot1(row, col) = rot0(col, n−1−row)`. [`Match::rotation`] is the index `r` for which the
//! observed code equals rotation `r` of the stored one (OpenCV's rotation index from
//! `Dictionary::identify`); turning the observed code `r` quarter turns clockwise gives the stored
//! code, and OpenCV's detector reorders the observed corners accordingly (the corner observed at
//! index `(4 − r) % 4` is the marker's top-left one).

use std::sync::OnceLock;

/// Errors of dictionary lookup and construction.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DictionaryError {
    /// No predefined dictionary has this name.
    #[error("unknown dictionary `{name}` (known: {known})")]
    Unknown {
        /// The name asked for.
        name: String,
        /// The accepted names, comma separated.
        known: String,
    },
    /// A compiled-in table could not be parsed (a build problem, not a user error).
    #[error("dictionary data for {name} is corrupt: {reason}")]
    CorruptData {
        /// The dictionary.
        name: &'static str,
        /// What was wrong.
        reason: String,
    },
    /// A custom dictionary with an unsupported marker size (1 ≤ n ≤ 8: n² bits must fit a u64).
    #[error("marker size {0} is not supported (1 to 8 cells per side)")]
    InvalidMarkerSize(usize),
    /// A custom code with bits set above bit n² − 1.
    #[error("code {code:#x} of id {id} has more than {bits} bits")]
    CodeTooWide {
        /// The id of the offending code.
        id: usize,
        /// The code.
        code: u64,
        /// The number of bits allowed (n²).
        bits: usize,
    },
}

/// A dictionary: a list of marker codes of `marker_size × marker_size` bits, with all four
/// rotations precomputed for identification.
#[derive(Clone, Debug)]
pub struct Dictionary {
    name: &'static str,
    marker_size: usize,
    max_correction_bits: usize,
    /// `rotations[4·id + r]` = rotation `r` of marker `id` (see the module docs).
    rotations: Vec<u64>,
    /// Every `(code, 4·id + r)` sorted by code, for the exact-match fast path of `identify`.
    exact: Vec<(u64, u32)>,
    /// `chunk_index[k − 1]`: the multi-index for `identify(_, k)`, built on first use
    /// (`None` when the chunks would be too short to help, then `identify` scans).
    chunk_index: [OnceLock<Option<ChunkIndex>>; MAX_INDEXED_HAMMING as usize],
}

impl PartialEq for Dictionary {
    fn eq(&self, other: &Self) -> bool {
        (self.name, self.marker_size, self.max_correction_bits, &self.rotations)
            == (other.name, other.marker_size, other.max_correction_bits, &other.rotations)
    }
}
impl Eq for Dictionary {}

/// Largest `max_hamming` served by a multi-index; beyond it `identify` scans every code.
const MAX_INDEXED_HAMMING: u32 = 12;
/// Longest chunk (bits): a chunk's bucket table has 2^bits + 1 entries.
const MAX_CHUNK_BITS: u32 = 16;
/// Shortest useful chunk (bits): with fewer, buckets hold a large share of the codes.
const MIN_CHUNK_BITS: u32 = 4;

/// Multi-index hashing (Norouzi et al., CVPR 2012) for Hamming search within `k` bits: the n²
/// bits are cut into `c ≥ k + 1` contiguous chunks, so a code within distance `k` of a stored
/// one equals it exactly on at least one chunk (pigeonhole). Per chunk, the stored slots are
/// bucketed by their chunk value (CSR layout).
#[derive(Clone, Debug, PartialEq, Eq)]
struct ChunkIndex {
    /// Per chunk: (shift from the least significant bit, width in bits).
    ranges: Vec<(u32, u32)>,
    /// Per chunk: `offsets[v]..offsets[v + 1]` indexes `slots` for chunk value `v`.
    offsets: Vec<Vec<u32>>,
    /// Per chunk: slots (4·id + rotation) grouped by chunk value.
    slots: Vec<Vec<u32>>,
}

impl ChunkIndex {
    fn build(rotations: &[u64], nbits: u32, k: u32) -> Option<ChunkIndex> {
        let chunks = (k + 1).max(nbits.div_ceil(MAX_CHUNK_BITS));
        if nbits / chunks < MIN_CHUNK_BITS {
            return None;
        }
        let (base, extra) = (nbits / chunks, nbits % chunks);
        let mut ranges = Vec::with_capacity(chunks as usize);
        let mut shift = 0;
        for j in 0..chunks {
            let width = base + u32::from(j < extra);
            ranges.push((shift, width));
            shift += width;
        }
        let mut offsets = Vec::with_capacity(ranges.len());
        let mut slots = Vec::with_capacity(ranges.len());
        for &(shift, width) in &ranges {
            let mask = (1u64 << width) - 1;
            let mut counts = vec![0u32; (1usize << width) + 1];
            for &c in rotations {
                counts[((c >> shift) & mask) as usize + 1] += 1;
            }
            for v in 1..counts.len() {
                counts[v] += counts[v - 1];
            }
            let mut fill = counts.clone();
            let mut bucketed = vec![0u32; rotations.len()];
            for (slot, &c) in rotations.iter().enumerate() {
                let v = ((c >> shift) & mask) as usize;
                bucketed[fill[v] as usize] = slot as u32;
                fill[v] += 1;
            }
            offsets.push(counts);
            slots.push(bucketed);
        }
        Some(ChunkIndex { ranges, offsets, slots })
    }
}

/// The result of [`Dictionary::identify`].
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Match {
    /// The marker id.
    pub id: u32,
    /// OpenCV's rotation index: the observed code equals rotation `rotation` of the stored one,
    /// i.e. turning the observed code `rotation` quarter turns clockwise gives the stored code.
    pub rotation: u8,
    /// Number of bits that differ between the observed code and that rotation.
    pub hamming: u32,
}

/// OpenCV's spelling of every predefined dictionary, in the order of OpenCV's
/// `PredefinedDictionaryType` enum (`DICT_4X4_50` = 0 … `DICT_ARUCO_MIP_36h12` = 21).
pub const PREDEFINED_NAMES: [&str; 22] = [
    "DICT_4X4_50",
    "DICT_4X4_100",
    "DICT_4X4_250",
    "DICT_4X4_1000",
    "DICT_5X5_50",
    "DICT_5X5_100",
    "DICT_5X5_250",
    "DICT_5X5_1000",
    "DICT_6X6_50",
    "DICT_6X6_100",
    "DICT_6X6_250",
    "DICT_6X6_1000",
    "DICT_7X7_50",
    "DICT_7X7_100",
    "DICT_7X7_250",
    "DICT_7X7_1000",
    "DICT_ARUCO_ORIGINAL",
    "DICT_APRILTAG_16h5",
    "DICT_APRILTAG_25h9",
    "DICT_APRILTAG_36h10",
    "DICT_APRILTAG_36h11",
    "DICT_ARUCO_MIP_36h12",
];

/// `<OpenCV name> table=<table> marker_size=<n> max_correction_bits=<k> count=<N>` per line.
const INDEX: &str = include_str!("../data/dictionaries/index.txt");

/// The distinct code tables (OpenCV's `_50/_100/_250` dictionaries are prefixes of `_1000`).
const TABLES: [(&str, &str); 10] = [
    ("4x4_1000", include_str!("../data/dictionaries/4x4_1000.txt")),
    ("5x5_1000", include_str!("../data/dictionaries/5x5_1000.txt")),
    ("6x6_1000", include_str!("../data/dictionaries/6x6_1000.txt")),
    ("7x7_1000", include_str!("../data/dictionaries/7x7_1000.txt")),
    ("aruco_original", include_str!("../data/dictionaries/aruco_original.txt")),
    ("apriltag_16h5", include_str!("../data/dictionaries/apriltag_16h5.txt")),
    ("apriltag_25h9", include_str!("../data/dictionaries/apriltag_25h9.txt")),
    ("apriltag_36h10", include_str!("../data/dictionaries/apriltag_36h10.txt")),
    ("apriltag_36h11", include_str!("../data/dictionaries/apriltag_36h11.txt")),
    ("aruco_mip_36h12", include_str!("../data/dictionaries/aruco_mip_36h12.txt")),
];

static LOADED: [OnceLock<Result<Dictionary, DictionaryError>>; PREDEFINED_NAMES.len()] =
    [const { OnceLock::new() }; PREDEFINED_NAMES.len()];

/// The index in [`PREDEFINED_NAMES`] of a user-given name: case-insensitive, the `DICT_` prefix
/// optional.
fn predefined_index(name: &str) -> Option<usize> {
    let trimmed = name.trim();
    let bare = match trimmed.get(..5) {
        Some(p) if p.eq_ignore_ascii_case("dict_") => &trimmed[5..],
        _ => trimmed,
    };
    PREDEFINED_NAMES.iter().position(|n| n[5..].eq_ignore_ascii_case(bare))
}

/// Reads `key=value` from a whitespace-separated header line.
fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split_whitespace().find_map(|kv| kv.strip_prefix(key).and_then(|rest| rest.strip_prefix('=')))
}

fn corrupt(name: &'static str, reason: impl Into<String>) -> DictionaryError {
    DictionaryError::CorruptData { name, reason: reason.into() }
}

fn load_predefined(index: usize) -> Result<Dictionary, DictionaryError> {
    let name = PREDEFINED_NAMES.get(index).copied().ok_or_else(|| corrupt("?", "index out of range"))?;
    let line = INDEX
        .lines()
        .find(|l| l.split_whitespace().next() == Some(name))
        .ok_or_else(|| corrupt(name, "missing from index.txt"))?;
    let parse = |key: &str| -> Result<usize, DictionaryError> {
        field(line, key)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| corrupt(name, format!("index.txt: bad or missing `{key}`")))
    };
    let (marker_size, max_correction_bits, count) =
        (parse("marker_size")?, parse("max_correction_bits")?, parse("count")?);
    let table = field(line, "table").ok_or_else(|| corrupt(name, "index.txt: missing `table`"))?;
    let text = TABLES
        .iter()
        .find(|(t, _)| *t == table)
        .map(|(_, text)| *text)
        .ok_or_else(|| corrupt(name, format!("no table `{table}`")))?;
    let mut lines = text.lines();
    let header = lines.next().ok_or_else(|| corrupt(name, "empty table"))?;
    if field(header, "marker_size").and_then(|v| v.parse().ok()) != Some(marker_size) {
        return Err(corrupt(name, "table marker size differs from index.txt"));
    }
    let codes = lines
        .take(count)
        .enumerate()
        .map(|(id, l)| u64::from_str_radix(l.trim(), 16).map_err(|e| corrupt(name, format!("id {id}: {e}"))))
        .collect::<Result<Vec<u64>, _>>()?;
    if codes.len() != count {
        return Err(corrupt(name, format!("table has {} codes, index says {count}", codes.len())));
    }
    Dictionary::build(name, marker_size, max_correction_bits, &codes).map_err(|e| corrupt(name, e.to_string()))
}

/// Rotation `r` (quarter turns counter-clockwise, OpenCV's index) of an `n × n` code:
/// `rot_r(row, col)` as in OpenCV's `getByteListFromBits`.
fn rotate(code: u64, n: usize, r: u8) -> u64 {
    let nbits = n * n;
    let bit = |row: usize, col: usize| (code >> (nbits - 1 - (row * n + col))) & 1;
    let mut out = 0u64;
    for row in 0..n {
        for col in 0..n {
            let b = match r % 4 {
                0 => bit(row, col),
                1 => bit(col, n - 1 - row),
                2 => bit(n - 1 - row, n - 1 - col),
                _ => bit(n - 1 - col, row),
            };
            out = (out << 1) | b;
        }
    }
    out
}

impl Dictionary {
    /// A predefined OpenCV dictionary by name: `"5x5_1000"`, `"DICT_5X5_1000"`,
    /// `"aruco_original"`, `"apriltag_36h11"`, … (case-insensitive, `DICT_` optional; see
    /// [`PREDEFINED_NAMES`]). Parsed on first use, then shared.
    pub fn predefined(name: &str) -> Result<&'static Dictionary, DictionaryError> {
        let index = predefined_index(name).ok_or_else(|| DictionaryError::Unknown {
            name: name.to_string(),
            known: PREDEFINED_NAMES.iter().map(|n| n[5..].to_ascii_lowercase()).collect::<Vec<_>>().join(", "),
        })?;
        match LOADED.get(index).map(|cell| cell.get_or_init(|| load_predefined(index))) {
            Some(Ok(d)) => Ok(d),
            Some(Err(e)) => Err(e.clone()),
            None => Err(corrupt("?", "index out of range")),
        }
    }

    /// A custom dictionary from rotation-0 codes (bit convention of the module docs). `name` is
    /// reported by [`Dictionary::name`].
    pub fn custom(
        name: &'static str,
        marker_size: usize,
        max_correction_bits: usize,
        codes: &[u64],
    ) -> Result<Dictionary, DictionaryError> {
        Self::build(name, marker_size, max_correction_bits, codes)
    }

    fn build(
        name: &'static str,
        marker_size: usize,
        max_correction_bits: usize,
        codes: &[u64],
    ) -> Result<Dictionary, DictionaryError> {
        if !(1..=8).contains(&marker_size) {
            return Err(DictionaryError::InvalidMarkerSize(marker_size));
        }
        let bits = marker_size * marker_size;
        let mut rotations = Vec::with_capacity(codes.len() * 4);
        for (id, &code) in codes.iter().enumerate() {
            if bits < 64 && code >> bits != 0 {
                return Err(DictionaryError::CodeTooWide { id, code, bits });
            }
            rotations.extend((0..4).map(|r| rotate(code, marker_size, r)));
        }
        let mut exact: Vec<(u64, u32)> = rotations.iter().enumerate().map(|(i, &c)| (c, i as u32)).collect();
        // Ties (codes equal to another code or rotation) keep the lowest id and rotation first,
        // as OpenCV's linear search would report.
        exact.sort_unstable();
        let chunk_index = [const { OnceLock::new() }; MAX_INDEXED_HAMMING as usize];
        Ok(Dictionary { name, marker_size, max_correction_bits, rotations, exact, chunk_index })
    }

    /// OpenCV's spelling of the name, e.g. `"DICT_5X5_1000"`.
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Inner cells per side (5 for `DICT_5X5_*`), without the black border.
    pub fn marker_size(&self) -> usize {
        self.marker_size
    }

    /// OpenCV's `maxCorrectionBits`: bits the dictionary's inter-marker distance allows to correct.
    /// OpenCV's detector accepts `floor(max_correction_bits × errorCorrectionRate)` (0.6 by default).
    pub fn max_correction_bits(&self) -> usize {
        self.max_correction_bits
    }

    /// Number of markers.
    pub fn len(&self) -> usize {
        self.rotations.len() / 4
    }

    /// True when the dictionary has no marker.
    pub fn is_empty(&self) -> bool {
        self.rotations.is_empty()
    }

    /// The rotation-0 code of marker `id` (bit convention of the module docs); `None` if
    /// `id ≥ len()`.
    pub fn code(&self, id: u32) -> Option<u64> {
        self.rotations.get(id as usize * 4).copied()
    }

    /// The code of marker `id` in OpenCV's rotation `rotation` (0..4); `None` out of range.
    pub fn rotated_code(&self, id: u32, rotation: u8) -> Option<u64> {
        if rotation >= 4 {
            return None;
        }
        self.rotations.get(id as usize * 4 + rotation as usize).copied()
    }

    /// Cell `(row, col)` of marker `id` in rotation 0: `true` = white. `None` out of range.
    pub fn bit(&self, id: u32, row: usize, col: usize) -> Option<bool> {
        let n = self.marker_size;
        if row >= n || col >= n {
            return None;
        }
        self.code(id).map(|c| (c >> (n * n - 1 - (row * n + col))) & 1 == 1)
    }

    /// The closest marker to an observed code over all ids and the four rotations, if its
    /// Hamming distance is at most `max_hamming`. Ties go to the lowest id, then the lowest
    /// rotation. Within the dictionary's correction capacity (`max_hamming ≤
    /// max_correction_bits`) the match is unique, so this equals OpenCV's `identify`, which
    /// returns the first id within the threshold. The one exception is `DICT_ARUCO_ORIGINAL`,
    /// whose minimum distance is 0 (rotationally symmetric markers) and 1 between some pairs: at
    /// `max_hamming = 0` both rules give the lowest id and rotation with that exact code (what
    /// OpenCV's detector uses there, `floor(1 × 0.6) = 0`), beyond that this returns the closest.
    ///
    /// Cost: an exact match is found by binary search, O(log 4N). Otherwise, for
    /// `max_hamming ≤ 12`, a multi-index built on first use for that distance (pigeonhole over
    /// ≥ `max_hamming + 1` chunks of 4–16 bits) narrows the candidates to the codes that equal the
    /// observed one on some chunk — a handful for 5×5 dictionaries at 1 bit, instead of all 4N;
    /// each candidate costs one XOR + popcount. Larger distances (or chunks too short to help)
    /// scan all 4N stored rotations.
    pub fn identify(&self, code: u64, max_hamming: u32) -> Option<Match> {
        let to_match = |slot: usize, hamming: u32| Match { id: (slot / 4) as u32, rotation: (slot % 4) as u8, hamming };
        let first = self.exact.partition_point(|&(c, _)| c < code);
        if let Some(&(c, slot)) = self.exact.get(first)
            && c == code
        {
            return Some(to_match(slot as usize, 0));
        }
        if max_hamming == 0 {
            return None;
        }
        let nbits = (self.marker_size * self.marker_size) as u32;
        let index = (max_hamming <= MAX_INDEXED_HAMMING)
            .then(|| {
                self.chunk_index[max_hamming as usize - 1]
                    .get_or_init(|| ChunkIndex::build(&self.rotations, nbits, max_hamming))
            })
            .and_then(|i| i.as_ref());
        // best = (distance, slot): the lexicographic minimum is the closest code, lowest id and
        // rotation among equals, whatever order the candidates come in.
        let mut best: Option<(u32, usize)> = None;
        let mut consider = |slot: usize, c: u64| {
            let d = (c ^ code).count_ones();
            if d <= max_hamming && best.is_none_or(|b| (d, slot) < b) {
                best = Some((d, slot));
            }
        };
        match index {
            Some(index) => {
                for (j, &(shift, width)) in index.ranges.iter().enumerate() {
                    let v = ((code >> shift) & ((1u64 << width) - 1)) as usize;
                    let (lo, hi) = (index.offsets[j][v] as usize, index.offsets[j][v + 1] as usize);
                    for &slot in &index.slots[j][lo..hi] {
                        consider(slot as usize, self.rotations[slot as usize]);
                    }
                }
            }
            None => {
                for (slot, &c) in self.rotations.iter().enumerate() {
                    consider(slot, c);
                }
            }
        }
        best.map(|(d, slot)| to_match(slot, d))
    }

    /// [`Dictionary::identify`] by scanning every stored rotation (no index): the reference the
    /// index is tested against, O(4N).
    pub fn identify_linear(&self, code: u64, max_hamming: u32) -> Option<Match> {
        self.rotations
            .iter()
            .enumerate()
            .map(|(slot, &c)| ((c ^ code).count_ones(), slot))
            .filter(|&(d, _)| d <= max_hamming)
            .min()
            .map(|(d, slot)| Match { id: (slot / 4) as u32, rotation: (slot % 4) as u8, hamming: d })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_accepted_in_every_spelling() {
        for n in ["5x5_1000", "DICT_5X5_1000", "dict_5x5_1000", " 5X5_1000 "] {
            assert_eq!(Dictionary::predefined(n).map(|d| d.name()), Ok("DICT_5X5_1000"), "{n}");
        }
        assert_eq!(Dictionary::predefined("apriltag_36H11").map(|d| d.name()), Ok("DICT_APRILTAG_36h11"));
        assert_eq!(Dictionary::predefined("aruco_original").map(|d| d.len()), Ok(1024));
        assert!(matches!(Dictionary::predefined("5x5_1001"), Err(DictionaryError::Unknown { .. })));
        assert!(matches!(Dictionary::predefined(""), Err(DictionaryError::Unknown { .. })));
        assert!(matches!(Dictionary::predefined("DICT_"), Err(DictionaryError::Unknown { .. })));
    }

    #[test]
    fn every_predefined_dictionary_loads() {
        for n in PREDEFINED_NAMES {
            let d = Dictionary::predefined(n);
            assert!(d.is_ok(), "{n}: {d:?}");
        }
    }

    #[test]
    fn four_rotations_return_to_the_start() {
        let c = 0x145b2bc; // DICT_5X5_1000 id 0
        let mut x = c;
        for _ in 0..4 {
            x = rotate(x, 5, 1);
        }
        assert_eq!(x, c);
        assert_eq!(rotate(rotate(c, 5, 1), 5, 1), rotate(c, 5, 2));
        assert_eq!(rotate(rotate(c, 5, 2), 5, 1), rotate(c, 5, 3));
    }

    #[test]
    fn the_multi_index_equals_the_linear_scan() {
        let mut state = 0x1234_5678_9abc_def1u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        for name in [
            "DICT_4X4_1000",
            "DICT_5X5_1000",
            "DICT_6X6_250",
            "DICT_7X7_50",
            "DICT_ARUCO_ORIGINAL",
            "DICT_APRILTAG_36h11",
        ] {
            let d = Dictionary::predefined(name).unwrap_or_else(|e| panic!("{e}"));
            let nbits = (d.marker_size() * d.marker_size()) as u64;
            for k in 0..=14u32 {
                for t in 0..300u32 {
                    // half near a marker (a few flipped bits), half random words
                    let code = if t % 2 == 0 {
                        let base = d.rotated_code(next() as u32 % d.len() as u32, (t % 4) as u8).unwrap_or(0);
                        (0..(next() % (k as u64 + 2))).fold(base, |c, _| c ^ (1 << (next() % nbits)))
                    } else {
                        next() & ((1u64 << nbits) - 1)
                    };
                    assert_eq!(d.identify(code, k), d.identify_linear(code, k), "{name} k {k} code {code:#x}");
                }
            }
        }
    }

    #[test]
    fn custom_rejects_bad_input() {
        assert_eq!(Dictionary::custom("x", 0, 0, &[]), Err(DictionaryError::InvalidMarkerSize(0)));
        assert_eq!(Dictionary::custom("x", 9, 0, &[]), Err(DictionaryError::InvalidMarkerSize(9)));
        assert!(matches!(Dictionary::custom("x", 2, 0, &[0b10000]), Err(DictionaryError::CodeTooWide { .. })));
        let d = Dictionary::custom("x", 8, 0, &[u64::MAX]).map(|d| d.identify(u64::MAX, 0));
        assert_eq!(d, Ok(Some(Match { id: 0, rotation: 0, hamming: 0 })));
    }
}
