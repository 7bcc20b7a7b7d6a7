//! CartPole with gymnasium's dynamics, bit for bit (gymnasium 1.x,
//! `CartPole-v1` without its time limit).
//!
//! State `(x, x_dot, theta, theta_dot)` in f64; the observation is the state
//! cast to f32. One step with force `F = +-10` (action 1 pushes right), in
//! gymnasium's order of operations (explicit Euler, `tau = 0.02`):
//!
//! ```text
//! temp      = (F + m_p l theta_dot^2 sin theta) / (m_c + m_p)
//! theta_acc = (g sin theta - cos theta temp) / (l (4/3 - m_p cos^2 theta / (m_c + m_p)))
//! x_acc     = temp - m_p l theta_acc cos theta / (m_c + m_p)
//! x += tau x_dot;  x_dot += tau x_acc;  theta += tau theta_dot;  theta_dot += tau theta_acc
//! ```
//!
//! with g = 9.8, m_c = 1.0, m_p = 0.1 and l = 0.5 the half-pole length. The
//! episode terminates when `|x| > 2.4` or `|theta| > 12 * 2 * pi / 360`.
//! Resets draw each component uniformly from [-0.05, 0.05) with this crate's
//! own generator (gymnasium's numpy streams are not reproduced).

use crate::error::{Result, value_error};
use crate::rng::Random;

const GRAVITY: f64 = 9.8;
const MASS_CART: f64 = 1.0;
const MASS_POLE: f64 = 0.1;
const TOTAL_MASS: f64 = MASS_POLE + MASS_CART;
/// Half the pole's length, as in gymnasium.
const LENGTH: f64 = 0.5;
const POLE_MASS_LENGTH: f64 = MASS_POLE * LENGTH;
const FORCE_MAG: f64 = 10.0;
const TAU: f64 = 0.02;
/// Termination: `|x| > X_THRESHOLD`.
pub const X_THRESHOLD: f64 = 2.4;
/// Termination: `|theta| > THETA_THRESHOLD` (12 degrees).
pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
/// Half-width of the uniform reset distribution.
pub const RESET_BOUND: f64 = 0.05;

/// One CartPole: a state and its own random stream for resets.
#[derive(Clone, Debug)]
pub struct CartPole {
    state: [f64; 4],
    rng: Random,
}

impl CartPole {
    /// A cart-pole whose resets come from `seed`'s stream; the state starts
    /// at the first reset of that stream.
    pub fn new(seed: u64) -> Self {
        let mut pole = Self {
            state: [0.0; 4],
            rng: Random::new(seed),
        };
        pole.reset(None);
        pole
    }

    /// New uniform state in [-0.05, 0.05)^4, from the stream of `seed` when
    /// given (restarting it), else from the current stream.
    pub fn reset(&mut self, seed: Option<u64>) -> [f32; 4] {
        if let Some(seed) = seed {
            self.rng = Random::new(seed);
        }
        for v in &mut self.state {
            *v = self.rng.uniform_in(-RESET_BOUND, RESET_BOUND);
        }
        self.observation()
    }

    /// The f64 state `(x, x_dot, theta, theta_dot)`.
    pub fn state(&self) -> [f64; 4] {
        self.state
    }

    /// Sets the state (finite values only), e.g. to render a predicted one.
    pub fn set_state(&mut self, state: [f64; 4]) -> Result<()> {
        if let Some(i) = state.iter().position(|v| !v.is_finite()) {
            return Err(value_error!(
                "a CartPole state must be finite, but entry {i} is {}",
                state[i]
            ));
        }
        self.state = state;
        Ok(())
    }

    /// The state cast to f32, as gymnasium observes it.
    pub fn observation(&self) -> [f32; 4] {
        self.state.map(|v| v as f32)
    }

    /// Whether the current state is out of bounds.
    pub fn terminated(&self) -> bool {
        let [x, _, theta, _] = self.state;
        !(-X_THRESHOLD..=X_THRESHOLD).contains(&x)
            || !(-THETA_THRESHOLD..=THETA_THRESHOLD).contains(&theta)
    }

    /// Applies action 0 (push left) or 1 (push right); returns the new
    /// observation and whether the episode terminated.
    pub fn step(&mut self, action: usize) -> Result<([f32; 4], bool)> {
        if action > 1 {
            return Err(value_error!(
                "a CartPole action must be 0 or 1, got {action}"
            ));
        }
        let [x, x_dot, theta, theta_dot] = self.state;
        let force = if action == 1 { FORCE_MAG } else { -FORCE_MAG };
        let (cos, sin) = (theta.cos(), theta.sin());
        let temp = (force + POLE_MASS_LENGTH * (theta_dot * theta_dot) * sin) / TOTAL_MASS;
        let theta_acc = (GRAVITY * sin - cos * temp)
            / (LENGTH * (4.0 / 3.0 - MASS_POLE * (cos * cos) / TOTAL_MASS));
        let x_acc = temp - POLE_MASS_LENGTH * theta_acc * cos / TOTAL_MASS;
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ];
        Ok((self.observation(), self.terminated()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_are_gymnasiums() {
        // Several public ports got polemass_length wrong: it is m_p * l = 0.05.
        assert_eq!(POLE_MASS_LENGTH, 0.05);
        assert_eq!(TOTAL_MASS, 1.1);
        assert!((THETA_THRESHOLD - 0.20943951023931953).abs() < 1e-17);
    }

    #[test]
    fn one_step_by_hand_from_rest() {
        // From rest at theta = 0: temp = F / 1.1, theta_acc = -temp / (0.5 * (4/3 - 0.1/1.1)).
        let mut pole = CartPole::new(0);
        pole.set_state([0.0; 4]).unwrap();
        let (obs, done) = pole.step(1).unwrap();
        assert!(!done);
        assert_eq!(obs[0], 0.0);
        assert_eq!(obs[2], 0.0);
        let temp = 10.0 / 1.1;
        let theta_acc = -temp / (0.5 * (4.0 / 3.0 - 0.1 / 1.1));
        let x_acc = temp - 0.05 * theta_acc / 1.1;
        let s = pole.state();
        assert_eq!(s[1], 0.02 * x_acc);
        assert_eq!(s[3], 0.02 * theta_acc);
    }

    #[test]
    fn terminates_strictly_beyond_the_thresholds() {
        let mut pole = CartPole::new(0);
        pole.set_state([X_THRESHOLD, 0.0, 0.0, 0.0]).unwrap();
        assert!(!pole.terminated());
        pole.set_state([0.0, 0.0, -THETA_THRESHOLD - 1e-12, 0.0])
            .unwrap();
        assert!(pole.terminated());
        assert!(pole.step(2).is_err());
        assert!(pole.set_state([f64::INFINITY, 0.0, 0.0, 0.0]).is_err());
    }

    #[test]
    fn resets_are_seeded_and_bounded() {
        let (mut a, mut b) = (CartPole::new(3), CartPole::new(3));
        assert_eq!(a.reset(None), b.reset(None));
        assert_eq!(a.reset(Some(9)), b.reset(Some(9)));
        assert_ne!(a.reset(Some(9)), a.reset(None));
        assert!(a.state().iter().all(|v| v.abs() <= RESET_BOUND));
    }
}
