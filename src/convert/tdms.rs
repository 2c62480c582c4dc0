//! NI TDMS reader: the bytes of a `.tdms` file into groups of typed channels with their
//! properties.
//!
//! Written from NI's description of the format, "TDMS File Format Internal Structure". A file is
//! a sequence of segments. Each segment starts with a 28-byte lead-in (tag `TDSm`, table-of-contents
//! mask, version, next-segment offset, raw-data offset), followed by metadata (the objects `/`,
//! `/'group'` and `/'group'/'channel'` with their raw data indexes and properties) and raw data
//! (one or more chunks, each holding every channel's values of the segment in object order).
//!
//! What the reader takes from the lab's own files where the description is silent:
//! - With `kTocBigEndian` LabVIEW writes the lead-in after the ToC mask (version and both offsets)
//!   big-endian too. A lead-in written little-endian throughout is accepted as well; the version
//!   number (4712 or 4713) tells which.
//! - A big-endian timestamp is the 128-bit value in big-endian order: the `i64` seconds first,
//!   then the `u64` fractions.
//!
//! An incomplete final segment (next-segment offset all ones, the mark of a writer that stopped,
//! or a file cut short) is not an error: the whole chunks present are read and
//! [`TdmsFile::warnings`] says how many values were recovered and where reading stopped.
//! Refused with an error naming the channel: DAQmx raw data, extended-precision floats, complex
//! numbers and any type code the description does not list.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use crate::convert::error::{ConvertError, Result};
use crate::text::one_line;

/// Seconds from the TDMS epoch (1904-01-01 00:00 UTC) to the Unix epoch (1970-01-01 00:00 UTC).
pub const TDMS_EPOCH_TO_UNIX_S: i64 = 2_082_844_800;

/// Length of a segment lead-in in bytes.
const LEAD_IN_LEN: usize = 28;

// ToC mask bits of the lead-in ("TDMS File Format Internal Structure", "Lead In").
const TOC_META_DATA: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW_DATA: u32 = 1 << 3;
const TOC_INTERLEAVED_DATA: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX_RAW_DATA: u32 = 1 << 7;

// Special raw data index values ("Meta Data", "Raw data index").
const NO_RAW_DATA: u32 = 0xFFFF_FFFF;
const SAME_RAW_DATA_INDEX: u32 = 0x0000_0000;
const DAQMX_FORMAT_CHANGING_SCALER: u32 = 0x6912_0000;
const DAQMX_DIGITAL_LINE_SCALER: u32 = 0x6913_0000;

/// A TDMS timestamp: `seconds` since 1904-01-01 00:00:00 UTC plus `fractions` of 2⁻⁶⁴ s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Timestamp {
    /// Whole seconds since 1904-01-01 00:00:00 UTC \[s\] (negative before it).
    pub seconds: i64,
    /// Fraction of the second after `seconds` [2⁻⁶⁴ s].
    pub fractions: u64,
}

impl Timestamp {
    /// Nanoseconds since the Unix epoch; the fraction of a second is rounded down to whole
    /// nanoseconds.
    pub fn to_unix_nanos(&self) -> i128 {
        let whole = (self.seconds as i128 - TDMS_EPOCH_TO_UNIX_S as i128) * 1_000_000_000;
        whole + ((self.fractions as i128 * 1_000_000_000) >> 64)
    }
}

/// A property value, typed as in the file.
#[derive(Debug, Clone, PartialEq)]
pub enum Property {
    /// `tdsTypeI8` (data type code 0x01).
    I8(i8),
    /// `tdsTypeI16` (0x02).
    I16(i16),
    /// `tdsTypeI32` (0x03).
    I32(i32),
    /// `tdsTypeI64` (0x04).
    I64(i64),
    /// `tdsTypeU8` (0x05).
    U8(u8),
    /// `tdsTypeU16` (0x06).
    U16(u16),
    /// `tdsTypeU32` (0x07).
    U32(u32),
    /// `tdsTypeU64` (0x08).
    U64(u64),
    /// `tdsTypeSingleFloat` (0x09; also `tdsTypeSingleFloatWithUnit`, 0x19).
    F32(f32),
    /// `tdsTypeDoubleFloat` (0x0A; also `tdsTypeDoubleFloatWithUnit`, 0x1A).
    F64(f64),
    /// `tdsTypeString` (0x20): UTF-8, invalid sequences replaced.
    String(String),
    /// `tdsTypeBoolean` (0x21): one byte, true unless 0.
    Bool(bool),
    /// `tdsTypeTimeStamp` (0x44), such as `wf_start_time`.
    Timestamp(Timestamp),
}

impl Property {
    /// The value as `f64` for the numeric types (64-bit integers beyond 2⁵³ are rounded).
    pub fn as_f64(&self) -> Option<f64> {
        Some(match *self {
            Property::I8(v) => v.into(),
            Property::I16(v) => v.into(),
            Property::I32(v) => v.into(),
            Property::I64(v) => v as f64,
            Property::U8(v) => v.into(),
            Property::U16(v) => v.into(),
            Property::U32(v) => v.into(),
            Property::U64(v) => v as f64,
            Property::F32(v) => v.into(),
            Property::F64(v) => v,
            Property::String(_) | Property::Bool(_) | Property::Timestamp(_) => return None,
        })
    }

    /// The value of a string property.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Property::String(s) => Some(s),
            _ => None,
        }
    }

    /// The value of a timestamp property.
    pub fn as_timestamp(&self) -> Option<Timestamp> {
        match self {
            Property::Timestamp(t) => Some(*t),
            _ => None,
        }
    }
}

/// A channel's values, of the channel's TDMS data type.
#[derive(Debug, Clone, PartialEq)]
pub enum ChannelData {
    /// A channel that never had raw data in the file, so has no data type.
    Empty,
    /// `tdsTypeI8` (data type code 0x01).
    I8(Vec<i8>),
    /// `tdsTypeI16` (0x02).
    I16(Vec<i16>),
    /// `tdsTypeI32` (0x03).
    I32(Vec<i32>),
    /// `tdsTypeI64` (0x04).
    I64(Vec<i64>),
    /// `tdsTypeU8` (0x05).
    U8(Vec<u8>),
    /// `tdsTypeU16` (0x06).
    U16(Vec<u16>),
    /// `tdsTypeU32` (0x07).
    U32(Vec<u32>),
    /// `tdsTypeU64` (0x08).
    U64(Vec<u64>),
    /// `tdsTypeSingleFloat` (also `tdsTypeSingleFloatWithUnit`, stored the same way).
    F32(Vec<f32>),
    /// `tdsTypeDoubleFloat` (also `tdsTypeDoubleFloatWithUnit`, stored the same way).
    F64(Vec<f64>),
    /// `tdsTypeBoolean` (0x21): one byte per value, true unless 0.
    Bool(Vec<bool>),
    /// `tdsTypeString` (0x20): UTF-8, invalid sequences replaced.
    String(Vec<String>),
    /// `tdsTypeTimeStamp` (0x44).
    Timestamp(Vec<Timestamp>),
}

impl ChannelData {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            ChannelData::Empty => 0,
            ChannelData::I8(v) => v.len(),
            ChannelData::I16(v) => v.len(),
            ChannelData::I32(v) => v.len(),
            ChannelData::I64(v) => v.len(),
            ChannelData::U8(v) => v.len(),
            ChannelData::U16(v) => v.len(),
            ChannelData::U32(v) => v.len(),
            ChannelData::U64(v) => v.len(),
            ChannelData::F32(v) => v.len(),
            ChannelData::F64(v) => v.len(),
            ChannelData::Bool(v) => v.len(),
            ChannelData::String(v) => v.len(),
            ChannelData::Timestamp(v) => v.len(),
        }
    }

    /// Whether the channel holds no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The TDMS name of the data type (`"f64"`, `"string"`, …); `None` for [`ChannelData::Empty`].
    pub fn type_name(&self) -> Option<&'static str> {
        Some(match self {
            ChannelData::Empty => return None,
            ChannelData::I8(_) => "i8",
            ChannelData::I16(_) => "i16",
            ChannelData::I32(_) => "i32",
            ChannelData::I64(_) => "i64",
            ChannelData::U8(_) => "u8",
            ChannelData::U16(_) => "u16",
            ChannelData::U32(_) => "u32",
            ChannelData::U64(_) => "u64",
            ChannelData::F32(_) => "f32",
            ChannelData::F64(_) => "f64",
            ChannelData::Bool(_) => "bool",
            ChannelData::String(_) => "string",
            ChannelData::Timestamp(_) => "timestamp",
        })
    }
}

