//! Reading and editing `crack run --json`'s one-line summaries: flat JSON objects of
//! numbers, booleans and strings. xtask keeps its dependencies to serde and toml, so
//! this is the little it needs rather than a JSON library.

/// The raw text of the value under `key` (a string keeps its quotes and escapes).
pub(crate) fn json_value<'a>(json: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!("\"{key}\":");
    let start = json.find(&pat)? + pat.len();
    let rest = &json[start..];
    let len = if let Some(inner) = rest.strip_prefix('"') {
        let mut escaped = false;
        1 + inner.char_indices().find_map(|(i, c)| match c {
            '\\' if !escaped => {
                escaped = true;
                None
            }
            '"' if !escaped => Some(i + 1),
            _ => {
                escaped = false;
                None
            }
        })?
    } else {
        rest.find([',', '}']).unwrap_or(rest.len())
    };
    Some(&rest[..len])
}

/// The number under `key`, NaN when absent or not a number.
pub(crate) fn json_num(json: &str, key: &str) -> f64 {
    json_value(json, key)
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or(f64::NAN)
}

/// The string under `key` (escapes kept as written), empty when absent or not a string.
pub(crate) fn json_text(json: &str, key: &str) -> String {
    json_value(json, key)
        .and_then(|v| v.strip_prefix('"')?.strip_suffix('"'))
        .unwrap_or_default()
        .to_string()
}

/// `json` with the value under `key` replaced by `value` (raw JSON text), or the pair
/// appended when absent.
pub(crate) fn set_json_value(json: &str, key: &str, value: &str) -> String {
    match json_value(json, key) {
        Some(old) => {
            let start = old.as_ptr() as usize - json.as_ptr() as usize;
            format!("{}{value}{}", &json[..start], &json[start + old.len()..])
        }
        None => match json.rfind('}') {
            Some(end) if json[..end].trim_end().ends_with('{') => {
                format!("{}\"{key}\":{value}{}", &json[..end], &json[end..])
            }
            Some(end) => format!("{},\"{key}\":{value}{}", &json[..end], &json[end..]),
            None => json.to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINE: &str = r#"{"solver":"srks-explicit","steps":362,"status":"failed: \"cut\", at step 361","wall_s":4.5e1,"resumed":true}"#;

    #[test]
    fn values_are_read_by_key() {
        assert_eq!(json_value(LINE, "steps"), Some("362"));
        assert_eq!(json_value(LINE, "resumed"), Some("true"));
        assert_eq!(json_value(LINE, "missing"), None);
        assert_eq!(json_num(LINE, "wall_s"), 45.0);
        assert!(json_num(LINE, "missing").is_nan());
        assert!(json_num(LINE, "solver").is_nan());
        assert_eq!(json_text(LINE, "solver"), "srks-explicit");
        assert_eq!(json_text(LINE, "status"), r#"failed: \"cut\", at step 361"#);
        assert_eq!(json_text(LINE, "steps"), "");
    }

    #[test]
    fn a_value_is_replaced_in_place_or_appended() {
        let json = set_json_value(LINE, "status", r#""done""#);
        assert_eq!(json_text(&json, "status"), "done");
        assert_eq!(json_num(&json, "wall_s"), 45.0);
        let json = set_json_value(&json, "extra", "7");
        assert!(json.ends_with(r#","extra":7}"#), "{json}");
        assert_eq!(set_json_value("{}", "a", "1"), r#"{"a":1}"#);
        assert_eq!(set_json_value("not json", "a", "1"), "not json");
    }
}
