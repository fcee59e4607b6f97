//! Diagnostics for input files: every problem names the file, line, column, dotted field,
//! the rule it breaks and the value it got (`path:line:col: field: rule, got value`).
//! Validation collects *all* problems and reports them at once.

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// One problem in an input file.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    pub path: PathBuf,
    /// 1-based line and column; 0 when the problem has no location (e.g. a missing file).
    pub line: usize,
    pub col: usize,
    /// Dotted field name, e.g. `bridge.damping_ratio`.
    pub field: String,
    /// The rule broken, e.g. `must be in [0, 1)`.
    pub rule: String,
    /// The offending value as written, or a description of it.
    pub got: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}:{}: ", self.path.display(), self.line, self.col)?;
        } else {
            write!(f, "{}: ", self.path.display())?;
        }
        if self.field.is_empty() {
            write!(f, "{}", self.rule)
        } else {
            write!(f, "{}: {}, got {}", self.field, self.rule, self.got)
        }
    }
}

/// All the problems found in one or more files (never empty when returned as an error).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StudyErrors {
    pub problems: Vec<Problem>,
}

impl fmt::Display for StudyErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

impl std::error::Error for StudyErrors {}

/// Collects problems while validating one source text.
#[derive(Debug)]
pub struct Diagnostics<'a> {
    path: PathBuf,
    src: &'a str,
    problems: Vec<Problem>,
}

impl<'a> Diagnostics<'a> {
    /// For the text `src` read from `path` (the path is only used in messages).
    pub fn new(path: &Path, src: &'a str) -> Self {
        Self {
            path: path.to_path_buf(),
            src,
            problems: Vec::new(),
        }
    }

    /// The path messages name.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// 1-based (line, column) of a byte offset into the source.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.src.len());
        let before = &self.src[..offset];
        let line = before.matches('\n').count() + 1;
        let col = before.rfind('\n').map_or(offset, |i| offset - i - 1) + 1;
        (line, col)
    }

    /// The source text of a span as a message shows it (`got …`): on one line (runs of
    /// white space folded to one space), at most 60 characters (longer text is cut with
    /// `…`). The one snippet rule of every input checker.
    pub fn written(&self, span: Range<usize>) -> String {
        let text = self.src.get(span).unwrap_or("");
        let one_line = text.split_whitespace().collect::<Vec<_>>().join(" ");
        if one_line.chars().count() > 60 {
            let cut: String = one_line.chars().take(59).collect();
            format!("{cut}…")
        } else {
            one_line
        }
    }

    /// Records a problem at a byte span of the source (e.g. from `toml::Spanned::span`).
    pub fn at(&mut self, span: Range<usize>, field: &str, rule: &str, got: impl fmt::Display) {
        let (line, col) = self.line_col(span.start);
        self.problems.push(Problem {
            path: self.path.clone(),
            line,
            col,
            field: field.to_string(),
            rule: rule.to_string(),
            got: got.to_string(),
        });
    }

    /// Records a problem with no location in the source (e.g. a cross-field rule on a file).
    pub fn whole(&mut self, field: &str, rule: &str, got: impl fmt::Display) {
        self.problems.push(Problem {
            path: self.path.clone(),
            line: 0,
            col: 0,
            field: field.to_string(),
            rule: rule.to_string(),
            got: got.to_string(),
        });
    }

    /// Records a TOML syntax / type error, keeping toml's own message ([`toml_message`]).
    pub fn toml(&mut self, err: &toml::de::Error) {
        let (line, col) = err.span().map_or((0, 0), |s| self.line_col(s.start));
        self.problems.push(Problem {
            path: self.path.clone(),
            line,
            col,
            field: String::new(),
            rule: toml_message(self.src, err),
            got: String::new(),
        });
    }

    pub fn is_empty(&self) -> bool {
        self.problems.is_empty()
    }

    /// `Ok(value)` when no problem was recorded, else every problem.
    ///
    /// # Errors
    /// The collected problems.
    pub fn finish<T>(self, value: T) -> Result<T, StudyErrors> {
        if self.problems.is_empty() {
            Ok(value)
        } else {
            Err(StudyErrors {
                problems: self.problems,
            })
        }
    }

    /// Moves the problems out (for merging diagnostics of several sections).
    pub fn into_problems(self) -> Vec<Problem> {
        self.problems
    }

    /// `Ok(value)` when no problem was recorded, else every problem sorted by place in the
    /// file (problems without a place first).
    ///
    /// # Errors
    /// The collected problems.
    pub fn finish_sorted<T>(mut self, value: T) -> Result<T, StudyErrors> {
        self.problems.sort_by_key(|p| (p.line, p.col));
        self.finish(value)
    }
}

