//! Integration tests of the pure-Rust model API: training on the native
//! CartPole, the streaming form, validation, planning and control. No Python.

use std::fmt::Debug;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::{Arc, OnceLock};

use nalgebra::DMatrix;
use sapsom_rs::{CartPole, Ending, Error, Goal, Params, PlannerKind, Readout, Result, SapSom};

/// A tiny xorshift64 for random pushes (deterministic, no dependency).
struct XorShift(u64);

impl XorShift {
    fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1)
    }

    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.0 = x;
        x
    }

    fn action(&mut self) -> usize {
        (self.next() >> 32) as usize & 1
    }

    /// Uniform in [-scale, scale).
    fn uniform(&mut self, scale: f32) -> f32 {
        let unit = (self.next() >> 40) as f32 / (1u64 << 24) as f32;
        (2.0 * unit - 1.0) * scale
    }
}

/// One random-action episode: T+1 flat states (rows of 4) and T actions.
struct Episode {
    states: Vec<f32>,
    actions: Vec<usize>,
}

fn random_episode(pole: &mut CartPole, coin: &mut XorShift, seed: u64) -> Episode {
    let mut states = pole.reset(Some(seed)).to_vec();
    let mut actions = Vec::new();
    loop {
        let action = coin.action();
        let (obs, fell) = pole.step(action).expect("0 or 1 is a valid action");
        actions.push(action);
        states.extend_from_slice(&obs);
        if fell {
            break;
        }
    }
    Episode { states, actions }
}

fn random_episodes(n: usize, seed: u64) -> Vec<Episode> {
    let mut pole = CartPole::new(seed);
    let mut coin = XorShift::new(seed);
    (0..n as u64)
        .map(|i| random_episode(&mut pole, &mut coin, seed * 1_000_003 + i))
        .collect()
}

fn params(rows: usize, cols: usize, seed: u64) -> Params {
    Params {
        rows,
        cols,
        seed,
        ..Default::default()
    }
}

fn new_model(rows: usize, cols: usize, seed: u64) -> SapSom {
    SapSom::new(&params(rows, cols, seed).check().expect("valid parameters"))
}

fn balance() -> Goal {
    Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true).expect("a valid goal")
}

/// An 8 x 8 map: the paper's pretraining schedule shortened to 60 episodes,
/// then 400 episodes of joint learning, all with random pushes (trained once).
fn trained_model() -> &'static SapSom {
    static MODEL: OnceLock<SapSom> = OnceLock::new();
    MODEL.get_or_init(train_model)
}

fn train_model() -> SapSom {
    let mut model = new_model(8, 8, 1);
    let episodes = random_episodes(460, 3);
    let pretrain = 60;
    for (k, episode) in episodes[..pretrain].iter().enumerate() {
        let progress = k as f64 / pretrain as f64;
        let sigma = 4.0 * (0.5f64 / 4.0).powf(progress);
        let eta = 0.3 * (0.01f64 / 0.3).powf(progress);
        model
            .pretrain_episode(&episode.states, sigma, eta)
            .expect("valid pretraining");
    }
    for episode in &episodes[pretrain..] {
        model
            .train_episode(&episode.states, &episode.actions, true)
            .expect("valid episode");
    }
    model
}

/// Asserts two model files are the same bytes, with a short message if not.
fn assert_same_bytes(a: &[u8], b: &[u8], what: &str) {
    if a != b {
        let at = a
            .iter()
            .zip(b)
            .position(|(x, y)| x != y)
            .unwrap_or(a.len().min(b.len()));
        let context = |bytes: &[u8]| {
            String::from_utf8_lossy(&bytes[at..(at + 40).min(bytes.len())]).into_owned()
        };
        panic!(
            "{what}: the bytes differ (lengths {} and {}), first at offset {at}: {:?} vs {:?}",
            a.len(),
            b.len(),
            context(a),
            context(b)
        );
    }
}

fn bits(values: &[f32]) -> Vec<u32> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn codebook_bits(model: &SapSom) -> Vec<u32> {
    bits(model.som().codebook().as_slice())
}

fn transition_bits(model: &SapSom) -> Vec<u32> {
    bits(&model.transitions().to_row_major())
}

/// States spread over the region random episodes visit.
fn sample_states(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = XorShift::new(seed);
    let scale = [0.3, 0.6, 0.1, 0.9];
    (0..n * 4).map(|i| rng.uniform(scale[i % 4])).collect()
}

// -- training ------------------------------------------------------------------

