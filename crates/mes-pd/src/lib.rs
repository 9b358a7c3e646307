//! mes-pd: the joint-level control of Multi-Expert Synthesis (section 3.1).
//!
//! - [`PdController`]: the PD law of eq. 1 with per-joint [`PdGains`] and
//!   torque clamping from [`JointLimits`].
//! - [`Butterworth`]: low-pass design of any order as cascaded second-order
//!   sections (bilinear transform with pre-warping, as `scipy.signal.butter`);
//!   [`FilterBank`] runs it channel by channel and resets without transient.
//! - [`propose_cutoff`]: a cutoff from the spectrum of an idle recording
//!   (section 3.2.1).
//! - [`ActionShaper`]: low-pass filtered, position- and rate-limited targets.
//! - [`MultiRateLoop`]: one policy step (25 Hz) drives 16 PD ticks (400 Hz)
//!   through the [`Plant`] trait; a tick does not allocate.
//! - [`PdConfig`]: joints and loop rates from a validated TOML file.
//!
//! Eq. 1 for two joints, `tau = Kp (q_d - q) - Kd qdot`; the second torque
//! is clamped to the actuator's `tau_max`:
//!
//! ```
//! use mes_pd::{JointConfig, JointLimits, PdController, PdGains};
//!
//! let joint = |name: &str| JointConfig {
//!     name: name.into(),
//!     gains: PdGains { kp: 100.0, kd: 2.0 },
//!     limits: JointLimits { q_min: -1.0, q_max: 1.0, tau_max: 40.0, rate_max: 10.0 },
//! };
//! let pd = PdController::new(&[joint("hip"), joint("knee")])?;
//! let mut tau = [0.0; 2];
//! pd.torques(&[0.3, 0.9], &[0.1, -0.5], &[1.0, 0.0], &mut tau);
//! assert!((tau[0] - (100.0 * 0.2 - 2.0 * 1.0)).abs() < 1e-12); // 18 N m
//! assert_eq!(tau[1], 40.0); // 140 N m asked
//! # Ok::<(), mes_pd::PdError>(())
//! ```

mod butterworth;
mod config;
mod cutoff;
mod error;
mod filter_bank;
mod joint;
mod multirate;
mod pd;
mod shaping;

pub use butterworth::{Biquad, Butterworth, FilterConfig};
pub use config::PdConfig;
pub use cutoff::{CutoffConfig, CutoffEstimate, propose_cutoff, welch_psd};
pub use error::PdError;
pub use filter_bank::FilterBank;
pub use joint::{JointConfig, JointLimits, PdGains};
pub use multirate::{LoopConfig, MultiRateLoop, Plant};
pub use pd::{PdController, pd_torque};
pub use shaping::ActionShaper;
