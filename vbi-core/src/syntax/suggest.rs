//! "Did you mean …?" suggestions for misspelt names.

/// Names longer than this are never compared (keeps pathological input fast).
const MAX_NAME_LEN: usize = 64;

/// The largest edit distance at which a name is still suggested.
const MAX_DISTANCE: usize = 2;

/// Levenshtein distance between `a` and `b`, counted in characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let substitute = prev[j] + usize::from(ca != cb);
            cur[j + 1] = substitute.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

/// The candidate closest to `name` by edit distance (the first one wins a tie), if one is within
/// distance 2 and differs in fewer characters than `name` has, or differs only in letter case.
pub fn closest<'a>(name: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let len = name.chars().count();
    if len > MAX_NAME_LEN {
        return None;
    }
    candidates
        .into_iter()
        .filter(|c| *c != name && c.chars().count().abs_diff(len) <= MAX_DISTANCE)
        .map(|c| {
            let d = if c.eq_ignore_ascii_case(name) {
                0
            } else {
                edit_distance(name, c)
            };
            (d, c)
        })
        .filter(|(d, _)| *d <= MAX_DISTANCE && *d < len)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

/// `" (did you mean 'x'?)"` for the closest candidate, or an empty string.
pub(crate) fn did_you_mean<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> String {
    closest(name, candidates)
        .map(|c| format!(" (did you mean '{c}'?)"))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("omega", "omegaa"), 1);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("abc", ""), 3);
    }

    #[test]
    fn closest_prefers_smaller_distance_then_first() {
        assert_eq!(
            closest("omegaa", ["Omega", "omega_d", "omega"]),
            Some("omega")
        );
        assert_eq!(closest("xy", ["xa", "xb"]), Some("xa"));
        assert_eq!(closest("zeta", ["omega", "L"]), None);
        assert_eq!(closest("q", ["j", "qq"]), None);
        assert_eq!(closest("x", ["j", "X"]), Some("X"));
        assert_eq!(closest("tau", ["t"]), Some("t"));
        assert_eq!(did_you_mean("lett", ["let"]), " (did you mean 'let'?)");
        assert_eq!(did_you_mean("q", std::iter::empty()), "");
    }
}
