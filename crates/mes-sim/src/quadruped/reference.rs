//! Reference trajectories for imitation (section 3.3): one gait cycle of
//! the baseline trot, as functions of the phase, recorded from the
//! simulator and stored as CSV (`assets/quadruped/trot_reference.csv`).

use std::fmt::Write as _;
use std::path::Path;

use super::model::{LEG_JOINTS, LEGS};
use super::task::Measurement;
use crate::error::SimError;

/// The robot's state at one phase of the reference cycle.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReferenceFrame {
    /// Phase in [0, 1).
    pub phase: f64,
    /// Joint positions (rad) and velocities (rad/s).
    pub q: [f64; 12],
    pub qdot: [f64; 12],
    /// Foot positions relative to the base, body frame, m.
    pub foot_pos: [[f64; 3]; 4],
    /// Foot contact states.
    pub contact: [bool; 4],
    /// Base velocity, body frame, m/s.
    pub base_vel: [f64; 3],
    /// Base height, m.
    pub base_height: f64,
}

/// One periodic reference cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    period_s: f64,
    /// Sorted by phase, phases distinct in [0, 1).
    frames: Vec<ReferenceFrame>,
}

const WIDTH: usize = 1 + 12 + 12 + 12 + 4 + 3 + 1;

fn header() -> Vec<String> {
    let mut h = vec!["phase".to_string()];
    let joints = || LEGS.iter().flat_map(|l| LEG_JOINTS.iter().map(move |j| format!("{l}_{j}")));
    h.extend(joints().map(|j| format!("q_{j}")));
    h.extend(joints().map(|j| format!("qdot_{j}")));
    h.extend(LEGS.iter().flat_map(|l| ["x", "y", "z"].map(|a| format!("foot_{l}_{a}"))));
    h.extend(LEGS.iter().map(|l| format!("contact_{l}")));
    h.extend(["base_vx", "base_vy", "base_vz", "base_height"].map(String::from));
    h
}

impl Reference {
    /// Averages `samples` (time s, measurement) into `bins` phase bins of a
    /// cycle of `period_s`; empty bins are dropped, contacts take the
    /// majority.
    pub fn from_samples(samples: &[(f64, Measurement)], period_s: f64, bins: usize) -> Result<Self, SimError> {
        if !(period_s.is_finite() && period_s > 0.0) || bins == 0 {
            return Err(SimError::config("reference.period_s", period_s, "must be > 0 with at least one bin"));
        }
        let mut sums = vec![(0usize, [0.0f64; WIDTH]); bins];
        for (t, m) in samples {
            let phase = (t / period_s).rem_euclid(1.0);
            let b = ((phase * bins as f64).round() as usize) % bins;
            let row = Self::row(&ReferenceFrame {
                phase: 0.0,
                q: m.q,
                qdot: m.qdot,
                foot_pos: m.foot_pos,
                contact: m.foot_contact,
                base_vel: m.lin_vel,
                base_height: m.base_pos[2],
            });
            sums[b].0 += 1;
            for (s, v) in sums[b].1.iter_mut().zip(row) {
                *s += v;
            }
        }
        let mut frames = Vec::new();
        for (b, (n, sum)) in sums.iter().enumerate() {
            if *n > 0 {
                let mut row = sum.map(|s| s / *n as f64);
                row[0] = b as f64 / bins as f64;
                for c in &mut row[37..41] {
                    *c = if *c >= 0.5 { 1.0 } else { 0.0 };
                }
                frames.push(Self::frame(&row));
            }
        }
        if frames.len() < 2 {
            return Err(SimError::config("reference.samples", samples.len(), "must fill at least two phase bins"));
        }
        Ok(Self { period_s, frames })
    }

    fn row(f: &ReferenceFrame) -> [f64; WIDTH] {
        let mut r = [0.0; WIDTH];
        r[0] = f.phase;
        r[1..13].copy_from_slice(&f.q);
        r[13..25].copy_from_slice(&f.qdot);
        for (leg, p) in f.foot_pos.iter().enumerate() {
            r[25 + 3 * leg..28 + 3 * leg].copy_from_slice(p);
        }
        for (leg, &c) in f.contact.iter().enumerate() {
            r[37 + leg] = c as u8 as f64;
        }
        r[41..44].copy_from_slice(&f.base_vel);
        r[44] = f.base_height;
        r
    }