#[test]
fn training_counts_and_stats() {
    let mut model = new_model(6, 6, 0);
    let episodes = random_episodes(30, 1);
    let (mut states, mut transitions) = (0u64, 0u64);
    for episode in &episodes {
        let stats = model
            .train_episode(&episode.states, &episode.actions, true)
            .unwrap();
        assert_eq!(stats.states, episode.actions.len() + 1);
        assert_eq!(stats.transitions, episode.actions.len());
        assert!(stats.quantization_error.is_finite() && stats.quantization_error > 0.0);
        assert!(stats.sigma >= 1.0, "sigma {} below sigma_min", stats.sigma);
        assert!(stats.transition_error.is_finite());
        assert!((0.0..=1.0).contains(&stats.next_unit_accuracy));
        states += stats.states as u64;
        transitions += stats.transitions as u64;
    }
    let c = model.counters();
    assert_eq!(c.episodes_trained, 30);
    assert_eq!(c.episodes_pretrained, 0);
    assert_eq!(c.steps_trained, states);
    assert_eq!(c.transitions_trained, transitions);
    // Random episodes last about 22 steps (SPEC section 2).
    let mean = transitions as f64 / 30.0;
    assert!((12.0..35.0).contains(&mean), "mean episode length {mean}");
}

#[test]
fn pretraining_leaves_the_transitions_alone() {
    let mut model = new_model(6, 6, 0);
    let untouched = transition_bits(&model);
    let before = codebook_bits(&model);
    let episode = &random_episodes(1, 2)[0];
    let stats = model.pretrain_episode(&episode.states, 2.0, 0.3).unwrap();
    assert_eq!(stats.states, episode.actions.len() + 1);
    assert_eq!(stats.transitions, 0);
    assert_eq!(stats.sigma, 2.0);
    assert!(stats.transition_error.is_nan());
    assert_eq!(transition_bits(&model), untouched);
    assert_ne!(codebook_bits(&model), before);
    let c = model.counters();
    assert_eq!((c.episodes_pretrained, c.episodes_trained), (1, 0));
    assert_eq!(c.steps_trained, stats.states as u64);
    assert_eq!(c.transitions_trained, 0);
}

#[test]
fn streaming_form_equals_the_episode_call() {
    let mut batch = new_model(8, 8, 5);
    let mut stream = batch.clone();
    for episode in &random_episodes(40, 4) {
        let expected = batch
            .train_episode(&episode.states, &episode.actions, true)
            .unwrap();
        stream.begin_episode(&episode.states[..4], true).unwrap();
        assert!(stream.episode_open());
        for (&a, u) in episode.actions.iter().zip(episode.states[4..].chunks(4)) {
            stream.observe(a, u).unwrap();
        }
        let got = stream.end_episode().unwrap();
        assert!(!stream.episode_open());
        assert_eq!(got.states, expected.states);
        assert_eq!(got.transitions, expected.transitions);
        assert_eq!(
            got.quantization_error.to_bits(),
            expected.quantization_error.to_bits()
        );
        assert_eq!(got.sigma.to_bits(), expected.sigma.to_bits());
        assert_eq!(
            got.transition_error.to_bits(),
            expected.transition_error.to_bits()
        );
        assert_eq!(
            got.next_unit_accuracy.to_bits(),
            expected.next_unit_accuracy.to_bits()
        );
    }
    assert_eq!(batch, stream);
    assert_eq!(codebook_bits(&batch), codebook_bits(&stream));
    assert_eq!(transition_bits(&batch), transition_bits(&stream));
    assert_eq!(batch.counters(), stream.counters());
}

#[test]
fn streaming_and_episode_models_serialize_to_identical_bytes() {
    let mut batch = new_model(6, 6, 5);
    let mut stream = batch.clone();
    for episode in &random_episodes(10, 8) {
        batch
            .train_episode(&episode.states, &episode.actions, true)
            .unwrap();
        stream.begin_episode(&episode.states[..4], true).unwrap();
        for (&a, u) in episode.actions.iter().zip(episode.states[4..].chunks(4)) {
            stream.observe(a, u).unwrap();
        }
        stream.end_episode().unwrap();
    }
    assert_eq!(batch, stream);
    assert_same_bytes(
        &batch.to_bytes(),
        &stream.to_bytes(),
        "streamed vs episode model",
    );
}

#[test]
fn to_bytes_is_deterministic() {
    // One model, one byte string: files must be reproducible (checksums, caches).
    let model = new_model(4, 4, 0);
    let first = model.to_bytes();
    for _ in 0..5 {
        assert_same_bytes(&model.to_bytes(), &first, "to_bytes twice");
        assert_same_bytes(&model.clone().to_bytes(), &first, "to_bytes of a clone");
    }
}

