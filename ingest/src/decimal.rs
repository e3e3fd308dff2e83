//! The fast path of number parsing of the text readers (WINanalyze and the trackers).
//!
//! Tracker numbers are short decimals (`0.575`, `6.417E-2`, `1149.668`). For those
//! the exact double needs no big-number arithmetic: with at most 15 significant digits the
//! digits form an integer below 2^53, and 10^k for k <= 22 is exact, so one IEEE division or
//! multiplication gives the correctly rounded value (Clinger's fast path), the same double
//! `str::parse` returns. Everything else is left to `str::parse`.

/// Exact powers of ten as doubles.
const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// `-?digits(<point>digits)?([eE][+-]?digits)?` with at most 15 significant digits, as the
/// correctly rounded double; `None` for anything else (the caller falls back to
/// `str::parse`). `point` is the decimal separator (`b'.'`, or `b','` for a decimal comma).
#[inline]
pub(crate) fn fast_decimal(raw: &[u8], point: u8) -> Option<f64> {
    let (negative, rest) = match raw.split_first()? {
        (b'-', rest) => (true, rest),
        _ => (false, raw),
    };
    let mut mantissa: u64 = 0;
    let mut significant = 0usize;
    let mut decimals = 0i32;
    let mut seen_point = false;
    // Digits since the start or since the point: both parts need one.
    let mut digits = 0usize;
    let mut exponent = 0i32;
    let mut bytes = rest.iter();
    while let Some(&b) = bytes.next() {
        let d = b.wrapping_sub(b'0');
        if d < 10 {
            digits += 1;
            mantissa = mantissa * 10 + u64::from(d);
            if mantissa != 0 {
                significant += 1;
                if significant > 15 {
                    return None;
                }
            }
            decimals += i32::from(seen_point);
        } else if b == point && !seen_point && digits > 0 {
            seen_point = true;
            digits = 0;
        } else if (b == b'e' || b == b'E') && digits > 0 {
            exponent = exponent_of(bytes.as_slice())?;
            break;
        } else {
            return None;
        }
    }
    if digits == 0 {
        // No digit at all, or none after the point (`5.`).
        return None;
    }
    let scale = exponent - decimals;
    let value = if scale >= 0 {
        mantissa as f64 * *POW10.get(usize::try_from(scale).ok()?)?
    } else {
        mantissa as f64 / *POW10.get(usize::try_from(-scale).ok()?)?
    };
    Some(if negative { -value } else { value })
}

/// Parses `s` as f64 after replacing decimal commas by points, without heap allocation
/// for ordinary lengths. With `reject_point`, a `.` in `s` makes it invalid (decimal-comma
/// files have no points).
#[inline]
pub(crate) fn parse_comma_number(s: &[u8], reject_point: bool) -> Option<f64> {
    if let Some(v) = fast_decimal(s, b',') {
        return Some(v);
    }
    let mut buf = [0u8; 64];
    let mut point = false;
    let mut convert = |c: u8| {
        point |= c == b'.';
        if c == b',' { b'.' } else { c }
    };
    let value = if let Some(dst) = buf.get_mut(..s.len()) {
        for (d, &c) in dst.iter_mut().zip(s) {
            *d = convert(c);
        }
        std::str::from_utf8(dst).ok()?.parse().ok()?
    } else {
        let owned: Vec<u8> = s.iter().map(|&c| convert(c)).collect();
        String::from_utf8(owned).ok()?.parse().ok()?
    };
    (!(reject_point && point)).then_some(value)
}

/// The exponent after `e`: `[+-]?digits`, at most three digits.
#[inline]
fn exponent_of(tail: &[u8]) -> Option<i32> {
    let (sign, digits) = match tail.split_first()? {
        (b'-', d) => (-1, d),
        (b'+', d) => (1, d),
        _ => (1, tail),
    };
    if digits.is_empty() || digits.len() > 3 {
        return None;
    }
    let mut exponent = 0i32;
    for &b in digits {
        let d = b.wrapping_sub(b'0');
        if d >= 10 {
            return None;
        }
        exponent = exponent * 10 + i32::from(d);
    }
    Some(sign * exponent)
}

/// Parses a number with a decimal point: the fast path, else `str::parse`.
#[inline]
pub(crate) fn parse_point_number(s: &str) -> Option<f64> {
    fast_decimal(s.as_bytes(), b'.').or_else(|| s.parse().ok())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    // Guards the exactness claim on the shapes the readers meet: the fast path returns
    // exactly what `str::parse` returns, or declines.
    #[test]
    fn agrees_with_str_parse() {
        for text in [
            "0",
            "-0",
            "0.575",
            "6.417E-2",
            "6.417e-2",
            "1149.668",
            "-231.666",
            "1e22",
            "1E+3",
            "0.000000E0",
            "123456789012345",
            "0.0001",
            "-0.0",
        ] {
            let fast = fast_decimal(text.as_bytes(), b'.').expect(text);
            let std: f64 = text.parse().expect(text);
            assert_eq!(fast.to_bits(), std.to_bits(), "{text}");
        }
        assert_eq!(fast_decimal(b"6,417E-2", b','), Some(0.06417));
        for declined in [
            "",
            "-",
            ".5",
            "5.",
            "1e",
            "1e+",
            "1.2.3",
            "nan",
            "1234567890123456",
            "1e999",
            "+1",
        ] {
            assert_eq!(fast_decimal(declined.as_bytes(), b'.'), None, "{declined}");
        }
    }

    proptest! {
        // Guards the fast path against any decimal of up to 15 digits and any exponent.
        #[test]
        fn random_decimals_agree(
            int in 0u64..10_000_000,
            frac in 0u64..100_000_000,
            frac_digits in 0usize..9,
            exp in -30i32..30,
            with_exp in any::<bool>(),
            negative in any::<bool>(),
        ) {
            let mut text = format!("{}{int}", if negative { "-" } else { "" });
            if frac_digits > 0 {
                let f = format!("{frac:08}");
                text.push('.');
                text.push_str(&f[..frac_digits]);
            }
            if with_exp {
                text.push_str(&format!("E{exp}"));
            }
            if let Some(fast) = fast_decimal(text.as_bytes(), b'.') {
                let std: f64 = text.parse().expect("valid");
                prop_assert_eq!(fast.to_bits(), std.to_bits(), "{}", text);
            }
        }
    }
}
