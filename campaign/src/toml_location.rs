//! Where in a TOML text a field is: the parser's own spans, followed along
//! the field's dotted path (`variants[1].allocation`,
//! `dispersions.mass_scale`, `faults.which.sets[2]`), so an error names the
//! line and column of the key that is wrong — not the first line that
//! happens to contain the same text.

use std::fmt;

use toml_edit::{ImDocument, Item, Table, Value};

/// A position in a text, both 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    /// Line, 1-based.
    pub line: usize,
    /// Column in characters, 1-based.
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}, column {}", self.line, self.column)
    }
}

/// The location of byte `offset` in `text`.
pub fn location_of(text: &str, offset: usize) -> Location {
    let before = &text[..offset.min(text.len())];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Location {
        line: before.matches('\n').count() + 1,
        column: before[line_start..].chars().count() + 1,
    }
}

/// One step of a field path: a key, then any number of indices.
fn steps(field: &str) -> Vec<(String, Vec<usize>)> {
    field
        .split('.')
        .filter(|s| !s.is_empty())
        .map(|segment| {
            let mut parts = segment.split('[');
            let key = parts.next().unwrap_or("").trim().to_string();
            let indices = parts
                .filter_map(|p| p.trim_end_matches(']').trim().parse().ok())
                .collect();
            (key, indices)
        })
        .collect()
}

/// Where `field` is set in `text`: the key of its deepest part that the text
/// holds (the whole path when the text sets it). None when the text is not
/// TOML or does not set even the first key.
pub fn locate(text: &str, field: &str) -> Option<Location> {
    let doc = ImDocument::parse(text).ok()?;
    let mut current: Node<'_> = Node::Item(doc.as_item());
    let mut best: Option<usize> = None;
    for (key, indices) in steps(field) {
        let Some((span, next)) = current.child(&key) else {
            break;
        };
        best = span.or(best);
        current = next;
        for i in indices {
            let Some((span, next)) = current.index(i) else {
                return best.map(|o| location_of(text, o));
            };
            best = span.or(best);
            current = next;
        }
    }
    best.map(|o| location_of(text, o))
}

/// A node of the parsed document: an item, a table of an array of tables, or a value.
#[derive(Clone, Copy)]
enum Node<'a> {
    Item(&'a Item),
    Table(&'a Table),
    Value(&'a Value),
}

impl<'a> Node<'a> {
    /// The child under `key`, with the start of its key's span.
    fn child(self, key: &str) -> Option<(Option<usize>, Node<'a>)> {
        let found = match self {
            Node::Item(Item::Table(t)) | Node::Table(t) => t.get_key_value(key),
            Node::Item(Item::Value(v)) | Node::Value(v) => v.as_inline_table()?.get_key_value(key),
            _ => None,
        };
        let (k, item) = found?;
        Some((k.span().map(|s| s.start), Node::Item(item)))
    }

    /// Element `i` of an array or an array of tables, with the start of its span.
    fn index(self, i: usize) -> Option<(Option<usize>, Node<'a>)> {
        match self {
            Node::Item(Item::ArrayOfTables(a)) => {
                let t = a.get(i)?;
                Some((t.span().map(|s| s.start), Node::Table(t)))
            }
            Node::Item(Item::Value(v)) | Node::Value(v) => {
                let e = v.as_array()?.get(i)?;
                Some((e.span().map(|s| s.start), Node::Value(e)))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same key text appears earlier, in an inline scenario table and in
    /// a variant: the span walk finds the one the path names.
    const SPEC: &str = r#"name = "t"
seed = 1
runs = 10

[scenario]
name = "inline"
uncertainty = { mass_scale = 1.0 }

[[variants]]
name = "a"
safety_filter = true

[[variants]]
name = ""
safety_filter = false

[dispersions]
mass_scale = { dist = "uniform", low = 1.2, high = 0.8 }

[faults]
onset_s = { dist = "fixed", value = 60.0 }
which = { sets = [[1, 2], [3, 3]] }
"#;

    #[test]
    fn the_path_not_the_first_matching_text_decides_the_line() {
        let at = |f| locate(SPEC, f).map(|l| (l.line, l.column));
        // `mass_scale` first appears on line 7 (inside the scenario); the
        // dispersion is on line 18, key at column 1.
        assert_eq!(at("dispersions.mass_scale"), Some((18, 1)));
        assert_eq!(at("scenario.uncertainty.mass_scale"), Some((7, 17)));
        // `name` is on lines 1, 6, 10 and 14; variants[1].name is line 14.
        assert_eq!(at("variants[1].name"), Some((14, 1)));
        assert_eq!(at("name"), Some((1, 1)));
        // Into an inline array: the second set starts at column 27 of line 22.
        assert_eq!(at("faults.which.sets[1]"), Some((22, 27)));
        // A path the text sets only in part points at its deepest key.
        assert_eq!(at("dispersions.ixx_scale"), Some((17, 2)));
        assert_eq!(at("success.barrier_tolerance"), None);
        assert_eq!(locate("not toml = = =", "name"), None);
    }

    #[test]
    fn columns_count_characters_not_bytes() {
        assert_eq!(
            location_of("a = \"αβ\"\nb = 1", 11),
            Location { line: 2, column: 1 }
        );
        // The closing quote: 9 bytes but 7 characters in.
        assert_eq!(
            location_of("a = \"αβ\"\nb = 1", 9),
            Location { line: 1, column: 8 }
        );
        assert_eq!(location_of("αβγ", 4), Location { line: 1, column: 3 });
    }
}
