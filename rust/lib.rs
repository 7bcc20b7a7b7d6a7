//! # sapsom_rs
//!
//! State-action-prediction self-organizing maps (SapSom, Stetter & Lang,
//! "Learning intuitive physics and one-shot imitation using
//! state-action-prediction self-organizing maps"): a Kohonen map represents
//! states, one transition matrix per action learns which unit follows which,
//! and an agent plans by walking the learned transitions towards a goal shown
//! once.
//!
//! The crate is a plain Rust library (no Python needed, for embedded
//! inference) and, with the `python` feature that maturin enables, the
//! `sapsom_rs._core` extension module.
//!
//! ```
//! use sapsom_rs::{CartPole, Goal, Params, SapSom};
//!
//! // Learn from random pushes ("playful exploration") on the native CartPole.
//! let mut model = SapSom::new(&Params { rows: 8, cols: 8, ..Default::default() }.check()?);
//! let mut pole = CartPole::new(0);
//! let mut coin = 0x9e3779b97f4a7c15u64;
//! for episode in 0..30 {
//!     let mut states: Vec<f32> = pole.reset(Some(episode)).to_vec();
//!     let mut actions = Vec::new();
//!     loop {
//!         coin ^= coin << 13; coin ^= coin >> 7; coin ^= coin << 17;
//!         let action = (coin & 1) as usize;
//!         let (obs, fell) = pole.step(action)?;
//!         actions.push(action);
//!         states.extend_from_slice(&obs);
//!         if fell { break; }
//!     }
//!     model.train_episode(&states, &actions, true)?;
//! }
//!
//! // Plan: balance the pole, goal (0, 0, 0, 0) with precision (0, 0, 1, 1).
//! let goal = Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true)?;
//! let obs = pole.reset(Some(99));
//! let action = model.act(&obs, &goal, 1)?;
//! let predicted = model.predict(&obs, &[action], sapsom_rs::Readout::Mode)?;
//! assert_eq!(predicted.len(), 4);
//!
//! // Save and load: the same predictions.
//! let bytes = model.to_bytes();
//! let loaded = SapSom::from_bytes(&bytes)?;
//! assert_eq!(loaded.act(&obs, &goal, 1)?, action);
//! # Ok::<(), sapsom_rs::Error>(())
//! ```
//!
//! [`SapSom`], [`Goal`], [`Params`] and [`CartPole`] check everything they
//! are given and answer with an [`Error`], never a panic. The modules
//! [`som`] and [`transitions`] expose the model's building blocks (for
//! benchmarks and research code); their methods trust their inputs (a state
//! of D finite entries, an action in range), which [`SapSom`] checks before
//! calling them.

#![deny(missing_docs)]

pub mod cartpole;
mod compiled;
pub mod control;
pub mod error;
pub mod explore;
pub mod file;
pub mod grid;
mod kernels;
pub mod linear;
pub mod model;
pub mod params;
pub mod planner;
pub mod policy;
pub mod readout;
pub mod rest;
mod rng;
pub mod schedule;
pub mod som;
pub mod transitions;

#[cfg(feature = "python")]
mod python;

pub use cartpole::CartPole;
pub use control::ControlRun;
pub use error::{Error, Result};
pub use model::{Counters, Ending, EpisodeStats, SapSom};
pub use params::{CheckedParams, Params};
pub use planner::{AtEnd, Goal, MAX_HORIZON, Plan, Planner, PlannerKind};
pub use readout::Readout;
pub use schedule::Schedule;
