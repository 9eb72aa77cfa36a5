//! The codec of a run's state for checkpoints: what each part of a run
//! (grains, contacts, bodies, arm, samplers, bag) needs to go on to the
//! bit, written as a flat little-endian byte string in named sections.
//!
//! Owns: [`StateWriter`], [`StateReader`] and their errors; floats are
//! stored as their bits, so a value read back is the value written. The
//! file around the bytes (header, version, checksum) is `checkpoint`'s.
//! Must not import anything from the crate but `math`. Also: [`json_diff`],
//! the key-by-key difference of two JSON values that a refused checkpoint
//! (and a stale bed) names.

use crate::math::{Real, Vec3};

/// Why a state could not be read back.
#[derive(Debug, thiserror::Error)]
pub enum StateError {
    #[error("the state ends inside `{what}` (byte {at})")]
    Truncated { what: String, at: usize },
    #[error("expected section `{want}`, found `{got}` (byte {at})")]
    Section {
        want: String,
        got: String,
        at: usize,
    },
    #[error("{0}")]
    Mismatch(String),
}

/// Appends a state.
#[derive(Debug, Default)]
pub struct StateWriter {
    buf: Vec<u8>,
}

impl StateWriter {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn into_bytes(self) -> Vec<u8> {
        self.buf
    }

    /// Start a named section (checked on reading).
    pub fn section(&mut self, name: &str) {
        self.u32(name.len() as u32);
        self.buf.extend_from_slice(name.as_bytes());
    }

    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn bool(&mut self, v: bool) {
        self.u8(v as u8);
    }

    pub fn u32(&mut self, v: u32) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn u64(&mut self, v: u64) {
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn f64(&mut self, v: Real) {
        self.u64(v.to_bits());
    }

    pub fn opt_f64(&mut self, v: Option<Real>) {
        self.bool(v.is_some());
        self.f64(v.unwrap_or(0.0));
    }

    pub fn vec3(&mut self, v: &Vec3) {
        for k in 0..3 {
            self.f64(v[k]);
        }
    }

    pub fn str(&mut self, s: &str) {
        self.bytes(s.as_bytes());
    }

    pub fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.buf.extend_from_slice(b);
    }

    pub fn f64s(&mut self, v: &[Real]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(*x);
        }
    }

    pub fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.u32(*x);
        }
    }

    pub fn u16s(&mut self, v: &[u16]) {
        self.u64(v.len() as u64);
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
    }

    pub fn u8s(&mut self, v: &[u8]) {
        self.bytes(v);
    }

    pub fn vec3s(&mut self, v: &[Vec3]) {
        self.u64(v.len() as u64);
        for x in v {
            self.vec3(x);
        }
    }
}

