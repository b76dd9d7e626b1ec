//! The composer's last step: every loop of the composed kernel that counts to one of the task
//! shape's small constants (the learners, the inputs, the bodies, …) written out, a block per
//! trip.
//!
//! Why: through lavapipe's SPIR-V path Mesa leaves such loops rolled when their bodies are
//! long, and the arrays they index (each learner's rule base, fired rules and rates; a state's
//! inputs and memberships; the bodies) then live in memory, read and written lane by lane.
//! Territory 1v2 on lavapipe: the learner loops written out ran 1.3 × as fast (1.8 × through
//! GL), the input and body loops then another 2–4 × (1.4 × through GL); docs/performance.md.
//! WGSL has no unroll attribute; a GPU's compiler unrolls a loop of a constant few trips anyway.
//!
//! A loop is written out when it has the one form the shaders use,
//! `for (var i = S; i < BOUND; i += 1u) {` (or `<=`), with `S` a `u32` literal, `BOUND` one of
//! the constants handed in, and no `break` or `continue` in its body. Its copies are nested
//! blocks with the variable replaced by the trip's literal, so a `let` in the body stays local
//! to its trip. Loops inside a body are written out too.

/// `source` with each loop bounded by a constant of `bounds` (name, value) written out.
pub(super) fn unroll_counted_loops(source: &str, bounds: &[(&str, usize)]) -> String {
    let mut out = String::with_capacity(source.len() * 2);
    let mut rest = source;
    while let Some((at, header)) = next_loop(rest, bounds) {
        let body_start = at + header.len;
        let Some(body_len) = block_length(&rest[body_start..]) else {
            break;
        };
        let body = &rest[body_start..body_start + body_len];
        // Inner loops count to constants, not to this loop's variable: written out once.
        let inner = unroll_counted_loops(body, bounds);
        out.push_str(&rest[..at]);
        if has_word(body, "break") || has_word(body, "continue") {
            out.push_str(&rest[at..body_start]);
            out.push_str(&inner);
            out.push('}');
        } else {
            for trip in header.trips {
                out.push('{');
                out.push_str(&replace_word(&inner, header.variable, &format!("{trip}u")));
                out.push('}');
            }
        }
        rest = &rest[body_start + body_len + 1..];
    }
    out.push_str(rest);
    out
}

/// A loop header `for (var i = S; i < BOUND; i += 1u) {` as parsed: its variable, its trips and
/// its length in bytes.
struct CountedLoop<'s> {
    variable: &'s str,
    trips: std::ops::Range<usize>,
    len: usize,
}

/// The offset and header of the first loop in `text` that counts to one of `bounds` (one in a
/// `//` comment is not a loop).
fn next_loop<'s>(text: &'s str, bounds: &[(&str, usize)]) -> Option<(usize, CountedLoop<'s>)> {
    text.match_indices("for (var ").find_map(|(at, _)| {
        let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
        if text[line_start..at].contains("//") {
            return None;
        }
        counted_loop(&text[at..], bounds).map(|header| (at, header))
    })
}

fn counted_loop<'s>(text: &'s str, bounds: &[(&str, usize)]) -> Option<CountedLoop<'s>> {
    let close = text.find(") {")?;
    let inside = text[..close].strip_prefix("for (var ")?;
    let [init, test, step] = <[&str; 3]>::try_from(inside.split("; ").collect::<Vec<_>>()).ok()?;
    let (variable, start) = init.split_once(" = ")?;
    let start: usize = start.strip_suffix('u')?.parse().ok()?;
    let (name, inclusive, bound) = if let Some((name, bound)) = test.split_once(" <= ") {
        (name, true, bound)
    } else {
        let (name, bound) = test.split_once(" < ")?;
        (name, false, bound)
    };
    let &(_, value) = bounds.iter().find(|(constant, _)| *constant == bound)?;
    if name != variable || step != format!("{variable} += 1u") {
        return None;
    }
    let end = if inclusive { value + 1 } else { value };
    Some(CountedLoop {
        variable,
        trips: start..end.max(start),
        len: close + ") {".len(),
    })
}

