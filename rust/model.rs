//! The SapSom aggregate: one map, one transition matrix per action, and the
//! training, prediction and planning verbs on them.
//!
//! Training follows the paper's order (SPEC 1.2): every state of an episode
//! is presented to the map exactly once; when `u_t` is presented its density
//! `p_t` is computed with the codebook as it was before that presentation's
//! learning step and kept; after action `a_t`, `u_{t+1}` is presented and then
//! `T_{a_t}` learns from `(p_t, p_{t+1})`, and the continuous readouts
//! ([`crate::readout`]) from `(u_t, a_t, u_{t+1})` weighted by `p_t`'s
//! neighbourhood. The first state of an episode gets a map step but no
//! transition update. With [`Params::learn_termination`](crate::Params) every
//! state of joint learning also teaches the [`Ends`] whether an episode
//! ended there (known once the next state arrives, or the episode closes as
//! [`Ending::Terminated`]). Queries take `&self` and never learn.

use std::sync::{Arc, Mutex, OnceLock, PoisonError};

use nalgebra::DMatrix;

use crate::compiled::Lazy;
use crate::error::{Result, check_rows, check_vector, value_error};
use crate::grid::Grid;
use crate::linear::Linearisation;
use crate::params::{CheckedParams, positive, unit_interval};
use crate::planner::continuous::{ContinuousKind, ContinuousModel, ContinuousPlanner, GoalModel};
use crate::planner::explorer::{self, Explorer};
use crate::planner::tracking::{Tracker, TrackingKind};
use crate::planner::trajectory::Trajectory;
use crate::planner::{Goal, Plan, Planner, PlannerKind, PlannerSpec, Prediction};
use crate::readout::{LocalMaps, Predictor, Reading, Readout, ReadoutStats};
use crate::som::{Recognition, Som, Width};
use crate::transitions::{Ends, MarkovChain, NextUnits, Transitions};

/// How an episode of joint learning ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Ending {
    /// It stopped without the environment ending it (a step cap, a time
    /// limit, or the caller stopped): nothing is learned about its end.
    #[default]
    Truncated,
    /// The environment ended it (gymnasium's `terminated`: the pole fell, the
    /// car reached the flag): with [`Params::learn_termination`](crate::Params)
    /// the last state's units learn that entering them ends an episode.
    Terminated,
}

/// Training counters, saved with the model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Episodes given to [`SapSom::pretrain_episode`].
    pub episodes_pretrained: u64,
    /// Episodes trained jointly (episode call or streaming form).
    pub episodes_trained: u64,
    /// States presented to the map, pretraining included.
    pub steps_trained: u64,
    /// Transition updates made.
    pub transitions_trained: u64,
}

/// What one training episode did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeStats {
    /// States presented.
    pub states: usize,
    /// Transitions seen (`states - 1` for a whole episode).
    pub transitions: usize,
    /// Mean `||u - w_{s*(u)}||` before each step's learning.
    pub quantization_error: f64,
    /// Mean neighbourhood width.
    pub sigma: f64,
    /// Mean `||p_{t+1} - T_{a_t} p_t||` (before the update); NaN without transitions.
    pub transition_error: f64,
    /// Fraction of transitions whose mode prediction `next_a(s*(u_t))` was the
    /// winner of `u_{t+1}`; NaN without transitions.
    pub next_unit_accuracy: f64,
}

/// Running sums behind [`EpisodeStats`].
#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    states: usize,
    transitions: usize,
    quantization_error: f64,
    sigma: f64,
    transition_error: f64,
    hits: usize,
}

impl Tally {
    fn presented(&mut self, rec: &Recognition) {
        self.states += 1;
        self.quantization_error += rec.quantization_error;
        self.sigma += rec.sigma;
    }

    fn finish(&self) -> EpisodeStats {
        let per = |sum: f64, count: usize| {
            if count == 0 {
                f64::NAN
            } else {
                sum / count as f64
            }
        };
        EpisodeStats {
            states: self.states,
            transitions: self.transitions,
            quantization_error: per(self.quantization_error, self.states),
            sigma: per(self.sigma, self.states),
            transition_error: per(self.transition_error, self.transitions),
            next_unit_accuracy: per(self.hits as f64, self.transitions),
        }
    }
}

/// An episode being streamed: `p_t` of its last state sits in `Workspace::prev`.
#[derive(Clone, Debug)]
struct OpenEpisode {
    learn_transitions: bool,
    tally: Tally,
}

/// Buffers reused by every training step, so the loop allocates nothing.
#[derive(Clone, Debug)]
struct Workspace {
    prev: Recognition,
    next: Recognition,
    /// `u_t`, the state `prev` recognised.
    prev_state: Vec<f32>,
    error: Vec<f32>,
    /// The readouts' sample `(x, d)` and `x - mu_x` ([`ReadoutStats::learn`]).
    sample: Vec<f64>,
}

