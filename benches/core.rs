//! The kernels a user pays for, at the paper's size (16 x 16, D = 4, K = 2)
//! on a model trained with the paper's schedule on the native CartPole.
//!
//! ```sh
//! cargo bench --bench core            # all
//! cargo bench --bench core -- act     # a filter
//! ```

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use sapsom_rs::planner::PlannerOptions;
use sapsom_rs::planner::continuous::{ContinuousKind, GoalModel};
use sapsom_rs::som::{Recognition, Width};
use sapsom_rs::{CartPole, Goal, Params, PlannerKind, Readout, SapSom, Schedule};

/// xorshift64: random pushes without a dependency.
struct Coin(u64);

impl Coin {
    fn flip(&mut self) -> usize {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 32) as usize & 1
    }
}

/// A random episode on the native CartPole: (T+1) x 4 states, T actions.
fn episode(pole: &mut CartPole, coin: &mut Coin, seed: u64) -> (Vec<f32>, Vec<usize>) {
    let mut states = pole.reset(Some(seed)).to_vec();
    let mut actions = Vec::new();
    loop {
        let a = coin.flip();
        let (obs, fell) = pole.step(a).expect("0 or 1");
        actions.push(a);
        states.extend_from_slice(&obs);
        if fell {
            return (states, actions);
        }
    }
}

/// The paper's schedule: 1000 pretraining and 3000 training episodes.
fn trained(rows: usize, cols: usize) -> SapSom {
    trained_with(rows, cols, None)
}

/// [`trained`] for a model with `action_values` (the readout on `(u, v)`
/// learns beside the rest).
fn trained_with(rows: usize, cols: usize, action_values: Option<Vec<f64>>) -> SapSom {
    let params = Params {
        rows,
        cols,
        action_values,
        ..Default::default()
    }
    .check()
    .expect("valid");
    let mut model = SapSom::new(&params);
    let (mut pole, mut coin) = (CartPole::new(0), Coin(0x9e37_79b9_7f4a_7c15));
    let sigma = Schedule::exponential(8.0, 0.1, 1000).expect("valid");
    let eta = Schedule::exponential(0.3, 0.01, 1000).expect("valid");
    for k in 0..1000 {
        let (states, _) = episode(&mut pole, &mut coin, k);
        model
            .pretrain_episode(&states, sigma.at(k as usize), eta.at(k as usize))
            .expect("ok");
    }
    for k in 1000..4000 {
        let (states, actions) = episode(&mut pole, &mut coin, k);
        model.train_episode(&states, &actions, true).expect("ok");
    }
    model
}

fn balance() -> Goal {
    Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true).expect("valid")
}

