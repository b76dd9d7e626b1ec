//! Numbers in words a reader takes in at a glance: counts with thousands separators and their
//! noun, byte sizes in binary units.

/// `5681802` → `5,681,802`.
pub fn grouped(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::with_capacity(digits.len() + digits.len() / 3);
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// `1 chunk`, `3 chunks`, `1,024 trials`.
pub fn counted(n: usize, noun: &str) -> String {
    let plural = if n == 1 { "" } else { "s" };
    format!("{} {noun}{plural}", grouped(n as u64))
}

/// A rate or count with an SI prefix and `decimals` decimals: `5403.9` → `5.4 k`, `1.2e7` →
/// `12.0 M`; below 1,000 without decimals.
pub fn si(x: f64, decimals: usize) -> String {
    match x {
        x if x >= 1e9 => format!("{:.decimals$} G", x / 1e9),
        x if x >= 1e6 => format!("{:.decimals$} M", x / 1e6),
        x if x >= 1e3 => format!("{:.decimals$} k", x / 1e3),
        x => format!("{x:.0}"),
    }
}

/// Four significant digits (trailing zeros dropped), without an exponent for the magnitudes a
/// report holds.
pub fn number(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let decimals = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
    let text = format!("{x:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// `3920` → `3.8 KiB`; below 1 KiB in bytes.
pub fn bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    if n < 1024 {
        return format!("{n} B");
    }
    let mut value = n as f64 / 1024.0;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    let decimals = if value < 10.0 { 1 } else { 0 };
    format!("{value:.decimals$} {}", UNITS[unit])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_words() {
        assert_eq!(grouped(5_681_802), "5,681,802");
        assert_eq!(grouped(999), "999");
        assert_eq!(grouped(1000), "1,000");
        assert_eq!(counted(1, "chunk"), "1 chunk");
        assert_eq!(counted(1024, "trial"), "1,024 trials");
        assert_eq!(bytes(3920), "3.8 KiB");
        assert_eq!(bytes(512), "512 B");
        assert_eq!(bytes(9 << 20), "9.0 MiB");
        assert_eq!(bytes(150 << 20), "150 MiB");
        assert_eq!(number(-5.0), "-5");
        assert_eq!(number(1.234_56), "1.235");
        assert_eq!(number(-0.000_123_4), "-0.000123");
        assert_eq!(number(40.0), "40");
        assert_eq!(number(100.0), "100");
    }
}