    fn frame(r: &[f64; WIDTH]) -> ReferenceFrame {
        let mut f = ReferenceFrame { phase: r[0], base_height: r[44], ..ReferenceFrame::default() };
        f.q.copy_from_slice(&r[1..13]);
        f.qdot.copy_from_slice(&r[13..25]);
        for leg in 0..4 {
            f.foot_pos[leg].copy_from_slice(&r[25 + 3 * leg..28 + 3 * leg]);
            f.contact[leg] = r[37 + leg] >= 0.5;
        }
        f.base_vel.copy_from_slice(&r[41..44]);
        f
    }

    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    pub fn frames(&self) -> &[ReferenceFrame] {
        &self.frames
    }

    /// The reference at `phase` (wrapped into [0, 1)): linear interpolation
    /// between the neighbouring frames, contacts from the nearer one.
    pub fn at(&self, phase: f64) -> ReferenceFrame {
        let p = phase.rem_euclid(1.0);
        let n = self.frames.len();
        let i = self.frames.partition_point(|f| f.phase <= p);
        let (a, b) = (&self.frames[(i + n - 1) % n], &self.frames[i % n]);
        let span = (b.phase - a.phase).rem_euclid(1.0);
        let w = if span > 0.0 { (p - a.phase).rem_euclid(1.0) / span } else { 0.0 };
        let (ra, rb) = (Self::row(a), Self::row(b));
        let mut row = [0.0; WIDTH];
        for k in 0..WIDTH {
            row[k] = ra[k] + w * (rb[k] - ra[k]);
        }
        row[0] = p;
        let mut f = Self::frame(&row);
        f.contact = if w < 0.5 { a.contact } else { b.contact };
        f
    }

    /// The CSV text: a `# period_s = ...` line, a header, one row per frame.
    pub fn to_csv(&self) -> String {
        let mut out = format!("# mes trot reference, period_s = {}\n{}\n", self.period_s, header().join(","));
        for f in &self.frames {
            let row: Vec<String> = Self::row(f).iter().map(|v| format!("{v:.6}")).collect();
            writeln!(out, "{}", row.join(",")).expect("writing to a String");
        }
        out
    }

    pub fn save(&self, path: &Path) -> Result<(), SimError> {
        std::fs::write(path, self.to_csv()).map_err(|source| SimError::Write { path: path.into(), source })
    }