impl Workspace {
    fn new(grid: Grid, dim: usize) -> Self {
        Self {
            prev: Recognition::new(grid),
            next: Recognition::new(grid),
            prev_state: vec![0.0; dim],
            error: vec![0.0; grid.len()],
            sample: Vec::new(),
        }
    }
}

/// The planner of the last goal and planner asked for, so that repeated
/// decisions for one goal compile it once. When the model learns it is
/// marked stale, and the next request for the same goal refreshes it
/// (value iteration starts from its values) instead of compiling anew; a
/// clone starts empty.
#[derive(Debug, Default)]
struct PlannerCache(Mutex<Option<CachedPlanner>>);

#[derive(Debug)]
struct CachedPlanner {
    planner: Arc<Planner>,
    current: bool,
}

impl Clone for PlannerCache {
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// A state-action-prediction self-organizing map.
///
/// ```
/// use sapsom_rs::{Goal, Params, SapSom};
/// let mut model = SapSom::new(&Params { rows: 4, cols: 4, ..Default::default() }.check()?);
/// let states = [0.0, 0.0, 0.01, 0.0, 0.0, -0.2, 0.01, 0.3];
/// let stats = model.train_episode(&states, &[0], true)?;
/// assert_eq!((stats.states, stats.transitions), (2, 1));
/// let goal = Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true)?;
/// let action = model.act(&states[..4], &goal, 1)?;
/// assert!(action < 2);
/// # Ok::<(), sapsom_rs::Error>(())
/// ```
#[derive(Clone, Debug)]
pub struct SapSom {
    params: CheckedParams,
    som: Som,
    transitions: Transitions,
    /// What the continuous readouts are computed from (`None` when the
    /// model does not learn them).
    readout: Option<ReadoutStats>,
    /// What the readout that takes the action as an input is computed from
    /// (`None` without action values).
    action_readout: Option<ReadoutStats>,
    /// Where episodes terminate (`None` when the model does not learn it).
    ends: Option<Ends>,
    counters: Counters,
    /// The continuous readouts, compiled on first use and dropped when they
    /// learn.
    local_maps: OnceLock<LocalMaps>,
    /// The readout on `(u, v)`, compiled and dropped as `local_maps`.
    action_maps: OnceLock<LocalMaps>,
    /// `next_a(s)`, compiled on first use and refreshed, where `T` learned,
    /// when next used.
    next_units: Lazy<NextUnits>,
    /// `P_a(s' | s)`, compiled on first use and refreshed, where `T` or the
    /// ends learned, when next used.
    chain: Lazy<MarkovChain>,
    planner: PlannerCache,
    episode: Option<OpenEpisode>,
    work: Workspace,
}

impl SapSom {
    /// A fresh model: codebook `N(0, 0.1^2)` from the seed, uniform transitions.
    pub fn new(params: &CheckedParams) -> Self {
        let grid = Grid::new(params.rows(), params.cols());
        let som = Som::new(grid, params.dim(), params.seed()).with_weights(params.som_weights());
        let transitions = Transitions::uniform(params.n_actions(), params.n_units());
        let readout = params
            .learn_readouts()
            .then(|| ReadoutStats::new(params.n_actions(), params.n_units(), params.dim()));
        let ends = params
            .learn_termination()
            .then(|| Ends::new(params.n_units()));
        let action_readout = Self::new_action_readout(params);
        Self::from_parts(
            params.clone(),
            som,
            transitions,
            [readout, action_readout],
            ends,
            Counters::default(),
        )
    }

    /// The empty statistics of the readout on `(u, v)`, for a model with
    /// action values.
    fn new_action_readout(params: &CheckedParams) -> Option<ReadoutStats> {
        let (n, d, m) = (params.n_units(), params.dim(), params.action_inputs());
        (m > 0).then(|| ReadoutStats::with_inputs(1, n, d, d + m))
    }

    /// A model from checked parts (the loader's constructor).
    /// `readouts` are those of the state alone and the one on `(u, v)`.
    pub(crate) fn from_parts(
        params: CheckedParams,
        som: Som,
        transitions: Transitions,
        readouts: [Option<ReadoutStats>; 2],
        ends: Option<Ends>,
        counters: Counters,
    ) -> Self {
        let work = Workspace::new(som.grid(), som.dim());
        let [readout, action_readout] = readouts;
        Self {
            params,
            som,
            transitions,
            readout,
            action_readout,
            ends,
            counters,
            local_maps: OnceLock::new(),
            action_maps: OnceLock::new(),
            next_units: Lazy::default(),
            chain: Lazy::default(),
            planner: PlannerCache::default(),
            episode: None,
            work,
        }
    }

    /// The hyperparameters.
    pub fn params(&self) -> &CheckedParams {
        &self.params
    }

    /// The map.
    pub fn som(&self) -> &Som {
        &self.som
    }

    /// The transition matrices.
    pub fn transitions(&self) -> &Transitions {
        &self.transitions
    }

    /// Where episodes terminate (`None` when the model does not learn it).
    pub fn ends(&self) -> Option<&Ends> {
        self.ends.as_ref()
    }

