//! Control of the native CartPole by a compiled planner, many episodes at once.
//!
//! Each episode: observe (the f32 observation, as an agent on gymnasium
//! would), find the winner, take the planner's first action, step; until the
//! pole falls or `max_steps` steps have been made. The goal is compiled once
//! for all episodes (learning is off); episodes are split into contiguous blocks, one per core,
//! each writing its own rows of the output, so results do not depend on the
//! number of threads.

use std::num::NonZeroUsize;

use crate::cartpole::CartPole;
use crate::error::{Result, value_error};
use crate::model::SapSom;
use crate::planner::{Goal, Planner, PlannerKind};

/// Most states [`SapSom::control_cartpole`] records in one call
/// (`episodes * (max_steps + 1)`, 40 bytes each: four f64 and an action).
pub const MAX_RECORDED_STATES: usize = 1 << 24;

/// The episodes of one [`SapSom::control_cartpole`] call.
#[derive(Clone, Debug, PartialEq)]
pub struct ControlRun {
    /// Steps made in each episode.
    pub steps: Vec<usize>,
    /// Whether each episode ended by the pole falling (not by the cap).
    pub terminated: Vec<bool>,
    /// Row-major (episodes, max_steps + 1, 4) f64 states, NaN past the end.
    pub states: Vec<f64>,
    /// Row-major (episodes, max_steps) actions, -1 past the end.
    pub actions: Vec<i64>,
    /// The step cap.
    pub max_steps: usize,
}

/// One episode's rows of the output.
struct EpisodeRows<'a> {
    steps: &'a mut usize,
    terminated: &'a mut bool,
    states: &'a mut [f64],
    actions: &'a mut [i64],
}

impl SapSom {
    /// [`Planner::control_cartpole`] with `goal` compiled for `kind`.
    pub fn control_cartpole(
        &self,
        goal: &Goal,
        seeds: &[u64],
        initial_states: Option<&[[f64; 4]]>,
        kind: PlannerKind,
        max_steps: usize,
    ) -> Result<ControlRun> {
        check_cartpole(self.params().dim(), self.params().n_actions())?;
        self.planner(goal, kind)?
            .control_cartpole(seeds, initial_states, max_steps)
    }
}

fn check_cartpole(dim: usize, n_actions: usize) -> Result<()> {
    if dim != 4 || n_actions != 2 {
        return Err(value_error!(
            "CartPole control needs dim = 4 and n_actions = 2, the model has {dim} and {n_actions}"
        ));
    }
    Ok(())
}

impl Planner {
    /// Runs one control episode per seed (each CartPole resets from its
    /// seed's stream, or starts at `initial_states[i]` when given), each
    /// capped at `max_steps`.
    pub fn control_cartpole(
        &self,
        seeds: &[u64],
        initial_states: Option<&[[f64; 4]]>,
        max_steps: usize,
    ) -> Result<ControlRun> {
        check_cartpole(self.som().dim(), self.next_units().n_actions())?;
        if let Some(starts) = initial_states {
            if starts.len() != seeds.len() {
                return Err(value_error!(
                    "initial_states must have one row per seed ({}), got {}",
                    seeds.len(),
                    starts.len()
                ));
            }
            if let Some(i) = starts.iter().position(|s| s.iter().any(|v| !v.is_finite())) {
                return Err(value_error!(
                    "initial_states must be finite, row {i} is not"
                ));
            }
        }
        let recorded = (max_steps.checked_add(1)).and_then(|m| m.checked_mul(seeds.len()));
        if max_steps == 0 || recorded.is_none_or(|r| r > MAX_RECORDED_STATES) {
            return Err(value_error!(
                "max_steps must be >= 1 and episodes * (max_steps + 1) at most \
                 {MAX_RECORDED_STATES}, got {} episodes of max_steps = {max_steps}",
                seeds.len()
            ));
        }
        let n = seeds.len();
        let mut run = ControlRun {
            steps: vec![0; n],
            terminated: vec![false; n],
            states: vec![f64::NAN; n * (max_steps + 1) * 4],
            actions: vec![-1; n * max_steps],
            max_steps,
        };
        let rows: Vec<EpisodeRows<'_>> = run
            .steps
            .iter_mut()
            .zip(run.terminated.iter_mut())
            .zip(run.states.chunks_exact_mut((max_steps + 1) * 4))
            .zip(run.actions.chunks_exact_mut(max_steps))
            .map(|(((steps, terminated), states), actions)| EpisodeRows {
                steps,
                terminated,
                states,
                actions,
            })
            .collect();
        let threads = std::thread::available_parallelism().map_or(1, NonZeroUsize::get);
        let block = n.div_ceil(threads).max(1);
        let run_block = |first: usize, block: Vec<EpisodeRows<'_>>| {
            let mut scratch = vec![0.0; self.som().grid().len()];
            for (i, out) in block.into_iter().enumerate() {
                let episode = first + i;
                let mut pole = CartPole::new(seeds[episode]);
                if let Some(starts) = initial_states {
                    pole.set_state(starts[episode])
                        .expect("checked finite above");
                }
                self.run_episode(&mut pole, &mut scratch, out);
            }
        };
        if n <= block {
            // One block: no thread to spawn.
            run_block(0, rows);
        } else {
            let mut rows = rows;
            std::thread::scope(|scope| {
                let mut first = 0;
                while !rows.is_empty() {
                    let rest = rows.split_off(block.min(rows.len()));
                    let mine = std::mem::replace(&mut rows, rest);
                    let (start, run_block) = (first, &run_block);
                    first += mine.len();
                    scope.spawn(move || run_block(start, mine));
                }
            });
        }
        Ok(run)
    }

    fn run_episode(&self, pole: &mut CartPole, scratch: &mut [f32], out: EpisodeRows<'_>) {
        out.states[..4].copy_from_slice(&pole.state());
        let mut obs = pole.observation();
        for t in 0..out.actions.len() {
            let action = self.act_from_unit(self.som().winner(&obs, scratch));
            let (next, fell) = pole.step(action).expect("the planner returns 0 or 1");
            out.actions[t] = action as i64;
            out.states[(t + 1) * 4..(t + 2) * 4].copy_from_slice(&pole.state());
            *out.steps = t + 1;
            if fell {
                *out.terminated = true;
                return;
            }
            obs = next;
        }
    }
}
