//! The authors' rollout bookkeeping (`compat = "authors"`), pinned one
//! behaviour at a time against the textbook one on a scripted environment.

use ppo::{ActorCritic, Compat, EpisodeTracker, Rollout, TimeLimit, VecEnv, collect_rollout};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Two environments whose episodes end at the goal after a fixed number of
/// steps (3 and 5); the observation is `[steps so far, index]`, the final
/// observation `[100 + length, index]`.
struct Scripted {
    lengths: [u32; 2],
    steps: [u32; 2],
    ended: [bool; 2],
    resets: u32,
}

impl Scripted {
    fn new() -> Scripted {
        Scripted {
            lengths: [3, 5],
            steps: [0; 2],
            ended: [false; 2],
            resets: 0,
        }
    }
}

impl VecEnv for Scripted {
    fn n_envs(&self) -> usize {
        2
    }

    fn obs_dim(&self) -> usize {
        2
    }

    fn observations(&self, out: &mut [f32]) {
        for i in 0..2 {
            out[2 * i] = self.steps[i] as f32;
            out[2 * i + 1] = i as f32;
        }
    }

    fn step(&mut self, _actions: &[f32]) {
        for i in 0..2 {
            self.steps[i] += 1;
            self.ended[i] = self.steps[i] == self.lengths[i];
            if self.ended[i] {
                self.steps[i] = 0;
            }
        }
    }

    fn reward(&self, _i: usize) -> f32 {
        -1.0
    }

    fn terminated(&self) -> &[bool] {
        &self.ended
    }

    fn truncated(&self) -> &[bool] {
        &[false, false]
    }

    fn final_observation(&self, i: usize, out: &mut [f32]) {
        out.copy_from_slice(&[100.0 + self.lengths[i] as f32, i as f32]);
    }

    fn action_bound(&self) -> Option<f32> {
        Some(1.0)
    }

    fn reset_all(&mut self) {
        self.steps = [0; 2];
        self.resets += 1;
    }
}

/// An agent whose std (e ≈ 2.7) sends most samples outside `[−1, 1]`.
fn agent() -> ActorCritic {
    ActorCritic::new(2, 2, &[8], 1.0, false, &mut ChaCha8Rng::seed_from_u64(3))
}

/// Six steps of each environment: environment 0 ends on steps 3 and 6 (the
/// last), environment 1 on step 5.
fn rollout(compat: Compat) -> (Rollout, Scripted, EpisodeTracker) {
    let mut env = Scripted::new();
    let mut tracker = EpisodeTracker::new(2);
    let rollout = collect_rollout(
        &mut agent(),
        &mut env,
        &mut tracker,
        6,
        TimeLimit::Terminal,
        compat,
        &mut ChaCha8Rng::seed_from_u64(11),
    );
    (rollout, env, tracker)
}

#[test]
fn the_buffer_holds_the_clipped_action_with_the_samples_log_probability() {
    let (textbook, ..) = rollout(Compat::Textbook);
    let (authors, ..) = rollout(Compat::Authors);
    let sampled = textbook.actions.to_row_major();
    let stored = authors.actions.to_row_major();
    assert!(sampled.iter().filter(|a| a.abs() > 1.0).count() >= 6);
    for (s, c) in sampled.iter().zip(&stored) {
        assert_eq!(*c, s.clamp(-1.0, 1.0));
    }
    // The log-probabilities are the unclipped samples' in both.
    assert_eq!(textbook.log_probs, authors.log_probs);
}

#[test]
fn every_environment_is_reset_at_the_end_of_an_iteration() {
    let (_, env, tracker) = rollout(Compat::Textbook);
    assert_eq!(env.resets, 0);
    // Environment 1's next episode runs on into the next rollout.
    assert_ne!(tracker, EpisodeTracker::new(2));
    let (rollout, env, tracker) = rollout(Compat::Authors);
    assert_eq!(env.resets, 1);
    assert_eq!(env.steps, [0, 0]);
    assert_eq!(tracker, EpisodeTracker::new(2));
    // The episodes that finished are reported either way.
    assert_eq!(rollout.episodes.len(), 3);
}

#[test]
fn the_cut_bootstraps_even_after_a_terminal_step() {
    let value = |obs: [f32; 2]| agent().values(&agent().input(&obs)).as_slice()[0];
    let last = 5 * 2;
    let (textbook, ..) = rollout(Compat::Textbook);
    let (authors, ..) = rollout(Compat::Authors);
    // Environment 0 reached the goal on the last step.
    assert!(textbook.episode_ended[last] && authors.episode_ended[last]);
    assert_eq!(textbook.next_values[last], 0.0);
    assert_eq!(authors.next_values[last], value([103.0, 0.0]));
    // Environment 1 is one step into a new episode: both bootstrap it.
    assert_eq!(textbook.next_values[last + 1], value([1.0, 1.0]));
    assert_eq!(authors.next_values[last + 1], value([1.0, 1.0]));
    // Inside the rollout, a terminal step is worth 0 in both.
    assert_eq!(authors.next_values[2 * 2], 0.0);
}
