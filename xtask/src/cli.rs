//! Command-line value parsers shared by the commands.

/// A count on the command line (`--episodes`): a whole number >= 0, with
/// a message that says so.
pub fn parse_count(s: &str) -> Result<usize, String> {
    s.trim().parse().map_err(|_| format!("`{s}` is not a count: give a whole number of at least 0"))
}

/// `--seed` of every command: a whole number in `0..=u64::MAX`, with a
/// message that says so (clap alone reads `-1` as an unknown flag).
pub fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim().parse().map_err(|_| format!("`{s}` is not a seed: seeds are whole numbers from 0 to {}", u64::MAX))
}
