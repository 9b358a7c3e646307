//! The one integration-test binary of the workspace: behaviour that spans
//! crates, and properties (like "does not allocate") that need a global
//! allocator of their own.

mod alloc;
mod fuzz;
mod nn;
mod pd;
mod reward;
mod sim;
mod statesel;