    /// The statistics the continuous readouts are computed from (`None`
    /// when the model does not learn them).
    pub fn readout_stats(&self) -> Option<&ReadoutStats> {
        self.readout.as_ref()
    }

    /// The statistics of the readout that takes the action as an input
    /// (`None` without action values).
    pub fn action_readout_stats(&self) -> Option<&ReadoutStats> {
        self.action_readout.as_ref()
    }

    /// The training counters.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Whether a streamed episode is open.
    pub fn episode_open(&self) -> bool {
        self.episode.is_some()
    }

    pub(crate) fn refuse_open_episode(&self, what: &str) -> Result<()> {
        if self.episode.is_some() {
            Err(value_error!(
                "cannot {what} while a streamed episode is open; call end_episode first"
            ))
        } else {
            Ok(())
        }
    }

    /// Replaces the codebook (N x D, row j = `w_j`).
    pub fn set_codebook(&mut self, codebook: DMatrix<f32>) -> Result<()> {
        self.refuse_open_episode("replace the codebook")?;
        if codebook.ncols() != self.params.dim() {
            return Err(value_error!(
                "the codebook must have {} columns (dim), got {}",
                self.params.dim(),
                codebook.ncols()
            ));
        }
        self.som =
            Som::from_codebook(self.som.grid(), codebook)?.with_weights(self.params.som_weights());
        self.changed();
        Ok(())
    }

    /// Replaces the transition matrices.
    pub fn set_transitions(&mut self, transitions: Transitions) -> Result<()> {
        self.refuse_open_episode("replace the transitions")?;
        if transitions.n_actions() != self.params.n_actions()
            || transitions.n_units() != self.params.n_units()
        {
            return Err(value_error!(
                "the transitions must be {} matrices of {n} x {n}",
                self.params.n_actions(),
                n = self.params.n_units()
            ));
        }
        self.transitions = transitions;
        self.next_units.clear();
        self.chain.clear();
        *self
            .planner
            .0
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner) = None;
        Ok(())
    }

    /// Marks the compiled planner stale (it depends on the codebook and the
    /// transitions).
    fn changed(&mut self) {
        if let Some(cached) = self
            .planner
            .0
            .get_mut()
            .unwrap_or_else(PoisonError::into_inner)
        {
            cached.current = false;
        }
    }

    fn adaptive_width(&self) -> Width {
        Width::Adaptive {
            sigma0: self.params.sigma0(),
            sigma_min: self.params.sigma_min(),
        }
    }

    fn support_threshold(&self) -> f64 {
        self.params.support_threshold()
    }

    fn check_state(&self, name: &str, u: &[f32]) -> Result<()> {
        check_vector(name, u, self.params.dim())
    }

    /// Fails unless `v` is a finite continuous action of `M` entries, for a
    /// model with action values.
    fn check_input(&self, name: &str, v: &[f64]) -> Result<()> {
        let m = self.params.action_inputs();
        if m == 0 {
            return Err(value_error!(
                "this model has no action values, so it takes no {name}"
            ));
        }
        if v.len() != m {
            return Err(value_error!(
                "{name} must have {m} entries, got {}",
                v.len()
            ));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(value_error!(
                "{name} must be finite, but entry {i} is {}",
                v[i]
            ));
        }
        Ok(())
    }

    fn check_action(&self, action: usize) -> Result<()> {
        if action < self.params.n_actions() {
            Ok(())
        } else {
            Err(value_error!(
                "actions must be in 0..{}, got {action}",
                self.params.n_actions()
            ))
        }
    }

    fn check_actions(&self, actions: &[usize]) -> Result<()> {
        actions.iter().try_for_each(|&a| self.check_action(a))
    }

    // -- learning ---------------------------------------------------------

    /// SOM steps with a fixed width `sigma` and rate `eta` for each state
    /// (rows of D), no transition learning: the paper's pretraining episode.
    pub fn pretrain_episode(
        &mut self,
        states: &[f32],
        sigma: f64,
        eta: f64,
    ) -> Result<EpisodeStats> {
        self.refuse_open_episode("pretrain")?;
        positive("sigma", sigma)?;
        unit_interval("eta", eta)?;
        let rows = check_rows("states", states, self.params.dim())?;
        let mut tally = Tally::default();
        let rec = &mut self.work.next;
        for u in rows {
            self.som.recognise(u, Width::Fixed(sigma), 0.0, rec);
            self.som.learn(u, rec, eta);
            tally.presented(rec);
        }
        self.counters.episodes_pretrained += 1;
        self.counters.steps_trained += tally.states as u64;
        self.changed();
        Ok(tally.finish())
    }

    /// One episode of joint learning: `states` holds T+1 rows of D, `actions`
    /// T entries. Everything is checked before anything is learned. Identical,
    /// bit for bit, to [`Self::begin_episode`], T x [`Self::observe`] and
    /// [`Self::end_episode`], which it calls. The episode is taken as
    /// truncated; [`Self::train_episode_to`] says how it ended.
    pub fn train_episode(
        &mut self,
        states: &[f32],
        actions: &[usize],
        learn_transitions: bool,
    ) -> Result<EpisodeStats> {
        self.train_episode_to(states, actions, learn_transitions, Ending::Truncated)
    }

