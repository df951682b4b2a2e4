//! What is wrong with an input, where: the one shape every parser's "bad
//! input" has (the file, the line and field when known, the problem), and
//! the class of a failure that decides the command line's exit code.

use std::fmt;

/// A problem in something the user gave, located as closely as known: the
/// file (or argument), the 1-based line, the field. Shown as
/// `file: line 3: field 'x': problem`, each part only when known.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Located {
    /// The file, as the user named it.
    pub file: String,
    /// The 1-based line (a CSV's header is line 1).
    pub line: Option<usize>,
    /// The field (a scenario's dotted name, a column).
    pub field: Option<String>,
    /// What is wrong, in the user's words and units.
    pub problem: String,
}

impl Located {
    /// A problem with `file` as a whole.
    pub fn new(file: impl fmt::Display, problem: impl fmt::Display) -> Self {
        Located {
            file: file.to_string(),
            line: None,
            field: None,
            problem: problem.to_string(),
        }
    }

    /// The same problem, on `line` (none: not in the file, a default).
    pub fn at_line(self, line: Option<usize>) -> Self {
        Located { line, ..self }
    }

    /// The same problem, in `field`.
    pub fn in_field(self, field: impl fmt::Display) -> Self {
        Located {
            field: Some(field.to_string()),
            ..self
        }
    }
}

impl fmt::Display for Located {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.file)?;
        if let Some(line) = self.line {
            write!(f, "line {line}: ")?;
        }
        if let Some(field) = &self.field {
            write!(f, "field '{field}': ")?;
        }
        f.write_str(&self.problem)
    }
}

impl std::error::Error for Located {}

/// An output that could not be written: the file and what failed (a
/// folder that cannot be made, a table that cannot be encoded). The one
/// shape of it: the app's and the study's errors carry this.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{file}: {problem}")]
pub struct Unwritten {
    /// The file, as the user named it.
    pub file: String,
    /// What failed.
    pub problem: String,
}

impl Unwritten {
    /// `file` could not be written for `problem`.
    pub fn new(file: impl std::fmt::Display, problem: impl std::fmt::Display) -> Self {
        Self {
            file: file.to_string(),
            problem: problem.to_string(),
        }
    }
}

/// The class of a failure, and so the command line's exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitClass {
    /// The program or its environment failed: an output that cannot be
    /// written, a fault of the program (exit code 1).
    Fault,
    /// Bad input: a file, field, line or argument the user gave (exit
    /// code 2).
    BadInput,
}

impl ExitClass {
    /// The exit code of the class.
    pub fn code(self) -> u8 {
        match self {
            ExitClass::Fault => 1,
            ExitClass::BadInput => 2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Located;

    #[test]
    fn each_part_is_shown_only_when_known() {
        let p = Located::new("s.toml", "must be positive");
        assert_eq!(p.to_string(), "s.toml: must be positive");
        let p = p.in_field("gland.radius_mm");
        assert_eq!(
            p.to_string(),
            "s.toml: field 'gland.radius_mm': must be positive"
        );
        let p = p.at_line(Some(12));
        assert_eq!(
            p.to_string(),
            "s.toml: line 12: field 'gland.radius_mm': must be positive"
        );
        let p = Located::new("obs.csv", "bad x_mm").at_line(Some(3));
        assert_eq!(p.to_string(), "obs.csv: line 3: bad x_mm");
    }
}