#[test]
fn streaming_without_transition_learning_equals_the_episode_call() {
    let mut batch = new_model(6, 6, 2);
    let mut stream = batch.clone();
    let uniform = transition_bits(&batch);
    for episode in &random_episodes(10, 6) {
        batch
            .train_episode(&episode.states, &episode.actions, false)
            .unwrap();
        stream.begin_episode(&episode.states[..4], false).unwrap();
        for (&a, u) in episode.actions.iter().zip(episode.states[4..].chunks(4)) {
            stream.observe(a, u).unwrap();
        }
        stream.end_episode().unwrap();
    }
    assert_eq!(batch, stream);
    assert_eq!(transition_bits(&batch), uniform);
    assert_eq!(batch.counters().transitions_trained, 0);
}

// -- validation ----------------------------------------------------------------

/// Collects the calls that did not return `Err(Error::Value(_))` (a panic included).
#[derive(Default)]
struct Refusals(Vec<String>);

impl Refusals {
    fn check<T: Debug>(&mut self, what: &str, call: impl FnOnce() -> Result<T>) {
        match catch_unwind(AssertUnwindSafe(call)) {
            Ok(Err(Error::Value(message))) => {
                assert!(!message.is_empty(), "{what}: empty message");
            }
            Ok(Err(other)) => self.0.push(format!("{what}: wrong error kind {other:?}")),
            Ok(Ok(value)) => self.0.push(format!("{what}: accepted, returned {value:?}")),
            Err(_) => self.0.push(format!("{what}: panicked")),
        }
    }

    fn assert_none(self) {
        assert!(self.0.is_empty(), "not refused:\n{}", self.0.join("\n"));
    }
}

