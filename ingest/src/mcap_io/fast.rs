//! A fast reader of `peristalsis.MarkerFrame` messages in the shape our writer (and most
//! writers) produce: the four keys, marker objects with `name`, `x`, `y`, strings without
//! escapes. It returns `None` for anything else so the caller can fall back to serde_json;
//! numbers are parsed by `str::parse`, correctly rounded like serde_json's
//! `float_roundtrip`, so both paths give the same doubles.

use std::borrow::Cow;

use super::schemas::{MarkerFrameMsg, MarkerMsg, Stamp};

struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn ws(&mut self) {
        while let Some(b' ' | b'\n' | b'\r' | b'\t') = self.bytes.get(self.at) {
            self.at += 1;
        }
    }

    fn eat(&mut self, byte: u8) -> Option<()> {
        self.ws();
        (self.bytes.get(self.at) == Some(&byte)).then(|| self.at += 1)
    }

    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.bytes.get(self.at).copied()
    }

    fn string(&mut self) -> Option<&'a str> {
        self.eat(b'"')?;
        let start = self.at;
        loop {
            match self.bytes.get(self.at)? {
                b'"' => break,
                b'\\' => return None,
                c if *c < 0x20 => return None,
                _ => self.at += 1,
            }
        }
        let text = std::str::from_utf8(self.bytes.get(start..self.at)?).ok()?;
        self.at += 1;
        Some(text)
    }

    /// An object key as raw bytes (keys are compared with ASCII names, so no UTF-8
    /// check is needed; a key with an escape declines the fast path).
    fn key(&mut self) -> Option<&'a [u8]> {
        self.eat(b'"')?;
        let start = self.at;
        loop {
            match self.bytes.get(self.at)? {
                b'"' => break,
                b'\\' => return None,
                _ => self.at += 1,
            }
        }
        let key = self.bytes.get(start..self.at)?;
        self.at += 1;
        self.eat(b':')?;
        Some(key)
    }

    fn integer(&mut self) -> Option<u64> {
        self.ws();
        let start = self.at;
        let mut value: u64 = 0;
        while let Some(d @ b'0'..=b'9') = self.bytes.get(self.at) {
            value = value.checked_mul(10)?.checked_add(u64::from(d - b'0'))?;
            self.at += 1;
        }
        (self.at > start && !matches!(self.bytes.get(self.at), Some(b'.' | b'e' | b'E')))
            .then_some(value)
    }

    fn number_or_null(&mut self) -> Option<Option<f64>> {
        self.ws();
        if self.bytes.get(self.at..self.at + 4) == Some(b"null") {
            self.at += 4;
            return Some(None);
        }
        let start = self.at;
        while let Some(b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') = self.bytes.get(self.at) {
            self.at += 1;
        }
        let raw = self.bytes.get(start..self.at)?;
        if let Some(v) = simple_decimal(raw) {
            return Some(Some(v));
        }
        let text = std::str::from_utf8(raw).ok()?;
        // JSON has no leading `+`, `.5` or `5.`; leave those to serde_json's errors.
        let first = *text.as_bytes().first()?;
        if first == b'+' || first == b'.' || text.ends_with('.') {
            return None;
        }
        text.parse::<f64>().ok().filter(|v| v.is_finite()).map(Some)
    }
}