    pub fn load(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: path.into(), source })?;
        Self::from_csv(&text, &path.display().to_string())
    }

    /// Parses [`Reference::to_csv`]'s format; errors name the file, line and column.
    pub fn from_csv(text: &str, file: &str) -> Result<Self, SimError> {
        let err = |line: usize, message: String| SimError::Parse {
            file: file.into(),
            message: format!("line {line}: {message}"),
        };
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
        let (n, first) = lines.next().ok_or_else(|| err(1, "empty file".into()))?;
        let period_s: f64 = first
            .strip_prefix("# mes trot reference, period_s = ")
            .and_then(|v| v.trim().parse().ok())
            .filter(|p: &f64| p.is_finite() && *p > 0.0)
            .ok_or_else(|| err(n, format!("expected `# mes trot reference, period_s = <seconds>`, found `{first}`")))?;
        let (n, head) = lines.next().ok_or_else(|| err(n + 1, "missing header".into()))?;
        let expected = header();
        let found: Vec<&str> = head.split(',').map(str::trim).collect();
        if found != expected {
            let k = found.iter().zip(&expected).position(|(a, b)| a != b).unwrap_or(found.len().min(expected.len()));
            let (f, e) =
                (found.get(k).copied().unwrap_or("<missing>"), expected.get(k).map(String::as_str).unwrap_or("<none>"));
            return Err(err(n, format!("header column {} is `{f}`, expected `{e}`", k + 1)));
        }
        let mut frames: Vec<ReferenceFrame> = Vec::new();
        for (n, line) in lines {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != WIDTH {
                return Err(err(n, format!("{} columns, expected {WIDTH}", cells.len())));
            }
            let mut row = [0.0; WIDTH];
            for (k, c) in cells.iter().enumerate() {
                row[k] = c.trim().parse().ok().filter(|v: &f64| v.is_finite()).ok_or_else(|| {
                    err(n, format!("column `{}` = `{}` is not a finite number", expected[k], c.trim()))
                })?;
            }
            if !(0.0..1.0).contains(&row[0]) || frames.last().is_some_and(|f| f.phase >= row[0]) {
                return Err(err(n, format!("phase {} must be in [0, 1) and increase", row[0])));
            }
            frames.push(Self::frame(&row));
        }
        if frames.len() < 2 {
            let found = match frames.len() {
                0 => "no frames".to_string(),
                n => format!("only {n} frame"),
            };
            let message = format!("{found} after the header; a reference needs at least two rows");
            return Err(SimError::Parse { file: file.into(), message });
        }
        Ok(Self { period_s, frames })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference() -> Reference {
        let samples: Vec<(f64, Measurement)> = (0..100)
            .map(|k| {
                let t = k as f64 * 0.04;
                let mut m = Measurement::default();
                m.q[0] = (std::f64::consts::TAU * t / 0.5).sin();
                m.foot_contact[0] = (t / 0.5).rem_euclid(1.0) < 0.5;
                m.base_pos[2] = 0.43;
                (t, m)
            })
            .collect();
        Reference::from_samples(&samples, 0.5, 25).unwrap()
    }

    #[test]
    fn csv_round_trips_and_interpolates() {
        let r = reference();
        assert_eq!(r.frames().len(), 25);
        let back = Reference::from_csv(&r.to_csv(), "r.csv").unwrap();
        assert_eq!(back.frames().len(), 25);
        let f = back.at(0.25);
        assert!((f.q[0] - 1.0).abs() < 0.02, "{}", f.q[0]);
        assert!(back.at(0.1).contact[0] && !back.at(0.7).contact[0]);
        assert!((back.at(1.02).q[0] - back.at(0.02).q[0]).abs() < 1e-9, "wraps");
        let mid = back.at(0.98);
        assert!(mid.q[0] < 0.0 && mid.q[0] > -0.2, "interpolates across the wrap: {}", mid.q[0]);
    }

    #[test]
    fn a_failed_write_says_write() {
        // A directory in the way: writing fails, and the error must not say "cannot read".
        let dir = std::env::temp_dir().join(format!("mes-ref-write-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = reference().save(&dir).unwrap_err().to_string();
        assert!(err.contains("cannot write") && !err.contains("cannot read"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn malformed_files_name_line_and_column() {
        let text = reference().to_csv();
        let err = Reference::from_csv("", "r.csv").unwrap_err().to_string();
        assert!(err.contains("r.csv") && err.contains("empty"), "{err}");
        let err = Reference::from_csv(&text.replace("q_LF_HFE", "q_LF_HIP"), "r.csv").unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("q_LF_HIP") && err.contains("q_LF_HFE"), "{err}");
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        lines[4] = lines[4].replacen("0.", "x.", 1);
        let err = Reference::from_csv(&lines.join("\n"), "r.csv").unwrap_err().to_string();
        assert!(err.contains("line 5") && err.contains("`phase`"), "{err}");
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        lines[5] = lines[5].rsplit_once(',').unwrap().0.to_string();
        let err = Reference::from_csv(&lines.join("\n"), "r.csv").unwrap_err().to_string();
        assert!(err.contains("line 6") && err.contains("44 columns"), "{err}");
    }

    #[test]
    fn a_reference_without_frames_says_so_and_names_the_file() {
        // Issue 16, item 10: a header with no rows said "line 0: needs at least two frames".
        let text = reference().to_csv();
        let head: String = text.lines().take(2).map(|l| format!("{l}\n")).collect();
        let err = Reference::from_csv(&head, "trot.csv").unwrap_err().to_string();
        assert!(err.starts_with("trot.csv: ") && err.contains("no frames"), "{err}");
        assert!(!err.contains("line 0"), "{err}");
        let one: String = text.lines().take(3).map(|l| format!("{l}\n")).collect();
        let err = Reference::from_csv(&one, "trot.csv").unwrap_err().to_string();
        assert!(err.starts_with("trot.csv: ") && err.contains("1 frame") && !err.contains("line 0"), "{err}");
        // Through `load`, the path is named.
        let path = std::env::temp_dir().join(format!("mes-ref-empty-{}.csv", std::process::id()));
        std::fs::write(&path, &head).unwrap();
        let err = Reference::load(&path).unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(err.contains(&path.display().to_string()) && err.contains("no frames"), "{err}");
    }
}
