//! A TDMS writer for tests: builds segments byte by byte as NI's "TDMS File Format Internal
//! Structure" lays them out, and can also build the broken ones (wrong tag, all-ones
//! next-segment offset, odd raw data indexes) that the reader must cope with.
//!
//! Used by the reader's unit tests (`src/convert/tdms.rs`) and by `tests/convert_tdms.rs`.
#![allow(dead_code)]

// ToC mask bits.
pub const META: u32 = 1 << 1;
pub const NEW_OBJ_LIST: u32 = 1 << 2;
pub const RAW: u32 = 1 << 3;
pub const INTERLEAVED: u32 = 1 << 5;
pub const BIG_ENDIAN: u32 = 1 << 6;
pub const DAQMX: u32 = 1 << 7;

// Data type codes.
pub const I8: u32 = 0x01;
pub const I16: u32 = 0x02;
pub const I32: u32 = 0x03;
pub const I64: u32 = 0x04;
pub const U8: u32 = 0x05;
pub const U16: u32 = 0x06;
pub const U32: u32 = 0x07;
pub const U64: u32 = 0x08;
pub const F32: u32 = 0x09;
pub const F64: u32 = 0x0A;
pub const EXTENDED: u32 = 0x0B;
pub const STRING: u32 = 0x20;
pub const BOOL: u32 = 0x21;
pub const TIMESTAMP: u32 = 0x44;
pub const COMPLEX64: u32 = 0x08_000C;
pub const DAQMX_RAW: u32 = 0xFFFF_FFFF;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Endian {
    Little,
    Big,
}

impl Endian {
    pub fn of(toc: u32) -> Endian {
        if toc & BIG_ENDIAN != 0 {
            Endian::Big
        } else {
            Endian::Little
        }
    }
    fn put(self, out: &mut Vec<u8>, le: &[u8]) {
        match self {
            Endian::Little => out.extend_from_slice(le),
            Endian::Big => out.extend(le.iter().rev()),
        }
    }
    pub fn u32(self, out: &mut Vec<u8>, v: u32) {
        self.put(out, &v.to_le_bytes())
    }
    pub fn u64(self, out: &mut Vec<u8>, v: u64) {
        self.put(out, &v.to_le_bytes())
    }
}

/// A typed value, for properties and raw data.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    I8(i8),
    I16(i16),
    I32(i32),
    I64(i64),
    U8(u8),
    U16(u16),
    U32(u32),
    U64(u64),
    F32(f32),
    F64(f64),
    Str(String),
    Bool(bool),
    /// Seconds since 1904-01-01 UTC, fractions of 2⁻⁶⁴ s.
    Time(i64, u64),
}

impl Value {
    pub fn type_code(&self) -> u32 {
        match self {
            Value::I8(_) => I8,
            Value::I16(_) => I16,
            Value::I32(_) => I32,
            Value::I64(_) => I64,
            Value::U8(_) => U8,
            Value::U16(_) => U16,
            Value::U32(_) => U32,
            Value::U64(_) => U64,
            Value::F32(_) => F32,
            Value::F64(_) => F64,
            Value::Str(_) => STRING,
            Value::Bool(_) => BOOL,
            Value::Time(..) => TIMESTAMP,
        }
    }

    /// The value's bytes; a string as `u32` length then UTF-8 (the property form).
    pub fn encode(&self, e: Endian, out: &mut Vec<u8>) {
        match self {
            Value::I8(v) => out.push(*v as u8),
            Value::I16(v) => e.put(out, &v.to_le_bytes()),
            Value::I32(v) => e.put(out, &v.to_le_bytes()),
            Value::I64(v) => e.put(out, &v.to_le_bytes()),
            Value::U8(v) => out.push(*v),
            Value::U16(v) => e.put(out, &v.to_le_bytes()),
            Value::U32(v) => e.put(out, &v.to_le_bytes()),
            Value::U64(v) => e.put(out, &v.to_le_bytes()),
            Value::F32(v) => e.put(out, &v.to_le_bytes()),
            Value::F64(v) => e.put(out, &v.to_le_bytes()),
            Value::Str(s) => {
                e.u32(out, s.len() as u32);
                out.extend_from_slice(s.as_bytes());
            }
            Value::Bool(v) => out.push(*v as u8),
            // Little-endian: u64 fractions then i64 seconds; big-endian the whole 128 bits reversed.
            Value::Time(s, f) => match e {
                Endian::Little => {
                    e.u64(out, *f);
                    e.u64(out, *s as u64);
                }
                Endian::Big => {
                    e.u64(out, *s as u64);
                    e.u64(out, *f);
                }
            },
        }
    }
}

/// An object's raw data index in a segment's metadata.
#[derive(Debug, Clone, PartialEq)]
pub enum Index {
    /// 0xFFFFFFFF: no raw data in this segment.
    None,
    /// 0x00000000: the same as in the previous segment.
    Same,
    /// A full index (length 20, or 28 with the total size for strings).
    New {
        type_code: u32,
        values: u64,
        total: Option<u64>,
    },
    /// Only this `u32`, for the DAQmx markers and other odd values.
    Raw(u32),
}

impl Index {
    /// A full index for `values` fixed-size values of `type_code`.
    pub fn of(type_code: u32, values: u64) -> Index {
        Index::New {
            type_code,
            values,
            total: None,
        }
    }

