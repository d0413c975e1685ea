//! Errors that say where: file, line, column, field, and what is wrong.

use std::fmt;
use std::path::{Path, PathBuf};

/// One problem in an arm file.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line (0 when the problem has no position, e.g. I/O).
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// Dotted field path, e.g. `joint[2].link.mass`.
    pub field: String,
    /// What is wrong, in words.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let path = self.path.display();
        match (self.line, self.field.is_empty()) {
            (0, true) => write!(f, "{path}: {}", self.message),
            (0, false) => write!(f, "{path}: {}: {}", self.field, self.message),
            (_, true) => write!(f, "{path}:{}:{}: {}", self.line, self.column, self.message),
            (_, false) => write!(
                f,
                "{path}:{}:{}: {}: {}",
                self.line, self.column, self.field, self.message
            ),
        }
    }
}

/// Every problem found in one file (validation does not stop at the first).
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigErrors(pub Vec<ConfigError>);

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for ConfigErrors {}

impl ConfigErrors {
    /// The file at `path` could not be read.
    pub fn unreadable(path: &Path, error: &std::io::Error) -> Self {
        ConfigErrors(vec![ConfigError {
            path: path.to_path_buf(),
            line: 0,
            column: 0,
            field: String::new(),
            message: format!("cannot read: {error}"),
        }])
    }
}

/// Turns byte offsets into positions and collects errors for one file.
pub(crate) struct Reporter<'a> {
    path: &'a Path,
    text: &'a str,
    pub(crate) errors: Vec<ConfigError>,
}

impl<'a> Reporter<'a> {
    pub(crate) fn new(path: &'a Path, text: &'a str) -> Self {
        Reporter {
            path,
            text,
            errors: Vec::new(),
        }
    }

    pub(crate) fn path(&self) -> &Path {
        self.path
    }

    /// 1-based (line, column) of a byte offset; columns count characters.
    pub(crate) fn position(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        (line, before[line_start..].chars().count() + 1)
    }

    pub(crate) fn error(
        &self,
        span: std::ops::Range<usize>,
        field: &str,
        message: impl Into<String>,
    ) -> ConfigError {
        let (line, column) = self.position(span.start);
        ConfigError {
            path: self.path.to_path_buf(),
            line,
            column,
            field: field.to_string(),
            message: message.into(),
        }
    }

    pub(crate) fn push(&mut self, span: std::ops::Range<usize>, field: &str, message: impl Into<String>) {
        let e = self.error(span, field, message);
        self.errors.push(e);
    }
}