/// A channel: object `/'group'/'channel'`.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// The channel's name, from its object path (a doubled quote read as one).
    pub name: String,
    /// The object's properties from the metadata, by name (a later segment's value replaces an
    /// earlier one's), such as the waveform properties `wf_start_time` and `wf_increment`.
    pub properties: BTreeMap<String, Property>,
    /// The channel's raw data, every segment's chunks appended in file order.
    pub data: ChannelData,
}

impl Channel {
    /// The values as `f64` for the numeric types (64-bit integers beyond 2⁵³ are rounded);
    /// `None` for bool, string, timestamp and empty channels.
    pub fn values_f64(&self) -> Option<Vec<f64>> {
        fn conv<T: Copy>(v: &[T], f: impl Fn(T) -> f64) -> Option<Vec<f64>> {
            Some(v.iter().map(|&x| f(x)).collect())
        }
        match &self.data {
            ChannelData::I8(v) => conv(v, f64::from),
            ChannelData::I16(v) => conv(v, f64::from),
            ChannelData::I32(v) => conv(v, f64::from),
            ChannelData::I64(v) => conv(v, |x| x as f64),
            ChannelData::U8(v) => conv(v, f64::from),
            ChannelData::U16(v) => conv(v, f64::from),
            ChannelData::U32(v) => conv(v, f64::from),
            ChannelData::U64(v) => conv(v, |x| x as f64),
            ChannelData::F32(v) => conv(v, f64::from),
            ChannelData::F64(v) => Some(v.clone()),
            ChannelData::Empty
            | ChannelData::Bool(_)
            | ChannelData::String(_)
            | ChannelData::Timestamp(_) => None,
        }
    }

    /// Each sample's absolute time in nanoseconds since the Unix epoch, from the waveform
    /// properties: `wf_start_time` + `wf_start_offset` (s, 0 when absent) + k·`wf_increment` (s).
    /// The start time is taken to the nanosecond below; the offset from it,
    /// `wf_start_offset + k·wf_increment` computed in `f64`, is rounded to the nearest nanosecond.
    /// `None` without `wf_start_time` (a timestamp) and a numeric `wf_increment`, or when the
    /// offsets are not finite or the times do not fit in i128 nanoseconds.
    pub fn waveform_time_ns(&self) -> Option<Vec<i128>> {
        let start = self.properties.get("wf_start_time")?.as_timestamp()?;
        let increment = self.properties.get("wf_increment")?.as_f64()?;
        let offset = match self.properties.get("wf_start_offset") {
            Some(p) => p.as_f64()?,
            None => 0.0,
        };
        let start_ns = start.to_unix_nanos();
        (0..self.data.len())
            .map(|k| {
                let ns = (offset + k as f64 * increment) * 1e9;
                // `as` saturates: beyond i128 the sum would overflow.
                (ns.abs() < i128::MAX as f64)
                    .then(|| start_ns.checked_add(ns.round() as i128))
                    .flatten()
            })
            .collect()
    }
}

/// A group: object `/'group'`, and its channels in the order they first appear in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// The group's name, from its object path (a doubled quote read as one).
    pub name: String,
    /// The object's properties from the metadata, by name (a later segment's value replaces an
    /// earlier one's).
    pub properties: BTreeMap<String, Property>,
    /// The group's channels, in the order they first appear in the file.
    pub channels: Vec<Channel>,
}

impl Group {
    /// The channel of this name.
    pub fn channel(&self, name: &str) -> Option<&Channel> {
        self.channels.iter().find(|c| c.name == name)
    }
}

/// A whole TDMS file.
#[derive(Debug, Clone, PartialEq)]
pub struct TdmsFile {
    /// Properties of the root object `/`.
    pub properties: BTreeMap<String, Property>,
    /// Groups in the order they first appear in the file.
    pub groups: Vec<Group>,
    /// What was read but is not quite right (an incomplete final segment, unused bytes), one
    /// line each, with the byte offset.
    pub warnings: Vec<String>,
}

impl TdmsFile {
    /// The group of this name.
    pub fn group(&self, name: &str) -> Option<&Group> {
        self.groups.iter().find(|g| g.name == name)
    }

    /// The channel `/'group'/'channel'`.
    pub fn channel(&self, group: &str, channel: &str) -> Option<&Channel> {
        self.group(group)?.channel(channel)
    }
}

/// Reads and parses a TDMS file.
pub fn read_tdms_file(path: &Path) -> Result<TdmsFile> {
    let bytes = std::fs::read(path).map_err(|source| ConvertError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_tdms(&bytes, path)
}

/// Parses the bytes of a TDMS file; `path` only names the file in errors.
pub fn parse_tdms(bytes: &[u8], path: &Path) -> Result<TdmsFile> {
    Parser::new(bytes, path).run()
}

/// A TDMS data type this reader takes ("Data Types": `tdsDataType` codes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum DataType {
    I8,
    I16,
    I32,
    I64,
    U8,
    U16,
    U32,
    U64,
    F32,
    F64,
    String,
    Bool,
    Timestamp,
}

impl DataType {
    /// The type of a `tdsDataType` code, or what the code is when this reader refuses it.
    fn from_code(code: u32) -> std::result::Result<DataType, String> {
        Ok(match code {
            0x01 => DataType::I8,
            0x02 => DataType::I16,
            0x03 => DataType::I32,
            0x04 => DataType::I64,
            0x05 => DataType::U8,
            0x06 => DataType::U16,
            0x07 => DataType::U32,
            0x08 => DataType::U64,
            0x09 | 0x19 => DataType::F32,
            0x0A | 0x1A => DataType::F64,
            0x20 => DataType::String,
            0x21 => DataType::Bool,
            0x44 => DataType::Timestamp,
            0x00 => return Err("void data (type 0x00) is not supported".into()),
            0x0B | 0x1B => {
                return Err(format!(
                    "extended-precision float data (type {code:#04x}) is not supported"
                ))
            }
            0x08_000C | 0x10_000D => return Err(format!("complex data (type {code:#x}) is not supported")),
            0xFFFF_FFFF => return Err("DAQmx raw data (type 0xFFFFFFFF) is not supported".into()),
            _ => return Err(format!("unknown data type {code:#x}")),
        })
    }

    /// Bytes per value; `None` for strings (variable length).
    fn size(self) -> Option<usize> {
        Some(match self {
            DataType::I8 | DataType::U8 | DataType::Bool => 1,
            DataType::I16 | DataType::U16 => 2,
            DataType::I32 | DataType::U32 | DataType::F32 => 4,
            DataType::I64 | DataType::U64 | DataType::F64 => 8,
            DataType::Timestamp => 16,
            DataType::String => return None,
        })
    }

    fn name(self) -> &'static str {
        match self {
            DataType::I8 => "i8",
            DataType::I16 => "i16",
            DataType::I32 => "i32",
            DataType::I64 => "i64",
            DataType::U8 => "u8",
            DataType::U16 => "u16",
            DataType::U32 => "u32",
            DataType::U64 => "u64",
            DataType::F32 => "f32",
            DataType::F64 => "f64",
            DataType::String => "string",
            DataType::Bool => "bool",
            DataType::Timestamp => "timestamp",
        }
    }

    fn empty_data(self) -> ChannelData {
        match self {
            DataType::I8 => ChannelData::I8(Vec::new()),
            DataType::I16 => ChannelData::I16(Vec::new()),
            DataType::I32 => ChannelData::I32(Vec::new()),
            DataType::I64 => ChannelData::I64(Vec::new()),
            DataType::U8 => ChannelData::U8(Vec::new()),
            DataType::U16 => ChannelData::U16(Vec::new()),
            DataType::U32 => ChannelData::U32(Vec::new()),
            DataType::U64 => ChannelData::U64(Vec::new()),
            DataType::F32 => ChannelData::F32(Vec::new()),
            DataType::F64 => ChannelData::F64(Vec::new()),
            DataType::String => ChannelData::String(Vec::new()),
            DataType::Bool => ChannelData::Bool(Vec::new()),
            DataType::Timestamp => ChannelData::Timestamp(Vec::new()),
        }
    }
}

/// Byte order of a segment's metadata and raw data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    Little,
    Big,
}

/// Fixed-size reads in a byte order. Callers check the length first.
fn arr<const N: usize>(b: &[u8]) -> [u8; N] {
    let mut a = [0; N];
    a.copy_from_slice(&b[..N]);
    a
}