    /// A full index for one chunk of these strings.
    pub fn strings(values: &[&str]) -> Index {
        Index::New {
            type_code: STRING,
            values: values.len() as u64,
            total: Some(strings(Endian::Little, values).len() as u64),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    pub path: String,
    pub index: Index,
    pub properties: Vec<(String, Value)>,
}

impl Object {
    pub fn new(path: &str) -> Object {
        Object {
            path: path.into(),
            index: Index::None,
            properties: Vec::new(),
        }
    }
    pub fn root() -> Object {
        Object::new("/")
    }
    pub fn group(name: &str) -> Object {
        Object::new(&format!("/'{}'", name.replace('\'', "''")))
    }
    pub fn channel(group: &str, name: &str) -> Object {
        Object::new(&format!(
            "/'{}'/'{}'",
            group.replace('\'', "''"),
            name.replace('\'', "''")
        ))
    }
    pub fn index(mut self, index: Index) -> Object {
        self.index = index;
        self
    }
    pub fn prop(mut self, name: &str, value: Value) -> Object {
        self.properties.push((name.into(), value));
        self
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    pub toc: u32,
    pub version: u32,
    pub objects: Vec<Object>,
    pub raw: Vec<u8>,
    /// Replaces the next-segment offset (e.g. all ones for an incomplete segment).
    pub next_offset: Option<u64>,
    /// Writes the lead-in after the ToC mask little-endian even in a big-endian segment
    /// (LabVIEW writes it in the segment's byte order).
    pub lead_in_little: bool,
}

impl Segment {
    /// A segment with these ToC bits (`META` is added when objects are given with `objects`).
    pub fn new(toc: u32) -> Segment {
        Segment {
            toc,
            version: 4713,
            objects: Vec::new(),
            raw: Vec::new(),
            next_offset: None,
            lead_in_little: false,
        }
    }
    pub fn objects(mut self, objects: Vec<Object>) -> Segment {
        self.toc |= META;
        self.objects = objects;
        self
    }
    pub fn raw(mut self, raw: Vec<u8>) -> Segment {
        self.toc |= RAW;
        self.raw = raw;
        self
    }
    pub fn endian(&self) -> Endian {
        Endian::of(self.toc)
    }

    pub fn metadata(&self) -> Vec<u8> {
        let e = self.endian();
        let mut m = Vec::new();
        if self.toc & META == 0 {
            return m;
        }
        e.u32(&mut m, self.objects.len() as u32);
        for o in &self.objects {
            Value::Str(o.path.clone()).encode(e, &mut m);
            match &o.index {
                Index::None => e.u32(&mut m, 0xFFFF_FFFF),
                Index::Same => e.u32(&mut m, 0),
                Index::Raw(v) => e.u32(&mut m, *v),
                Index::New {
                    type_code,
                    values,
                    total,
                } => {
                    e.u32(&mut m, if total.is_some() { 28 } else { 20 });
                    e.u32(&mut m, *type_code);
                    e.u32(&mut m, 1);
                    e.u64(&mut m, *values);
                    if let Some(t) = total {
                        e.u64(&mut m, *t);
                    }
                }
            }
            e.u32(&mut m, o.properties.len() as u32);
            for (name, v) in &o.properties {
                Value::Str(name.clone()).encode(e, &mut m);
                e.u32(&mut m, v.type_code());
                v.encode(e, &mut m);
            }
        }
        m
    }

    pub fn bytes(&self) -> Vec<u8> {
        let meta = self.metadata();
        let lead = if self.lead_in_little {
            Endian::Little
        } else {
            self.endian()
        };
        let mut out = b"TDSm".to_vec();
        out.extend_from_slice(&self.toc.to_le_bytes());
        lead.u32(&mut out, self.version);
        let next = (meta.len() + self.raw.len()) as u64;
        lead.u64(&mut out, self.next_offset.unwrap_or(next));
        lead.u64(&mut out, meta.len() as u64);
        out.extend(meta);
        out.extend_from_slice(&self.raw);
        out
    }
}

/// The file of these segments.
pub fn file(segments: &[Segment]) -> Vec<u8> {
    segments.iter().flat_map(Segment::bytes).collect()
}

/// Fixed-size values as raw data.
pub fn values(e: Endian, values: &[Value]) -> Vec<u8> {
    let mut out = Vec::new();
    for v in values {
        v.encode(e, &mut out);
    }
    out
}

pub fn f64s(e: Endian, v: &[f64]) -> Vec<u8> {
    values(e, &v.iter().map(|&x| Value::F64(x)).collect::<Vec<_>>())
}

pub fn i32s(e: Endian, v: &[i32]) -> Vec<u8> {
    values(e, &v.iter().map(|&x| Value::I32(x)).collect::<Vec<_>>())
}

/// A string channel's raw data: `u32` end offsets, then the characters.
pub fn strings(e: Endian, v: &[&str]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut end = 0u32;
    for s in v {
        end += s.len() as u32;
        e.u32(&mut out, end);
    }
    for s in v {
        out.extend_from_slice(s.as_bytes());
    }
    out
}

/// Interleaved raw data: the first value of every column, then the second, …
pub fn interleave(e: Endian, columns: &[Vec<Value>]) -> Vec<u8> {
    let mut out = Vec::new();
    let rows = columns.iter().map(Vec::len).min().unwrap_or(0);
    for r in 0..rows {
        for c in columns {
            c[r].encode(e, &mut out);
        }
    }
    out
}