/// `-?digits(.digits)?` with at most 15 significant digits, converted exactly: the digits
/// form an integer below 2^53 and 10^k (k <= 22) is exact, so one IEEE division gives the
/// correctly rounded value (Clinger's fast path), the same double `str::parse` returns.
fn simple_decimal(raw: &[u8]) -> Option<f64> {
    const POW10: [f64; 23] = [
        1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
        1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
    ];
    let (negative, digits) = match raw.split_first()? {
        (b'-', rest) => (true, rest),
        _ => (false, raw),
    };
    let mut mantissa: u64 = 0;
    let mut significant = 0usize;
    let mut decimals = 0usize;
    let mut seen_point = false;
    let mut any = false;
    for (i, &b) in digits.iter().enumerate() {
        match b {
            b'0'..=b'9' => {
                any = true;
                // A leading zero before more digits is not JSON; let the parser judge.
                if i == 0 && b == b'0' && digits.get(1).is_some_and(u8::is_ascii_digit) {
                    return None;
                }
                mantissa = mantissa * 10 + u64::from(b - b'0');
                if mantissa != 0 {
                    significant += 1;
                }
                if seen_point {
                    decimals += 1;
                }
                if significant > 15 {
                    return None;
                }
            }
            b'.' if !seen_point && any => seen_point = true,
            _ => return None,
        }
    }
    if !any || (seen_point && decimals == 0) {
        return None;
    }
    let value = mantissa as f64 / *POW10.get(decimals)?;
    Some(if negative { -value } else { value })
}

/// The message, or `None` when it is not in the canonical shape (serde_json then reads it).
pub(super) fn marker_frame(bytes: &[u8]) -> Option<MarkerFrameMsg<'_>> {
    let mut c = Cursor { bytes, at: 0 };
    c.eat(b'{')?;
    let (mut stamp, mut frame, mut unit, mut markers) = (None, None, None, None);
    loop {
        match c.key()? {
            b"timestamp" => stamp = Some(timestamp(&mut c)?),
            b"frame" if frame.is_none() => {
                frame = Some(u32::try_from(c.integer()?).ok()?);
            }
            b"unit" if unit.is_none() => {
                unit = Some(c.string()?);
            }
            b"markers" if markers.is_none() => markers = Some(marker_list(&mut c)?),
            _ => return None,
        }
        if c.eat(b',').is_none() {
            break;
        }
    }
    c.eat(b'}')?;
    c.ws();
    if c.at != bytes.len() {
        return None;
    }
    Some(MarkerFrameMsg {
        timestamp: stamp?,
        frame: frame?,
        unit: Cow::Borrowed(unit?),
        markers: markers?,
    })
}

/// The `timestamp` object: `sec` and `nsec`, each once, in either order.
#[inline]
fn timestamp(c: &mut Cursor<'_>) -> Option<Stamp> {
    c.eat(b'{')?;
    let (mut sec, mut nsec) = (None, None);
    loop {
        match c.key()? {
            b"sec" if sec.is_none() => sec = Some(c.integer()?),
            b"nsec" if nsec.is_none() => nsec = Some(c.integer()?),
            _ => return None,
        }
        if c.eat(b',').is_none() {
            break;
        }
    }
    c.eat(b'}')?;
    Some(Stamp {
        sec: sec?,
        nsec: nsec?,
    })
}

/// The `markers` array (possibly empty).
#[inline]
fn marker_list<'a>(c: &mut Cursor<'a>) -> Option<Vec<MarkerMsg<'a>>> {
    c.eat(b'[')?;
    let mut list = Vec::with_capacity(16);
    if c.peek()? == b']' {
        c.at += 1;
    } else {
        loop {
            list.push(marker(c)?);
            if c.eat(b',').is_none() {
                break;
            }
        }
        c.eat(b']')?;
    }
    Some(list)
}

/// One marker object: `name`, `x`, `y`, each once, in any order.
#[inline]
fn marker<'a>(c: &mut Cursor<'a>) -> Option<MarkerMsg<'a>> {
    c.eat(b'{')?;
    let (mut name, mut x, mut y) = (None, None, None);
    loop {
        match c.key()? {
            b"name" if name.is_none() => name = Some(c.string()?),
            b"x" if x.is_none() => x = Some(c.number_or_null()?),
            b"y" if y.is_none() => y = Some(c.number_or_null()?),
            _ => return None,
        }
        if c.eat(b',').is_none() {
            break;
        }
    }
    c.eat(b'}')?;
    Some(MarkerMsg {
        name: Cow::Borrowed(name?),
        x: x?,
        y: y?,
    })
}
