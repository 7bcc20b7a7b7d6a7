//! Exploration policies that need the model.
//!
//! The paper explores by random pushes. A curious agent instead picks the
//! action whose outcome its transition matrices know least from the state it
//! is in: the column `T_a[., s*(u)]` starts uniform (`1/N` everywhere) and
//! concentrates as it learns, so its peak measures how well the outcome of
//! `a` from `s` is known. The novelty of an action is
//!
//! ```text
//! novelty_a(u) = 1 - (max_j T_a[j, s] - 1/N) / (1 - 1/N),   s = s*(u)
//! ```
//!
//! (1 for an untrained column, 0 for a certain outcome; clipped to [0, 1]),
//! and the curious action is the most novel one (the lowest action on ties).
//! It needs no state beyond the model: what the agent has not tried stays
//! novel until the transitions learn it.

use crate::error::Result;
use crate::model::SapSom;

impl SapSom {
    /// `novelty_a(u)` for every action (see the module documentation).
    pub fn novelty(&self, u: &[f32]) -> Result<Vec<f64>> {
        let s = self.winner(u)?;
        // The value of a uniform column, in the matrices' precision.
        let uniform = f64::from(1.0 / self.params().n_units() as f32);
        Ok((0..self.params().n_actions())
            .map(|a| {
                let peak = self
                    .transitions()
                    .column(a, s)
                    .iter()
                    .fold(f32::NEG_INFINITY, |m, &t| m.max(t));
                let known = (f64::from(peak) - uniform) / (1.0 - uniform);
                (1.0 - known).clamp(0.0, 1.0)
            })
            .collect())
    }

    /// The most novel action from `u` (the lowest on ties).
    pub fn curious_action(&self, u: &[f32]) -> Result<usize> {
        let novelty = self.novelty(u)?;
        Ok(novelty
            .iter()
            .enumerate()
            .fold(0, |best, (a, &v)| if v > novelty[best] { a } else { best }))
    }
}

#[cfg(test)]
mod tests {
    use crate::Params;
    use crate::model::SapSom;

    #[test]
    fn an_untrained_action_is_the_most_novel() {
        let params = Params {
            rows: 3,
            cols: 3,
            dim: 2,
            n_actions: 3,
            ..Default::default()
        };
        let mut model = SapSom::new(&params.check().unwrap());
        let u = [0.0f32, 0.0];
        assert_eq!(model.novelty(&u).unwrap(), vec![1.0; 3]);
        assert_eq!(model.curious_action(&u).unwrap(), 0, "ties to the lowest");
        // Learn action 0 from u (to a nearby state) a few times: it gets less novel.
        for _ in 0..20 {
            model
                .train_episode(&[0.0, 0.0, 0.01, 0.0], &[0], true)
                .unwrap();
        }
        let novelty = model.novelty(&u).unwrap();
        assert!(novelty[0] < 0.95, "{novelty:?}");
        assert_eq!(&novelty[1..], &[1.0, 1.0]);
        assert_eq!(model.curious_action(&u).unwrap(), 1);
        assert!(model.novelty(&[f32::NAN, 0.0]).is_err());
    }
}