fn benches(c: &mut Criterion) {
    let model = trained(16, 16);
    let (mut pole, mut coin) = (CartPole::new(1), Coin(42));
    let (states, actions) = episode(&mut pole, &mut coin, 123_456);
    let u = [0.01f32, 0.1, -0.02, -0.15];
    let som = model.som();
    let mut scratch = vec![0.0; som.grid().len()];
    let mut rec = Recognition::new(som.grid());

    c.bench_function("winner", |b| {
        b.iter(|| som.winner(black_box(&u), &mut scratch))
    });

    let adaptive = Width::Adaptive {
        sigma0: 4.0,
        sigma_min: 1.0,
    };
    let mut learner = som.clone();
    c.bench_function("som_step_adaptive", |b| {
        b.iter(|| {
            learner.recognise(black_box(&u), adaptive, 1e-9, &mut rec);
            learner.learn(&u, &rec, 0.05);
        })
    });
    c.bench_function("som_step_fixed", |b| {
        b.iter(|| {
            learner.recognise(black_box(&u), Width::Fixed(1.0), 0.0, &mut rec);
            learner.learn(&u, &rec, 0.05);
        })
    });

    let mut joint = model.clone();
    joint.begin_episode(&states[..4], true).expect("ok");
    let mut t = 0;
    c.bench_function("joint_step", |b| {
        b.iter(|| {
            let i = t % actions.len();
            t += 1;
            joint
                .observe(actions[i], &states[4 * (i + 1)..4 * (i + 2)])
                .expect("ok");
        })
    });
    joint.end_episode().expect("open");

    // The same step on the paper's model alone (no continuous readouts): the
    // readouts' share of the joint step, in one run.
    let mut bare = SapSom::new(
        &Params {
            learn_readouts: false,
            ..model.params().to_params()
        }
        .check()
        .unwrap(),
    );
    bare.set_codebook(model.som().codebook().clone()).unwrap();
    bare.set_transitions(model.transitions().clone()).unwrap();
    bare.begin_episode(&states[..4], true).expect("ok");
    c.bench_function("joint_step_without_readouts", |b| {
        b.iter(|| {
            let i = t % actions.len();
            t += 1;
            bare.observe(actions[i], &states[4 * (i + 1)..4 * (i + 2)])
                .expect("ok");
        })
    });
    bare.end_episode().expect("open");

    let mut dense = model.clone();
    let params = Params {
        support_threshold: 0.0,
        ..dense.params().to_params()
    }
    .check()
    .unwrap();
    dense = SapSom::from_bytes(&{
        let mut m = SapSom::new(&params);
        m.set_codebook(dense.som().codebook().clone()).unwrap();
        m.set_transitions(dense.transitions().clone()).unwrap();
        m.to_bytes()
    })
    .unwrap();
    dense.begin_episode(&states[..4], true).expect("ok");
    c.bench_function("joint_step_dense", |b| {
        b.iter(|| {
            let i = t % actions.len();
            t += 1;
            dense
                .observe(actions[i], &states[4 * (i + 1)..4 * (i + 2)])
                .expect("ok");
        })
    });

    c.bench_function("train_episode", |b| {
        b.iter_batched_ref(
            || model.clone(),
            |m| m.train_episode(&states, &actions, true).expect("ok"),
            BatchSize::LargeInput,
        )
    });

    c.bench_function("predict_one_step", |b| {
        b.iter(|| {
            model
                .predict(black_box(&u), &[1], Readout::Mode)
                .expect("ok")
        })
    });

    let goal = balance();
    let seven = [0, 1, 1, 0, 1, 0, 0];
    model.local_maps().expect("learned");
    for readout in [Readout::LocalLinear, Readout::LocalLinearDensity] {
        c.bench_function(&format!("predict_7_{}", readout.name()), |b| {
            b.iter(|| model.predict(black_box(&u), &seven, readout).expect("ok"))
        });
    }
    let rollout = model
        .planner_for(
            &balance(),
            PlannerKind::Path {
                horizon: 6,
                discount: 1.0,
            },
            Readout::LocalLinear,
        )
        .expect("ok");
    c.bench_function("act_rollout_path6_local_linear", |b| {
        b.iter(|| rollout.act(black_box(&u)).expect("ok"))
    });

    c.bench_function("act_h1", |b| {
        b.iter(|| model.act(black_box(&u), &goal, 1).expect("ok"))
    });
    c.bench_function("act_h6", |b| {
        b.iter(|| model.act(black_box(&u), &goal, 6).expect("ok"))
    });
    let planner = model.planner(&goal, PlannerKind::search(1)).expect("ok");
    c.bench_function("act_compiled_h1", |b| {
        b.iter(|| planner.act_from_unit(som.winner(black_box(&u), &mut scratch)))
    });
    let batch: Vec<f32> = states.iter().copied().cycle().take(4 * 1000).collect();
    c.bench_function("act_batch_1000", |b| {
        b.iter(|| model.act_batch(black_box(&batch), &goal, 1).expect("ok"))
    });

    c.bench_function("next_units_table", |b| {
        b.iter(|| model.transitions().next_units())
    });
    c.bench_function("markov_chain", |b| b.iter(|| model.transitions().chain()));
    let value = PlannerKind::value(0.95, None);
    model.chain();
    c.bench_function("compile_value", |b| {
        b.iter(|| model.compile_planner(black_box(&goal), value).expect("ok"))
    });
    let path = PlannerKind::Path {
        horizon: 20,
        discount: 1.0,
    };
    c.bench_function("compile_path_h20", |b| {
        b.iter(|| model.compile_planner(black_box(&goal), path).expect("ok"))
    });
    let compiled = model.planner(&goal, value).expect("ok");
    c.bench_function("act_compiled_value", |b| {
        b.iter(|| compiled.act(black_box(&u)).expect("ok"))
    });

    // Control on the continuous model: the local linear readout, the goal
    // upright with the cart centred (Q = diag(1, 1, 100, 1)).
    let upright = Goal::new(vec![0.0; 4], vec![1.0, 1.0, 100.0, 1.0], false).expect("valid");
    model.local_maps().expect("readouts");
    let lqr = PlannerKind::from_name("lqr", PlannerOptions::default()).expect("valid");
    c.bench_function("compile_lqr", |b| {
        b.iter(|| {
            model
                .compile_planner_for(black_box(&upright), lqr, Readout::LocalLinear)
                .expect("ok")
        })
    });
    let compiled = model
        .planner_for(&upright, lqr, Readout::LocalLinear)
        .expect("ok");
    c.bench_function("act_batch_lqr_1000", |b| {
        b.iter(|| compiled.act_batch(black_box(&batch)).expect("ok"))
    });
    let mpc = PlannerKind::from_name("mpc", PlannerOptions::default()).expect("valid");
    let compiled = model
        .planner_for(&upright, mpc, Readout::LocalLinear)
        .expect("ok");
    c.bench_function("act_mpc", |b| {
        b.iter(|| compiled.act(black_box(&u)).expect("ok"))
    });

    // Continuous actions: the pushes as forces of -10 and +10 N.
    let forces = trained_with(16, 16, Some(vec![-10.0, 10.0]));
    let continuous = |kind| {
        forces
            .continuous_planner(
                &upright,
                GoalModel::Unit,
                kind,
                0.99,
                0.1,
                Readout::LocalLinear,
            )
            .expect("ok")
    };
    c.bench_function("compile_continuous_lqr", |b| {
        b.iter(|| continuous(black_box(ContinuousKind::Lqr)))
    });
    let planner = continuous(ContinuousKind::Lqr);
    c.bench_function("act_continuous_lqr", |b| {
        b.iter(|| planner.decide(black_box(&u)).expect("ok"))
    });
    let planner = continuous(ContinuousKind::Ilqr {
        horizon: 10,
        iterations: 10,
    });
    c.bench_function("act_ilqr", |b| {
        b.iter(|| planner.decide(black_box(&u)).expect("ok"))
    });

    let mut native = CartPole::new(3);
    c.bench_function("cartpole_step", |b| {
        b.iter(|| {
            let (_, fell) = native.step(coin.flip()).expect("0 or 1");
            if fell {
                native.reset(None);
            }
        })
    });

    c.bench_function("control_episode_200", |b| {
        b.iter(|| {
            model
                .control_cartpole(
                    &goal,
                    &[7],
                    None,
                    PlannerKind::search(1),
                    Readout::Mode,
                    200,
                )
                .expect("ok")
        })
    });
    let seeds: Vec<u64> = (0..100).collect();
    c.bench_function("control_lqr_episode_10000", |b| {
        b.iter(|| {
            model
                .control_cartpole(&upright, &[7], None, lqr, Readout::LocalLinear, 10_000)
                .expect("ok")
        })
    });
    c.bench_function("control_100_episodes", |b| {
        b.iter(|| {
            model
                .control_cartpole(
                    &goal,
                    &seeds,
                    None,
                    PlannerKind::search(1),
                    Readout::Mode,
                    200,
                )
                .expect("ok")
        })
    });
}

criterion_group!(core, benches);
criterion_main!(core);