#[test]
fn invalid_input_is_refused_without_panic_or_learning() {
    let mut model = new_model(6, 6, 0);
    let episode = &random_episodes(1, 9)[0];
    model
        .train_episode(&episode.states, &episode.actions, true)
        .unwrap();
    let pristine = model.clone();
    let goal = balance();
    let ok = [0.01f32, 0.0, -0.02, 0.1];
    let nan = [0.0, f32::NAN, 0.0, 0.0];
    let inf = [0.0, 0.0, f32::INFINITY, 0.0];
    let two_states = [ok, ok].concat();
    let mut r = Refusals::default();

    // Training: wrong dims, actions out of range, NaN, empty, mismatched lengths.
    r.check("train: ragged states", || {
        model.train_episode(&two_states[..7], &[0], true)
    });
    r.check("train: 5-wide rows", || {
        model.train_episode(&[0.0; 10], &[0], true)
    });
    r.check("train: action 2", || {
        model.train_episode(&two_states, &[2], true)
    });
    r.check("train: action usize::MAX", || {
        model.train_episode(&two_states, &[usize::MAX], true)
    });
    r.check("train: NaN state", || {
        model.train_episode(&[ok, nan].concat(), &[0], true)
    });
    r.check("train: inf state", || {
        model.train_episode(&[inf, ok].concat(), &[0], true)
    });
    r.check("train: empty episode", || {
        model.train_episode(&[], &[], true)
    });
    r.check("train: no states, one action", || {
        model.train_episode(&[], &[0], true)
    });
    r.check("train: 2 states, 2 actions", || {
        model.train_episode(&two_states, &[0, 1], true)
    });
    r.check("train: 3 states, 1 action", || {
        model.train_episode(&[ok, ok, ok].concat(), &[0], true)
    });
    r.check("train: 2 states, 0 actions", || {
        model.train_episode(&two_states, &[], true)
    });
    r.check("pretrain: empty", || model.pretrain_episode(&[], 1.0, 0.1));
    r.check("pretrain: ragged", || {
        model.pretrain_episode(&ok[..3], 1.0, 0.1)
    });
    r.check("pretrain: NaN state", || {
        model.pretrain_episode(&nan, 1.0, 0.1)
    });
    r.check("pretrain: sigma 0", || {
        model.pretrain_episode(&ok, 0.0, 0.1)
    });
    r.check("pretrain: sigma NaN", || {
        model.pretrain_episode(&ok, f64::NAN, 0.1)
    });
    r.check("pretrain: eta 2", || model.pretrain_episode(&ok, 1.0, 2.0));
    r.check("pretrain: eta NaN", || {
        model.pretrain_episode(&ok, 1.0, f64::NAN)
    });

    // Streaming.
    r.check("observe without begin", || model.observe(0, &ok));
    r.check("end without begin", || model.end_episode());
    r.check("begin: 3 entries", || model.begin_episode(&ok[..3], true));
    r.check("begin: NaN", || model.begin_episode(&nan, true));
    r.check("begin: empty", || model.begin_episode(&[], true));

    // Replacing the state.
    r.check("set_codebook: 5 columns", || {
        model.set_codebook(DMatrix::zeros(36, 5))
    });
    r.check("set_codebook: 35 rows", || {
        model.set_codebook(DMatrix::zeros(35, 4))
    });
    r.check("set_codebook: NaN", || {
        model.set_codebook(DMatrix::from_element(36, 4, f32::NAN))
    });

    // Queries.
    r.check("winner: 3 entries", || model.winner(&ok[..3]));
    r.check("winner: 5 entries", || model.winner(&[0.0; 5]));
    r.check("winner: NaN", || model.winner(&nan));
    r.check("winners: empty", || model.winners(&[]));
    r.check("winners: ragged", || model.winners(&two_states[..6]));
    r.check("recognise: inf", || model.recognise(&inf).map(|_| ()));
    r.check("predict: action 2", || {
        model.predict(&ok, &[0, 2], Readout::Mode)
    });
    r.check("predict expectation: action 2", || {
        model.predict(&ok, &[2], Readout::Expectation)
    });
    r.check("predict: NaN state", || {
        model.predict(&nan, &[0], Readout::Mode)
    });
    r.check("predict expectation: NaN state", || {
        model.predict(&nan, &[0], Readout::Expectation)
    });
    r.check("predict: 3 entries", || {
        model.predict(&ok[..3], &[0], Readout::Mode)
    });
    r.check("predict_units: action 7", || model.predict_units(&ok, &[7]));
    r.check("predict_units: inf", || model.predict_units(&inf, &[0]));

    // Planning and control.
    let short_goal = Goal::new(vec![0.0; 3], vec![1.0; 3], true).unwrap();
    r.check("act: horizon 0", || model.act(&ok, &goal, 0));
    r.check("act: horizon MAX+1", || {
        model.act(&ok, &goal, sapsom_rs::MAX_HORIZON + 1)
    });
    r.check("act: goal of dim 3", || model.act(&ok, &short_goal, 1));
    r.check("act: NaN state", || model.act(&nan, &goal, 1));
    r.check("act: 5 entries", || model.act(&[0.0; 5], &goal, 1));
    r.check("act_batch: ragged", || {
        model.act_batch(&two_states[..5], &goal, 1)
    });
    r.check("act_batch: empty", || model.act_batch(&[], &goal, 1));
    r.check("act_batch: horizon 0", || {
        model.act_batch(&two_states, &goal, 0)
    });
    r.check("plan: horizon 0", || model.plan(&ok, &goal, 0));
    r.check("plan: goal of dim 3", || model.plan(&ok, &short_goal, 2));
    r.check("plan: NaN", || model.plan(&nan, &goal, 2));
    r.check("control: max_steps 0", || {
        model.control_cartpole(&goal, &[0], None, PlannerKind::search(1), Readout::Mode, 0)
    });
    r.check("control: max_steps usize::MAX", || {
        model.control_cartpole(
            &goal,
            &[0],
            None,
            PlannerKind::search(1),
            Readout::Mode,
            usize::MAX,
        )
    });
    r.check("control: horizon 0", || {
        model.control_cartpole(&goal, &[0], None, PlannerKind::search(0), Readout::Mode, 10)
    });
    r.check("control: goal of dim 3", || {
        model.control_cartpole(
            &short_goal,
            &[0],
            None,
            PlannerKind::search(1),
            Readout::Mode,
            10,
        )
    });
    r.check("control: initial states count", || {
        model.control_cartpole(
            &goal,
            &[0, 1],
            Some(&[[0.0; 4]]),
            PlannerKind::search(1),
            Readout::Mode,
            10,
        )
    });
    r.check("control: NaN initial state", || {
        model.control_cartpole(
            &goal,
            &[0],
            Some(&[[0.0, f64::NAN, 0.0, 0.0]]),
            PlannerKind::search(1),
            Readout::Mode,
            10,
        )
    });

    // Goals.
    r.check("goal: lengths", || {
        Goal::new(vec![0.0; 4], vec![1.0; 3], true)
    });
    r.check("goal: empty", || Goal::new(vec![], vec![], true));
    r.check("goal: negative precision", || {
        Goal::new(vec![0.0; 2], vec![1.0, -1.0], true)
    });
    r.check("goal: NaN target", || {
        Goal::new(vec![f32::NAN, 0.0], vec![1.0; 2], true)
    });
    r.check("demonstration: ragged", || {
        Goal::from_demonstration(&[0.0; 7], 4, true, 1.0, 0.1)
    });
    r.check("demonstration: dim 0", || {
        Goal::from_demonstration(&[0.0; 4], 0, true, 1.0, 0.1)
    });
    r.check("demonstration: max_precision 0", || {
        Goal::from_demonstration(&[0.0; 8], 4, true, 0.0, 0.0)
    });
    r.check("demonstration: min > max", || {
        Goal::from_demonstration(&[0.0; 8], 4, true, 1.0, 2.0)
    });

    // A model for a different problem.
    let other = SapSom::new(
        &Params {
            rows: 4,
            cols: 4,
            dim: 3,
            ..Default::default()
        }
        .check()
        .unwrap(),
    );
    r.check("control: dim 3 model", || {
        other.control_cartpole(
            &short_goal,
            &[0],
            None,
            PlannerKind::search(1),
            Readout::Mode,
            10,
        )
    });
    r.assert_none();

    // Nothing was learned by any refused call.
    assert!(!model.episode_open());
    assert_eq!(model, pristine);
    assert_eq!(codebook_bits(&model), codebook_bits(&pristine));
    assert_eq!(transition_bits(&model), transition_bits(&pristine));
}

