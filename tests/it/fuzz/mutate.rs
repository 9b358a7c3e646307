//! Seeded mutations of real input files, and the harness that feeds them to
//! a parser: no panic, no hang, every failure an `Err` that names the file.
//!
//! Shared by the fuzz tests of mes-reward, mes-sim and mes-nn (each crate's
//! `tests/fuzz.rs`; the other two include this file by path).
//!
//! - `MES_FUZZ_CASES`: cases per parser (default: each test's own, a few
//!   hundred to a few thousand, so the set stays well under 30 s in a dev build).
//! - `MES_FUZZ_SEED`: base seed (default 16). Case `k` of parser `p` draws from
//!   its own generator, seeded from (seed, p, k), so one case reruns alone.
//! - `MES_FUZZ_KINDS`: how many of the commonest error kinds a run prints
//!   (default 8; `--nocapture` to see them), to judge how deep cases reach.
//!
//! A panicking input is saved to the temporary directory and named in the
//! failure; all distinct panics of a run are listed, not only the first.
#![allow(dead_code)]

use std::cell::{Cell, RefCell};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::ops::Range;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub type Rng = ChaCha8Rng;

/// Tokens a number is replaced by: non-finite, huge, negative, zero, tiny,
/// past integer limits, and not numbers at all.
pub const NUMBERS: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "+inf",
    "infinity",
    "1e308",
    "1e999",
    "-1e999",
    "-1",
    "-0",
    "0",
    "0.0",
    "1e-320",
    "-1e-300",
    "1",
    "2",
    "3",
    "255",
    "65536",
    "4294967296",
    "2147483648",
    "9223372036854775807",
    "18446744073709551615",
    "18446744073709551616",
    "100000000000000000000000",
    "1000000",
    "999999999999",
    "-9999999",
    "0.5",
    "0x10",
    "1_000",
    "1e",
    ".",
    "",
];

/// Single characters that matter to the formats fuzzed here.
const SPECIALS: &[u8] = b"<>\"'=,.;:#/\\[]{}\n\r\t \0-+eE0123456789";

/// Cases per parser: `MES_FUZZ_CASES`, else `default`.
pub fn cases(default: usize) -> usize {
    std::env::var("MES_FUZZ_CASES").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(default)
}

fn base_seed() -> u64 {
    std::env::var("MES_FUZZ_SEED").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(16)
}

/// The generator of case `case` of parser `parser`.
pub fn rng_for(parser: &str, case: usize) -> Rng {
    // FNV-1a over the name, then the seed and the case: stable everywhere.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in parser.bytes().chain(base_seed().to_le_bytes()).chain((case as u64).to_le_bytes()) {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    Rng::seed_from_u64(h)
}

/// One to four mutations of `input`; positions are drawn inside `focus`
/// nine times in ten (the header of a binary file, say), else anywhere.
pub fn mutate(rng: &mut Rng, input: &[u8], focus: Range<usize>) -> Vec<u8> {
    let mut b = input.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let focus = focus.start.min(b.len())..focus.end.min(b.len());
        mutate_once(rng, &mut b, focus);
    }
    b
}

/// [`mutate`] over the whole input.
pub fn mutate_all(rng: &mut Rng, input: &[u8]) -> Vec<u8> {
    mutate(rng, input, 0..input.len())
}

fn pos(rng: &mut Rng, len: usize, focus: &Range<usize>) -> usize {
    if !focus.is_empty() && rng.random_bool(0.9) {
        rng.random_range(focus.start..=focus.end)
    } else {
        rng.random_range(0..=len)
    }
}

/// Byte ranges of the lines inside `focus`, newline excluded.
fn lines(b: &[u8], focus: &Range<usize>) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = focus.start;
    for i in focus.clone() {
        if b[i] == b'\n' {
            out.push(start..i);
            start = i + 1;
        }
    }
    out.push(start..focus.end);
    out
}

/// Byte ranges of the numbers inside `focus`: maximal runs of
/// `[0-9.eE+-]` that hold a digit and do not continue a word.
fn numbers(b: &[u8], focus: &Range<usize>) -> Vec<Range<usize>> {
    let numeric = |c: u8| c.is_ascii_digit() || matches!(c, b'.' | b'e' | b'E' | b'+' | b'-');
    let mut out = Vec::new();
    let mut i = focus.start;
    while i < focus.end {
        if numeric(b[i]) && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')) {
            let start = i;
            while i < focus.end && numeric(b[i]) {
                i += 1;
            }
            if b[start..i].iter().any(u8::is_ascii_digit) {
                out.push(start..i);
            }
        } else {
            i += 1;
        }
    }
    out
}