/// Bytes of WGSL `text` before the `}` that closes a block opened just before it (braces in
/// `//` comments do not count); `None` if it never closes.
fn block_length(text: &str) -> Option<usize> {
    let bytes = text.as_bytes();
    let (mut depth, mut i) = (1usize, 0);
    while i < bytes.len() {
        match bytes[i] {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                i += text[i..].find('\n').unwrap_or(text.len() - i);
            }
            b'{' => depth += 1,
            b'}' => {
                depth -= 1;
                if depth == 0 {
                    return Some(i);
                }
            }
            _ => {}
        }
        i += 1;
    }
    None
}

fn is_identifier_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// The byte offsets of `word` in `text` as a whole identifier.
fn word_offsets<'t>(text: &'t str, word: &'t str) -> impl Iterator<Item = usize> + 't {
    let bytes = text.as_bytes();
    text.match_indices(word).map(|(i, _)| i).filter(move |&i| {
        let before = i.checked_sub(1).map(|j| bytes[j]);
        let after = bytes.get(i + word.len()).copied();
        !before.is_some_and(is_identifier_byte) && !after.is_some_and(is_identifier_byte)
    })
}

fn has_word(text: &str, word: &str) -> bool {
    word_offsets(text, word).next().is_some()
}

fn replace_word(text: &str, word: &str, with: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut last = 0;
    for i in word_offsets(text, word) {
        out.push_str(&text[last..i]);
        out.push_str(with);
        last = i + word.len();
    }
    out.push_str(&text[last..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOUNDS: [(&str, usize); 2] = [("LEARNERS", 2), ("INPUTS", 2)];

    #[test]
    fn loops_to_a_shape_constant_are_written_out_once_per_trip() {
        let source = "fn f() {
    for (var l = 0u; l < LEARNERS; l += 1u) {
        // a comment's } does not close the loop
        if x[l] > 0.0 { y[l] = lane(l, len); }
    }
}";
        let once = |k: &str| {
            format!(
                "{{
        // a comment's }} does not close the loop
        if x[{k}] > 0.0 {{ y[{k}] = lane({k}, len); }}
    }}"
            )
        };
        assert_eq!(
            unroll_counted_loops(source, &BOUNDS),
            format!("fn f() {{\n    {}{}\n}}", once("0u"), once("1u"))
        );
    }

    #[test]
    fn a_loop_in_a_comment_is_not_a_loop() {
        let source = "// as in `for (var l = 0u; l < LEARNERS; l += 1u) {`
for (var l = 0u; l < LEARNERS; l += 1u) { f(l); }";
        assert_eq!(
            unroll_counted_loops(source, &BOUNDS),
            "// as in `for (var l = 0u; l < LEARNERS; l += 1u) {`\n{ f(0u); }{ f(1u); }"
        );
    }

    #[test]
    fn nested_inclusive_and_offset_loops_are_written_out() {
        let source = "for (var l = 0u; l < LEARNERS; l += 1u) { for (var k = 1u; k <= INPUTS; k += 1u) { s += w[l][k]; } }";
        assert_eq!(
            unroll_counted_loops(source, &BOUNDS),
            "{ { s += w[0u][1u]; }{ s += w[0u][2u]; } }{ { s += w[1u][1u]; }{ s += w[1u][2u]; } }"
        );
        let from_one = "for (var g = 1u; g < LEARNERS; g += 1u) { f(g); }";
        assert_eq!(unroll_counted_loops(from_one, &BOUNDS), "{ f(1u); }");
    }

    #[test]
    fn other_loops_stay_with_their_inner_loops_written_out() {
        // A `break` (here the inner loop's) keeps the outer loop; a bound that is not a shape
        // constant, or another step, keeps the loop.
        let with_break = "for (var l = 0u; l < LEARNERS; l += 1u) { for (var i = 0u; i < INPUTS; i += 1u) { g(i); } if x[l] { break; } }";
        assert_eq!(
            unroll_counted_loops(with_break, &BOUNDS),
            "for (var l = 0u; l < LEARNERS; l += 1u) { { g(0u); }{ g(1u); } if x[l] { break; } }"
        );
        for kept in [
            "for (var k = 0u; k < FIRED_RULES; k += 1u) { f(k); }",
            "for (var k = 0u; k < INPUTS; k += 2u) { f(k); }",
            "for (var k = 0u; j < INPUTS; k += 1u) { f(k); }",
        ] {
            assert_eq!(unroll_counted_loops(kept, &BOUNDS), kept);
        }
    }
}