impl Order {
    fn u16(self, b: &[u8]) -> u16 {
        match self {
            Order::Little => u16::from_le_bytes(arr(b)),
            Order::Big => u16::from_be_bytes(arr(b)),
        }
    }
    fn u32(self, b: &[u8]) -> u32 {
        match self {
            Order::Little => u32::from_le_bytes(arr(b)),
            Order::Big => u32::from_be_bytes(arr(b)),
        }
    }
    fn u64(self, b: &[u8]) -> u64 {
        match self {
            Order::Little => u64::from_le_bytes(arr(b)),
            Order::Big => u64::from_be_bytes(arr(b)),
        }
    }
    /// A timestamp: little-endian `u64` fractions then `i64` seconds; big-endian the reverse.
    fn timestamp(self, b: &[u8]) -> Timestamp {
        match self {
            Order::Little => Timestamp {
                fractions: self.u64(b),
                seconds: self.u64(&b[8..]) as i64,
            },
            Order::Big => Timestamp {
                seconds: self.u64(b) as i64,
                fractions: self.u64(&b[8..]),
            },
        }
    }
}

/// A channel's raw data index in one segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct RawIndex {
    data_type: DataType,
    /// Values per chunk.
    values: u64,
    /// Bytes per chunk (for strings: the offsets and the characters).
    bytes: u64,
}

/// What an object path names.
#[derive(Debug, Clone, PartialEq, Eq)]
enum ObjectKind {
    Root,
    Group(String),
    Channel(String, String),
}

/// An object as read so far, across segments.
struct Object {
    path: String,
    kind: ObjectKind,
    properties: BTreeMap<String, Property>,
    /// The raw data index last given; what "same as previous" (0x00000000) refers to.
    last_index: Option<RawIndex>,
    data: ChannelData,
    /// Position in the current object list.
    slot: Option<usize>,
}

/// One entry of a segment's object list: the object and its raw data index in that segment
/// (`None`: no raw data in this segment).
#[derive(Debug, Clone, Copy)]
struct ListEntry {
    object: usize,
    index: Option<RawIndex>,
}

/// A cursor over one byte region (a segment's metadata); every read is bounds-checked and an
/// error names the absolute byte offset.
struct Cursor<'a> {
    bytes: &'a [u8],
    pos: usize,
    end: usize,
    order: Order,
    path: &'a Path,
}

impl<'a> Cursor<'a> {
    fn err(&self, at: usize, problem: impl std::fmt::Display) -> ConvertError {
        format_error(self.path, at, problem)
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        if self.end - self.pos < n {
            return Err(self.err(
                self.pos,
                format!(
                    "{what}: needs {n} bytes, the metadata has {} left (it ends at byte {})",
                    self.end - self.pos,
                    self.end
                ),
            ));
        }
        let b = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(b)
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        let order = self.order;
        Ok(order.u32(self.take(4, what)?))
    }

    fn u64(&mut self, what: &str) -> Result<u64> {
        let order = self.order;
        Ok(order.u64(self.take(8, what)?))
    }

    /// A string: `u32` length in bytes, then UTF-8 (invalid sequences are replaced).
    fn string(&mut self, what: &str) -> Result<String> {
        let at = self.pos;
        let n = self.u32(what)? as usize;
        let b = self
            .take(n, what)
            .map_err(|_| self.err(at, format!("{what}: length {n} runs past the metadata")))?;
        Ok(String::from_utf8_lossy(b).into_owned())
    }

    /// A property value of `data_type`.
    fn value(&mut self, data_type: DataType, what: &str) -> Result<Property> {
        if data_type == DataType::String {
            return Ok(Property::String(self.string(what)?));
        }
        let size = data_type.size().unwrap_or(0);
        let order = self.order;
        let b = self.take(size, what)?;
        Ok(match data_type {
            DataType::I8 => Property::I8(b[0] as i8),
            DataType::I16 => Property::I16(order.u16(b) as i16),
            DataType::I32 => Property::I32(order.u32(b) as i32),
            DataType::I64 => Property::I64(order.u64(b) as i64),
            DataType::U8 => Property::U8(b[0]),
            DataType::U16 => Property::U16(order.u16(b)),
            DataType::U32 => Property::U32(order.u32(b)),
            DataType::U64 => Property::U64(order.u64(b)),
            DataType::F32 => Property::F32(f32::from_bits(order.u32(b))),
            DataType::F64 => Property::F64(f64::from_bits(order.u64(b))),
            DataType::Bool => Property::Bool(b[0] != 0),
            DataType::Timestamp => Property::Timestamp(order.timestamp(b)),
            DataType::String => unreachable!("handled above"),
        })
    }
}

/// An error at byte `at`. Object paths are the file's own bytes: control characters in them
/// (a line break) are escaped, so that the message stays one line.
fn format_error(path: &Path, at: usize, problem: impl std::fmt::Display) -> ConvertError {
    ConvertError::Format {
        path: path.to_path_buf(),
        problem: format!("TDMS, at byte {at}: {}", one_line(&problem.to_string())),
    }
}

/// Splits an object path (`/`, `/'group'`, `/'group'/'channel'`, a quote inside a name doubled)
/// into its names.
fn split_object_path(path: &str) -> Option<Vec<String>> {
    if path == "/" {
        return Some(Vec::new());
    }
    if path.is_empty() {
        return None;
    }
    let mut names = Vec::new();
    let mut chars = path.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '/' || chars.next() != Some('\'') {
            return None;
        }
        let mut name = String::new();
        loop {
            match chars.next()? {
                '\'' if chars.peek() == Some(&'\'') => {
                    chars.next();
                    name.push('\'');
                }
                '\'' => break,
                c => name.push(c),
            }
        }
        names.push(name);
    }
    Some(names)
}

struct Parser<'a> {
    bytes: &'a [u8],
    path: &'a Path,
    objects: Vec<Object>,
    by_path: HashMap<String, usize>,
    /// The object list of the segment read last.
    list: Vec<ListEntry>,
    warnings: Vec<String>,
}

impl<'a> Parser<'a> {
    fn new(bytes: &'a [u8], path: &'a Path) -> Self {
        Parser {
            bytes,
            path,
            objects: Vec::new(),
            by_path: HashMap::new(),
            list: Vec::new(),
            warnings: Vec::new(),
        }
    }

    fn err(&self, at: usize, problem: impl std::fmt::Display) -> ConvertError {
        format_error(self.path, at, problem)
    }

    /// Starts a new object list (kTocNewObjList).
    fn clear_list(&mut self) {
        for e in self.list.drain(..) {
            self.objects[e.object].slot = None;
        }
    }

    fn run(mut self) -> Result<TdmsFile> {
        let mut pos = 0;
        while pos < self.bytes.len() {
            match self.segment(pos)? {
                Some(next) => pos = next,
                None => break,
            }
        }
        Ok(self.finish())
    }