/// Any byte one time in four, else printable ASCII, so most text stays UTF-8
/// and reaches the parser rather than the UTF-8 check.
fn random_byte(rng: &mut Rng) -> u8 {
    if rng.random_bool(0.25) { rng.random() } else { rng.random_range(0x20..0x7f) }
}

fn mutate_once(rng: &mut Rng, b: &mut Vec<u8>, focus: Range<usize>) {
    let len = b.len();
    match rng.random_range(0..13) {
        // Flip one bit.
        0 if len > 0 => {
            let i = pos(rng, len - 1, &(focus.start..focus.end.saturating_sub(1)));
            b[i.min(len - 1)] ^= 1 << rng.random_range(0..8);
        }
        // Overwrite one byte.
        1 if len > 0 => {
            let i = pos(rng, len - 1, &(focus.start..focus.end.saturating_sub(1))).min(len - 1);
            b[i] = random_byte(rng);
        }
        // Truncate.
        2 => {
            let i = pos(rng, len, &focus);
            b.truncate(i);
        }
        // Insert random bytes.
        3 => {
            let i = pos(rng, len, &focus);
            let n = rng.random_range(1..=8);
            let bytes: Vec<u8> = (0..n).map(|_| random_byte(rng)).collect();
            b.splice(i..i, bytes);
        }
        // Insert a character that means something to the format.
        4 => {
            let i = pos(rng, len, &focus);
            b.insert(i, SPECIALS[rng.random_range(0..SPECIALS.len())]);
        }
        // Delete a range.
        5 if len > 0 => {
            let i = pos(rng, len - 1, &(focus.start..focus.end.saturating_sub(1))).min(len - 1);
            let j = (i + rng.random_range(1..=16)).min(len);
            b.drain(i..j);
        }
        // Duplicate, delete or swap lines.
        6..=8 => {
            let ls = lines(b, &focus);
            let a = ls[rng.random_range(0..ls.len())].clone();
            let line: Vec<u8> = b[a.clone()].to_vec();
            match rng.random_range(0..3) {
                0 => {
                    let mut dup = line;
                    dup.push(b'\n');
                    b.splice(a.start..a.start, dup);
                }
                1 => {
                    let end = (a.end + 1).min(b.len());
                    b.drain(a.start..end);
                }
                _ => {
                    let c = ls[rng.random_range(0..ls.len())].clone();
                    if c.start > a.end {
                        let other = b[c.clone()].to_vec();
                        b.splice(c, line);
                        b.splice(a, other);
                    }
                }
            }
        }
        // Replace a number by a bad one.
        9..=10 => {
            let ns = numbers(b, &focus);
            if !ns.is_empty() {
                let r = ns[rng.random_range(0..ns.len())].clone();
                b.splice(r, NUMBERS[rng.random_range(0..NUMBERS.len())].bytes());
            }
        }
        // Replace a number by a random one of any magnitude and sign.
        11 => {
            let ns = numbers(b, &focus);
            if !ns.is_empty() {
                let r = ns[rng.random_range(0..ns.len())].clone();
                let v = match rng.random_range(0..3) {
                    0 => rng.random_range(-3i64..100_000).to_string(),
                    1 => rng.random::<u64>().to_string(),
                    _ => format!("{:e}", rng.random_range(-1.0f64..1.0) * 10f64.powi(rng.random_range(-320..320))),
                };
                b.splice(r, v.into_bytes());
            }
        }
        // Copy a chunk elsewhere.
        _ if len > 0 => {
            let i = pos(rng, len - 1, &(focus.start..focus.end.saturating_sub(1))).min(len - 1);
            let j = (i + rng.random_range(1..=64)).min(len);
            let chunk = b[i..j].to_vec();
            let k = pos(rng, len, &focus);
            b.splice(k..k, chunk);
        }
        _ => {}
    }
}

thread_local! {
    static IN_FUZZ: Cell<bool> = const { Cell::new(false) };
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// One global hook: inside a fuzz loop a panic is recorded, not printed.
fn install_hook() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let default = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_FUZZ.with(Cell::get) {
                LAST_PANIC.with(|p| *p.borrow_mut() = Some(info.to_string()));
            } else {
                default(info);
            }
        }));
    });
}

/// What one parser's run saw.
#[derive(Debug)]
pub struct Tally {
    pub cases: usize,
    pub ok: usize,
    pub err: usize,
    pub elapsed: Duration,
    pub slowest: Duration,
}

/// A case slower than this is reported as a hang (inputs are a few kB).
const HANG: Duration = Duration::from_secs(2);

