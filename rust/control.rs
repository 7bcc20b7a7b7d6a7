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
use crate::model::{Ending, SapSom};
use crate::planner::{Goal, Planner, PlannerKind, Scratch};
use crate::readout::Readout;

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
    /// [`Planner::control_cartpole`] with `goal` compiled for `kind` on
    /// `readout` ([`Self::planner_for`]).
    pub fn control_cartpole(
        &self,
        goal: &Goal,
        seeds: &[u64],
        initial_states: Option<&[[f64; 4]]>,
        kind: PlannerKind,
        readout: Readout,
        max_steps: usize,
    ) -> Result<ControlRun> {
        check_cartpole(self.params().dim(), self.params().n_actions())?;
        self.planner_for(goal, kind, readout)?
            .control_cartpole(seeds, initial_states, max_steps)
    }

    /// Control with learning on: the episodes of
    /// [`Self::control_cartpole`], one after the other, each streamed into
    /// the model as it happens ([`Self::begin_episode`], one
    /// [`Self::observe`] per step, [`Self::end_episode_as`], terminated where
    /// the pole fell), every decision
    /// taken by the planner refreshed on the model as it is at that step
    /// ([`Self::planner`]: the next-unit table and the chain are kept
    /// current column by column, value iteration restarts from the last
    /// values; a rollout planner's local maps are compiled anew after each
    /// step, about 50 us at 16 x 16).
    #[allow(clippy::too_many_arguments)]
    pub fn control_cartpole_online(
        &mut self,
        goal: &Goal,
        seeds: &[u64],
        initial_states: Option<&[[f64; 4]]>,
        kind: PlannerKind,
        readout: Readout,
        max_steps: usize,
    ) -> Result<ControlRun> {
        check_cartpole(self.params().dim(), self.params().n_actions())?;
        self.refuse_open_episode("control with learning")?;
        self.planner_for(goal, kind, readout)?;
        let mut run = ControlRun::new(seeds.len(), initial_states, max_steps)?;
        for (episode, mut out) in run.rows().into_iter().enumerate() {
            let mut pole = start(seeds[episode], initial_states.map(|s| s[episode]));
            out.states[..4].copy_from_slice(&pole.state());
            let mut obs = pole.observation();
            self.begin_episode(&obs, true)?;
            let mut ending = Ending::Truncated;
            for t in 0..out.actions.len() {
                let planner = self.planner_for(goal, kind, readout)?;
                let action = planner.decide(&obs, &mut planner.scratch());
                let (next, fell) = pole.step(action).expect("the planner returns 0 or 1");
                self.observe(action, &next)?;
                if fell {
                    ending = Ending::Terminated;
                }
                if out.record(t, action, &pole, fell) {
                    break;
                }
                obs = next;
            }
            self.end_episode_as(ending)?;
        }
        Ok(run)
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

/// A CartPole reset from `seed`'s stream, or set to `state`.
fn start(seed: u64, state: Option<[f64; 4]>) -> CartPole {
    let mut pole = CartPole::new(seed);
    if let Some(state) = state {
        pole.set_state(state)
            .expect("checked finite by ControlRun::new");
    }
    pole
}

impl ControlRun {
    /// Empty records for `episodes` episodes of at most `max_steps` steps,
    /// after checking the arguments of a control call.
    fn new(episodes: usize, initial_states: Option<&[[f64; 4]]>, max_steps: usize) -> Result<Self> {
        if let Some(starts) = initial_states {
            if starts.len() != episodes {
                return Err(value_error!(
                    "initial_states must have one row per seed ({episodes}), got {}",
                    starts.len()
                ));
            }
            if let Some(i) = starts.iter().position(|s| s.iter().any(|v| !v.is_finite())) {
                return Err(value_error!(
                    "initial_states must be finite, row {i} is not"
                ));
            }
        }
        let recorded = (max_steps.checked_add(1)).and_then(|m| m.checked_mul(episodes));
        if max_steps == 0 || recorded.is_none_or(|r| r > MAX_RECORDED_STATES) {
            return Err(value_error!(
                "max_steps must be >= 1 and episodes * (max_steps + 1) at most \
                 {MAX_RECORDED_STATES}, got {episodes} episodes of max_steps = {max_steps}"
            ));
        }
        Ok(Self {
            steps: vec![0; episodes],
            terminated: vec![false; episodes],
            states: vec![f64::NAN; episodes * (max_steps + 1) * 4],
            actions: vec![-1; episodes * max_steps],
            max_steps,
        })
    }

    /// Each episode's rows of the output.
    fn rows(&mut self) -> Vec<EpisodeRows<'_>> {
        let m = self.max_steps;
        self.steps
            .iter_mut()
            .zip(self.terminated.iter_mut())
            .zip(self.states.chunks_exact_mut((m + 1) * 4))
            .zip(self.actions.chunks_exact_mut(m))
            .map(|(((steps, terminated), states), actions)| EpisodeRows {
                steps,
                terminated,
                states,
                actions,
            })
            .collect()
    }
}

impl EpisodeRows<'_> {
    /// Records step `t` (its action and the state it led to); true when the
    /// pole fell.
    fn record(&mut self, t: usize, action: usize, pole: &CartPole, fell: bool) -> bool {
        self.actions[t] = action as i64;
        self.states[(t + 1) * 4..(t + 2) * 4].copy_from_slice(&pole.state());
        *self.steps = t + 1;
        *self.terminated = fell;
        fell
    }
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
        let n = seeds.len();
        let mut run = ControlRun::new(n, initial_states, max_steps)?;
        let rows = run.rows();
        let threads = std::thread::available_parallelism().map_or(1, NonZeroUsize::get);
        let block = n.div_ceil(threads).max(1);
        let run_block = |first: usize, block: Vec<EpisodeRows<'_>>| {
            let mut scratch = self.scratch();
            for (i, out) in block.into_iter().enumerate() {
                let episode = first + i;
                let mut pole = start(seeds[episode], initial_states.map(|s| s[episode]));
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

    fn run_episode(&self, pole: &mut CartPole, scratch: &mut Scratch, mut out: EpisodeRows<'_>) {
        out.states[..4].copy_from_slice(&pole.state());
        let mut obs = pole.observation();
        for t in 0..out.actions.len() {
            let action = self.decide(&obs, scratch);
            let (next, fell) = pole.step(action).expect("the planner returns 0 or 1");
            if out.record(t, action, pole, fell) {
                return;
            }
            obs = next;
        }
    }
}