#[test]
fn refused_calls_inside_an_open_episode() {
    let mut model = new_model(6, 6, 0);
    let ok = [0.01f32, 0.0, -0.02, 0.1];
    model.begin_episode(&ok, true).unwrap();
    let mut r = Refusals::default();
    r.check("train while open", || {
        model.train_episode(&[ok, ok].concat(), &[0], true)
    });
    r.check("pretrain while open", || {
        model.pretrain_episode(&ok, 1.0, 0.1)
    });
    r.check("begin while open", || model.begin_episode(&ok, true));
    r.check("set_codebook while open", || {
        model.set_codebook(DMatrix::zeros(36, 4))
    });
    r.check("observe: action 2", || model.observe(2, &ok));
    r.check("observe: NaN", || model.observe(0, &[f32::NAN; 4]));
    r.check("observe: 3 entries", || model.observe(0, &ok[..3]));
    r.assert_none();
    assert!(model.episode_open());
    model.observe(1, &ok).unwrap();
    let stats = model.end_episode().unwrap();
    assert_eq!((stats.states, stats.transitions), (2, 1));
    assert_eq!(model.counters().episodes_trained, 1);
}

#[test]
fn parameters_are_validated() {
    let bad = [
        Params {
            rows: 0,
            ..Default::default()
        },
        Params {
            rows: 1,
            cols: 1,
            ..Default::default()
        },
        Params {
            dim: 0,
            ..Default::default()
        },
        Params {
            n_actions: 0,
            ..Default::default()
        },
        Params {
            rows: usize::MAX,
            cols: usize::MAX,
            ..Default::default()
        },
        Params {
            sigma0: Some(f64::INFINITY),
            ..Default::default()
        },
        Params {
            som_learning_rate: f64::NAN,
            ..Default::default()
        },
    ];
    let mut r = Refusals::default();
    for (i, p) in bad.iter().enumerate() {
        r.check(&format!("params #{i}"), || p.check().map(|_| ()));
    }
    r.assert_none();
}

// -- queries -------------------------------------------------------------------

#[test]
fn queries_never_learn_and_agree() {
    let model = trained_model();
    let pristine = model.clone();
    let bytes = codebook_bits(model);
    let goal = balance();
    let states = sample_states(300, 17);
    for horizon in [1, 2, 4] {
        let batch = model.act_batch(&states, &goal, horizon).unwrap();
        assert_eq!(batch.len(), 300);
        for (u, &a) in states.chunks(4).zip(&batch) {
            assert!(a < 2);
            assert_eq!(model.act(u, &goal, horizon).unwrap(), a);
            let (plan, target) = model.plan(u, &goal, horizon).unwrap();
            assert_eq!(plan.actions[0], a);
            assert_eq!(plan.actions.len(), horizon);
            assert_eq!(plan.units.len(), horizon);
            assert_eq!(plan.start_unit, model.winner(u).unwrap());
            // The plan's units are the mode rollout of its actions.
            let (units, _) = model.predict_units(u, &plan.actions).unwrap();
            assert_eq!(units, plan.units);
            // Its cost is the distance of the last unit's codebook vector to the target.
            let mut last = [0.0f32; 4];
            model
                .som()
                .unit_into(*plan.units.last().unwrap(), &mut last);
            let cost: f64 = last
                .iter()
                .zip(&target)
                .zip(goal.precision())
                .map(|((&w, &g), &p)| f64::from(p) * (f64::from(w) - f64::from(g)).powi(2))
                .sum();
            assert!((plan.cost - cost).abs() <= 1e-12 * cost.max(1e-300));
        }
    }
    // Both pushes are used when balancing over a spread of states.
    let actions = model.act_batch(&states, &goal, 1).unwrap();
    assert!(actions.contains(&0) && actions.contains(&1));
    // Mode predictions are codebook rows.
    for u in states.chunks(4).take(50) {
        let predicted = model.predict(u, &[0, 1, 1, 0], Readout::Mode).unwrap();
        let (units, known) = model.predict_units(u, &[0, 1, 1, 0]).unwrap();
        assert!(known.iter().all(|&k| k));
        for (row, &s) in predicted.chunks(4).zip(&units) {
            let mut w = [0.0f32; 4];
            model.som().unit_into(s, &mut w);
            assert_eq!(bits(row), bits(&w));
        }
        let mean = model.predict(u, &[0, 1], Readout::Expectation).unwrap();
        assert_eq!(mean.len(), 8);
        assert!(mean.iter().all(|v| v.is_finite()));
    }
    let _ = model
        .control_cartpole(
            &goal,
            &[1, 2, 3],
            None,
            PlannerKind::search(1),
            Readout::Mode,
            100,
        )
        .unwrap();
    assert_eq!(*model, pristine);
    assert_eq!(codebook_bits(model), bytes);
}