    /// [`Self::train_episode`] of an episode that ended as `ending` says
    /// ([`Self::end_episode_as`]).
    pub fn train_episode_to(
        &mut self,
        states: &[f32],
        actions: &[usize],
        learn_transitions: bool,
        ending: Ending,
    ) -> Result<EpisodeStats> {
        self.refuse_open_episode("train an episode")?;
        let d = self.params.dim();
        let rows = check_rows("states", states, self.params.dim())?;
        if rows.len() != actions.len() + 1 {
            return Err(value_error!(
                "an episode of {} actions needs {} states, got {}",
                actions.len(),
                actions.len() + 1,
                rows.len()
            ));
        }
        self.check_actions(actions)?;
        self.begin_unchecked(&states[..d], learn_transitions);
        for (&a, u) in actions.iter().zip(states[d..].chunks_exact(d)) {
            self.observe_unchecked(a, None, u);
        }
        self.end_episode_as(ending)
    }

    /// Streaming form: opens an episode with its first state `u_0` (one map
    /// step, no transition update).
    pub fn begin_episode(&mut self, u0: &[f32], learn_transitions: bool) -> Result<()> {
        self.refuse_open_episode("begin an episode")?;
        self.check_state("state", u0)?;
        self.begin_unchecked(u0, learn_transitions);
        Ok(())
    }

    /// Streaming form: action `a_t` was taken and `u_{t+1}` observed.
    pub fn observe(&mut self, action: usize, u_next: &[f32]) -> Result<()> {
        self.observe_input(action, None, u_next)
    }

    /// [`Self::observe`] where the continuous action taken was `input` (`M`
    /// entries; the readout on `(u, v)` learns it instead of `v_a`, while
    /// `T_a` learns under the discrete `action`). Fails if `input` is given to
    /// a model without action values.
    pub fn observe_input(
        &mut self,
        action: usize,
        input: Option<&[f64]>,
        u_next: &[f32],
    ) -> Result<()> {
        if self.episode.is_none() {
            return Err(value_error!("no episode is open; call begin_episode first"));
        }
        self.check_action(action)?;
        if let Some(input) = input {
            self.check_input("action_input", input)?;
        }
        self.check_state("next_state", u_next)?;
        self.observe_unchecked(action, input, u_next);
        Ok(())
    }

    /// Streaming form: closes the episode (as truncated) and returns its
    /// statistics.
    pub fn end_episode(&mut self) -> Result<EpisodeStats> {
        self.end_episode_as(Ending::Truncated)
    }

    /// Streaming form: closes the episode, which ended as `ending` says: with
    /// [`Ends`] learned, the last state's units learn whether entering them
    /// ends an episode (every earlier state learned that it did not).
    pub fn end_episode_as(&mut self, ending: Ending) -> Result<EpisodeStats> {
        let episode = self
            .episode
            .take()
            .ok_or_else(|| value_error!("no episode is open; call begin_episode first"))?;
        if episode.learn_transitions {
            self.learn_end(ending == Ending::Terminated);
        }
        self.counters.episodes_trained += 1;
        Ok(episode.tally.finish())
    }

    /// `tau` learns on the state in `work.prev` (see [`Ends`]).
    fn learn_end(&mut self, ended: bool) {
        let Some(ends) = &mut self.ends else {
            return;
        };
        let gamma = self.params.transition_learning_rate() as f32;
        let last = &self.work.prev;
        ends.learn(last, ended, gamma);
        self.chain.mark_ends();
        self.changed();
    }

    fn begin_unchecked(&mut self, u0: &[f32], learn_transitions: bool) {
        let mut tally = Tally::default();
        self.present(u0, &mut tally);
        std::mem::swap(&mut self.work.prev, &mut self.work.next);
        self.work.prev_state.copy_from_slice(u0);
        self.episode = Some(OpenEpisode {
            learn_transitions,
            tally,
        });
    }

    /// Presents `u` into `work.next`: recognition, then the map's learning step.
    fn present(&mut self, u: &[f32], tally: &mut Tally) {
        let width = self.adaptive_width();
        let threshold = self.support_threshold();
        let eta = self.params.som_learning_rate();
        self.som.recognise(u, width, threshold, &mut self.work.next);
        self.som.learn(u, &self.work.next, eta);
        tally.presented(&self.work.next);
        self.counters.steps_trained += 1;
        self.changed();
    }