    /// Reads the segment at `start`; the position of the next one, or `None` when this was the
    /// last one that can be read.
    fn segment(&mut self, start: usize) -> Result<Option<usize>> {
        let bytes = self.bytes;
        let left = bytes.len() - start;
        if left < 4 || &bytes[start..start + 4] != b"TDSm" {
            let found = &bytes[start..start + left.min(4)];
            return Err(self.err(
                start,
                format!(
                    "no segment tag \"TDSm\" (found {:?}); not a TDMS file, or corrupt",
                    String::from_utf8_lossy(found)
                ),
            ));
        }
        if left < LEAD_IN_LEN {
            self.warnings.push(format!(
                "file ends at byte {} inside the lead-in of the segment at byte {start}; \
                 recovered 0 values from it",
                bytes.len()
            ));
            return Ok(None);
        }
        // Lead-in: the ToC mask is little-endian; the rest follows the segment's byte order.
        let toc = u32::from_le_bytes(arr(&bytes[start + 4..]));
        let order = if toc & TOC_BIG_ENDIAN != 0 {
            Order::Big
        } else {
            Order::Little
        };
        let version = |o: Order| o.u32(&bytes[start + 8..]);
        let lead_order = if matches!(version(order), 4712 | 4713) {
            order
        } else if matches!(version(Order::Little), 4712 | 4713) {
            Order::Little
        } else {
            return Err(self.err(
                start + 8,
                format!(
                    "unknown TDMS version {} (this reader knows 4712 and 4713)",
                    version(order)
                ),
            ));
        };
        let next_offset = lead_order.u64(&bytes[start + 12..]);
        let raw_offset = lead_order.u64(&bytes[start + 20..]);
        let lead_end = start + LEAD_IN_LEN;
        let available = (bytes.len() - lead_end) as u64;
        let incomplete = next_offset == u64::MAX || next_offset > available;
        let segment_len = if incomplete { available } else { next_offset };
        if !incomplete && raw_offset > next_offset {
            return Err(self.err(
                start + 20,
                format!(
                    "raw data offset {raw_offset} lies beyond the segment's end \
                     (next-segment offset {next_offset})"
                ),
            ));
        }
        let seg_end = lead_end + segment_len as usize;
        if raw_offset > available {
            self.warnings.push(format!(
                "incomplete final segment at byte {start}: the file ends at byte {} inside its \
                 metadata; recovered 0 values from it",
                bytes.len()
            ));
            return Ok(None);
        }
        let meta_end = lead_end + raw_offset as usize;

        if toc & TOC_META_DATA != 0 {
            self.metadata(lead_end, meta_end, order, toc & TOC_NEW_OBJ_LIST != 0)?;
        } else if toc & TOC_NEW_OBJ_LIST != 0 {
            self.clear_list();
        }
        if toc & TOC_RAW_DATA != 0 {
            if toc & TOC_DAQMX_RAW_DATA != 0 {
                if let Some(e) = self.list.iter().find(|e| e.index.is_some()) {
                    return Err(self.err(
                        start + 4,
                        format!(
                            "DAQmx raw data (channel {}) is not supported",
                            self.objects[e.object].path
                        ),
                    ));
                }
            }
            let interleaved = toc & TOC_INTERLEAVED_DATA != 0;
            self.raw_data(start, meta_end, seg_end, order, interleaved, incomplete)?;
        } else if incomplete && next_offset != u64::MAX {
            self.warnings.push(format!(
                "incomplete final segment at byte {start}: its next-segment offset points past \
                 the end of the file (byte {})",
                bytes.len()
            ));
        }
        Ok((!incomplete).then_some(seg_end))
    }

    /// The metadata in `[start, end)`: object count, then each object's path, raw data index and
    /// properties. Updates the object list.
    fn metadata(&mut self, start: usize, end: usize, order: Order, new_list: bool) -> Result<()> {
        let mut c = Cursor {
            bytes: self.bytes,
            pos: start,
            end,
            order,
            path: self.path,
        };
        let count = c.u32("object count")?;
        if new_list {
            self.clear_list();
        }
        for _ in 0..count {
            let at = c.pos;
            let path = c.string("object path")?;
            let kind = match split_object_path(&path).as_deref() {
                Some([]) => ObjectKind::Root,
                Some([g]) => ObjectKind::Group(g.clone()),
                Some([g, ch]) => ObjectKind::Channel(g.clone(), ch.clone()),
                _ => {
                    return Err(c.err(
                        at,
                        format!(
                            "object path {path:?} is not \"/\", \"/'group'\" or \
                             \"/'group'/'channel'\""
                        ),
                    ))
                }
            };
            let id = match self.by_path.get(&path) {
                Some(&id) => id,
                None => {
                    self.objects.push(Object {
                        path: path.clone(),
                        kind,
                        properties: BTreeMap::new(),
                        last_index: None,
                        data: ChannelData::Empty,
                        slot: None,
                    });
                    self.by_path.insert(path, self.objects.len() - 1);
                    self.objects.len() - 1
                }
            };
            let index = self.raw_index(&mut c, id)?;
            let n_props = c.u32("property count")?;
            for _ in 0..n_props {
                let name = c.string("property name")?;
                let type_at = c.pos;
                let code = c.u32("property type")?;
                let data_type = DataType::from_code(code).map_err(|why| {
                    c.err(
                        type_at,
                        format!("property {name:?} of {}: {why}", self.objects[id].path),
                    )
                })?;
                let value = c.value(data_type, "property value")?;
                self.objects[id].properties.insert(name, value);
            }
            match self.objects[id].slot {
                Some(slot) => self.list[slot].index = index,
                None => {
                    self.objects[id].slot = Some(self.list.len());
                    self.list.push(ListEntry { object: id, index });
                }
            }
        }
        if c.pos != end {
            self.warnings.push(format!(
                "segment metadata ends at byte {} but its raw data starts at byte {end}; \
                 the {} bytes between are ignored",
                c.pos,
                end - c.pos
            ));
        }
        Ok(())
    }

    /// An object's raw data index; `None` when it has no raw data in this segment.
    fn raw_index(&mut self, c: &mut Cursor, id: usize) -> Result<Option<RawIndex>> {
        let at = c.pos;
        let object = &self.objects[id];
        let len = c.u32("raw data index")?;
        let index = match len {
            NO_RAW_DATA => return Ok(None),
            SAME_RAW_DATA_INDEX => match object.last_index {
                Some(i) => i,
                None => {
                    return Err(c.err(
                        at,
                        format!(
                            "{} refers to the raw data index of a previous segment, \
                             but none came before",
                            object.path
                        ),
                    ))
                }
            },
            DAQMX_FORMAT_CHANGING_SCALER | DAQMX_DIGITAL_LINE_SCALER => {
                return Err(c.err(
                    at,
                    format!("DAQmx raw data (channel {}) is not supported", object.path),
                ))
            }
            _ => {
                let type_at = c.pos;
                let code = c.u32("raw data type")?;
                let data_type = DataType::from_code(code)
                    .map_err(|why| c.err(type_at, format!("channel {}: {why}", object.path)))?;
                let dim_at = c.pos;
                let dimension = c.u32("array dimension")?;
                if dimension != 1 {
                    return Err(c.err(
                        dim_at,
                        format!(
                            "channel {}: array dimension {dimension} (TDMS allows only 1)",
                            object.path
                        ),
                    ));
                }
                let values = c.u64("number of values")?;
                let bytes = match data_type.size() {
                    Some(size) => values.checked_mul(size as u64),
                    None => {
                        let total = c.u64("total size of string data")?;
                        (values.checked_mul(4).is_some_and(|o| o <= total)).then_some(total)
                    }
                };
                let bytes = bytes.ok_or_else(|| {
                    c.err(
                        at,
                        format!(
                            "channel {}: {values} values of {} do not fit the size given",
                            object.path,
                            data_type.name()
                        ),
                    )
                })?;
                let read = (c.pos - at) as u64;
                if u64::from(len) < read {
                    return Err(c.err(
                        at,
                        format!(
                            "channel {}: raw data index length {len} is shorter than its \
                             {read} bytes of fields",
                            object.path
                        ),
                    ));
                }
                c.take((u64::from(len) - read) as usize, "raw data index")?;
                RawIndex {
                    data_type,
                    values,
                    bytes,
                }
            }
        };
        let object = &mut self.objects[id];
        if !matches!(object.kind, ObjectKind::Channel(..)) {
            return Err(c.err(at, format!("{} is not a channel but has raw data", object.path)));
        }
        match &object.data {
            ChannelData::Empty => object.data = index.data_type.empty_data(),
            d if d.type_name() != Some(index.data_type.name()) => {
                return Err(c.err(
                    at,
                    format!(
                        "channel {} changes data type from {} to {}",
                        object.path,
                        d.type_name().unwrap_or("none"),
                        index.data_type.name()
                    ),
                ))
            }
            _ => {}
        }
        object.last_index = Some(index);
        Ok(Some(index))
    }