/// toml's message for `err` in `src`, with the key named where toml does not: its
/// `duplicate key` becomes ``duplicate key `wavelet.backend` (each key is written once)``,
/// or ``duplicate section `[wavelet]` …`` for a table header written twice.
pub fn toml_message(src: &str, err: &toml::de::Error) -> String {
    let msg = err.message().trim();
    match err.span() {
        Some(span) if msg == "duplicate key" => duplicate_key(src, span).unwrap_or(msg.into()),
        _ => msg.to_string(),
    }
}

/// The message for the duplicate key at `span` (toml gives the span of its last part).
fn duplicate_key(src: &str, span: Range<usize>) -> Option<String> {
    let line_start = src[..span.start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = src[span.start..]
        .find('\n')
        .map_or(src.len(), |i| span.start + i);
    let line = src[line_start..line_end].trim();
    if let Some(header) = line.strip_prefix('[') {
        // `[a.b]` or `[[a.b]]`: the header is the whole name.
        let name = header.trim_start_matches('[');
        let name = name.split(']').next()?.trim();
        return Some(format!(
            "duplicate section `[{name}]` (each section is written once)"
        ));
    }
    // `a.b = …` up to the duplicate part, inside the table the lines above it opened: the
    // key's table is where a probe key written in its place lands.
    let dotted = src[line_start..span.end].trim();
    let inline = dotted.contains(['=', '{', ',', '[']);
    if inline {
        // Inside an inline table: the part toml points at is all that is sure.
        return Some(format!(
            "duplicate key `{}` (each key is written once)",
            src.get(span)?.trim()
        ));
    }
    let key = dotted;
    let probe = format!("{}\n__driveby_probe__ = 0\n", &src[..line_start]);
    let table = toml::de::DeTable::parse(&probe)
        .ok()
        .and_then(|doc| probe_path(doc.get_ref(), ""));
    let full = match table.as_deref() {
        Some("") | None => key.to_string(),
        Some(t) => format!("{t}.{key}"),
    };
    Some(format!("duplicate key `{full}` (each key is written once)"))
}

/// The dotted name of the table holding `__driveby_probe__`, `""` at the top level.
fn probe_path(table: &toml::de::DeTable<'_>, prefix: &str) -> Option<String> {
    use toml::de::DeValue;
    if table
        .iter()
        .any(|(k, _)| k.get_ref() == "__driveby_probe__")
    {
        return Some(prefix.to_string());
    }
    table.iter().find_map(|(k, v)| {
        let name = if prefix.is_empty() {
            k.get_ref().to_string()
        } else {
            format!("{prefix}.{}", k.get_ref())
        };
        match v.get_ref() {
            DeValue::Table(t) => probe_path(t, &name),
            // An array of tables: the probe is in its last one.
            DeValue::Array(a) => a.last().and_then(|last| match last.get_ref() {
                DeValue::Table(t) => probe_path(t, &name),
                _ => None,
            }),
            _ => None,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn duplicate(src: &str) -> String {
        let err = toml::de::DeTable::parse(src).unwrap_err();
        toml_message(src, &err)
    }

    #[test]
    fn r15_a_duplicate_key_is_named() {
        assert_eq!(
            duplicate("seed = 1\nseed = 2\n"),
            "duplicate key `seed` (each key is written once)"
        );
        assert_eq!(
            duplicate("[noise]\nlevels = [0]\n[wavelet]\nbackend = \"cpu\"\nbackend = \"gpu\"\n"),
            "duplicate key `wavelet.backend` (each key is written once)"
        );
        assert_eq!(
            duplicate("[wavelet]\nmethod = \"crn\"\n[noise]\n[wavelet]\n"),
            "duplicate section `[wavelet]` (each section is written once)"
        );
        assert_eq!(
            duplicate("damage = { levels = [0], levels = [1] }\n"),
            "duplicate key `levels` (each key is written once)"
        );
        assert_eq!(
            duplicate("[bridge]\na.b = 1\na.b = 2\n"),
            "duplicate key `bridge.a.b` (each key is written once)"
        );
    }

    #[test]
    fn written_text_is_one_short_line() {
        let src = "a = [1,\n     2]\nb = \"0123456789012345678901234567890123456789012345678901234567890123\"\n";
        let d = Diagnostics::new(Path::new("x.toml"), src);
        let a = src.find('[').unwrap();
        assert_eq!(d.written(a..a + 12), "[1, 2]");
        let b = src.find('"').unwrap();
        let w = d.written(b..src.len() - 1);
        assert_eq!(w.chars().count(), 60);
        assert!(w.ends_with('…'), "{w}");
    }

    #[test]
    fn line_and_column_are_one_based() {
        let src = "a = 1\n[bridge]\ndamping_ratio = 1.5\n";
        let mut d = Diagnostics::new(Path::new("x.toml"), src);
        let off = src.find("1.5").unwrap();
        d.at(
            off..off + 3,
            "bridge.damping_ratio",
            "must be in [0, 1)",
            1.5,
        );
        let e = d.finish(()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "x.toml:3:17: bridge.damping_ratio: must be in [0, 1), got 1.5"
        );
    }
}