#[test]
fn next_units_exclude_the_current_unit() {
    let model = trained_model();
    let table = model.next_units();
    let n = model.params().n_units();
    assert_eq!((table.n_actions(), table.n_units()), (2, n));
    for a in 0..2 {
        for s in 0..n {
            if table.known(a, s) {
                assert_ne!(table.next(a, s), s, "next_{a}({s})");
                assert!(table.next(a, s) < n);
            } else {
                assert_eq!(table.next(a, s), s);
            }
        }
    }
    let fresh = new_model(4, 4, 0);
    let untrained = fresh.next_units();
    assert!((0..16).all(|s| !untrained.known(0, s) && untrained.next(1, s) == s));
}

// -- control -------------------------------------------------------------------

#[test]
fn a_trained_model_balances_far_longer_than_random_pushes() {
    let model = trained_model();
    let seeds: Vec<u64> = (0..100).collect();
    let run = model
        .control_cartpole(
            &balance(),
            &seeds,
            None,
            PlannerKind::search(1),
            Readout::Mode,
            200,
        )
        .unwrap();
    let controlled = run.steps.iter().sum::<usize>() as f64 / 100.0;

    // Random pushes from the same starts.
    let mut coin = XorShift::new(77);
    let mut random_steps = 0usize;
    for &seed in &seeds {
        let mut pole = CartPole::new(seed);
        for t in 1..=200 {
            let (_, fell) = pole.step(coin.action()).unwrap();
            if fell || t == 200 {
                random_steps += t;
                break;
            }
        }
    }
    let random = random_steps as f64 / 100.0;
    assert!(
        (12.0..35.0).contains(&random),
        "random pushes lasted {random} steps on average"
    );
    assert!(
        controlled > 3.0 * random && controlled > 80.0,
        "controlled {controlled} vs random {random}"
    );
    assert!(run.steps.iter().filter(|&&s| s == 200).count() >= 10);
}

