//! A float as Rust's `Display` writes it (`0`, `-0`, `0.5`, `0.0000001`, `1e21` in full), at the
//! speed of `ryu`: a trace's bytes stay what `{}` wrote, and its rows cost the recorder less.
//!
//! Both give the shortest digits that parse back to the same bits, the nearest such when there
//! are several; the layout differs (`ryu` switches to an exponent, `Display` never does), so
//! `ryu`'s digits are laid out here as `Display` lays them. They also differ on an exact tie
//! between two nearest (`1 + 2⁻¹⁷` is exactly `1.00000762939453125`: `ryu` keeps the even `…312`,
//! `Display` the `…313` above), so a value that could be a tie is left to `Display` itself.

use std::io::Write;

/// Whether `v`'s exact decimal expansion is short enough for its shortest digits to be a tie
/// between two: a tie drops one final `5`, and the shortest take at most 17 digits, so the
/// exact expansion has at most 18. With `v = m 2^e`, `m` odd, that is `m 5^(−e) < 10¹⁸` for
/// `e < 0`; an integer below 2⁵³ is written exactly and cannot tie.
fn may_tie(v: f64) -> bool {
    let bits = v.to_bits();
    let biased = ((bits >> 52) & 0x7ff) as i32;
    let fraction = bits & ((1 << 52) - 1);
    let (significand, exponent) = match biased {
        0 => (fraction, -1074),
        _ => (fraction | 1 << 52, biased - 1075),
    };
    if significand == 0 {
        return false;
    }
    let zeros = significand.trailing_zeros();
    let (m, e) = (significand >> zeros, exponent + zeros as i32);
    if e >= 0 {
        return v.abs() >= 9_007_199_254_740_992.0;
    }
    // 5²⁷ alone exceeds 10¹⁸.
    -e <= 26 && u128::from(m) * 5u128.pow(e.unsigned_abs()) < 10u128.pow(18)
}

/// Appends `v`'s `Display` text to `out`.
pub fn push(out: &mut Vec<u8>, v: f64) {
    if !v.is_finite() || may_tie(v) {
        write!(out, "{v}").expect("writing to a Vec");
        return;
    }
    let mut buffer = ryu::Buffer::new();
    let text = buffer.format_finite(v).as_bytes();
    let (negative, text) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    let (mantissa, exponent) = match text.iter().position(|&b| b == b'e') {
        Some(at) => (&text[..at], parse_exponent(&text[at + 1..])),
        None => (text, 0),
    };
    // The digits without the point, and where the point goes: `value = 0.d₁d₂… × 10^point`.
    let whole = mantissa
        .iter()
        .position(|&b| b == b'.')
        .unwrap_or(mantissa.len());
    let mut point = whole as i32 + exponent;
    let mut digits = [0u8; 24];
    let mut len = 0;
    for &d in mantissa.iter().filter(|&&b| b != b'.') {
        if len == 0 && d == b'0' {
            // A leading zero moves the point, it is not a digit.
            point -= 1;
            continue;
        }
        digits[len] = d;
        len += 1;
    }
    while len > 0 && digits[len - 1] == b'0' {
        len -= 1;
    }
    let digits = &digits[..len];
    if negative {
        out.push(b'-');
    }
    if digits.is_empty() {
        out.push(b'0');
    } else if point <= 0 {
        out.extend_from_slice(b"0.");
        out.resize(out.len() + point.unsigned_abs() as usize, b'0');
        out.extend_from_slice(digits);
    } else if point as usize >= len {
        out.extend_from_slice(digits);
        out.resize(out.len() + point as usize - len, b'0');
    } else {
        let (int, frac) = digits.split_at(point as usize);
        out.extend_from_slice(int);
        out.push(b'.');
        out.extend_from_slice(frac);
    }
}

/// `ryu`'s exponent: an optional `-` and decimal digits.
fn parse_exponent(text: &[u8]) -> i32 {
    let (sign, digits) = match text.split_first() {
        Some((b'-', rest)) => (-1, rest),
        _ => (1, text),
    };
    sign * digits.iter().fold(0, |e, &d| 10 * e + i32::from(d - b'0'))
}

#[cfg(test)]
mod tests {
    use super::push;
    use proptest::prelude::*;

    fn text(v: f64) -> String {
        let mut s = Vec::new();
        push(&mut s, v);
        String::from_utf8(s).expect("ASCII")
    }

    #[test]
    fn the_edges_are_written_as_display_writes_them() {
        let edges = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.5,
            1e-7,
            1e16,
            1e21,
            1e22,
            123.456,
            0.001,
            f64::MIN_POSITIVE,
            5e-324,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            0.1 + 0.2,
            1.0 / 3.0,
            // Ties between two nearest shortest digit strings.
            1.0 + 2f64.powi(-17),
            1_909_098_164_281_008.0 + 0.25,
            -(3.0 + 2f64.powi(-20)),
        ];
        for v in edges {
            assert_eq!(text(v), format!("{v}"), "{v:e}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]
        #[test]
        fn any_bit_pattern_is_written_as_display_writes_it(bits in any::<u64>()) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(text(v), format!("{v}"));
        }

        #[test]
        fn a_trace_sized_value_is_written_as_display_writes_it(v in -1e4f64..1e4) {
            prop_assert_eq!(text(v), format!("{v}"));
        }
    }
}
