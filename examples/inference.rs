//! Pure-Rust inference: load a model saved from Python (or train a small one
//! when no file is given) and balance the native CartPole with it.
//!
//! ```sh
//! cargo run --release --example inference -- results/model.safetensors
//! ```

use sapsom_rs::{CartPole, Goal, Params, PlannerKind, SapSom};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let model = match std::env::args().nth(1) {
        Some(path) => SapSom::load(path)?,
        None => train_small()?,
    };
    let goal = Goal::new(vec![0.0; 4], vec![0.0, 0.0, 1.0, 1.0], true)?;
    let planner = model.planner(&goal, PlannerKind::search(1))?;
    let mut pole = CartPole::new(7);
    let mut total = 0;
    for episode in 0..10 {
        let mut obs = pole.reset(Some(episode));
        let mut steps = 0;
        while steps < 200 {
            let action = planner.act_from_unit(model.winner(&obs)?);
            let (next, fell) = pole.step(action)?;
            steps += 1;
            if fell {
                break;
            }
            obs = next;
        }
        println!("episode {episode}: balanced {steps} steps");
        total += steps;
    }
    println!("mean {:.1} steps of 200", total as f64 / 10.0);
    Ok(())
}

/// A 12 x 12 map trained for 1500 random episodes, when no model file is given.
fn train_small() -> Result<SapSom, sapsom_rs::Error> {
    let mut model = SapSom::new(
        &Params {
            rows: 12,
            cols: 12,
            ..Default::default()
        }
        .check()?,
    );
    let mut pole = CartPole::new(0);
    let mut bits = 0x2545_f491_4f6c_dd1du64;
    for episode in 0..1500 {
        let mut states = pole.reset(Some(episode)).to_vec();
        let mut actions = Vec::new();
        loop {
            bits ^= bits << 13;
            bits ^= bits >> 7;
            bits ^= bits << 17;
            let action = (bits >> 32) as usize & 1;
            let (obs, fell) = pole.step(action)?;
            actions.push(action);
            states.extend_from_slice(&obs);
            if fell {
                break;
            }
        }
        model.train_episode(&states, &actions, true)?;
    }
    Ok(model)
}
