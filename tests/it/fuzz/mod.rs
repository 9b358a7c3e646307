//! Fuzzing of the parsers that read user files (issue 16): mutated copies
//! of the shipped files fed to the reward-config, reference-CSV, URDF and
//! safetensors parsers. No panic, no hang, every failure an error; what is
//! accepted must be usable. `MES_FUZZ_CASES` sets the cases per parser
//! (CI: a few thousand; docs/RELIABILITY.md records a 100k run).

mod checkpoint;
mod mutate;
mod nn;
mod pipeline;
mod reward;
mod sim;