    /// The raw data of a segment in `[start, end)`: whole chunks, each the active channels'
    /// values in object-list order, contiguous or interleaved.
    fn raw_data(
        &mut self,
        segment: usize,
        start: usize,
        end: usize,
        order: Order,
        interleaved: bool,
        incomplete: bool,
    ) -> Result<()> {
        let active: Vec<(usize, RawIndex)> = self
            .list
            .iter()
            .filter_map(|e| e.index.map(|i| (e.object, i)))
            .filter(|(_, i)| i.bytes > 0)
            .collect();
        let chunk = active
            .iter()
            .try_fold(0u64, |sum, (_, i)| sum.checked_add(i.bytes))
            .ok_or_else(|| self.err(segment, "chunk size overflows"))?;
        let available = (end - start) as u64;
        if chunk == 0 {
            if available > 0 && !incomplete {
                self.warnings.push(format!(
                    "segment at byte {segment}: {available} bytes of raw data but no channel \
                     has values; ignored"
                ));
            }
            return Ok(());
        }
        if interleaved {
            let first = active[0].1.values;
            for (id, i) in &active {
                if i.data_type == DataType::String {
                    return Err(self.err(
                        segment,
                        format!(
                            "interleaved string data (channel {}) cannot be read",
                            self.objects[*id].path
                        ),
                    ));
                }
                if i.values != first {
                    return Err(self.err(
                        segment,
                        format!(
                            "interleaved data with different numbers of values per channel \
                             ({} has {}, {} has {first})",
                            self.objects[*id].path, i.values, self.objects[active[0].0].path
                        ),
                    ));
                }
            }
        }
        let n_chunks = available / chunk;
        let rest = available % chunk;
        let mut pos = start;
        let mut recovered = 0u64;
        for _ in 0..n_chunks {
            let chunk_end = pos + chunk as usize;
            if interleaved {
                let row = (chunk / active[0].1.values) as usize;
                let mut col = 0;
                for &(id, i) in &active {
                    let n = i.values as usize;
                    decode(
                        &mut self.objects[id].data,
                        &self.bytes[pos + col..chunk_end],
                        row,
                        n,
                        order,
                    );
                    col += i.bytes as usize / n;
                }
            } else {
                for &(id, i) in &active {
                    let block = &self.bytes[pos..pos + i.bytes as usize];
                    if i.data_type == DataType::String {
                        let strings =
                            decode_strings(block, i.values as usize, order).map_err(|(at, why)| {
                                self.err(pos + at, format!("channel {}: {why}", self.objects[id].path))
                            })?;
                        if let ChannelData::String(v) = &mut self.objects[id].data {
                            v.extend(strings);
                        }
                    } else {
                        let size = i.data_type.size().unwrap_or(1);
                        decode(&mut self.objects[id].data, block, size, i.values as usize, order);
                    }
                    pos += i.bytes as usize;
                }
            }
            pos = chunk_end;
            recovered += active.iter().map(|(_, i)| i.values).sum::<u64>();
        }
        if incomplete {
            self.warnings.push(format!(
                "incomplete final segment at byte {segment}: recovered {recovered} values in \
                 {n_chunks} whole chunks of {chunk} bytes; stopped at byte {pos} \
                 (the file ends at byte {end}, {rest} bytes of a partial chunk left unread)",
            ));
        } else if rest != 0 {
            self.warnings.push(format!(
                "segment at byte {segment}: {rest} bytes of raw data after its {n_chunks} whole \
                 chunks of {chunk} bytes, from byte {pos}; ignored"
            ));
        }
        Ok(())
    }

    fn finish(self) -> TdmsFile {
        let mut file = TdmsFile {
            properties: BTreeMap::new(),
            groups: Vec::new(),
            warnings: self.warnings,
        };
        let mut positions = HashMap::new();
        let mut group = |groups: &mut Vec<Group>, name: String| -> usize {
            *positions.entry(name).or_insert_with_key(|name| {
                groups.push(Group {
                    name: name.clone(),
                    properties: BTreeMap::new(),
                    channels: Vec::new(),
                });
                groups.len() - 1
            })
        };
        for o in self.objects {
            match o.kind {
                ObjectKind::Root => file.properties = o.properties,
                ObjectKind::Group(g) => {
                    let i = group(&mut file.groups, g);
                    file.groups[i].properties = o.properties;
                }
                ObjectKind::Channel(g, name) => {
                    let i = group(&mut file.groups, g);
                    file.groups[i].channels.push(Channel {
                        name,
                        properties: o.properties,
                        data: o.data,
                    });
                }
            }
        }
        file
    }
}

/// Appends `n` fixed-size values to `data`, the k-th at byte `k·stride` of `b`.
fn decode(data: &mut ChannelData, b: &[u8], stride: usize, n: usize, order: Order) {
    fn push<T>(v: &mut Vec<T>, b: &[u8], stride: usize, n: usize, f: impl Fn(&[u8]) -> T) {
        v.reserve(n);
        v.extend((0..n).map(|k| f(&b[k * stride..])));
    }
    match data {
        ChannelData::I8(v) => push(v, b, stride, n, |x| x[0] as i8),
        ChannelData::I16(v) => push(v, b, stride, n, |x| order.u16(x) as i16),
        ChannelData::I32(v) => push(v, b, stride, n, |x| order.u32(x) as i32),
        ChannelData::I64(v) => push(v, b, stride, n, |x| order.u64(x) as i64),
        ChannelData::U8(v) => push(v, b, stride, n, |x| x[0]),
        ChannelData::U16(v) => push(v, b, stride, n, |x| order.u16(x)),
        ChannelData::U32(v) => push(v, b, stride, n, |x| order.u32(x)),
        ChannelData::U64(v) => push(v, b, stride, n, |x| order.u64(x)),
        ChannelData::F32(v) => push(v, b, stride, n, |x| f32::from_bits(order.u32(x))),
        ChannelData::F64(v) => push(v, b, stride, n, |x| f64::from_bits(order.u64(x))),
        ChannelData::Bool(v) => push(v, b, stride, n, |x| x[0] != 0),
        ChannelData::Timestamp(v) => push(v, b, stride, n, |x| order.timestamp(x)),
        ChannelData::Empty | ChannelData::String(_) => {}
    }
}

/// A string channel's block in one chunk: `n` `u32` end offsets (from the start of the
/// characters), then the concatenated UTF-8 strings. Errors give the offset within `b`.
fn decode_strings(b: &[u8], n: usize, order: Order) -> std::result::Result<Vec<String>, (usize, String)> {
    let chars = &b[4 * n..];
    let mut out = Vec::with_capacity(n);
    let mut begin = 0usize;
    for k in 0..n {
        let end = order.u32(&b[4 * k..]) as usize;
        if end < begin || end > chars.len() {
            return Err((
                4 * k,
                format!(
                    "string end offset {end} of value {k} outside {begin}..={}",
                    chars.len()
                ),
            ));
        }
        out.push(String::from_utf8_lossy(&chars[begin..end]).into_owned());
        begin = end;
    }
    Ok(out)
}

#[cfg(test)]
#[path = "../../tests/tdms_writer/mod.rs"]
mod writer;

#[cfg(test)]
mod tests {
    use super::writer::{self as w, Endian, Index, Object, Segment, Value};
    use super::*;

    fn parse(bytes: &[u8]) -> Result<TdmsFile> {
        parse_tdms(bytes, Path::new("test.tdms"))
    }

    fn f64_data(file: &TdmsFile, group: &str, channel: &str) -> Vec<f64> {
        match &file.channel(group, channel).unwrap().data {
            ChannelData::F64(v) => v.clone(),
            d => panic!("{group}/{channel}: {d:?}"),
        }
    }

    fn err_text(bytes: &[u8]) -> String {
        parse(bytes).unwrap_err().to_string()
    }

    /// One segment: root, a group and two channels (f64, i32) with properties of several types,
    /// in byte order `toc`'s.
    fn small_file(toc: u32) -> Vec<u8> {
        let e = Endian::of(toc);
        let mut raw = w::f64s(e, &[1.5, -2.25, 1e300]);
        raw.extend(w::i32s(e, &[7, -8, i32::MAX]));
        w::file(&[Segment::new(toc | w::NEW_OBJ_LIST)
            .objects(vec![
                Object::root().prop("name", Value::Str("run 7".into())),
                Object::group("Basin").prop("depth", Value::F32(1.5)),
                Object::channel("Basin", "heave")
                    .index(Index::of(w::F64, 3))
                    .prop("unit", Value::Str("m".into()))
                    .prop("wf_increment", Value::F64(0.05))
                    .prop("wf_start_offset", Value::F64(0.5))
                    .prop("wf_start_time", Value::Time(3_600_000_000, 1 << 63))
                    .prop("wf_samples", Value::I32(3)),
                Object::channel("Basin", "count")
                    .index(Index::of(w::I32, 3))
                    .prop("flag", Value::Bool(true))
                    .prop("big", Value::U64(u64::MAX))
                    .prop("small", Value::I8(-3))
                    .prop("u16", Value::U16(65535))
                    .prop("i16", Value::I16(-32768))
                    .prop("i64", Value::I64(i64::MIN))
                    .prop("u8", Value::U8(200))
                    .prop("u32", Value::U32(4_000_000_000)),
            ])
            .raw(raw)])
    }

