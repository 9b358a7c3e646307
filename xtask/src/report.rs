//! How a command ends: a short table for a person, or with `--json` the one
//! JSON line scripts read. Where the command has an output directory the
//! JSON is kept there as `summary.json` either way.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

#[derive(clap::Args, Debug, Clone, Copy, Default)]
pub struct Output {
    /// Print the result as one JSON line (for scripts) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A small aligned table with a title and notes below it.
#[derive(Debug, Default)]
pub struct Table {
    pub title: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    pub notes: Vec<String>,
}

impl Table {
    pub fn new(title: impl Into<String>, header: &[&str]) -> Self {
        Self { title: title.into(), header: header.iter().map(|s| s.to_string()).collect(), ..Self::default() }
    }

    pub fn row(&mut self, cells: Vec<String>) -> &mut Self {
        self.rows.push(cells);
        self
    }

    pub fn note(&mut self, note: impl Into<String>) -> &mut Self {
        self.notes.push(note.into());
        self
    }

    pub fn render(&self) -> String {
        let cols = self.header.len().max(self.rows.iter().map(Vec::len).max().unwrap_or(0));
        let width = |c: usize| {
            std::iter::once(&self.header)
                .chain(&self.rows)
                .filter_map(|r| r.get(c))
                .map(|s| s.chars().count())
                .max()
                .unwrap_or(0)
        };
        let widths: Vec<usize> = (0..cols).map(width).collect();
        let line = |cells: &[String]| {
            let mut s = String::from("  ");
            for (c, w) in widths.iter().enumerate() {
                let cell = cells.get(c).map_or("", String::as_str);
                write!(s, "{cell:<w$}   ").expect("writing to a String");
            }
            s.trim_end().to_owned()
        };
        let mut out = format!("{}\n", self.title);
        if !self.header.is_empty() {
            out.push_str(&line(&self.header));
            out.push('\n');
        }
        for r in &self.rows {
            out.push_str(&line(r));
            out.push('\n');
        }
        for n in &self.notes {
            writeln!(out, "  {n}").expect("writing to a String");
        }
        out
    }
}

/// A two-column table of `json`'s scalar fields after `skip` (a flat report
/// such as the evaluation suites'), `-` for null.
pub fn fields(title: impl Into<String>, json: &serde_json::Value, skip: &[&str]) -> Table {
    let mut t = Table::new(title, &[]);
    for (k, v) in json.as_object().into_iter().flatten().filter(|(k, _)| !skip.contains(&k.as_str())) {
        let cell = match v {
            serde_json::Value::Null => "-".into(),
            serde_json::Value::Number(n) if n.is_f64() => format!("{:.3}", n.as_f64().unwrap_or(f64::NAN)),
            serde_json::Value::String(s) => s.clone(),
            serde_json::Value::Array(_) | serde_json::Value::Object(_) => continue,
            other => other.to_string(),
        };
        t.row(vec![k.clone(), cell]);
    }
    t
}

/// Prints `json` (with `--json`) or `table`, and keeps `json` as
/// `keep/summary.json` where the command has an output directory.
pub fn finish(output: Output, json: &serde_json::Value, table: &Table, keep: Option<&Path>) -> Result<()> {
    if let Some(dir) = keep {
        let path = dir.join("summary.json");
        std::fs::write(&path, format!("{json}\n")).with_context(|| format!("writing {}", path.display()))?;
    }
    let text = if output.json { format!("{json}\n") } else { table.render() };
    use std::io::Write as _;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        // `cargo xtask ... | head` closing the pipe early is not an error.
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

/// `mean ± std` of a JSON pair, or `-` where the run has none.
pub fn mean_std(mean: &serde_json::Value, std: &serde_json::Value) -> String {
    match (mean.as_f64(), std.as_f64()) {
        (Some(m), Some(s)) => format!("{m:.1} ± {s:.1}"),
        (Some(m), None) => format!("{m:.1}"),
        _ => "-".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_line_up_and_notes_follow() {
        let mut t = Table::new("result", &["policy", "return"]);
        t.row(vec!["expert trot".into(), "12.5".into()]).row(vec!["MES".into(), "100.0".into()]).note("files: runs/x");
        let text = t.render();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "result");
        let col = lines[1].find("return").unwrap();
        assert_eq!(lines[2].find("12.5"), Some(col));
        assert_eq!(lines[3].find("100.0"), Some(col));
        assert_eq!(lines[4], "  files: runs/x");
        assert_eq!(mean_std(&serde_json::json!(1.26), &serde_json::json!(0.04)), "1.3 ± 0.0");
        assert_eq!(mean_std(&serde_json::Value::Null, &serde_json::Value::Null), "-");
        let f =
            fields("r", &serde_json::json!({"suite": "robust", "rate": 0.5, "n": 3, "x": null, "a": [1]}), &["suite"]);
        assert_eq!(f.rows, [["n", "3"], ["rate", "0.500"], ["x", "-"]]);
    }
}