#[test]
fn control_is_deterministic_and_well_formed() {
    let model = trained_model();
    let goal = balance();
    let seeds: Vec<u64> = (1000..1050).collect();
    let run = || {
        model
            .control_cartpole(
                &goal,
                &seeds,
                None,
                PlannerKind::search(1),
                Readout::Mode,
                120,
            )
            .unwrap()
    };
    let (first, second) = (run(), run());
    // NaN padding defeats PartialEq on f64, so compare the bits.
    let state_bits = |run: &sapsom_rs::ControlRun| -> Vec<u64> {
        run.states.iter().map(|v| v.to_bits()).collect()
    };
    assert_eq!(first.steps, second.steps);
    assert_eq!(first.terminated, second.terminated);
    assert_eq!(first.actions, second.actions);
    assert_eq!(state_bits(&first), state_bits(&second));
    assert_eq!(first.max_steps, 120);
    assert_eq!(first.states.len(), 50 * 121 * 4);
    assert_eq!(first.actions.len(), 50 * 120);

    for (i, &seed) in seeds.iter().enumerate() {
        let steps = first.steps[i];
        assert!((1..=120).contains(&steps));
        // Terminated exactly when the last state is out of bounds; only the cap ends
        // an episode early otherwise.
        let last = &first.states[(i * 121 + steps) * 4..(i * 121 + steps + 1) * 4];
        let mut end = CartPole::new(0);
        end.set_state([last[0], last[1], last[2], last[3]]).unwrap();
        assert_eq!(first.terminated[i], end.terminated());
        assert!(first.terminated[i] || steps == 120);
        // Replay natively: the same states, and each action is `act` on the observation.
        let mut pole = CartPole::new(seed);
        let states = &first.states[i * 121 * 4..(i + 1) * 121 * 4];
        let actions = &first.actions[i * 120..(i + 1) * 120];
        assert_eq!(&states[..4], &pole.state());
        for t in 0..steps {
            let obs = pole.observation();
            let action = model.act(&obs, &goal, 1).unwrap();
            assert_eq!(actions[t], action as i64);
            let (_, fell) = pole.step(action).unwrap();
            assert_eq!(&states[(t + 1) * 4..(t + 2) * 4], &pole.state());
            assert_eq!(fell, t + 1 == steps && first.terminated[i]);
        }
        assert!(states[(steps + 1) * 4..].iter().all(|v| v.is_nan()));
        assert!(actions[steps..].iter().all(|&a| a == -1));
    }
    assert!(first.terminated.iter().any(|&t| t));
    assert!(first.terminated.iter().any(|&t| !t));

    // Initial states override the seeded resets; the seeds then do not matter.
    let starts = [[0.01, -0.02, 0.03, 0.0], [0.0, 0.0, -0.1, 0.5]];
    let a = model
        .control_cartpole(
            &goal,
            &[0, 1],
            Some(&starts),
            PlannerKind::search(2),
            Readout::Mode,
            80,
        )
        .unwrap();
    let b = model
        .control_cartpole(
            &goal,
            &[7, 9],
            Some(&starts),
            PlannerKind::search(2),
            Readout::Mode,
            80,
        )
        .unwrap();
    assert_eq!((a.steps.clone(), a.actions.clone()), (b.steps, b.actions));
    assert_eq!(&a.states[..4], &starts[0]);
    assert_eq!(&a.states[81 * 4..81 * 4 + 4], &starts[1]);

    // No episodes: an empty, well-formed run.
    let empty = model
        .control_cartpole(&goal, &[], None, PlannerKind::search(1), Readout::Mode, 10)
        .unwrap();
    assert!(empty.steps.is_empty() && empty.states.is_empty() && empty.actions.is_empty());
}

// -- planners on a learning model ------------------------------------------------

fn value_planner() -> PlannerKind {
    PlannerKind::value(0.95, None)
}

#[test]
fn a_refreshed_planner_is_a_fresh_compilation_of_the_learned_model() {
    let mut model = trained_model().clone();
    let goal = balance();
    for kind in [PlannerKind::search(3), value_planner()] {
        let before = model.planner(&goal, kind).unwrap();
        // Learn a little: the cached planner goes stale and is refreshed on request.
        let mut pole = CartPole::new(5);
        let mut obs = pole.reset(Some(5));
        model.begin_episode(&obs, true).unwrap();
        for t in 0..30 {
            let (next, fell) = pole.step(t % 2).unwrap();
            model.observe(t % 2, &next).unwrap();
            obs = next;
            if fell {
                break;
            }
        }
        model.end_episode().unwrap();
        let _ = obs;
        let refreshed = model.planner(&goal, kind).unwrap();
        assert!(!Arc::ptr_eq(&before, &refreshed), "{kind:?}: not refreshed");
        let fresh = model.compile_planner(&goal, kind).unwrap();
        assert_eq!(refreshed.som(), fresh.som());
        assert_eq!(refreshed.next_units(), fresh.next_units());
        assert_eq!(refreshed.costs(), fresh.costs());
        let scale = fresh.values().iter().fold(0.0f64, |m, v| m.max(*v));
        for (s, (a, b)) in refreshed.values().iter().zip(fresh.values()).enumerate() {
            assert!((a - b).abs() <= 2e-4 * scale, "{kind:?} V({s}): {a} vs {b}");
        }
        if let PlannerKind::Search { .. } = kind {
            assert_eq!(*refreshed, fresh, "the search is recomputed exactly");
        } else {
            assert!(refreshed.iterations() < fresh.iterations(), "warm start");
        }
        // The tables kept current column by column equal a recompilation.
        assert_eq!(*model.next_units(), model.transitions().next_units());
        assert_eq!(*model.chain(), model.transitions().chain());
    }
}