    #[test]
    fn little_endian_channels_and_properties() {
        let f = parse(&small_file(0)).unwrap();
        assert!(f.warnings.is_empty(), "{:?}", f.warnings);
        assert_eq!(f.properties["name"], Property::String("run 7".into()));
        assert_eq!(f.groups.len(), 1);
        assert_eq!(f.groups[0].name, "Basin");
        assert_eq!(f.groups[0].properties["depth"], Property::F32(1.5));
        assert_eq!(f64_data(&f, "Basin", "heave"), [1.5, -2.25, 1e300]);
        let count = f.channel("Basin", "count").unwrap();
        assert_eq!(count.data, ChannelData::I32(vec![7, -8, i32::MAX]));
        assert_eq!(count.values_f64().unwrap(), [7.0, -8.0, i32::MAX as f64]);
        let p = &count.properties;
        assert_eq!(p["flag"], Property::Bool(true));
        assert_eq!(p["big"], Property::U64(u64::MAX));
        assert_eq!(p["small"], Property::I8(-3));
        assert_eq!(p["u16"], Property::U16(65535));
        assert_eq!(p["i16"], Property::I16(-32768));
        assert_eq!(p["i64"], Property::I64(i64::MIN));
        assert_eq!(p["u8"], Property::U8(200));
        assert_eq!(p["u32"], Property::U32(4_000_000_000));
        let heave = f.channel("Basin", "heave").unwrap();
        assert_eq!(
            heave.properties["wf_start_time"],
            Property::Timestamp(Timestamp {
                seconds: 3_600_000_000,
                fractions: 1 << 63
            })
        );
        assert!(f.channel("Basin", "nothing").is_none());
        assert!(f.channel("Nothing", "heave").is_none());
    }

    #[test]
    fn big_endian_reads_the_same_as_little_endian() {
        let le = parse(&small_file(0)).unwrap();
        let be_bytes = small_file(w::BIG_ENDIAN);
        assert_ne!(be_bytes, small_file(0));
        // LabVIEW writes the lead-in big-endian after the ToC mask (see the lab sample).
        assert_eq!(&be_bytes[8..12], &4713u32.to_be_bytes());
        assert_eq!(parse(&be_bytes).unwrap(), le);
        // A writer that keeps the lead-in little-endian is read too.
        let mut seg = Segment::new(w::BIG_ENDIAN | w::NEW_OBJ_LIST)
            .objects(vec![Object::channel("g", "c").index(Index::of(w::F64, 2))])
            .raw(w::f64s(Endian::Big, &[3.0, 4.0]));
        seg.lead_in_little = true;
        let f = parse(&seg.bytes()).unwrap();
        assert_eq!(f64_data(&f, "g", "c"), [3.0, 4.0]);
    }

