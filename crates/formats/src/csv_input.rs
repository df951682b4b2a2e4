//! CSV inputs, read alike: the header is required and checked (every
//! required column, no unknown or repeated one, any order), `#` comment lines,
//! blank lines and spaces around values are allowed, and a problem names the
//! file's physical line and the column.

use std::path::Path;

/// One CSV input being read.
pub struct Input {
    reader: csv::Reader<Uncommented>,
    columns: Vec<String>,
    record: csv::StringRecord,
    lines: std::rc::Rc<std::cell::RefCell<Vec<u64>>>,
}

/// One row: its physical line (1-based, counting comments and blank lines)
/// and its values.
pub struct Row<'a> {
    /// The line the row starts on.
    pub line: u64,
    input: &'a Input,
}

impl Input {
    /// Opens `path`, a CSV of `what` (e.g. "targets") with the `required`
    /// columns and perhaps some `optional` ones. The error is the problem
    /// alone; the caller names the file.
    pub fn open(
        path: &Path,
        what: &str,
        required: &[&str],
        optional: &[&str],
    ) -> Result<Self, String> {
        if path.is_dir() {
            return Err(format!("is a folder, not a CSV file of {what}"));
        }
        // A built-in file (the example observations) is read from the
        // program's copy, as every other reader of a project file does.
        let file: Box<dyn std::io::Read> = if crate::builtin::is_builtin(path) {
            let text = crate::builtin::read_to_string(path)
                .map_err(|e| format!("cannot read the {what}: {e}"))?;
            Box::new(std::io::Cursor::new(text.into_bytes()))
        } else {
            Box::new(std::fs::File::open(path).map_err(|e| format!("cannot read the {what}: {e}"))?)
        };
        let lines = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
        // The csv crate's own comments would not count toward its line
        // numbers; blank lines do.
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(Uncommented {
                inner: std::io::BufReader::new(file),
                pending: Vec::new(),
                at: 0,
                read: 0,
                lines: lines.clone(),
            });
        let expected = header_text(required, optional);
        let header = reader
            .headers()
            .map_err(|e| format!("cannot read the {what}: {}", io_cause(&e)))?
            .clone();
        let physical = |csv_line: u64| -> u64 {
            let l = lines.borrow();
            l.get(csv_line.saturating_sub(1) as usize)
                .copied()
                .unwrap_or(csv_line)
        };
        let line = physical(header.position().map_or(1, |p| p.line()));
        let names: Vec<String> = header.iter().map(str::to_string).collect();
        if names.iter().all(|n| n.is_empty()) {
            return Err(format!(
                "is empty: the first line that is not a comment must be the header {expected}"
            ));
        }
        if names.iter().all(|n| n.parse::<f64>().is_ok()) {
            return Err(format!(
                "line {line}: '{}' is a row of numbers, not the header: the first line must be the header {expected}",
                names.join(",")
            ));
        }
        for (k, n) in names.iter().enumerate() {
            if !required.contains(&n.as_str()) && !optional.contains(&n.as_str()) {
                return Err(format!(
                    "line {line}: column '{n}' is not known: the header is {expected}"
                ));
            }
            if names[..k].contains(n) {
                return Err(format!("line {line}: column '{n}' appears twice"));
            }
        }
        if let Some(missing) = required.iter().find(|r| !names.iter().any(|n| n == *r)) {
            return Err(format!(
                "line {line}: column {missing} is missing: the header is {expected}"
            ));
        }
        Ok(Self {
            reader,
            columns: names,
            record: csv::StringRecord::new(),
            lines,
        })
    }

    /// Whether the header has `column`.
    pub fn has(&self, column: &str) -> bool {
        self.columns.iter().any(|c| c == column)
    }

    /// The physical line of the csv crate's line `csv_line`.
    fn physical(&self, csv_line: u64) -> u64 {
        let l = self.lines.borrow();
        l.get(csv_line.saturating_sub(1) as usize)
            .copied()
            .unwrap_or(csv_line)
    }

    /// The next row, or none at the end of the file.
    pub fn next_row(&mut self) -> Result<Option<Row<'_>>, String> {
        match self.reader.read_record(&mut self.record) {
            Ok(false) => Ok(None),
            Ok(true) => {
                let line = self.physical(self.record.position().map_or(0, |p| p.line()));
                if self.record.len() != self.columns.len() {
                    return Err(format!(
                        "line {line}: {} values, but the header has {} ({})",
                        self.record.len(),
                        self.columns.len(),
                        self.columns.join(",")
                    ));
                }
                Ok(Some(Row { line, input: self }))
            }
            Err(e) => {
                let line = self.physical(e.position().map_or(0, |p| p.line()));
                Err(format!("line {line}: {}", io_cause(&e)))
            }
        }
    }
}

