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

/// Longest text typed by a user that a message repeats whole.
pub const ECHO_LIMIT: usize = 80;

/// Typed text as a message repeats it: whole up to [`ECHO_LIMIT`] characters, else its start and
/// its size (`xxxx… (50,000,088 bytes)`), so a pasted file in a value does not flood stderr.
pub fn echo(typed: &str) -> std::borrow::Cow<'_, str> {
    match typed.char_indices().nth(ECHO_LIMIT) {
        None => typed.into(),
        Some((end, _)) => {
            format!("{}… ({} bytes)", &typed[..end], grouped(typed.len() as u64)).into()
        }
    }
}

/// `message` with each long `typed` text in it as [`echo`] repeats it.
pub fn echo_within(message: &str, typed: &[&str]) -> String {
    typed
        .iter()
        .filter(|t| t.chars().nth(ECHO_LIMIT).is_some())
        .fold(message.to_string(), |m, t| m.replace(t, &echo(t)))
}

/// `message` with each long quoted text in it (`"…"`, `` `…` ``: a value serde repeats) as
/// [`echo`] repeats it.
pub fn echo_quoted(message: &str) -> String {
    let mut out = String::with_capacity(message.len().min(1024));
    let mut rest = message;
    while let Some(open) = rest.find(['"', '`']) {
        let quote = &rest[open..=open];
        out += &rest[..=open];
        rest = &rest[open + 1..];
        let Some(close) = rest.find(quote) else { break };
        out += &echo(&rest[..close]);
        out += quote;
        rest = &rest[close + 1..];
    }
    out + rest
}

/// `1 chunk`, `3 chunks`, `1,024 trials`, `5 batches`, `2 submission series`.
pub fn counted(n: usize, noun: &str) -> String {
    let plural = if n == 1 || noun.ends_with("series") {
        ""
    } else if ["s", "x", "ch", "sh"].iter().any(|end| noun.ends_with(end)) {
        "es"
    } else {
        "s"
    };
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
        assert_eq!(counted(1, "lane"), "1 lane");
        assert_eq!(counted(5, "batch"), "5 batches");
        assert_eq!(counted(2, "submission series"), "2 submission series");
        assert_eq!(
            echo(&"x".repeat(81)),
            format!("{}… (81 bytes)", "x".repeat(80))
        );
        assert_eq!(echo_quoted("a `short` \"value\""), "a `short` \"value\"");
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