    #[test]
    fn several_chunks_per_segment_contiguous() {
        // Two channels of 2 values each per chunk, three chunks: a a b b | a a b b | a a b b.
        let e = Endian::Little;
        let mut raw = Vec::new();
        for k in 0..3 {
            let k = k as f64;
            raw.extend(w::f64s(e, &[10.0 * k, 10.0 * k + 1.0]));
            raw.extend(w::i32s(e, &[-(k as i32), -(k as i32) - 100]));
        }
        let bytes = w::file(&[Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "a").index(Index::of(w::F64, 2)),
                Object::channel("g", "b").index(Index::of(w::I32, 2)),
            ])
            .raw(raw)]);
        let f = parse(&bytes).unwrap();
        assert!(f.warnings.is_empty(), "{:?}", f.warnings);
        assert_eq!(f64_data(&f, "g", "a"), [0.0, 1.0, 10.0, 11.0, 20.0, 21.0]);
        assert_eq!(
            f.channel("g", "b").unwrap().data,
            ChannelData::I32(vec![0, -100, -1, -101, -2, -102])
        );
    }

    #[test]
    fn interleaved_chunks_in_both_byte_orders() {
        for toc in [w::INTERLEAVED, w::INTERLEAVED | w::BIG_ENDIAN] {
            let e = Endian::of(toc);
            // 3 values per channel per chunk, 2 chunks.
            let mut raw = Vec::new();
            for k in 0..2i16 {
                raw.extend(w::interleave(
                    e,
                    &[
                        (0..3).map(|i| Value::I16(k * 10 + i)).collect(),
                        (0..3).map(|i| Value::F32(f32::from(k * 10 + i) / 4.0)).collect(),
                        (0..3).map(|i| Value::U8((k * 10 + i) as u8 + 1)).collect(),
                    ],
                ));
            }
            let bytes = w::file(&[Segment::new(toc | w::NEW_OBJ_LIST)
                .objects(vec![
                    Object::group("g"),
                    Object::channel("g", "i").index(Index::of(w::I16, 3)),
                    Object::channel("g", "f").index(Index::of(w::F32, 3)),
                    Object::channel("g", "u").index(Index::of(w::U8, 3)),
                ])
                .raw(raw)]);
            let f = parse(&bytes).unwrap();
            assert!(f.warnings.is_empty(), "{:?}", f.warnings);
            let g = f.group("g").unwrap();
            assert_eq!(g.channels[0].data, ChannelData::I16(vec![0, 1, 2, 10, 11, 12]));
            assert_eq!(
                g.channels[1].data,
                ChannelData::F32(vec![0.0, 0.25, 0.5, 2.5, 2.75, 3.0])
            );
            assert_eq!(g.channels[2].data, ChannelData::U8(vec![1, 2, 3, 11, 12, 13]));
        }
    }

    #[test]
    fn later_segments_reuse_and_extend_the_object_list() {
        let e = Endian::Little;
        let u16s = |v: &[u16]| w::values(e, &v.iter().map(|&x| Value::U16(x)).collect::<Vec<_>>());
        let seg1 = Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::root(),
                Object::group("g"),
                Object::channel("g", "a").index(Index::of(w::F64, 2)),
                Object::channel("g", "b").index(Index::of(w::I32, 1)),
            ])
            .raw([w::f64s(e, &[1.0, 2.0]), w::i32s(e, &[10])].concat());
        // No metadata: the same objects and indexes as before.
        let seg2 = Segment::new(0).raw([w::f64s(e, &[3.0, 4.0]), w::i32s(e, &[20])].concat());
        // Metadata without kTocNewObjList: `a` "same as previous" (0x00000000), `b` not
        // mentioned (keeps its index), `c` new and appended at the end: chunk a a b c.
        let seg3 = Segment::new(0)
            .objects(vec![
                Object::channel("g", "a").index(Index::Same),
                Object::channel("g", "c").index(Index::of(w::U16, 1)),
            ])
            .raw([w::f64s(e, &[5.0, 6.0]), w::i32s(e, &[30]), u16s(&[7])].concat());
        // `b` mentioned with no raw data (0xFFFFFFFF) and a new property: chunk a a c.
        let seg4 = Segment::new(0)
            .objects(vec![
                Object::channel("g", "b").prop("unit", Value::Str("N".into()))
            ])
            .raw([w::f64s(e, &[7.0, 8.0]), u16s(&[8])].concat());
        // A new object list of `c` then `b`, both "same as previous" (for `b` that is the index
        // of seg1): chunk c b; `a` has no data.
        let seg5 = Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "c").index(Index::Same),
                Object::channel("g", "b").index(Index::Same),
            ])
            .raw([u16s(&[9]), w::i32s(e, &[50])].concat());
        let f = parse(&w::file(&[seg1, seg2, seg3, seg4, seg5])).unwrap();
        assert!(f.warnings.is_empty(), "{:?}", f.warnings);
        assert_eq!(f64_data(&f, "g", "a"), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
        let b = f.channel("g", "b").unwrap();
        assert_eq!(b.data, ChannelData::I32(vec![10, 20, 30, 50]));
        assert_eq!(b.properties["unit"], Property::String("N".into()));
        let c = f.channel("g", "c").unwrap();
        assert_eq!(c.data, ChannelData::U16(vec![7, 8, 9]));
        let names: Vec<_> = f.groups[0].channels.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["a", "b", "c"]);
    }

    #[test]
    fn a_new_object_list_replaces_the_old_one() {
        let e = Endian::Little;
        let seg1 = Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "a").index(Index::of(w::F64, 1)),
                Object::channel("g", "b").index(Index::of(w::F64, 1)),
            ])
            .raw(w::f64s(e, &[1.0, 2.0]));
        let seg2 = Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![Object::channel("g", "b").index(Index::Same)])
            .raw(w::f64s(e, &[3.0, 4.0]));
        let f = parse(&w::file(&[seg1, seg2])).unwrap();
        assert!(f.warnings.is_empty(), "{:?}", f.warnings);
        assert_eq!(f64_data(&f, "g", "a"), [1.0]);
        assert_eq!(f64_data(&f, "g", "b"), [2.0, 3.0, 4.0]);
    }

    #[test]
    fn string_channels_over_several_chunks() {
        for toc in [0, w::BIG_ENDIAN] {
            let e = Endian::of(toc);
            let chunk1 = ["", "wave", "bølge ≈ 0.1 m"];
            // A chunk's size is fixed by the index: the second chunk's strings are as long.
            let chunk2 = ["wave", "", "bølge ≈ 0.2 m"];
            let raw = [
                w::strings(e, &chunk1),
                w::f64s(e, &[1.0]),
                w::strings(e, &chunk2),
                w::f64s(e, &[2.0]),
            ];
            assert_eq!(raw[0].len(), raw[2].len());
            let bytes = w::file(&[Segment::new(toc | w::NEW_OBJ_LIST)
                .objects(vec![
                    Object::channel("log", "note").index(Index::strings(&chunk1)),
                    Object::channel("log", "value").index(Index::of(w::F64, 1)),
                ])
                .raw(raw.concat())]);
            let f = parse(&bytes).unwrap();
            assert!(f.warnings.is_empty(), "{:?}", f.warnings);
            let note = f.channel("log", "note").unwrap();
            let want: Vec<String> = chunk1.iter().chain(&chunk2).map(|s| s.to_string()).collect();
            assert_eq!(note.data, ChannelData::String(want));
            assert_eq!(note.values_f64(), None);
            assert_eq!(f64_data(&f, "log", "value"), [1.0, 2.0]);
        }
    }

    #[test]
    fn timestamp_channels_and_unix_time() {
        let stamps = [
            (0i64, 0u64),
            (TDMS_EPOCH_TO_UNIX_S, 1 << 63),
            (3_788_905_723, 1_265_713_805_430_620_160),
            (-1, u64::MAX),
        ];
        for toc in [0, w::BIG_ENDIAN] {
            let e = Endian::of(toc);
            let vals: Vec<Value> = stamps.iter().map(|&(s, f)| Value::Time(s, f)).collect();
            let bytes = w::file(&[Segment::new(toc | w::NEW_OBJ_LIST)
                .objects(vec![Object::channel("g", "t").index(Index::of(w::TIMESTAMP, 4))])
                .raw(w::values(e, &vals))]);
            let f = parse(&bytes).unwrap();
            let want: Vec<Timestamp> = stamps
                .iter()
                .map(|&(seconds, fractions)| Timestamp { seconds, fractions })
                .collect();
            assert_eq!(f.channel("g", "t").unwrap().data, ChannelData::Timestamp(want));
        }
        let ns = |seconds, fractions| Timestamp { seconds, fractions }.to_unix_nanos();
        assert_eq!(ns(0, 0), -2_082_844_800_000_000_000);
        assert_eq!(ns(TDMS_EPOCH_TO_UNIX_S, 0), 0);
        assert_eq!(ns(TDMS_EPOCH_TO_UNIX_S, 1 << 63), 500_000_000);
        // Rounded down: 2⁻⁶⁴·(2⁶⁴ − 1) s is 999 999 999.99… ns.
        assert_eq!(ns(TDMS_EPOCH_TO_UNIX_S, u64::MAX), 999_999_999);
        assert_eq!(ns(TDMS_EPOCH_TO_UNIX_S - 1, u64::MAX), -1);
        // 1 265 713 805 430 620 160 · 10⁹ / 2⁶⁴ = 68 614 482.6… ns (the lab sample's start time).
        assert_eq!(
            ns(3_788_905_723, 1_265_713_805_430_620_160),
            1_706_060_923_068_614_482
        );
    }

    #[test]
    fn waveform_times_from_start_offset_and_increment() {
        let f = parse(&small_file(0)).unwrap();
        let heave = f.channel("Basin", "heave").unwrap();
        // wf_start_time = 3 600 000 000 s + 0.5 s after 1904, offset 0.5 s, increment 0.05 s.
        let start = (3_600_000_000i128 - 2_082_844_800) * 1_000_000_000 + 500_000_000;
        let want: Vec<i128> = (0..3).map(|k| start + 500_000_000 + k * 50_000_000).collect();
        assert_eq!(heave.waveform_time_ns().unwrap(), want);
        // Without wf_start_offset the offset is 0; without wf_start_time there is no time.
        let mut c = heave.clone();
        c.properties.remove("wf_start_offset");
        assert_eq!(c.waveform_time_ns().unwrap()[0], start);
        c.properties.remove("wf_start_time");
        assert_eq!(c.waveform_time_ns(), None);
        assert_eq!(f.channel("Basin", "count").unwrap().waveform_time_ns(), None);
    }

    /// Two segments, the second with 3 chunks of channel `a` (2 f64) and `b` (1 i32).
    fn two_segments(last_next_offset: Option<u64>) -> (Vec<u8>, usize) {
        let e = Endian::Little;
        let seg1 = Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "a").index(Index::of(w::F64, 2)),
                Object::channel("g", "b").index(Index::of(w::I32, 1)),
            ])
            .raw([w::f64s(e, &[0.0, 0.5]), w::i32s(e, &[0])].concat());
        let mut raw = Vec::new();
        for k in 1..4 {
            raw.extend(w::f64s(e, &[k as f64, k as f64 + 0.5]));
            raw.extend(w::i32s(e, &[k]));
        }
        let mut seg2 = Segment::new(0).raw(raw);
        seg2.next_offset = last_next_offset;
        let first = seg1.bytes().len();
        (w::file(&[seg1, seg2]), first)
    }

    #[test]
    fn incomplete_final_segment_with_all_ones_offset() {
        let (bytes, first) = two_segments(Some(u64::MAX));
        // All three chunks present.
        let f = parse(&bytes).unwrap();
        assert_eq!(f64_data(&f, "g", "a"), [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5]);
        assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
        let warning = &f.warnings[0];
        assert!(warning.contains(&format!("segment at byte {first}")), "{warning}");
        assert!(warning.contains("recovered 9 values"), "{warning}");
        assert!(
            warning.contains(&format!("stopped at byte {}", bytes.len())),
            "{warning}"
        );
        // Cut inside the third chunk: two whole chunks read.
        let cut = bytes.len() - 5;
        let f = parse(&bytes[..cut]).unwrap();
        assert_eq!(f64_data(&f, "g", "a"), [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]);
        assert_eq!(f.channel("g", "b").unwrap().data, ChannelData::I32(vec![0, 1, 2]));
        let warning = &f.warnings[0];
        assert!(warning.contains("recovered 6 values"), "{warning}");
        assert!(
            warning.contains(&format!("stopped at byte {}", cut - 15)),
            "{warning}"
        );
    }

    #[test]
    fn file_cut_short_mid_chunk() {
        let (bytes, first) = two_segments(None);
        let whole = parse(&bytes).unwrap();
        assert!(whole.warnings.is_empty(), "{:?}", whole.warnings);
        assert_eq!(f64_data(&whole, "g", "a").len(), 8);
        // Cut 3 bytes into the second chunk of the second segment.
        let cut = first + 28 + 20 + 3;
        let f = parse(&bytes[..cut]).unwrap();
        assert_eq!(f64_data(&f, "g", "a"), [0.0, 0.5, 1.0, 1.5]);
        assert_eq!(f.channel("g", "b").unwrap().data, ChannelData::I32(vec![0, 1]));
        let warning = &f.warnings[0];
        assert!(warning.contains(&format!("incomplete final segment at byte {first}")));
        assert!(warning.contains("recovered 3 values"), "{warning}");
        assert!(
            warning.contains(&format!("stopped at byte {}", cut - 3)),
            "{warning}"
        );
        // Cut inside a lead-in or inside the metadata: the segments before are kept.
        for cut in [first + 10, 30] {
            let f = parse(&bytes[..cut]).unwrap();
            assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
            assert!(f.warnings[0].contains("recovered 0 values"), "{:?}", f.warnings);
        }
        assert_eq!(
            f64_data(&parse(&bytes[..first + 10]).unwrap(), "g", "a"),
            [0.0, 0.5]
        );
    }

    #[test]
    fn a_corrupt_lead_in_tag_is_an_error_naming_the_offset() {
        let (mut bytes, first) = two_segments(None);
        bytes[first + 1] = b'X';
        let e = err_text(&bytes);
        assert!(e.contains(&format!("at byte {first}")), "{e}");
        assert!(e.contains("TDSm") && e.contains("TXSm"), "{e}");
        bytes[0] = b'P';
        let e = err_text(&bytes);
        assert!(e.starts_with("test.tdms: TDMS, at byte 0: "), "{e}");
        assert!(err_text(b"PK\x03\x04 not a TDMS file at all").contains("at byte 0"));
        // An empty file is an empty TDMS file.
        assert_eq!(parse(b"").unwrap().groups, []);
    }

    #[test]
    fn refused_data_types_name_the_channel() {
        let one = |o: Object, toc: u32| {
            w::file(&[Segment::new(toc | w::NEW_OBJ_LIST)
                .objects(vec![o])
                .raw(vec![0; 64])])
        };
        let ch = || Object::channel("g", "volts");
        for (bytes, want) in [
            (one(ch().index(Index::Raw(0x6912_0000)), 0), "DAQmx"),
            (one(ch().index(Index::Raw(0x6913_0000)), w::DAQMX), "DAQmx"),
            (one(ch().index(Index::of(w::DAQMX_RAW, 1)), w::DAQMX), "DAQmx"),
            (
                one(ch().index(Index::of(w::EXTENDED, 1)), 0),
                "extended-precision",
            ),
            (one(ch().index(Index::of(w::COMPLEX64, 1)), 0), "complex"),
            (one(ch().index(Index::of(0x55, 1)), 0), "unknown data type 0x55"),
        ] {
            let e = err_text(&bytes);
            assert!(e.contains(want) && e.contains("/'g'/'volts'"), "{e}");
            assert!(e.contains("at byte "), "{e}");
        }
    }

    #[test]
    fn inconsistent_files_are_errors() {
        let e = Endian::Little;
        let seg = |objects, raw| Segment::new(w::NEW_OBJ_LIST).objects(objects).raw(raw);
        // "Same as previous" without a previous index.
        let bytes = w::file(&[seg(vec![Object::channel("g", "a").index(Index::Same)], vec![])]);
        assert!(err_text(&bytes).contains("none came before"));
        // A channel changing type between segments.
        let bytes = w::file(&[
            seg(
                vec![Object::channel("g", "a").index(Index::of(w::F64, 1))],
                w::f64s(e, &[1.0]),
            ),
            seg(
                vec![Object::channel("g", "a").index(Index::of(w::I32, 1))],
                w::i32s(e, &[1]),
            ),
        ]);
        assert!(err_text(&bytes).contains("changes data type from f64 to i32"));
        // An unknown version.
        let mut s = seg(vec![], vec![]);
        s.version = 4711;
        assert!(err_text(&s.bytes()).contains("unknown TDMS version 4711"));
        // String end offsets running backwards.
        let mut raw = w::strings(e, &["ab", "c"]);
        raw[4..8].copy_from_slice(&1u32.to_le_bytes());
        let bytes = w::file(&[seg(
            vec![Object::channel("g", "s").index(Index::strings(&["ab", "c"]))],
            raw,
        )]);
        let msg = err_text(&bytes);
        assert!(msg.contains("string end offset 1 of value 1"), "{msg}");
        // A path that is not /'group'/'channel'.
        let bytes = w::file(&[seg(vec![Object::new("/'a'/'b'/'c'")], vec![])]);
        assert!(err_text(&bytes).contains("is not \"/\""));
        // A raw data offset beyond the segment's end.
        let mut bytes = w::file(&[seg(vec![Object::root()], vec![])]);
        bytes[20..28].copy_from_slice(&1000u64.to_le_bytes());
        assert!(err_text(&bytes).contains("raw data offset 1000"));
        // Interleaved channels with different numbers of values.
        let bytes = w::file(&[Segment::new(w::INTERLEAVED | w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "a").index(Index::of(w::F64, 2)),
                Object::channel("g", "b").index(Index::of(w::F64, 1)),
            ])
            .raw(w::f64s(e, &[1.0, 2.0, 3.0]))]);
        assert!(err_text(&bytes).contains("different numbers of values"));
    }

    #[test]
    fn quoted_names_and_implicit_groups() {
        let bytes = w::file(&[Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("it's", "a/b").index(Index::of(w::BOOL, 3)),
                Object::group("later").prop("x", Value::I32(1)),
                Object::channel("empty", "never written"),
            ])
            .raw(vec![1, 0, 7])]);
        let f = parse(&bytes).unwrap();
        let names: Vec<_> = f.groups.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(names, ["it's", "later", "empty"]);
        let c = f.channel("it's", "a/b").unwrap();
        assert_eq!(c.data, ChannelData::Bool(vec![true, false, true]));
        assert_eq!(
            f.channel("empty", "never written").unwrap().data,
            ChannelData::Empty
        );
        assert_eq!(
            split_object_path("/'a''b'/'c'"),
            Some(vec!["a'b".into(), "c".into()])
        );
        assert_eq!(split_object_path("/'unterminated"), None);
        assert_eq!(split_object_path(""), None);
        assert_eq!(split_object_path("'no slash'"), None);
    }

    #[test]
    fn leftover_raw_bytes_are_a_warning() {
        let bytes = w::file(&[Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![Object::channel("g", "a").index(Index::of(w::F64, 1))])
            .raw([w::f64s(Endian::Little, &[1.0, 2.0]), vec![9, 9, 9]].concat())]);
        let f = parse(&bytes).unwrap();
        assert_eq!(f64_data(&f, "g", "a"), [1.0, 2.0]);
        assert!(f.warnings[0].contains("3 bytes of raw data after its 2 whole chunks"));
    }

    #[test]
    fn absurd_counts_allocate_nothing_absurd() {
        // 2⁶⁰ values a chunk, 16 bytes present: no whole chunk, so nothing is read or reserved.
        let bytes = w::file(&[Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![Object::channel("g", "a").index(Index::of(w::U8, 1 << 60))])
            .raw(vec![0; 16])]);
        let f = parse(&bytes).unwrap();
        assert_eq!(f.channel("g", "a").unwrap().data, ChannelData::U8(vec![]));
        assert!(!f.warnings.is_empty());
        // Values whose byte size overflows u64.
        let bytes = w::file(&[Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "a").index(Index::of(w::F64, u64::MAX / 2))
            ])
            .raw(vec![0; 16])]);
        assert!(err_text(&bytes).contains("do not fit"));
        // An object count of 4 billion in a tiny metadata block.
        let mut bytes = w::file(&[Segment::new(w::NEW_OBJ_LIST).objects(vec![Object::root()])]);
        bytes[28..32].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(err_text(&bytes).contains("object path"));
    }

    /// Every file the tests above build, and the lab samples.
    fn corpus() -> Vec<Vec<u8>> {
        let mut files = vec![
            small_file(0),
            small_file(w::BIG_ENDIAN),
            two_segments(None).0,
            two_segments(Some(u64::MAX)).0,
        ];
        let e = Endian::Big;
        files.push(w::file(&[Segment::new(
            w::INTERLEAVED | w::BIG_ENDIAN | w::NEW_OBJ_LIST,
        )
        .objects(vec![
            Object::channel("g", "t").index(Index::of(w::TIMESTAMP, 2)),
            Object::channel("g", "s").index(Index::of(w::I64, 2)),
        ])
        .raw(w::interleave(
            e,
            &[
                vec![Value::Time(1, 2), Value::Time(3, 4)],
                vec![Value::I64(-5), Value::I64(6)],
            ],
        ))]));
        files.push(w::file(&[Segment::new(w::NEW_OBJ_LIST)
            .objects(vec![
                Object::channel("g", "s").index(Index::strings(&["ab", "", "cde"])),
                Object::channel("g", "n").index(Index::of(w::U32, 1)),
            ])
            .raw(
                [w::strings(Endian::Little, &["ab", "", "cde"]), vec![1, 0, 0, 0]].concat(),
            )]));
        let lab = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/lab/tdms");
        for name in ["raw_timestamps.tdms", "big_endian.tdms"] {
            files.push(std::fs::read(lab.join(name)).unwrap());
        }
        files
    }

    #[test]
    fn truncated_and_flipped_files_never_panic() {
        for file in corpus() {
            let n = file.len();
            // Every cut in the first 2 KiB, then every 97th byte.
            for cut in (0..n.min(2048)).chain((2048..n).step_by(97)) {
                if let Err(e) = parse(&file[..cut]) {
                    assert!(e.to_string().contains("at byte"), "{e}");
                }
            }
            // Every byte of the first 2 KiB flipped in three ways.
            let mut bytes = file.clone();
            for i in 0..n.min(2048) {
                for x in [0xFF, 0x01, 0x80] {
                    bytes[i] ^= x;
                    if let Err(e) = parse(&bytes) {
                        assert!(e.to_string().contains("at byte"), "{e}");
                    }
                    bytes[i] ^= x;
                }
            }
        }
    }
}