/// Reads a state back, in the order it was written.
#[derive(Debug)]
pub struct StateReader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> StateReader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        StateReader { buf, at: 0 }
    }

    /// Everything read.
    pub fn at_end(&self) -> bool {
        self.at == self.buf.len()
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], StateError> {
        if self.buf.len() - self.at < n {
            return Err(StateError::Truncated {
                what: what.into(),
                at: self.at,
            });
        }
        let s = &self.buf[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    /// If the next section is `name`, step into it and say so; else read
    /// nothing (a section a newer build adds, absent from older states).
    pub fn optional_section(&mut self, name: &str) -> bool {
        let at = self.at;
        let found = self.section(name).is_ok();
        if !found {
            self.at = at;
        }
        found
    }

    /// The next section must be `name`.
    pub fn section(&mut self, name: &str) -> Result<(), StateError> {
        let at = self.at;
        let n = self.u32()? as usize;
        let got = self.take(n.min(self.buf.len() - self.at), "section name")?;
        if got != name.as_bytes() {
            return Err(StateError::Section {
                want: name.into(),
                got: String::from_utf8_lossy(got).into_owned(),
                at,
            });
        }
        Ok(())
    }

    pub fn u8(&mut self) -> Result<u8, StateError> {
        Ok(self.take(1, "u8")?[0])
    }

    pub fn bool(&mut self) -> Result<bool, StateError> {
        Ok(self.u8()? != 0)
    }

    pub fn u32(&mut self) -> Result<u32, StateError> {
        let b = self.take(4, "u32")?;
        Ok(u32::from_le_bytes(b.try_into().expect("4 bytes")))
    }

    pub fn u64(&mut self) -> Result<u64, StateError> {
        let b = self.take(8, "u64")?;
        Ok(u64::from_le_bytes(b.try_into().expect("8 bytes")))
    }

    pub fn f64(&mut self) -> Result<Real, StateError> {
        Ok(Real::from_bits(self.u64()?))
    }

    pub fn opt_f64(&mut self) -> Result<Option<Real>, StateError> {
        let some = self.bool()?;
        let v = self.f64()?;
        Ok(some.then_some(v))
    }

    pub fn vec3(&mut self) -> Result<Vec3, StateError> {
        Ok(Vec3::new(self.f64()?, self.f64()?, self.f64()?))
    }

    pub fn bytes(&mut self) -> Result<&'a [u8], StateError> {
        let n = self.u64()? as usize;
        self.take(n, "bytes")
    }

    pub fn str(&mut self) -> Result<String, StateError> {
        let b = self.bytes()?;
        String::from_utf8(b.to_vec())
            .map_err(|_| StateError::Mismatch("a name is not UTF-8".into()))
    }

    fn len(&mut self, item: usize, what: &str) -> Result<usize, StateError> {
        let n = self.u64()? as usize;
        if n.checked_mul(item)
            .is_none_or(|b| b > self.buf.len() - self.at)
        {
            return Err(StateError::Truncated {
                what: what.into(),
                at: self.at,
            });
        }
        Ok(n)
    }

    pub fn f64s(&mut self) -> Result<Vec<Real>, StateError> {
        let n = self.len(8, "f64 array")?;
        (0..n).map(|_| self.f64()).collect()
    }

    pub fn u32s(&mut self) -> Result<Vec<u32>, StateError> {
        let n = self.len(4, "u32 array")?;
        (0..n).map(|_| self.u32()).collect()
    }

    pub fn u16s(&mut self) -> Result<Vec<u16>, StateError> {
        let n = self.len(2, "u16 array")?;
        (0..n)
            .map(|_| {
                let b = self.take(2, "u16")?;
                Ok(u16::from_le_bytes(b.try_into().expect("2 bytes")))
            })
            .collect()
    }

    pub fn u8s(&mut self) -> Result<Vec<u8>, StateError> {
        Ok(self.bytes()?.to_vec())
    }

    pub fn vec3s(&mut self) -> Result<Vec<Vec3>, StateError> {
        let n = self.len(24, "vector array")?;
        (0..n).map(|_| self.vec3()).collect()
    }

    /// A length-checked array: `what` has `want` entries in this run.
    pub fn expect_len<T>(v: Vec<T>, want: usize, what: &str) -> Result<Vec<T>, StateError> {
        if v.len() != want {
            return Err(StateError::Mismatch(format!(
                "{what}: {} in the checkpoint, {want} in this run",
                v.len()
            )));
        }
        Ok(v)
    }
}

/// Where two JSON values differ, one "dotted.key old -> new" per leaf.
pub fn json_diff(a: &serde_json::Value, b: &serde_json::Value) -> Vec<String> {
    fn walk(prefix: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
                keys.sort();
                keys.dedup();
                for k in keys {
                    let p = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    let null = serde_json::Value::Null;
                    walk(
                        &p,
                        x.get(k).unwrap_or(&null),
                        y.get(k).unwrap_or(&null),
                        out,
                    );
                }
            }
            _ if a != b => out.push(format!("{prefix} {a} -> {b}")),
            _ => {}
        }
    }
    let mut out = vec![];
    walk("", a, b, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_come_back_to_the_bit() {
        let mut w = StateWriter::new();
        w.section("a");
        w.f64(-0.0);
        w.f64(0.1 + 0.2);
        w.opt_f64(None);
        w.opt_f64(Some(f64::MIN_POSITIVE));
        w.vec3s(&[Vec3::new(1.0, -2.5, 1e-300)]);
        w.u32s(&[7, u32::MAX]);
        w.u16s(&[3]);
        w.str("héad");
        let b = w.into_bytes();
        let mut r = StateReader::new(&b);
        r.section("a").unwrap();
        assert_eq!(r.f64().unwrap().to_bits(), (-0.0f64).to_bits());
        assert_eq!(r.f64().unwrap(), 0.1 + 0.2);
        assert_eq!(r.opt_f64().unwrap(), None);
        assert_eq!(r.opt_f64().unwrap(), Some(f64::MIN_POSITIVE));
        assert_eq!(r.vec3s().unwrap(), vec![Vec3::new(1.0, -2.5, 1e-300)]);
        assert_eq!(r.u32s().unwrap(), vec![7, u32::MAX]);
        assert_eq!(r.u16s().unwrap(), vec![3]);
        assert_eq!(r.str().unwrap(), "héad");
        assert!(r.at_end());
    }

    #[test]
    fn a_wrong_section_or_a_short_state_is_named() {
        let mut w = StateWriter::new();
        w.section("grains");
        w.u64(1 << 40); // a length far beyond the bytes
        let b = w.into_bytes();
        let mut r = StateReader::new(&b);
        let e = r.section("bodies").unwrap_err().to_string();
        assert!(e.contains("`bodies`") && e.contains("`grains`"), "{e}");
        let mut r = StateReader::new(&b);
        r.section("grains").unwrap();
        assert!(r.f64s().unwrap_err().to_string().contains("f64 array"));
    }
}
