//! One field reader for both encodings: every message layout is written once, as a sequence of
//! typed reads, and runs over either the binary body (little-endian, packed) or the ASCII field
//! list (comma separated, enums by name, hex words in hex, strings quoted).

use std::fmt;

/// Why a field could not be read. `field` is the NovAtel field name; `at` is a byte offset inside
/// the message body (binary) or inside the ASCII field list.
#[derive(Clone, Debug, PartialEq)]
pub struct FieldError {
    pub field: &'static str,
    pub at: usize,
    pub what: String,
}

impl fmt::Display for FieldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "field `{}` at body byte {}: {}", self.field, self.at, self.what)
    }
}

pub type FieldResult<T> = Result<T, FieldError>;

/// The typed reads a message layout is made of (NovAtel type names in the comments).
pub trait FieldSrc {
    /// UCHAR, decimal in ASCII.
    fn u8(&mut self, field: &'static str) -> FieldResult<u8>;
    /// UCHAR printed as hex in ASCII (status bytes, signal masks).
    fn hex_u8(&mut self, field: &'static str) -> FieldResult<u8>;
    /// USHORT.
    fn u16(&mut self, field: &'static str) -> FieldResult<u16>;
    /// ULONG.
    fn u32(&mut self, field: &'static str) -> FieldResult<u32>;
    /// ULONG printed as hex in ASCII (status words).
    fn hex_u32(&mut self, field: &'static str) -> FieldResult<u32>;
    /// LONG.
    fn i32(&mut self, field: &'static str) -> FieldResult<i32>;
    /// FLOAT.
    fn f32(&mut self, field: &'static str) -> FieldResult<f32>;
    /// DOUBLE.
    fn f64(&mut self, field: &'static str) -> FieldResult<f64>;
    /// BOOL: 4 bytes in binary, TRUE/FALSE in ASCII.
    fn boolean(&mut self, field: &'static str) -> FieldResult<bool>;
    /// ENUM: 4 bytes in binary, the name in ASCII (`parse` maps name or number to the value).
    fn enum_u32(&mut self, field: &'static str, parse: fn(&str) -> Option<u32>) -> FieldResult<u32>;
    /// ENUM stored in one byte (RAWIMUSX IMU type): a UCHAR in binary, the name in ASCII.
    fn enum_u8(&mut self, field: &'static str, parse: fn(&str) -> Option<u32>) -> FieldResult<u8>;
    /// CHAR[n]: NUL-padded in binary, quoted in ASCII.
    fn chars(&mut self, field: &'static str, n: usize) -> FieldResult<String>;
    /// Bytes (binary) or fields (ASCII) left unread.
    fn remaining(&self) -> usize;
    fn position(&self) -> usize;
}

/// Binary body reader.
pub struct BinSrc<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> BinSrc<'a> {
    pub fn new(b: &'a [u8]) -> Self {
        BinSrc { b, pos: 0 }
    }
    #[inline]
    fn take<const N: usize>(&mut self, field: &'static str) -> FieldResult<[u8; N]> {
        if self.pos + N > self.b.len() {
            return Err(FieldError {
                field,
                at: self.pos,
                what: format!(
                    "body ends after {} bytes, field needs {} more",
                    self.b.len(),
                    self.pos + N - self.b.len()
                ),
            });
        }
        let mut out = [0u8; N];
        out.copy_from_slice(&self.b[self.pos..self.pos + N]);
        self.pos += N;
        Ok(out)
    }
}

impl FieldSrc for BinSrc<'_> {
    fn u8(&mut self, f: &'static str) -> FieldResult<u8> {
        Ok(self.take::<1>(f)?[0])
    }
    fn hex_u8(&mut self, f: &'static str) -> FieldResult<u8> {
        self.u8(f)
    }
    fn u16(&mut self, f: &'static str) -> FieldResult<u16> {
        Ok(u16::from_le_bytes(self.take(f)?))
    }
    fn u32(&mut self, f: &'static str) -> FieldResult<u32> {
        Ok(u32::from_le_bytes(self.take(f)?))
    }
    fn hex_u32(&mut self, f: &'static str) -> FieldResult<u32> {
        self.u32(f)
    }
    fn i32(&mut self, f: &'static str) -> FieldResult<i32> {
        Ok(i32::from_le_bytes(self.take(f)?))
    }
    fn f32(&mut self, f: &'static str) -> FieldResult<f32> {
        Ok(f32::from_le_bytes(self.take(f)?))
    }
    fn f64(&mut self, f: &'static str) -> FieldResult<f64> {
        Ok(f64::from_le_bytes(self.take(f)?))
    }
    fn boolean(&mut self, f: &'static str) -> FieldResult<bool> {
        Ok(self.u32(f)? != 0)
    }
    fn enum_u32(&mut self, f: &'static str, _parse: fn(&str) -> Option<u32>) -> FieldResult<u32> {
        self.u32(f)
    }
    fn enum_u8(&mut self, f: &'static str, _parse: fn(&str) -> Option<u32>) -> FieldResult<u8> {
        self.u8(f)
    }
    fn chars(&mut self, field: &'static str, n: usize) -> FieldResult<String> {
        if self.pos + n > self.b.len() {
            return Err(FieldError { field, at: self.pos, what: format!("body too short for CHAR[{n}]") });
        }
        let raw = &self.b[self.pos..self.pos + n];
        self.pos += n;
        let end = raw.iter().position(|&c| c == 0).unwrap_or(n);
        Ok(String::from_utf8_lossy(&raw[..end]).into_owned())
    }
    fn remaining(&self) -> usize {
        self.b.len() - self.pos
    }
    fn position(&self) -> usize {
        self.pos
    }
}

/// ASCII field-list reader (the text between `;` and `*`).
pub struct AsciiSrc<'a> {
    s: &'a [u8],
    pos: usize,
}

impl<'a> AsciiSrc<'a> {
    pub fn new(s: &'a [u8]) -> Self {
        AsciiSrc { s, pos: 0 }
    }

    fn token(&mut self, field: &'static str) -> FieldResult<(&'a str, usize)> {
        let start = self.pos;
        if start > self.s.len() {
            return Err(FieldError { field, at: self.s.len(), what: "field list ended before this field".into() });
        }
        let mut i = start;
        let mut in_quotes = false;
        while i < self.s.len() {
            let c = self.s[i];
            if c == b'"' {
                in_quotes = !in_quotes;
            } else if c == b',' && !in_quotes {
                break;
            }
            i += 1;
        }
        let tok = &self.s[start..i];
        self.pos = i + 1; // past the comma (or past the end: the next read fails)
        let tok =
            std::str::from_utf8(tok).map_err(|_| FieldError { field, at: start, what: "not ASCII text".into() })?;
        Ok((tok, start))
    }

    fn parse<T: std::str::FromStr>(&mut self, field: &'static str, what: &str) -> FieldResult<T> {
        let (t, at) = self.token(field)?;
        t.trim().parse::<T>().map_err(|_| FieldError { field, at, what: format!("`{t}` is not a valid {what}") })
    }

    fn hex(&mut self, field: &'static str, max: u32) -> FieldResult<u32> {
        let (t, at) = self.token(field)?;
        match u32::from_str_radix(t.trim(), 16) {
            Ok(v) if v <= max => Ok(v),
            _ => Err(FieldError { field, at, what: format!("`{t}` is not a hex value <= {max:#x}") }),
        }
    }
}

impl FieldSrc for AsciiSrc<'_> {
    fn u8(&mut self, f: &'static str) -> FieldResult<u8> {
        self.parse(f, "UCHAR")
    }
    fn hex_u8(&mut self, f: &'static str) -> FieldResult<u8> {
        Ok(self.hex(f, 0xFF)? as u8)
    }
    fn u16(&mut self, f: &'static str) -> FieldResult<u16> {
        self.parse(f, "USHORT")
    }
    fn u32(&mut self, f: &'static str) -> FieldResult<u32> {
        self.parse(f, "ULONG")
    }
    fn hex_u32(&mut self, f: &'static str) -> FieldResult<u32> {
        self.hex(f, u32::MAX)
    }
    fn i32(&mut self, f: &'static str) -> FieldResult<i32> {
        self.parse(f, "LONG")
    }
    fn f32(&mut self, f: &'static str) -> FieldResult<f32> {
        self.parse(f, "FLOAT")
    }
    fn f64(&mut self, f: &'static str) -> FieldResult<f64> {
        self.parse(f, "DOUBLE")
    }
    fn boolean(&mut self, field: &'static str) -> FieldResult<bool> {
        let (t, at) = self.token(field)?;
        match t.trim() {
            "TRUE" | "1" => Ok(true),
            "FALSE" | "0" => Ok(false),
            _ => Err(FieldError { field, at, what: format!("`{t}` is not TRUE or FALSE") }),
        }
    }
    fn enum_u32(&mut self, field: &'static str, parse: fn(&str) -> Option<u32>) -> FieldResult<u32> {
        let (t, at) = self.token(field)?;
        parse(t.trim()).ok_or_else(|| FieldError { field, at, what: format!("`{t}` is not a known value") })
    }
    fn enum_u8(&mut self, field: &'static str, parse: fn(&str) -> Option<u32>) -> FieldResult<u8> {
        let at = self.pos;
        let v = self.enum_u32(field, parse)?;
        u8::try_from(v).map_err(|_| FieldError { field, at, what: format!("value {v} does not fit a UCHAR") })
    }
    fn chars(&mut self, field: &'static str, n: usize) -> FieldResult<String> {
        let (t, at) = self.token(field)?;
        let t = t.trim();
        let inner = t.strip_prefix('"').and_then(|x| x.strip_suffix('"')).unwrap_or(t);
        if inner.len() > n {
            return Err(FieldError { field, at, what: format!("`{t}` is longer than CHAR[{n}]") });
        }
        Ok(inner.to_string())
    }
    fn remaining(&self) -> usize {
        if self.pos > self.s.len() {
            0
        } else {
            1 + self.s[self.pos..].iter().filter(|&&c| c == b',').count()
        }
    }
    fn position(&self) -> usize {
        self.pos
    }
}