    fn observe_unchecked(&mut self, action: usize, input: Option<&[f64]>, u_next: &[f32]) {
        let Some(mut episode) = self.episode.take() else {
            return;
        };
        if episode.learn_transitions {
            // An episode goes on after `u_t`: it was not an end.
            self.learn_end(false);
        }
        self.present(u_next, &mut episode.tally);
        let Workspace {
            prev,
            next,
            prev_state,
            error,
            sample,
        } = &mut self.work;
        let predicted = self.transitions.next_unit(action, prev.winner);
        episode.tally.hits += usize::from(predicted == Some(next.winner));
        episode.tally.transitions += 1;
        if episode.learn_transitions {
            let gamma = self.params.transition_learning_rate() as f32;
            episode.tally.transition_error +=
                self.transitions.learn(action, prev, next, gamma, error);
            self.counters.transitions_trained += 1;
            if let Some(readout) = &mut self.readout {
                readout.learn(action, prev_state, &[], u_next, prev, sample);
                self.local_maps.take();
            }
            if let Some(readout) = &mut self.action_readout {
                let v = input.unwrap_or_else(|| self.params.action_value(action));
                readout.learn(0, prev_state, v, u_next, prev, sample);
                self.action_maps.take();
            }
            // Only the columns of prev's support changed: what was compiled
            // from them is refreshed when next used.
            let (n, cells) = (
                self.params.n_units(),
                self.params.n_actions() * self.params.n_units(),
            );
            self.next_units
                .mark_columns(action, prev.support(), n, cells);
            self.chain.mark_columns(action, prev.support(), n, cells);
            self.changed();
        } else {
            self.transitions.predict_density(action, prev, error);
            let sq: f64 = error
                .iter()
                .zip(next.density())
                .map(|(&e, &q)| f64::from(q - e).powi(2))
                .sum();
            episode.tally.transition_error += sq.sqrt();
        }
        std::mem::swap(&mut self.work.prev, &mut self.work.next);
        self.work.prev_state.copy_from_slice(u_next);
        self.episode = Some(episode);
    }

    // -- inspection -------------------------------------------------------

    /// `s*(u)`.
    pub fn winner(&self, u: &[f32]) -> Result<usize> {
        self.check_state("state", u)?;
        Ok(self.som.winner(u, &mut vec![0.0; self.params.n_units()]))
    }

    /// `s*(u)` of each row of `states`.
    pub fn winners(&self, states: &[f32]) -> Result<Vec<usize>> {
        let mut scratch = vec![0.0; self.params.n_units()];
        Ok(check_rows("states", states, self.params.dim())?
            .map(|u| self.som.winner(u, &mut scratch))
            .collect())
    }

    /// Recognises `u` with the adaptive width, without learning.
    pub fn recognise(&self, u: &[f32]) -> Result<Recognition> {
        self.check_state("state", u)?;
        let mut rec = Recognition::new(self.som.grid());
        self.som
            .recognise(u, self.adaptive_width(), self.support_threshold(), &mut rec);
        Ok(rec)
    }

    /// The next-unit table `next_a(s)`: compiled on first use; the columns
    /// the transitions learned since the last use are refreshed first.
    pub fn next_units(&self) -> Arc<NextUnits> {
        self.next_units.get(
            || self.transitions.next_units(),
            |table, changes| {
                let n = self.params.n_units();
                for &cell in changes.cells {
                    table.refresh(&self.transitions, cell / n, cell % n);
                }
            },
        )
    }

    /// The continuous readouts: compiled on first use (with the model's
    /// ridge), then dropped whenever they learn and compiled again when next
    /// asked for. Fails for a model that does not learn them.
    pub fn local_maps(&self) -> Result<&LocalMaps> {
        let stats = self.readout.as_ref().ok_or_else(|| {
            value_error!(
                "this model does not learn the continuous readouts (learn_readouts is false)"
            )
        })?;
        Ok(self
            .local_maps
            .get_or_init(|| stats.compile(self.params.readout_ridge())))
    }

    /// The readout that takes the action as an input, compiled and dropped
    /// as [`Self::local_maps`]. Fails for a model without action values.
    pub fn action_maps(&self) -> Result<&LocalMaps> {
        let stats = self.action_stats()?;
        Ok(self
            .action_maps
            .get_or_init(|| stats.compile(self.params.readout_ridge())))
    }

    /// The statistics of the readout on `(u, v)`. Fails for a model without
    /// action values.
    fn action_stats(&self) -> Result<&ReadoutStats> {
        self.action_readout.as_ref().ok_or_else(|| {
            value_error!(
                "this model has no action values, so no readout takes the action as an input"
            )
        })
    }

