//! JSON parsing that reports where a document went wrong: line, column and field path.

use serde::de::DeserializeOwned;

/// A JSON document that could not be read, with where it went wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}line {line}, column {column}: {message}", if path.is_empty() { String::new() } else { format!("{path}: ") })]
pub struct JsonError {
    /// The field path to the problem, for instance `tasks[3].reward` (empty when the
    /// document is not valid JSON at all).
    pub path: String,
    /// 1-based line of the problem.
    pub line: usize,
    /// 1-based column of the problem.
    pub column: usize,
    /// What is wrong, in serde_json's words.
    pub message: String,
}

/// Parses `text` into `T`, keeping the position and the field path of any error.
pub(crate) fn parse_with_path<T: DeserializeOwned>(text: &str) -> Result<T, JsonError> {
    let mut deserializer = serde_json::Deserializer::from_str(text);
    let value = serde_path_to_error::deserialize(&mut deserializer).map_err(|e| {
        // The crate writes "." for the document root and "?" where the syntax broke
        // before any field was known; neither says more than the line and column do.
        let path = match e.path().to_string() {
            p if p == "." || p == "?" => String::new(),
            p => p,
        };
        let inner = e.into_inner();
        JsonError { path, line: inner.line(), column: inner.column(), message: strip_position(&inner) }
    })?;
    // Trailing characters after the document are an error too.
    deserializer.end().map_err(|e| JsonError {
        path: String::new(),
        line: e.line(),
        column: e.column(),
        message: strip_position(&e),
    })?;
    Ok(value)
}

/// serde_json appends " at line L column C" to its messages; we report those separately.
fn strip_position(error: &serde_json::Error) -> String {
    let text = error.to_string();
    match text.rfind(" at line ") {
        Some(at) => text[..at].to_string(),
        None => text,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    struct Doc {
        #[allow(dead_code)]
        items: Vec<Item>,
    }
    #[derive(Debug, serde::Deserialize)]
    struct Item {
        #[allow(dead_code)]
        value: f64,
    }

    #[test]
    fn syntax_errors_have_line_and_column() {
        let err = parse_with_path::<Doc>("{\n  \"items\": [\n    {\"value\": 1.0,}\n  ]\n}").unwrap_err();
        assert_eq!(err.line, 3);
        assert!(err.column > 10, "{err:?}");
    }

    #[test]
    fn type_errors_name_the_field() {
        let err = parse_with_path::<Doc>(r#"{"items": [{"value": 1}, {"value": "x"}]}"#).unwrap_err();
        assert_eq!(err.path, "items[1].value");
        assert!(err.to_string().starts_with("items[1].value: line 1, column"), "{err}");
    }

    #[test]
    fn trailing_garbage_is_rejected() {
        assert!(parse_with_path::<Doc>(r#"{"items": []} x"#).is_err());
    }
}
