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

/// A positive, finite number (`tsne --perplexity`), with a message that
/// says so.
pub fn parse_positive(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive, finite number")),
    }
}

/// A thread count (`evaluate --threads`): 1 to 256, as `train.threads`.
pub fn parse_threads(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(v) if (1..=256).contains(&v) => Ok(v),
        _ => Err(format!("`{s}` is not a thread count: give a whole number from 1 to 256")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_out_of_range_are_refused_with_what_is_wanted() {
        for bad in ["0", "-1", "nan", "inf", "x"] {
            assert!(parse_positive(bad).unwrap_err().contains("positive, finite"), "{bad}");
        }
        assert_eq!(parse_positive(" 30 "), Ok(30.0));
        for bad in ["0", "257", "-2", "two"] {
            assert!(parse_threads(bad).unwrap_err().contains("1 to 256"), "{bad}");
        }
        assert_eq!(parse_threads("2"), Ok(2));
    }
}
