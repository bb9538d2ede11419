//! "Did you mean …?": the valid name nearest a mistyped one, for error messages.

/// Edits (insert, delete, substitute, swap two neighbours) that turn `a` into `b`, ignoring case.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    // Three rows of the optimal-string-alignment table: two back (for swaps), last, this.
    let mut before: Vec<usize> = vec![0; b.len() + 1];
    let mut last: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut row = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            row[j] = (last[j] + 1).min(row[j - 1] + 1).min(last[j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                row[j] = row[j].min(before[j - 2] + 1);
            }
        }
        before = std::mem::replace(&mut last, row);
    }
    last[b.len()]
}

/// The candidate nearest `typed`, when it is near enough to be what was meant: at most a third of
/// the longer name's letters differ (at least one edit allowed), or one name starts with the other.
pub fn nearest<'a>(typed: &str, candidates: &[&'a str]) -> Option<&'a str> {
    let typed_lower = typed.to_lowercase();
    candidates
        .iter()
        .map(|&c| (edit_distance(typed, c), c))
        .filter(|&(d, c)| {
            let longer = typed.chars().count().max(c.chars().count());
            let prefix = typed_lower.len() >= 3
                && (c.to_lowercase().starts_with(&typed_lower)
                    || typed_lower.starts_with(&c.to_lowercase()));
            d > 0 && (d <= (longer / 3).max(1) || prefix)
        })
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

/// " (did you mean `view`?)" or nothing.
pub fn did_you_mean(typed: &str, candidates: &[&str]) -> String {
    nearest(typed, candidates)
        .map(|c| format!(" (did you mean `{c}`?)"))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_count_each_kind_of_edit_once() {
        assert_eq!(edit_distance("view", "view"), 0);
        assert_eq!(edit_distance("vew", "view"), 1); // insert
        assert_eq!(edit_distance("viiew", "view"), 1); // delete
        assert_eq!(edit_distance("vuew", "view"), 1); // substitute
        assert_eq!(edit_distance("veiw", "view"), 1); // swap
        assert_eq!(edit_distance("HOUSE", "house"), 0);
        assert_eq!(edit_distance("", "abc"), 3);
    }

    #[test]
    fn the_nearest_name_is_offered_only_when_it_is_near() {
        let commands = ["view", "render", "bench", "sweep", "inspect", "tree"];
        assert_eq!(nearest("vew", &commands), Some("view"));
        assert_eq!(nearest("rendr", &commands), Some("render"));
        assert_eq!(nearest("insp", &commands), Some("inspect"));
        assert_eq!(
            nearest("view", &commands),
            None,
            "a valid name needs no hint"
        );
        assert_eq!(nearest("zzzzzz", &commands), None);
        let scenes = ["terrain", "forest", "dense-forest", "temple", "house"];
        assert_eq!(nearest("tempel", &scenes), Some("temple"));
        assert_eq!(nearest("dense_forest", &scenes), Some("dense-forest"));
        assert_eq!(did_you_mean("hous", &scenes), " (did you mean `house`?)");
        assert_eq!(did_you_mean("no_such_scene", &scenes), "");
    }
}
