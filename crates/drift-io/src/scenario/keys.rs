//! Where a key is in a TOML text, by its full dotted path (`sensors.imu.rate`,
//! `ground.changes.0.at`), and which key a byte offset of the text belongs to: the lines that
//! errors name, found the same way whether a table is written as `[a.b]`, as dotted keys or
//! inline, so that tables sharing key names (`mocap` and `imu`, the two PIDs) are told apart.

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// A parsed TOML text with the spans of its keys and values.
pub(crate) struct Keys<'a> {
    text: &'a str,
    root: Option<Spanned<DeTable<'a>>>,
}

impl<'a> Keys<'a> {
    /// Parses `text`; a text that does not parse locates nothing.
    pub(crate) fn new(text: &'a str) -> Self {
        Self {
            text,
            root: DeTable::parse(text).ok(),
        }
    }

    /// The 1-based line where the dotted `path` is written (its key; an array element's
    /// value); for a key the text does not hold, the line of its innermost ancestor that it
    /// does; `None` if not even the first part is written.
    pub(crate) fn line(&self, path: &str) -> Option<usize> {
        let mut table = Some(self.root.as_ref()?.get_ref());
        let mut array: Option<&[Spanned<DeValue<'a>>]> = None;
        let mut found = None;
        for part in path.split('.') {
            let next = match (table, array) {
                (Some(t), _) => t
                    .iter()
                    .find(|(k, _)| k.get_ref().as_ref() == part)
                    .map(|(k, v)| (k.span().start, v)),
                (None, Some(a)) => part
                    .parse::<usize>()
                    .ok()
                    .and_then(|i| a.get(i))
                    .map(|v| (v.span().start, v)),
                (None, None) => None,
            };
            let Some((start, value)) = next else { break };
            found = Some(start);
            table = value.get_ref().as_table();
            array = value.get_ref().as_array().map(|a| &a[..]);
        }
        found.map(|offset| line_of(self.text, offset))
    }

    /// The dotted path of the innermost key whose key or value spans byte `offset`.
    pub(crate) fn path_at(&self, offset: usize) -> Option<String> {
        let root = self.root.as_ref()?;
        let mut best: Option<Vec<String>> = None;
        let mut path = Vec::new();
        visit_table(root.get_ref(), offset, &mut path, &mut best);
        best.map(|p| p.join("."))
    }
}

fn contains(span: &std::ops::Range<usize>, offset: usize) -> bool {
    span.start <= offset && offset < span.end.max(span.start + 1)
}

fn visit_table(
    table: &DeTable<'_>,
    offset: usize,
    path: &mut Vec<String>,
    best: &mut Option<Vec<String>>,
) {
    for (key, value) in table {
        path.push(key.get_ref().to_string());
        visit(value, contains(&key.span(), offset), offset, path, best);
        path.pop();
    }
}

fn visit(
    value: &Spanned<DeValue<'_>>,
    key_hit: bool,
    offset: usize,
    path: &mut Vec<String>,
    best: &mut Option<Vec<String>>,
) {
    if (key_hit || contains(&value.span(), offset))
        && best.as_ref().is_none_or(|b| b.len() < path.len())
    {
        *best = Some(path.clone());
    }
    match value.get_ref() {
        DeValue::Table(t) => visit_table(t, offset, path, best),
        DeValue::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                path.push(i.to_string());
                visit(v, false, offset, path, best);
                path.pop();
            }
        }
        _ => {}
    }
}

/// Deserialises `value` as a `T`; an error names the dotted path of the key it is about,
/// when it is about one. `toml::Value` carries no spans, so the value goes through its text.
pub(crate) fn from_value<T: serde::de::DeserializeOwned>(
    value: &toml::Value,
) -> Result<T, (Option<String>, String)> {
    let text = toml::to_string(value).map_err(|e| (None, e.to_string()))?;
    toml::from_str(&text).map_err(|e: toml::de::Error| {
        let key = e
            .span()
            .and_then(|span| Keys::new(&text).path_at(span.start));
        (key, e.message().trim().to_owned())
    })
}

/// The 1-based line of byte offset `offset` in `text`.
pub(crate) fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())]
        .bytes()
        .filter(|b| *b == b'\n')
        .count()
        + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tables that share key names, in every form TOML writes a table.
    const TEXT: &str = r#"seed = 1
[sensors]
kind = "realistic"
mocap = { rate = 120.0, latency = 0.01 }
imu = { rate = -5.0 }
[controller.overrides.sideslip.pid]
derivative_filter = 0.1
[controller.overrides.curvature]
pid = { derivative_filter = 2.0 }
[[ground.changes]]
at = 1.0
[[ground.changes]]
at = 2.0
[vehicle]
params.tire.d = 0.3
"#;

    fn offset_of(needle: &str) -> usize {
        TEXT.find(needle).unwrap()
    }

    #[test]
    fn keys_are_found_by_their_full_path() {
        let keys = Keys::new(TEXT);
        for (path, line) in [
            ("seed", 1),
            ("sensors.mocap.rate", 4),
            ("sensors.imu.rate", 5),
            ("controller.overrides.sideslip.pid.derivative_filter", 7),
            ("controller.overrides.curvature.pid.derivative_filter", 9),
            ("ground.changes.0.at", 11),
            ("ground.changes.1.at", 13),
            ("vehicle.params.tire.d", 15),
            // Not written: the innermost ancestor that is.
            ("sensors.imu.noise", 5),
            ("controller.overrides.curvature.pid.kp", 9),
            ("ground.changes.5.at", 10),
        ] {
            assert_eq!(keys.line(path), Some(line), "{path}");
        }
        assert_eq!(keys.line("task.radius"), None);
        assert_eq!(Keys::new("a = ").line("a"), None);
    }

    #[test]
    fn an_offset_names_the_innermost_key() {
        let keys = Keys::new(TEXT);
        for (needle, path) in [
            ("-5.0", "sensors.imu.rate"),
            ("120.0", "sensors.mocap.rate"),
            (
                "2.0 }",
                "controller.overrides.curvature.pid.derivative_filter",
            ),
            (
                "0.1\n",
                "controller.overrides.sideslip.pid.derivative_filter",
            ),
            ("2.0\n[vehicle]", "ground.changes.1.at"),
            ("d = 0.3", "vehicle.params.tire.d"),
        ] {
            assert_eq!(
                keys.path_at(offset_of(needle)).as_deref(),
                Some(path),
                "{needle}"
            );
        }
    }
}
