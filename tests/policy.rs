//! Policy artifacts from trained planners: the no_std reader's decisions are
//! the planner's, for every planner, with and without recognition weights.

use sapsom_infer::Policy;
use sapsom_rs::som::{Recognition, Width};
use sapsom_rs::{CartPole, Goal, Params, Planner, PlannerKind, SapSom};

/// xorshift64 coin.
struct Coin(u64);

impl Coin {
    fn bits(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn uniform(&mut self, scale: f32) -> f32 {
        ((self.bits() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
    }
}

fn trained(rows: usize, cols: usize, weights: Option<Vec<f64>>) -> SapSom {
    let params = Params {
        rows,
        cols,
        recognition_weights: weights,
        ..Default::default()
    };
    let mut model = SapSom::new(&params.check().expect("valid"));
    let (mut pole, mut coin) = (CartPole::new(0), Coin(0x9e37_79b9_7f4a_7c15));
    for episode in 0..200 {
        let mut states: Vec<f32> = pole.reset(Some(episode)).to_vec();
        let mut actions = Vec::new();
        loop {
            let action = (coin.bits() & 1) as usize;
            let (obs, fell) = pole.step(action).expect("ok");
            actions.push(action);
            states.extend_from_slice(&obs);
            if fell {
                break;
            }
        }
        model.train_episode(&states, &actions, true).expect("ok");
    }
    model
}

/// The artifact in 4-byte aligned storage.
fn aligned(bytes: &[u8]) -> Vec<u32> {
    bytes
        .chunks(4)
        .map(|c| {
            let mut w = [0u8; 4];
            w[..c.len()].copy_from_slice(c);
            u32::from_ne_bytes(w)
        })
        .collect()
}

fn view(words: &[u32], len: usize) -> &[u8] {
    assert!(len <= 4 * words.len());
    // SAFETY: `words` holds at least `len` bytes, borrowed shared.
    unsafe { std::slice::from_raw_parts(words.as_ptr().cast::<u8>(), len) }
}

fn check_planner(model: &SapSom, planner: &Planner, coin: &mut Coin) {
    let bytes = planner.policy_bytes().expect("ok");
    let words = aligned(&bytes);
    let policy = Policy::from_bytes(view(&words, bytes.len())).expect("valid");
    let som = model.som();
    assert_eq!(policy.n_units(), som.grid().len());
    assert_eq!(
        (policy.rows(), policy.cols()),
        (som.grid().rows(), som.grid().cols())
    );
    assert_eq!(policy.dim(), 4);
    assert_eq!(policy.n_actions(), 2);
    assert_eq!(policy.planner(), planner.kind().name());
    assert_eq!(policy.weights(), som.weights());
    let mut scratch = vec![0.0; som.grid().len()];
    let mut rec = Recognition::new(som.grid());
    let width = Width::Fixed(1.0);
    let states: Vec<f32> = (0..4000)
        .map(|k| coin.uniform([2.4, 3.0, 0.21, 3.0][k % 4]))
        .collect();
    let batch = planner.act_batch(&states).expect("ok");
    for (u, &expect) in states.chunks_exact(4).zip(&batch) {
        let unit = som.winner(u, &mut scratch);
        assert_eq!(policy.winner(u).expect("ok"), unit);
        som.recognise(u, width, 0.0, &mut rec);
        assert_eq!(rec.winner, unit, "recognition and the winner search agree");
        assert_eq!(policy.decide(u).expect("ok"), expect);
        assert_eq!(planner.act(u).expect("ok"), expect);
    }
    // The decisions are not all the same action (the test can fail).
    assert!(
        batch.iter().any(|&a| a != batch[0]),
        "{}",
        planner.kind().name()
    );
}

#[test]
fn artifacts_decide_as_their_planners() {
    let goal = Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true).expect("valid");
    let mut coin = Coin(12345);
    for weights in [None, Some(vec![1e-4, 1e-4, 100.0, 1.0])] {
        let model = trained(8, 8, weights);
        for kind in [
            PlannerKind::search(1),
            PlannerKind::search(3),
            PlannerKind::value(0.95, None),
        ] {
            let planner = model.planner(&goal, kind).expect("ok");
            check_planner(&model, &planner, &mut coin);
        }
    }
}

#[test]
fn save_policy_writes_the_artifact_atomically() {
    let model = trained(4, 6, None);
    let goal = Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true).expect("valid");
    let planner = model.planner(&goal, PlannerKind::search(1)).expect("ok");
    let dir = std::env::temp_dir().join(format!("sapsom-policy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("policy.bin");
    std::fs::write(&path, b"an older file").expect("write");
    planner.save_policy(&path).expect("saved");
    let bytes = std::fs::read(&path).expect("read");
    assert_eq!(bytes, planner.policy_bytes().expect("ok"));
    assert_eq!(
        bytes.len(),
        sapsom_infer::format::encoded_len(24, 4, false).unwrap()
    );
    // No temporary file is left beside it.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .expect("dir")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("policy.bin")]);
    let missing = dir.join("no-such-dir").join("policy.bin");
    let err = planner.save_policy(&missing).unwrap_err();
    assert!(matches!(err, sapsom_rs::Error::Io { .. }), "{err}");
    std::fs::remove_dir_all(&dir).expect("cleanup");
}