    /// The readout on `(u, v)`, read as the continuous `readout` says.
    pub(crate) fn action_predictor(&self, readout: Readout) -> Result<Predictor<'_>> {
        Ok(Predictor {
            som: &self.som,
            maps: self.action_maps()?,
            reading: self.reading(readout),
        })
    }

    /// How this model reads the continuous `readout`.
    fn reading(&self, readout: Readout) -> Reading {
        Reading {
            readout,
            width: self.adaptive_width(),
            support_threshold: self.support_threshold(),
        }
    }

    /// `readout` on this model, for a continuous readout.
    pub(crate) fn predictor(&self, readout: Readout) -> Result<Predictor<'_>> {
        Ok(Predictor {
            som: &self.som,
            maps: self.local_maps()?,
            reading: self.reading(readout),
        })
    }

    /// The learned chain `P_a(s' | s)` the value planner reads: compiled on
    /// first use; the columns the transitions learned since the last use (and
    /// the ends, if they learned) are refreshed first.
    pub fn chain(&self) -> Arc<MarkovChain> {
        self.chain.get(
            || self.transitions.chain().with_ends(self.ends.as_ref()),
            |chain, changes| {
                let n = self.params.n_units();
                for &cell in changes.cells {
                    chain.refresh(&self.transitions, cell / n, cell % n);
                }
                if let (true, Some(ends)) = (changes.ends, &self.ends) {
                    chain.refresh_ends(ends);
                }
            },
        )
    }

    // -- prediction -------------------------------------------------------

    /// Mode rollout from `u`: the unit after each action and whether that
    /// step's column was trained (an untrained one stays at its unit).
    pub fn predict_units(&self, u: &[f32], actions: &[usize]) -> Result<(Vec<usize>, Vec<bool>)> {
        self.check_actions(actions)?;
        let table = self.next_units();
        let mut s = self.winner(u)?;
        let mut units = Vec::with_capacity(actions.len());
        let mut known = Vec::with_capacity(actions.len());
        for &a in actions {
            known.push(table.known(a, s));
            s = table.next(a, s);
            units.push(s);
        }
        Ok((units, known))
    }

    /// Predicted states after each action (rows of D, flat), by `readout`.
    /// A sequence applies the one-step prediction to each predicted state
    /// (see [`crate::readout`] for the continuous readouts).
    pub fn predict(&self, u: &[f32], actions: &[usize], readout: Readout) -> Result<Vec<f32>> {
        let d = self.params.dim();
        let mut out = vec![0.0; actions.len() * d];
        match readout {
            Readout::Mode => {
                let (units, _) = self.predict_units(u, actions)?;
                for (row, &s) in out.chunks_exact_mut(d).zip(&units) {
                    self.som.unit_into(s, row);
                }
            }
            Readout::Expectation => {
                self.check_actions(actions)?;
                let mut rec = self.recognise(u)?;
                let mut q = vec![0.0; self.params.n_units()];
                let codebook = self.som.codebook();
                for (k, &a) in actions.iter().enumerate() {
                    self.transitions.predict_density(a, &rec, &mut q);
                    let row = &mut out[k * d..(k + 1) * d];
                    for (i, value) in row.iter_mut().enumerate() {
                        let column = codebook.column(i);
                        *value = q
                            .iter()
                            .zip(column.iter())
                            .map(|(&qj, &w)| f64::from(qj) * f64::from(w))
                            .sum::<f64>() as f32;
                    }
                    self.check_state("predicted state", row)?;
                    self.som.recognise(
                        row,
                        self.adaptive_width(),
                        self.support_threshold(),
                        &mut rec,
                    );
                }
            }
            continuous => {
                self.check_state("state", u)?;
                self.check_actions(actions)?;
                self.predictor(continuous)?.rollout(u, actions, &mut out)?;
            }
        }
        Ok(out)
    }

    /// The local linear model at `u` ([`crate::linear`]): per action
    /// `u' = A_a u + c_a`, as the continuous `readout` predicts from `u`.
    pub fn linearise(&self, u: &[f32], readout: Readout) -> Result<Linearisation> {
        self.check_state("state", u)?;
        Self::refuse_unit_readout(readout)?;
        Ok(self
            .predictor(readout)?
            .linearise(u, self.params.n_actions()))
    }

    /// The local linear model at `u` of the readout on `(u, v)`:
    /// `u' = A u + B v + c` ([`crate::linear`]), one pooled action.
    pub fn linearise_input(&self, u: &[f32], readout: Readout) -> Result<Linearisation> {
        self.check_state("state", u)?;
        Self::refuse_unit_readout(readout)?;
        Ok(self.action_predictor(readout)?.linearise(u, 1))
    }

    /// States after each continuous action from `u` (`inputs`: rows of `M`;
    /// the result: rows of D, flat) by the readout on `(u, v)`, each step fed
    /// back through recognition.
    pub fn predict_inputs(&self, u: &[f32], inputs: &[f64], readout: Readout) -> Result<Vec<f32>> {
        self.check_state("state", u)?;
        Self::refuse_unit_readout(readout)?;
        let predictor = self.action_predictor(readout)?;
        let m = self.params.action_inputs();
        if !inputs.len().is_multiple_of(m) {
            return Err(value_error!(
                "action inputs must be rows of {m} entries, got {} entries",
                inputs.len()
            ));
        }
        let d = self.params.dim();
        let mut out = vec![0.0; inputs.len() / m * d];
        let mut scratch = crate::readout::PredictorScratch::new(&self.som);
        let mut current = u.to_vec();
        for (row, v) in out.chunks_exact_mut(d).zip(inputs.chunks_exact(m)) {
            self.check_input("action input", v)?;
            predictor.step_input(&current, v, &mut scratch, row);
            crate::error::check_finite("predicted state", row)?;
            current.copy_from_slice(row);
        }
        Ok(out)
    }

    fn refuse_unit_readout(readout: Readout) -> Result<()> {
        if readout.is_continuous() {
            Ok(())
        } else {
            Err(value_error!(
                "the {:?} readout names units and has no linearisation; use a continuous one",
                readout.name()
            ))
        }
    }

    // -- planning ---------------------------------------------------------

    /// `goal` compiled for continuous actions ([`ContinuousPlanner`]) on the
    /// local linear `readout` of `(u, v)` (LQR's model at the goal as
    /// `goal_model` says), with discount `beta` and action cost `rho`. Fails
    /// for a model without action values and for the readouts without an
    /// input matrix (the displacement ones).
    pub fn continuous_planner(
        &self,
        goal: &Goal,
        goal_model: GoalModel,
        kind: ContinuousKind,
        discount: f64,
        action_cost: f64,
        readout: Readout,
    ) -> Result<ContinuousPlanner> {
        if goal.dim() != self.params.dim() {
            return Err(value_error!(
                "the goal has dimension {}, the model {}",
                goal.dim(),
                self.params.dim()
            ));
        }
        Self::refuse_unit_readout(readout)?;
        if !readout.is_linear() {
            return Err(value_error!(
                "the continuous planners solve on the input matrix B of a local linear \
                 readout, which the {:?} readout has not: use \"local_linear\" or \
                 \"local_linear_density\"",
                readout.name()
            ));
        }
        let predictor = self.action_predictor(readout)?;
        let model = ContinuousModel {
            predictor,
            stats: self.action_stats()?,
            values: self.params.action_values().unwrap_or(&[]),
        };
        ContinuousPlanner::compile(
            model,
            goal.target(),
            goal.precision(),
            goal_model,
            kind,
            discount,
            action_cost,
        )
    }

    /// `trajectory` compiled for tracking ([`Tracker`]) on the continuous
    /// `readout`: with continuous actions on the readout on `(u, v)` (a model
    /// with action values; `bounds` the box, default the values' own), else
    /// with the model's discrete actions by `kind`; discount `beta` and
    /// action cost `rho`.
    #[allow(clippy::too_many_arguments)]
    pub fn tracker(
        &self,
        trajectory: Trajectory,
        kind: TrackingKind,
        continuous: bool,
        discount: f64,
        action_cost: f64,
        readout: Readout,
        bounds: Option<(&[f64], &[f64])>,
    ) -> Result<Tracker> {
        Self::refuse_unit_readout(readout)?;
        if continuous {
            if kind != TrackingKind::Lqr {
                return Err(value_error!(
                    "continuous actions are tracked by time-varying LQR only (kind \"lqr\")"
                ));
            }
            let values = self.params.action_values().ok_or_else(|| {
                value_error!("continuous tracking needs a model with action values")
            })?;
            return Tracker::continuous(
                &self.action_predictor(readout)?,
                values,
                bounds,
                trajectory,
                discount,
                action_cost,
            );
        }
        if bounds.is_some() {
            return Err(value_error!("bounds apply to continuous tracking only"));
        }
        let ends = self.ends.as_ref().map(Ends::tau);
        Tracker::discrete(
            &self.predictor(readout)?,
            self.params.n_actions(),
            trajectory,
            kind,
            discount,
            action_cost,
            ends,
        )
    }

    /// `goal` compiled for `kind` on this model (see [`PlannerKind`]), on
    /// the readout it plans on by default ([`PlannerSpec::new`]). The last
    /// one is kept, so repeated decisions for one goal compile it once;
    /// after the model learned, the same request refreshes it instead of
    /// compiling anew (value iteration restarts from its last values, the
    /// searches are recomputed): learning online stays cheap.
    pub fn planner(&self, goal: &Goal, kind: PlannerKind) -> Result<Arc<Planner>> {
        self.planner_with(goal, PlannerSpec::new(kind, None)?)
    }

    /// [`Self::planner`] planning on `readout`: [`Readout::Mode`] compiles
    /// the tables, a continuous readout makes the search or path planner
    /// search rollouts of it from each state (see [`crate::planner`]).
    pub fn planner_for(
        &self,
        goal: &Goal,
        kind: PlannerKind,
        readout: Readout,
    ) -> Result<Arc<Planner>> {
        self.planner_with(goal, PlannerSpec::new(kind, Some(readout))?)
    }

    /// [`Self::planner`] for a checked planner and readout.
    pub fn planner_with(&self, goal: &Goal, spec: PlannerSpec) -> Result<Arc<Planner>> {
        if let Some(planner) = self.current_planner(goal, spec) {
            return Ok(planner);
        }
        let mut cache = self
            .planner
            .0
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let planner = match cache.as_ref().filter(|c| c.planner.serves(goal, spec)) {
            Some(cached) if cached.current => return Ok(Arc::clone(&cached.planner)),
            Some(stale) => stale.planner.refreshed(
                &self.som,
                &self.next_units(),
                || self.chain(),
                |readout, action_input| self.prediction(readout, action_input),
                self.ends.as_ref().map(Ends::tau),
            )?,
            None => self.compile_planner_with(goal, spec)?,
        };
        let planner = Arc::new(planner);
        *cache = Some(CachedPlanner {
            planner: Arc::clone(&planner),
            current: true,
        });
        Ok(planner)
    }

    /// The kept planner if it serves `goal` and `spec` and the model has not
    /// learned since: what [`Self::planner_with`] returns without compiling.
    pub fn current_planner(&self, goal: &Goal, spec: PlannerSpec) -> Option<Arc<Planner>> {
        let cache = self
            .planner
            .0
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        cache
            .as_ref()
            .filter(|c| c.current && c.planner.serves(goal, spec))
            .map(|c| Arc::clone(&c.planner))
    }

    /// `goal` compiled for `kind`, always anew (what [`Self::planner`] caches).
    pub fn compile_planner(&self, goal: &Goal, kind: PlannerKind) -> Result<Planner> {
        self.compile_planner_with(goal, PlannerSpec::new(kind, None)?)
    }

    /// `goal` compiled for `kind` on `readout`, always anew (what
    /// [`Self::planner_for`] caches).
    pub fn compile_planner_for(
        &self,
        goal: &Goal,
        kind: PlannerKind,
        readout: Readout,
    ) -> Result<Planner> {
        self.compile_planner_with(goal, PlannerSpec::new(kind, Some(readout))?)
    }

    /// An explorer on this model (see [`crate::planner::explorer`]): the
    /// novelty bonuses `b_a(s) = W_0 / (W(a, s) + W_0)` with `W_0 = support`,
    /// planned on the readout chain of `spec` (a value planner with
    /// `chain="readout"` and no local controller). Compiled anew each call,
    /// and never kept in place of the planner of a goal.
    pub fn explorer(&self, spec: PlannerSpec, support: f64) -> Result<Explorer> {
        explorer::check(&spec, support)?;
        let d = self.params.dim();
        let anywhere = Goal::new(vec![0.0; d], vec![0.0; d], false)?;
        let planner = self.compile_planner_with(&anywhere, spec)?;
        let stats = self
            .readout
            .as_ref()
            .expect("a readout chain compiles only with the readouts");
        Ok(Explorer::new(&planner, stats, support))
    }

    /// `goal` compiled for `spec`, always anew (what [`Self::planner_with`]
    /// caches).
    pub fn compile_planner_with(&self, goal: &Goal, spec: PlannerSpec) -> Result<Planner> {
        let prediction = if spec.readout.is_continuous() {
            Some(self.prediction(spec.readout, spec.kind.action_input())?)
        } else {
            None
        };
        Planner::new(
            &self.som,
            &self.next_units(),
            || self.chain(),
            goal,
            spec,
            prediction,
            self.ends.as_ref().map(Ends::tau),
        )
    }

    /// What a planner on the continuous `readout` predicts with; with
    /// `action_input`, also the readout that takes the action as an input
    /// (a model without action values refuses it).
    fn prediction(&self, readout: Readout, action_input: bool) -> Result<Prediction<'_>> {
        let inputs = if action_input {
            let values = self.params.action_values().ok_or_else(|| {
                value_error!(
                    "action_input=True steps the readout that takes the action as an input, \
                     and this model has no action values (give action_values=...)"
                )
            })?;
            Some((self.action_maps()?, values))
        } else {
            None
        };
        Ok(Prediction {
            maps: self.local_maps()?,
            reading: self.reading(readout),
            stats: self
                .readout
                .as_ref()
                .expect("local_maps fails without the readouts"),
            inputs,
        })
    }

    /// The first action of the paper's `horizon`-step search from `u`
    /// (`self.planner(goal, kind)?.act(u)` for the other planners).
    pub fn act(&self, u: &[f32], goal: &Goal, horizon: usize) -> Result<usize> {
        self.check_state("state", u)?;
        self.planner(goal, PlannerKind::search(horizon))?.act(u)
    }

    /// [`Self::act`] for each row of `states`, compiling the goal once.
    pub fn act_batch(&self, states: &[f32], goal: &Goal, horizon: usize) -> Result<Vec<usize>> {
        self.planner(goal, PlannerKind::search(horizon))?
            .act_batch(states)
    }

    /// The paper's best `horizon`-step sequence from `u` and the target it
    /// was planned for.
    pub fn plan(&self, u: &[f32], goal: &Goal, horizon: usize) -> Result<(Plan, Vec<f32>)> {
        self.check_state("state", u)?;
        let planner = self.planner(goal, PlannerKind::search(horizon))?;
        Ok((planner.plan(u, Some(horizon))?, planner.target().to_vec()))
    }
}

impl PartialEq for SapSom {
    /// Equal learned state: parameters, codebook, transitions, readouts,
    /// ends and counters.
    fn eq(&self, other: &Self) -> bool {
        self.params == other.params
            && self.som == other.som
            && self.transitions == other.transitions
            && self.readout == other.readout
            && self.action_readout == other.action_readout
            && self.ends == other.ends
            && self.counters == other.counters
    }
}
