//! Per-epoch training logs: `log.csv` and the same rows as `log.jsonl`.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::SacError;

/// One epoch's figures. `None` where nothing was measured this epoch.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EpochRow {
    pub epoch: usize,
    pub env_steps: u64,
    pub wall_s: f64,
    pub eval_return_mean: Option<f64>,
    pub eval_return_std: Option<f64>,
    pub train_return_mean: Option<f64>,
    pub q_loss: Option<f64>,
    pub v_loss: Option<f64>,
    pub pi_loss: Option<f64>,
    pub alpha: f64,
    pub entropy: Option<f64>,
    pub updates_per_s: f64,
    /// The critics' bias on this epoch's evaluation episodes
    /// ([`crate::q_bias`]): mean `min Q(s, a)` minus the return collected.
    pub q_bias: Option<f64>,
    /// [`EpochRow::q_bias`] over the mean absolute return.
    pub q_bias_rel: Option<f64>,
    /// Mean per step of each named reward term, in the env's order.
    pub terms: Vec<(String, f64)>,
}

pub(crate) const FIXED_COLUMNS: [&str; 14] = [
    "epoch",
    "env_steps",
    "wall_s",
    "eval_return_mean",
    "eval_return_std",
    "train_return_mean",
    "q_loss",
    "v_loss",
    "pi_loss",
    "alpha",
    "entropy",
    "updates_per_s",
    "q_bias",
    "q_bias_rel",
];

impl EpochRow {
    fn values(&self) -> Vec<Option<f64>> {
        let mut v = vec![
            Some(self.epoch as f64),
            Some(self.env_steps as f64),
            Some(self.wall_s),
            self.eval_return_mean,
            self.eval_return_std,
            self.train_return_mean,
            self.q_loss,
            self.v_loss,
            self.pi_loss,
            Some(self.alpha),
            self.entropy,
            Some(self.updates_per_s),
            self.q_bias,
            self.q_bias_rel,
        ];
        v.extend(self.terms.iter().map(|(_, x)| Some(*x)));
        v
    }

    fn header(&self) -> Vec<String> {
        FIXED_COLUMNS
            .iter()
            .map(|s| s.to_string())
            .chain(self.terms.iter().map(|(n, _)| format!("reward_{n}")))
            .collect()
    }
}

/// Appends rows to `OUT/log.csv` and `OUT/log.jsonl` (created with a header
/// on the first row; a resumed run appends to the same files).
#[derive(Debug)]
pub struct EpochLog {
    csv: PathBuf,
    jsonl: PathBuf,
}

impl EpochLog {
    pub fn new(out: &Path) -> Self {
        Self { csv: out.join("log.csv"), jsonl: out.join("log.jsonl") }
    }

    /// Appends `row`. A file that exists keeps its header: the row's
    /// values go under the columns it names (a log begun before a column
    /// was added, `q_bias` say, goes on without that column rather than
    /// with cells under the wrong names).
    pub fn append(&self, row: &EpochRow) -> Result<(), SacError> {
        let (mut header, mut values) = (row.header(), row.values());
        let existing = read_if_exists(&self.csv)?.and_then(|t| t.lines().next().map(str::to_owned));
        let new_file = existing.is_none();
        if let Some(first) = existing.filter(|h| *h != header.join(",")) {
            let names: Vec<String> = first.split(',').map(str::to_owned).collect();
            values = names.iter().map(|n| header.iter().position(|h| h == n).and_then(|i| values[i])).collect();
            header = names;
        }
        let mut line = String::new();
        if new_file {
            line.push_str(&header.join(","));
            line.push('\n');
        }
        let cells: Vec<String> = values.iter().map(|v| v.map_or(String::new(), |x| format!("{x}"))).collect();
        line.push_str(&cells.join(","));
        line.push('\n');
        append(&self.csv, &line)?;
        let mut obj = serde_json::Map::new();
        for (name, v) in header.iter().zip(&values) {
            let json =
                v.and_then(serde_json::Number::from_f64).map_or(serde_json::Value::Null, serde_json::Value::Number);
            obj.insert(name.clone(), json);
        }
        append(&self.jsonl, &(serde_json::Value::Object(obj).to_string() + "\n"))
    }
}

impl EpochLog {
    /// Drops every row of an epoch after `epoch` from both files (rewritten
    /// atomically): a run killed after logging an epoch but before its
    /// checkpoint logs that epoch again when resumed, and a fresh run
    /// (`epoch` 0) into a directory with the logs of a run that never
    /// checkpointed starts them anew. Returns how many rows were dropped.
    pub fn truncate_after(&self, epoch: usize) -> Result<usize, SacError> {
        let mut dropped = 0;
        if let Some(text) = read_if_exists(&self.csv)? {
            let mut lines = text.lines();
            let mut kept = String::new();
            if let Some(header) = lines.next() {
                kept.push_str(header);
                kept.push('\n');
            }
            for line in lines {
                let e = line.split(',').next().and_then(|c| c.parse::<f64>().ok());
                if e.is_some_and(|e| e <= epoch as f64) {
                    kept.push_str(line);
                    kept.push('\n');
                } else {
                    dropped += 1;
                }
            }
            rewrite(&self.csv, if epoch == 0 { "" } else { &kept })?;
        }
        if let Some(text) = read_if_exists(&self.jsonl)? {
            let kept: String = text
                .lines()
                .filter(|l| {
                    let e = serde_json::from_str::<serde_json::Value>(l).ok().and_then(|v| v.get("epoch")?.as_f64());
                    e.is_some_and(|e| e <= epoch as f64)
                })
                .map(|l| format!("{l}\n"))
                .collect();
            rewrite(&self.jsonl, &kept)?;
        }
        Ok(dropped)
    }
}

fn read_if_exists(path: &Path) -> Result<Option<String>, SacError> {
    match std::fs::read_to_string(path) {
        Ok(t) => Ok(Some(t)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(SacError::Io { path: path.to_path_buf(), source }),
    }
}

/// Replaces `path` by `text` atomically; an empty text removes the file (so
/// the next append writes the header).
fn rewrite(path: &Path, text: &str) -> Result<(), SacError> {
    let io = |source| SacError::Io { path: path.to_path_buf(), source };
    if text.is_empty() {
        return std::fs::remove_file(path).map_err(io);
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

fn append(path: &Path, text: &str) -> Result<(), SacError> {
    let io = |source| SacError::Io { path: path.to_path_buf(), source };
    let mut f = std::fs::OpenOptions::new().create(true).append(true).open(path).map_err(io)?;
    f.write_all(text.as_bytes()).map_err(io)
}