impl Row<'_> {
    /// The text of `column`, if the header has it.
    pub fn text(&self, column: &str) -> Option<&str> {
        let k = self.input.columns.iter().position(|c| c == column)?;
        self.input.record.get(k)
    }

    /// `column` as a finite number.
    pub fn number(&self, column: &str) -> Result<f64, String> {
        let text = self.text(column).unwrap_or("");
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.problem(column, format!("'{text}' is not a finite number"))),
            Err(_) if text.is_empty() => Err(self.problem(column, "is empty".into())),
            Err(_) => Err(self.problem(column, format!("'{text}' is not a number"))),
        }
    }

    /// `column` as a whole number from 0.
    pub fn whole(&self, column: &str) -> Result<u64, String> {
        let text = self.text(column).unwrap_or("");
        text.parse::<u64>()
            .map_err(|_| self.problem(column, format!("'{text}' is not a whole number")))
    }

    /// A problem with `column` on this row, as `line N, column C: ...`.
    pub fn problem(&self, column: &str, what: String) -> String {
        format!("line {}, column {column}: {what}", self.line)
    }
}

/// A reader that leaves out blank lines and lines starting with `#` (after
/// spaces), and notes the physical line of every line it passes on: the
/// csv crate counts a record's line from the end of the record before it,
/// so it would not count what lies between.
struct Uncommented {
    inner: std::io::BufReader<Box<dyn std::io::Read>>,
    pending: Vec<u8>,
    at: usize,
    /// Physical lines read so far.
    read: u64,
    /// The physical line of each line passed on.
    lines: std::rc::Rc<std::cell::RefCell<Vec<u64>>>,
}

impl std::io::Read for Uncommented {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        use std::io::BufRead as _;
        while self.at == self.pending.len() {
            self.pending.clear();
            self.at = 0;
            if self.inner.read_until(b'\n', &mut self.pending)? == 0 {
                return Ok(0);
            }
            self.read += 1;
            match self.pending.iter().find(|b| !b.is_ascii_whitespace()) {
                None | Some(b'#') => self.pending.clear(),
                Some(_) => self.lines.borrow_mut().push(self.read),
            }
        }
        let n = buf.len().min(self.pending.len() - self.at);
        buf[..n].copy_from_slice(&self.pending[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }
}

fn header_text(required: &[&str], optional: &[&str]) -> String {
    let mut s = required.join(",");
    if !optional.is_empty() {
        s += &format!(" (and optionally {})", optional.join(", "));
    }
    s
}

/// The OS cause of a CSV error without the csv crate's wrapping.
fn io_cause(e: &csv::Error) -> String {
    match e.kind() {
        csv::ErrorKind::Io(io) => io.to_string(),
        csv::ErrorKind::Utf8 { .. } => "not UTF-8 text".into(),
        _ => e.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<(u64, f64, Option<String>)>, String> {
        let dir = std::env::temp_dir().join(format!("nt-csv-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!(
            "{:x}.csv",
            text.len() * 31 + text.bytes().map(usize::from).sum::<usize>()
        ));
        std::fs::write(&path, text).unwrap();
        let mut input = Input::open(&path, "targets", &["x_mm", "y_mm"], &["label"])?;
        let mut out = Vec::new();
        while let Some(row) = input.next_row()? {
            out.push((
                row.line,
                row.number("y_mm")?,
                row.text("label").map(str::to_string),
            ));
        }
        Ok(out)
    }

    #[test]
    fn lines_are_physical_and_columns_named() {
        // Line 1 a comment, 2 the header, 3 blank, 4 a row, 5 a comment, 6 blank, 7 the bad row.
        let text = "# made by hand\ny_mm, x_mm ,label\n\n1, 2, a\n# next\n\n3,x4,b\n";
        let rows = read(&text.replace("x4", "4")).unwrap();
        assert_eq!(rows.iter().map(|r| r.0).collect::<Vec<_>>(), [4, 7]);
        assert_eq!(rows[1].1, 3.0);
        assert_eq!(rows[0].2.as_deref(), Some("a"));
        let e = read(&text.replace("3,x4", "y,4")).unwrap_err();
        assert_eq!(e, "line 7, column y_mm: 'y' is not a number");
        let e = read("x_mm,y_mm\n1,2\n1,2,3\n").unwrap_err();
        assert!(
            e.starts_with("line 3: 3 values, but the header has 2"),
            "{e}"
        );
    }

    #[test]
    fn the_header_is_required_and_checked() {
        let e = read("1,2\n3,4\n").unwrap_err();
        assert!(
            e.starts_with("line 1: '1,2' is a row of numbers, not the header"),
            "{e}"
        );
        let e = read("x_mm,z_mm\n").unwrap_err();
        assert!(e.starts_with("line 1: column 'z_mm' is not known"), "{e}");
        let e = read("x_mm,label\n").unwrap_err();
        assert!(e.starts_with("line 1: column y_mm is missing"), "{e}");
        let e = read("x_mm,y_mm,x_mm\n").unwrap_err();
        assert_eq!(e, "line 1: column 'x_mm' appears twice");
        let e = read("# only a comment\n\n").unwrap_err();
        assert!(e.starts_with("is empty"), "{e}");
    }
}
