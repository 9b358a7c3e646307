//! Who may write a pipeline's directory (see `mes_sac::run_dir`).

use std::path::Path;

use crate::error::Result;

/// Claims `out` for a pipeline ([`mes_sac::run_dir::claim`]). A pipeline
/// directory from before the marker existed (it holds `pipeline.json`,
/// `experts/` or `stage2/` and nothing else of a user's) is adopted, so
/// it resumes as it did.
pub(super) fn claim_pipeline_dir(out: &Path) -> Result<()> {
    let ours = ["pipeline.json", "experts", "stage2", mes_sac::run_dir::RUN_LOCK];
    let legacy = !mes_sac::run_dir::is_marked(out)
        && std::fs::read_dir(out).is_ok_and(|entries| {
            let names: Vec<String> = entries.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
            names.iter().any(|n| n != mes_sac::run_dir::RUN_LOCK) && names.iter().all(|n| ours.contains(&n.as_str()))
        });
    if legacy {
        mes_sac::run_dir::mark(out, "pipeline")?;
    }
    mes_sac::run_dir::claim(out, "pipeline", false)?;
    Ok(())
}