#[test]
fn online_control_is_the_streaming_form_with_a_planner_per_step() {
    let goal = balance();
    let kind = value_planner();
    let seeds = [3u64, 4];
    let mut online = trained_model().clone();
    let run = online
        .control_cartpole_online(&goal, &seeds, None, kind, Readout::Mode, 60)
        .unwrap();
    // By hand: the same episodes, streamed, with the planner asked at each step.
    let mut by_hand = trained_model().clone();
    let mut scratch = vec![0.0; by_hand.params().n_units()];
    for (i, &seed) in seeds.iter().enumerate() {
        let mut pole = CartPole::new(seed);
        let mut obs = pole.observation();
        by_hand.begin_episode(&obs, true).unwrap();
        for t in 0..run.steps[i] {
            let unit = by_hand.som().winner(&obs, &mut scratch);
            let action = by_hand.planner(&goal, kind).unwrap().act_from_unit(unit);
            assert_eq!(
                run.actions[i * 60 + t],
                action as i64,
                "episode {i}, step {t}"
            );
            let (next, fell) = pole.step(action).unwrap();
            by_hand.observe(action, &next).unwrap();
            obs = next;
            if fell {
                break;
            }
        }
        by_hand.end_episode().unwrap();
    }
    assert!(online == by_hand, "the learned models differ");
    assert_eq!(
        online.counters().episodes_trained,
        trained_model().counters().episodes_trained + 2
    );
    assert!(
        online != *trained_model(),
        "control with learning learned nothing"
    );
    let mut open = trained_model().clone();
    open.begin_episode(&[0.0; 4], true).unwrap();
    assert!(
        open.control_cartpole_online(&goal, &seeds, None, kind, Readout::Mode, 10)
            .is_err()
    );
}

#[test]
fn ends_are_learned_where_terminated_episodes_end() {
    let episodes = random_episodes(60, 5);
    let learning = Params {
        learn_termination: true,
        ..params(6, 6, 5)
    }
    .check()
    .unwrap();
    let mut model = SapSom::new(&learning);
    let mut truncated = SapSom::new(&learning);
    let mut paper = SapSom::new(&params(6, 6, 5).check().unwrap());
    for e in &episodes {
        model
            .train_episode_to(&e.states, &e.actions, true, Ending::Terminated)
            .unwrap();
        truncated
            .train_episode(&e.states, &e.actions, true)
            .unwrap();
        paper
            .train_episode_to(&e.states, &e.actions, true, Ending::Terminated)
            .unwrap();
    }
    assert!(paper.ends().is_none(), "the paper's model learns no ends");
    assert!(truncated.ends().unwrap().tau().iter().all(|&t| t == 0.0));
    // The units of fallen poles end episodes; the upright ones do not.
    let tau = model.ends().unwrap().tau();
    let last = |e: &Episode| model.winner(&e.states[e.states.len() - 4..]).unwrap();
    let fallen: Vec<usize> = episodes.iter().map(last).collect();
    let upright = model.winner(&[0.0, 0.0, 0.0, 0.0]).unwrap();
    let mean_fallen = fallen.iter().map(|&s| f64::from(tau[s])).sum::<f64>() / fallen.len() as f64;
    assert!(mean_fallen > 0.04, "{mean_fallen}");
    assert!(
        f64::from(tau[upright]) < mean_fallen / 5.0,
        "{} vs {mean_fallen}",
        tau[upright]
    );
    // Learning the ends changes nothing else the model learns.
    assert_eq!(model.som(), paper.som());
    assert_eq!(model.transitions(), paper.transitions());
    // The streaming form learns the same ends; without transition learning none.
    let mut streamed = SapSom::new(&learning);
    let mut frozen = SapSom::new(&learning);
    for e in &episodes {
        for (m, learn) in [(&mut streamed, true), (&mut frozen, false)] {
            m.begin_episode(&e.states[..4], learn).unwrap();
            for (&a, u) in e.actions.iter().zip(e.states[4..].chunks_exact(4)) {
                m.observe(a, u).unwrap();
            }
            m.end_episode_as(Ending::Terminated).unwrap();
        }
    }
    assert_eq!(streamed, model);
    assert!(frozen.ends().unwrap().tau().iter().all(|&t| t == 0.0));
    // The value planner on the chain with ends refuses to fall: entering a
    // fallen unit costs its (large) cost at every step left.
    let chain = model.chain();
    assert_eq!(chain.ends().unwrap(), tau);
    assert!(paper.chain().ends().is_none());
    // Compiled, then learned on: the chain handed out stays as it was, and
    // the next one is refreshed where the columns and the ends learned, equal
    // to a compilation from scratch (a clone compiles anew).
    for e in &episodes[..3] {
        model
            .train_episode_to(&e.states, &e.actions, true, Ending::Terminated)
            .unwrap();
    }
    let refreshed = model.chain();
    assert_ne!(*refreshed, *chain, "the chain learned");
    assert_eq!(*refreshed, *model.clone().chain());
    assert_eq!(refreshed.ends().unwrap(), model.ends().unwrap().tau());
    assert_eq!(*model.next_units(), *model.clone().next_units());
}
