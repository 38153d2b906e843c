//! Numbers in messages: short enough to read, exact enough to find the value typed.

/// A number with at most six significant digits, scientific outside 1e-3..1e6: `5e-324` prints
/// as `4.94066e-324`, not as 324 decimals, `33.90838351161765` as `33.9084`, `20.0` as `20`.
///
/// ```
/// use canalid_data::fmt::short;
/// assert_eq!(short(5e-324), "4.94066e-324");
/// assert_eq!(short(0.0012000000000000001), "0.0012");
/// assert_eq!(short(20.0), "20");
/// ```
pub fn short(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e6).contains(&a) {
        let decimals = (5 - a.log10().floor() as i64).max(0) as usize;
        let s = format!("{x:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{x:.5e}");
        match s.split_once('e') {
            Some((m, e)) if m.contains('.') => {
                format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
            }
            _ => s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::short;

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(short(5e-324), "4.94066e-324");
        assert_eq!(short(1e308), "1e308");
        assert_eq!(short(33.90838351161765), "33.9084");
        assert_eq!(short(0.0012000000000000001), "0.0012");
        assert_eq!(short(20.0), "20");
        assert_eq!(short(-0.5), "-0.5");
        assert_eq!(short(123456.7), "123457");
        assert_eq!(short(f64::NAN), "NaN");
        assert_eq!(short(-2.5e-7), "-2.5e-7");
    }
}