/// Feeds `cases` inputs from `generate` to `check`, each under
/// `catch_unwind`. `check` returns `Ok` or the error's message, which must
/// contain `names` (the file); a panic, a case slower than [`HANG`], or an
/// error that does not name the file fails the test after the whole run,
/// with every distinct fault listed and its first input saved.
pub fn run(
    parser: &str,
    cases: usize,
    names: &str,
    mut generate: impl FnMut(&mut Rng) -> Vec<u8>,
    mut check: impl FnMut(&[u8]) -> Result<(), String>,
) -> Tally {
    install_hook();
    let started = Instant::now();
    let mut tally = Tally { cases, ok: 0, err: 0, elapsed: Duration::ZERO, slowest: Duration::ZERO };
    // Distinct faults (a panic's location, an error's kind) -> first case, count, first message.
    let mut faults: HashMap<String, (usize, usize, String)> = HashMap::new();
    let mut kinds: HashMap<String, usize> = HashMap::new();
    let mut fault = |key: String, what: String, case: usize, input: &[u8]| {
        let entry = faults.entry(key).or_insert((case, 0, what));
        if entry.1 == 0 {
            let path = std::env::temp_dir().join(format!("mes-fuzz-{parser}-case{case}.bin"));
            let _ = std::fs::write(&path, input);
        }
        entry.1 += 1;
    };
    for case in 0..cases {
        let input = generate(&mut rng_for(parser, case));
        let t = Instant::now();
        IN_FUZZ.with(|f| f.set(true));
        let outcome = catch_unwind(AssertUnwindSafe(|| check(&input)));
        IN_FUZZ.with(|f| f.set(false));
        let dt = t.elapsed();
        tally.slowest = tally.slowest.max(dt);
        if dt > HANG {
            fault("hang".into(), format!("hang: one case took {dt:?}"), case, &input);
        }
        match outcome {
            Ok(Ok(())) => tally.ok += 1,
            Ok(Err(message)) => {
                tally.err += 1;
                // The error's kind: its first and last lines without the file name, digits masked.
                let message_lines: Vec<&str> = message.lines().filter(|l| !l.trim().is_empty()).collect();
                let (first, last) = (message_lines.first().copied(), message_lines.last().copied());
                let mut kind: String = first.unwrap_or_default().replace(names, "").chars().take(60).collect();
                if message_lines.len() > 1 {
                    kind =
                        format!("{kind} .. {}", last.unwrap_or_default().trim().chars().take(40).collect::<String>());
                }
                let kind: String = kind.chars().map(|c| if c.is_ascii_digit() { '#' } else { c }).collect();
                if !message.contains(names) {
                    fault(
                        format!("unnamed: {kind}"),
                        format!("error does not name `{names}`: {message}"),
                        case,
                        &input,
                    );
                }
                *kinds.entry(kind).or_default() += 1;
            }
            Err(_) => {
                let what = LAST_PANIC.with(|p| p.borrow_mut().take()).unwrap_or_else(|| "panic".into());
                // "panicked at FILE:LINE:COL:\nMESSAGE": one fault per location.
                let at = what.lines().next().unwrap_or_default().to_string();
                fault(at, format!("panic: {what}"), case, &input);
            }
        }
    }
    tally.elapsed = started.elapsed();
    println!(
        "fuzz {parser}: {} cases, {} Ok, {} Err, {:.2} s, slowest case {:.1} ms, seed {}",
        tally.cases,
        tally.ok,
        tally.err,
        tally.elapsed.as_secs_f64(),
        tally.slowest.as_secs_f64() * 1e3,
        base_seed()
    );
    let mut kinds: Vec<_> = kinds.into_iter().collect();
    kinds.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    // The commonest error kinds (`MES_FUZZ_KINDS`, default 8), to see how deep the cases reach.
    let shown = std::env::var("MES_FUZZ_KINDS").ok().and_then(|v| v.parse().ok()).unwrap_or(8);
    for (kind, n) in kinds.iter().take(shown) {
        println!("    {n:>7} x {kind:?}");
    }
    if !faults.is_empty() {
        let mut report =
            format!("fuzz {parser}: {} distinct fault(s) (MES_FUZZ_SEED={}):\n", faults.len(), base_seed());
        let mut faults: Vec<_> = faults.into_iter().collect();
        faults.sort_by_key(|(_, (case, _, _))| *case);
        for (_, (case, n, what)) in faults.iter().take(20) {
            let path = std::env::temp_dir().join(format!("mes-fuzz-{parser}-case{case}.bin"));
            writeln!(report, "- case {case} ({n} cases): {what}\n  input saved to {}", path.display()).unwrap();
        }
        panic!("{report}");
    }
    tally
}
