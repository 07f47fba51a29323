//! Many navigation environments stepped together, with automatic reset.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

#[cfg(doc)]
use crate::env::STEP_REWARD;
use crate::env::{ConfigError, EnvConfig, env_rng, residual, write_probes};
use crate::identify::{HeldPlan, Holding};
use crate::prior::Prior;
use crate::vehicle::{State, THRUST_LIMIT, Vehicle, unit_headings};
use disturbances::Field;

/// How many environments [`BatchEnv`] steps in one pass of its loops: their
/// thrusts stay in cache between the passes.
const BLOCK: usize = 256;

/// The block of [`BatchEnv::advance`] for at most this many environments.
const SMALL_BLOCK: usize = 8;

/// A scalar an observation can be written as: `f32` for networks, `f64` for
/// exact work.
pub trait ObsScalar: Copy {
    /// Converts from the simulator's `f64`.
    fn from_f64(value: f64) -> Self;
}

impl ObsScalar for f32 {
    #[inline]
    fn from_f64(value: f64) -> f32 {
        value as f32
    }
}

impl ObsScalar for f64 {
    #[inline]
    fn from_f64(value: f64) -> f64 {
        value
    }
}

/// `n_envs` navigation environments stepped together.
///
/// States are stored as one array per component (structure of arrays), so a
/// step is a few tight loops over `n_envs` values. Actions come in as a
/// row-major `n_envs × 2` slice and observations go out as a row-major
/// `n_envs × obs_dim` slice in `f32` or `f64`: the layout of a network's input
/// batch.
///
/// Every step of every environment earns [`STEP_REWARD`] (−1).
///
/// An environment whose episode ends is reset at once, in the same step, from
/// its own RNG ([`env_rng`]`(seed, index)`): after [`BatchEnv::step`] the
/// observations are those of the new episodes, while the observation that
/// ended each old one is kept in [`BatchEnv::final_observation`], so that a
/// learner can bootstrap from it at a truncation. Environment `i` behaves
/// exactly like a [`crate::NavEnv`] built with `env_rng(seed, i)` and given the
/// same actions, whatever the size of the batch.
///
/// ```
/// use disturbances::Field;
/// use dynamics::{BatchEnv, EnvConfig};
///
/// let config = EnvConfig::with_disturbance(Field::named("current_h").unwrap());
/// let mut batch = BatchEnv::new(config, 3, 42).unwrap();
/// let mut observations = vec![0.0f32; 3 * batch.obs_dim()];
/// let mut actions = vec![0.0f32; 3 * 2];
/// for _ in 0..200 {
///     batch.observations_into(&mut observations);
///     for (action, obs) in actions.chunks_mut(2).zip(observations.chunks(batch.obs_dim())) {
///         action.copy_from_slice(&[-obs[0], -obs[1]]);
///     }
///     batch.step(&actions);
/// }
/// // Over 200 steps every environment has finished at least one episode.
/// assert!(batch.episodes_finished().iter().all(|&count| count >= 1));
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BatchEnv {
    config: EnvConfig,
    vehicle: Vehicle,
    rngs: Vec<ChaCha8Rng>,
    x: Vec<f64>,
    y: Vec<f64>,
    vx: Vec<f64>,
    vy: Vec<f64>,
    /// The previous state, for memory observations (equal to the current one
    /// at the start of an episode).
    previous: [Vec<f64>; 4],
    /// For a history memory of `k` steps: `6k` values per environment,
    /// `[s_{n−1}, u_{n−1}, …, s_{n−k}, u_{n−k}]`; for an estimate `d̂_{n−1}`
    /// (empty otherwise).
    #[serde(default)]
    history: Vec<f64>,
    /// Under domain randomisation, each environment's field for its current
    /// episode (empty otherwise).
    #[serde(default)]
    fields: Vec<Field>,
    /// Under [`EnvConfig::replan_every`] above 1, each environment's plan
    /// under a swirl, followed for that many steps (empty otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    held: Vec<HeldPlan>,
    steps: Vec<u32>,
    /// Scratch: the disturbance at each environment's position.
    dx: Vec<f64>,
    dy: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// Row-major `n_envs × obs_dim`; row `i` is valid where env `i` just ended.
    final_observations: Vec<f64>,
    /// The length of the episode that ended in the last step, 0 where none did.
    episode_lengths: Vec<u32>,
    episodes_finished: Vec<u64>,
    /// Under next-step autoreset ([`BatchEnv::set_next_step_autoreset`]),
    /// the environments whose episode ended in the last step, waiting at
    /// their final state for their reset (empty otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pending: Vec<bool>,
}

impl BatchEnv {
    /// `n_envs` environments under `config`, environment `i` drawing its starts
    /// from `env_rng(seed, i)`, each already reset.
    pub fn new(config: EnvConfig, n_envs: usize, seed: u64) -> Result<BatchEnv, ConfigError> {
        config.validate()?;
        let zeros = vec![0.0; n_envs];
        let obs_dim = config.obs_dim();
        let mut batch = BatchEnv {
            vehicle: config.vehicle(),
            rngs: (0..n_envs as u64).map(|i| env_rng(seed, i)).collect(),
            x: zeros.clone(),
            y: zeros.clone(),
            vx: zeros.clone(),
            vy: zeros.clone(),
            previous: [zeros.clone(), zeros.clone(), zeros.clone(), zeros.clone()],
            history: vec![0.0; n_envs * config.memory.stored()],
            fields: if config.randomized_disturbance.is_some() {
                vec![Field::Zero; n_envs]
            } else {
                Vec::new()
            },
            held: if config.replan_every > 1 {
                vec![HeldPlan::default(); n_envs]
            } else {
                Vec::new()
            },
            steps: vec![0; n_envs],
            dx: zeros.clone(),
            dy: zeros,
            terminated: vec![false; n_envs],
            truncated: vec![false; n_envs],
            final_observations: vec![0.0; n_envs * obs_dim],
            episode_lengths: vec![0; n_envs],
            episodes_finished: vec![0; n_envs],
            pending: Vec::new(),
            config,
        };
        for i in 0..n_envs {
            batch.reset_env(i);
        }
        Ok(batch)
    }

    /// The number of environments.
    pub fn n_envs(&self) -> usize {
        self.x.len()
    }

    /// Checks that a batch read from a file is whole and consistent: its
    /// config valid, its vehicle the config's, every per-environment array
    /// of `n_envs` entries (or rows), every episode within the time limit.
    /// The error names the first part that is not. (A batch built by
    /// [`BatchEnv::new`] always passes.)
    pub fn check(&self) -> Result<(), String> {
        self.config.validate().map_err(|e| e.to_string())?;
        if self.vehicle != self.config.vehicle() {
            return Err("the batch's vehicle differs from its config's".into());
        }
        let n = self.n_envs();
        let obs_dim = self.config.obs_dim();
        let fields = if self.config.randomized_disturbance.is_some() {
            n
        } else {
            0
        };
        let held = if self.config.replan_every > 1 { n } else { 0 };
        let sizes = [
            ("rngs", self.rngs.len(), n),
            ("y", self.y.len(), n),
            ("vx", self.vx.len(), n),
            ("vy", self.vy.len(), n),
            ("previous x", self.previous[0].len(), n),
            ("previous y", self.previous[1].len(), n),
            ("previous vx", self.previous[2].len(), n),
            ("previous vy", self.previous[3].len(), n),
            (
                "history",
                self.history.len(),
                n * self.config.memory.stored(),
            ),
            ("fields", self.fields.len(), fields),
            ("held", self.held.len(), held),
            ("steps", self.steps.len(), n),
            ("dx", self.dx.len(), n),
            ("dy", self.dy.len(), n),
            ("terminated", self.terminated.len(), n),
            ("truncated", self.truncated.len(), n),
            (
                "final_observations",
                self.final_observations.len(),
                n * obs_dim,
            ),
            ("episode_lengths", self.episode_lengths.len(), n),
            ("episodes_finished", self.episodes_finished.len(), n),
            (
                "pending",
                self.pending.len(),
                if self.pending.is_empty() { 0 } else { n },
            ),
        ];
        if let Some((name, len, expected)) = sizes.iter().find(|(_, len, want)| len != want) {
            return Err(format!(
                "the batch of {n} environments holds {len} values of `{name}`, not {expected}"
            ));
        }
        let every = self.config.replan_every;
        if let Some(i) = self.held.iter().position(|plan| !plan.fits(every)) {
            return Err(format!(
                "environment {i} holds a plan of {:?} that does not fit `replan_every = {every}`",
                self.held[i]
            ));
        }
        // Observations are `f32` for the networks: a state beyond that range
        // (only an edited file holds one) would make them infinite.
        let limit = f64::from(f32::MAX);
        let states = [
            ("x", &self.x),
            ("y", &self.y),
            ("vx", &self.vx),
            ("vy", &self.vy),
            ("previous x", &self.previous[0]),
            ("previous y", &self.previous[1]),
            ("previous vx", &self.previous[2]),
            ("previous vy", &self.previous[3]),
            ("history", &self.history),
            ("final_observations", &self.final_observations),
        ];
        for (name, values) in states {
            if let Some(v) = values.iter().find(|v| v.is_nan() || v.abs() > limit) {
                return Err(format!(
                    "the batch's `{name}` holds {v:e}, beyond the range of an observation (f32)"
                ));
            }
        }
        let max_steps = self.config.max_episode_steps;
        if let Some(i) = self.steps.iter().position(|&s| s > max_steps) {
            return Err(format!(
                "environment {i} is at step {} of an episode, past the limit of {max_steps}",
                self.steps[i]
            ));
        }
        Ok(())
    }

    /// The number of values in one observation (`EnvConfig::obs_dim`: the
    /// state, what the memory adds, the probes).
    pub fn obs_dim(&self) -> usize {
        self.config.obs_dim()
    }

    /// The config every environment runs under.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The state of environment `i`.
    pub fn state(&self, i: usize) -> State {
        State {
            x: self.x[i],
            y: self.y[i],
            vx: self.vx[i],
            vy: self.vy[i],
        }
    }

    /// The steps taken so far in each environment's current episode.
    pub fn steps(&self) -> &[u32] {
        &self.steps
    }

    /// Writes the current observations, row-major `n_envs × obs_dim`.
    ///
    /// # Panics
    /// If `out` does not hold exactly `n_envs × obs_dim` values.
    pub fn observations_into<T: ObsScalar>(&self, out: &mut [T]) {
        let obs_dim = self.obs_dim();
        assert_eq!(
            out.len(),
            self.n_envs() * obs_dim,
            "BatchEnv::observations_into: output holds {} values, expected n_envs × obs_dim = {} × {}",
            out.len(),
            self.n_envs(),
            obs_dim
        );
        if obs_dim == 4 {
            // No memory and no probes: the state alone, in a loop that vectorises.
            let states = self.x.iter().zip(&self.y).zip(self.vx.iter().zip(&self.vy));
            for (row, ((&x, &y), (&vx, &vy))) in out.chunks_exact_mut(4).zip(states) {
                row.copy_from_slice(&[x, y, vx, vy].map(T::from_f64));
            }
            return;
        }
        let lags = self.config.memory.stored();
        let memory = self.config.observed_memory();
        let past = memory.obs_dim();
        let [px, py, pvx, pvy] = &self.previous;
        for (i, row) in out.chunks_exact_mut(obs_dim).enumerate() {
            row[0] = T::from_f64(self.x[i]);
            row[1] = T::from_f64(self.y[i]);
            row[2] = T::from_f64(self.vx[i]);
            row[3] = T::from_f64(self.vy[i]);
            memory.write_past(
                [px[i], py[i], pvx[i], pvy[i]],
                &self.history[i * lags..(i + 1) * lags],
                &mut row[4..past],
                T::from_f64,
            );
            write_probes(
                self.field(i),
                self.x[i],
                self.y[i],
                &mut row[past..],
                T::from_f64,
            );
        }
    }

    /// The field environment `i` is in: the config's, or the one its current
    /// episode drew under domain randomisation.
    pub fn field(&self, i: usize) -> &Field {
        self.fields.get(i).unwrap_or(&self.config.disturbance)
    }

    /// Which environments reached the goal in the last step.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    /// Which environments were cut by the time limit in the last step.
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// The last observation of the episode that environment `i` ended in the
    /// last step; meaningful only where `terminated[i] || truncated[i]`.
    pub fn final_observation(&self, i: usize) -> &[f64] {
        let obs_dim = self.obs_dim();
        &self.final_observations[i * obs_dim..(i + 1) * obs_dim]
    }

    /// The length of the episode each environment ended in the last step (its
    /// undiscounted return is minus this), 0 where none ended.
    pub fn episode_lengths(&self) -> &[u32] {
        &self.episode_lengths
    }

    /// How many episodes each environment has finished since construction.
    pub fn episodes_finished(&self) -> &[u64] {
        &self.episodes_finished
    }

    /// One step of every environment under the policy's actions (row-major
    /// `n_envs × 2`, each row clipped to `[−1, 1]` and scaled to unit length),
    /// disturbed by the config's field. Ended episodes are reset at once.
    ///
    /// # Panics
    /// If `actions` does not hold `n_envs × 2` values, or one is not finite.
    pub fn step<A: Copy + Into<f64>>(&mut self, actions: &[A]) {
        check_finite_rows("actions", actions, self.n_envs());
        self.resetting_pending(|batch| {
            widest(
                #[inline(always)]
                || {
                    batch.evaluate_fields();
                    batch.advance(actions);
                },
            )
        });
    }

    /// The field of each environment at its position, into `dx`, `dy`.
    #[inline(always)]
    fn evaluate_fields(&mut self) {
        if self.fields.is_empty() {
            self.config
                .disturbance
                .eval_batch(&self.x, &self.y, &mut self.dx, &mut self.dy);
        } else {
            for (i, field) in self.fields.iter().enumerate() {
                [self.dx[i], self.dy[i]] = field.at(self.x[i], self.y[i]);
            }
        }
    }

    /// Whether the environments have a field of their own (a non-zero
    /// config field, or domain randomisation's): whether an adversary's push
    /// should add to it ([`BatchEnv::step_with_added_disturbance`]) rather
    /// than stand alone.
    pub fn has_field(&self) -> bool {
        !self.fields.is_empty() || self.config.disturbance != Field::Zero
    }

    /// One step of every environment under the policy's actions, disturbed by
    /// the field plus `pushes` (row-major `n_envs × 2` values added to the
    /// field at each position): an adversary acting on top of the sea.
    ///
    /// # Panics
    /// If either slice does not hold `n_envs × 2` values, or one is not finite.
    pub fn step_with_added_disturbance<A: Copy + Into<f64>, D: Copy + Into<f64>>(
        &mut self,
        actions: &[A],
        pushes: &[D],
    ) {
        check_finite_rows("actions", actions, self.n_envs());
        check_finite_rows("pushes", pushes, self.n_envs());
        self.resetting_pending(|batch| {
            widest(
                #[inline(always)]
                || {
                    batch.evaluate_fields();
                    for (i, pair) in pushes.chunks_exact(2).enumerate() {
                        batch.dx[i] += pair[0].into();
                        batch.dy[i] += pair[1].into();
                    }
                    batch.advance(actions);
                },
            )
        });
    }

    /// One step of every environment under the policy's actions, disturbed by
    /// `disturbances` (row-major `n_envs × 2` values of `(d_x, d_y)`) instead of
    /// the config's field: the entry point of an adversary.
    ///
    /// # Panics
    /// If either slice does not hold `n_envs × 2` values, or one is not finite.
    pub fn step_with_disturbance<A: Copy + Into<f64>, D: Copy + Into<f64>>(
        &mut self,
        actions: &[A],
        disturbances: &[D],
    ) {
        check_finite_rows("actions", actions, self.n_envs());
        check_finite_rows("disturbances", disturbances, self.n_envs());
        self.resetting_pending(|batch| {
            widest(
                #[inline(always)]
                || {
                    for (i, pair) in disturbances.chunks_exact(2).enumerate() {
                        batch.dx[i] = pair[0].into();
                        batch.dy[i] = pair[1].into();
                    }
                    batch.advance(actions);
                },
            )
        });
    }

    /// Next-step autoreset (Gymnasium's `AutoresetMode.NEXT_STEP`) or, with
    /// `false`, the same-step autoreset a batch starts with: an environment
    /// whose episode ends then waits at its final state (its observation is
    /// the episode's last, its `steps` the episode's length), and the next
    /// step spends it on its reset, drawn then from its RNG: it is not
    /// stepped (its action, push or disturbance is ignored, but must be
    /// finite), neither terminated nor truncated, ends no episode, and
    /// starts the step at the new episode's start. A reset in between
    /// ([`BatchEnv::reset_all`], [`BatchEnv::reset_env_to`]) takes its
    /// place, so the RNG draws exactly as a single environment reset on the
    /// next step does. Turned off, the waiting environments are reset at
    /// once, as same-step autoreset would have.
    pub fn set_next_step_autoreset(&mut self, on: bool) {
        if on {
            if self.pending.is_empty() {
                self.pending = vec![false; self.n_envs()];
            }
            return;
        }
        for i in 0..self.pending.len() {
            if self.pending[i] {
                self.reset_env(i);
            }
        }
        self.pending = Vec::new();
    }

    /// Whether [`BatchEnv::set_next_step_autoreset`] is on.
    pub fn next_step_autoreset(&self) -> bool {
        !self.pending.is_empty()
    }

    /// The environments the next step spends on their reset (next-step
    /// autoreset; all `false` otherwise, or an empty slice when it is off).
    pub fn pending_resets(&self) -> &[bool] {
        &self.pending
    }

    /// Runs `step`, the waiting environments of a next-step autoreset first
    /// reset and then held ([`BatchEnv::holding`]).
    #[inline(always)]
    fn resetting_pending(&mut self, step: impl FnOnce(&mut BatchEnv)) {
        if !self.pending.contains(&true) {
            return step(self);
        }
        let n_envs = self.n_envs();
        let waiting = std::mem::replace(&mut self.pending, vec![false; n_envs]);
        for (i, &wait) in waiting.iter().enumerate() {
            if wait {
                self.reset_env(i);
            }
        }
        self.holding(&waiting, step);
    }

    /// Runs `step` (one of the step methods: [`BatchEnv::step`],
    /// [`BatchEnv::step_with_added_disturbance`] or
    /// [`BatchEnv::step_with_disturbance`]) with every environment `i` where
    /// `held[i]` is set left exactly as it was: not stepped, its state,
    /// memory, plan, RNG and counts unchanged, neither terminated nor
    /// truncated, and no episode ended (its action, push or disturbance is
    /// ignored). The others step as they would without it. What a
    /// next-step autoreset needs: an environment whose episode ended in the
    /// last step spends this one on its reset (Gymnasium's
    /// `AutoresetMode.NEXT_STEP`), having been reset at once already.
    ///
    /// # Panics
    /// If `held` does not hold `n_envs` flags, or where `step` panics.
    pub fn holding(&mut self, held: &[bool], step: impl FnOnce(&mut BatchEnv)) {
        assert_eq!(
            held.len(),
            self.n_envs(),
            "BatchEnv::holding: {} flags for {} environments",
            held.len(),
            self.n_envs()
        );
        let kept: Vec<(usize, HeldEnv)> = (0..self.n_envs())
            .filter(|&i| held[i])
            .map(|i| (i, self.held_env(i)))
            .collect();
        step(self);
        for (i, env) in kept {
            self.restore_held_env(i, env);
        }
    }

    /// Everything of environment `i` that a step may change (every
    /// per-environment field, named one by one so that a new one cannot be
    /// forgotten here).
    fn held_env(&self, i: usize) -> HeldEnv {
        let BatchEnv {
            config,
            vehicle: _,
            rngs,
            x,
            y,
            vx,
            vy,
            previous,
            history,
            fields,
            held,
            steps,
            dx,
            dy,
            terminated: _,
            truncated: _,
            final_observations,
            episode_lengths: _,
            episodes_finished,
            pending: _,
        } = self;
        let lags = config.memory.stored();
        let obs_dim = config.obs_dim();
        HeldEnv {
            rng: rngs[i].clone(),
            state: [x[i], y[i], vx[i], vy[i]],
            previous: previous.each_ref().map(|component| component[i]),
            history: history[i * lags..(i + 1) * lags].to_vec(),
            field: fields.get(i).cloned(),
            plan: held.get(i).copied(),
            steps: steps[i],
            disturbance: [dx[i], dy[i]],
            final_observation: final_observations[i * obs_dim..(i + 1) * obs_dim].to_vec(),
            episodes_finished: episodes_finished[i],
        }
    }

    /// Puts back what [`BatchEnv::held_env`] kept of environment `i`, and
    /// marks it as having ended no episode in this step.
    fn restore_held_env(&mut self, i: usize, env: HeldEnv) {
        let lags = self.config.memory.stored();
        let obs_dim = self.config.obs_dim();
        self.rngs[i] = env.rng;
        [self.x[i], self.y[i], self.vx[i], self.vy[i]] = env.state;
        for (component, value) in self.previous.iter_mut().zip(env.previous) {
            component[i] = value;
        }
        self.history[i * lags..(i + 1) * lags].copy_from_slice(&env.history);
        if let Some(field) = env.field {
            self.fields[i] = field;
        }
        if let Some(plan) = env.plan {
            self.held[i] = plan;
        }
        self.steps[i] = env.steps;
        [self.dx[i], self.dy[i]] = env.disturbance;
        self.final_observations[i * obs_dim..(i + 1) * obs_dim]
            .copy_from_slice(&env.final_observation);
        self.episodes_finished[i] = env.episodes_finished;
        self.terminated[i] = false;
        self.truncated[i] = false;
        self.episode_lengths[i] = 0;
        // An episode its step ended is none: nothing waits for a reset.
        if let Some(wait) = self.pending.get_mut(i) {
            *wait = false;
        }
    }

    #[inline(always)]
    fn advance<A: Copy + Into<f64>>(&mut self, actions: &[A]) {
        // A few environments (the paper's one) in blocks of their own size:
        // zeroing the scratch of a 256-wide block cost more than the step.
        // Every environment's arithmetic is the same whatever the block.
        if self.n_envs() <= SMALL_BLOCK {
            self.advance_in_blocks::<SMALL_BLOCK, A>(actions);
        } else {
            self.advance_in_blocks::<BLOCK, A>(actions);
        }
    }

    /// [`BatchEnv::advance`] in blocks of `B` environments.
    #[inline(always)]
    fn advance_in_blocks<const B: usize, A: Copy + Into<f64>>(&mut self, actions: &[A]) {
        let vehicle = self.vehicle;
        let arrival = arrival_threshold(self.config.goal_radius);
        let max_steps = self.config.max_episode_steps;
        let memory = self.config.memory;
        let (scale, clip) = (self.config.residual_scale, self.config.clip_residual);
        let (prior, goal_radius) = (self.config.prior, self.config.goal_radius);
        let lags = memory.stored();
        self.episode_lengths.fill(0);
        let mut thrust_x = [0.0; B];
        let mut thrust_y = [0.0; B];
        let mut corrected = [[0.0f64; 2]; B];
        let mut ended = [0usize; B];
        for start in (0..self.n_envs()).step_by(B) {
            let end = (start + B).min(self.n_envs());
            let len = end - start;
            let (thrust_x, thrust_y) = (&mut thrust_x[..len], &mut thrust_y[..len]);
            match self.config.prior {
                Prior::None => unit_headings(
                    &actions[2 * start..2 * end],
                    THRUST_LIMIT,
                    thrust_x,
                    thrust_y,
                ),
                Prior::Compensator
                | Prior::Intercept
                | Prior::InterceptPath
                | Prior::InterceptSwirl
                | Prior::InterceptSwirlTurning => {
                    // The controller's heading plus the policy's correction,
                    // as `NavEnv` adds them, from the memory's values.
                    let inputs = (start..end).map(|env| {
                        let state = State::from_array([
                            self.x[env],
                            self.y[env],
                            self.vx[env],
                            self.vy[env],
                        ]);
                        (state, &self.history[env * lags..(env + 1) * lags])
                    });
                    let headings = &mut corrected[..len];
                    let held = self.config.replan().map(|replan| Holding {
                        replan,
                        plans: &mut self.held[start..end],
                    });
                    prior.headings(inputs, &vehicle, goal_radius, max_steps, headings, held);
                    let corrected = &mut corrected.as_flattened_mut()[..2 * len];
                    for (i, pair) in corrected.chunks_exact_mut(2).enumerate() {
                        let env = start + i;
                        let action = [actions[2 * env].into(), actions[2 * env + 1].into()];
                        let [ax, ay] = residual(action, clip);
                        pair[0] += scale * ax;
                        pair[1] += scale * ay;
                    }
                    unit_headings(corrected, THRUST_LIMIT, thrust_x, thrust_y);
                }
            }
            let [px, py, pvx, pvy] = &mut self.previous;
            let (px, py, pvx, pvy) = (
                &mut px[start..end],
                &mut py[start..end],
                &mut pvx[start..end],
                &mut pvy[start..end],
            );
            let (x, y, vx, vy) = (
                &mut self.x[start..end],
                &mut self.y[start..end],
                &mut self.vx[start..end],
                &mut self.vy[start..end],
            );
            let (dx, dy) = (&self.dx[start..end], &self.dy[start..end]);
            let steps = &mut self.steps[start..end];
            let terminated = &mut self.terminated[start..end];
            let truncated = &mut self.truncated[start..end];
            // One pass the compiler can vectorise: the same operations, in the
            // same order, as `Vehicle::step`, and the same arrivals as
            // `State::distance_to_goal() <= goal_radius` without its root.
            let mut done = 0usize;
            for i in 0..len {
                let state = State {
                    x: x[i],
                    y: y[i],
                    vx: vx[i],
                    vy: vy[i],
                };
                let next = vehicle.step(&state, [thrust_x[i], thrust_y[i]], [dx[i], dy[i]]);
                (px[i], py[i], pvx[i], pvy[i]) = (state.x, state.y, state.vx, state.vy);
                (x[i], y[i], vx[i], vy[i]) = (next.x, next.y, next.vx, next.vy);
                steps[i] += 1;
                let reached = next.x * next.x + next.y * next.y <= arrival;
                let cut = !reached & (steps[i] >= max_steps);
                terminated[i] = reached;
                truncated[i] = cut;
                done += usize::from(reached | cut);
            }
            if lags > 0 {
                for i in 0..len {
                    let state = State::from_array([px[i], py[i], pvx[i], pvy[i]]);
                    let next = State::from_array([x[i], y[i], vx[i], vy[i]]);
                    let env = start + i;
                    memory.push_past(
                        &vehicle,
                        &state,
                        [thrust_x[i], thrust_y[i]],
                        &next,
                        &mut self.history[env * lags..(env + 1) * lags],
                    );
                }
            }
            if done > 0 {
                // The ended environments, gathered without a branch; their
                // RNGs (10000 of them are megabytes, mostly out of cache)
                // fetched all at once before any is drawn from, so that
                // their memory latencies overlap.
                let mut count = 0;
                for i in 0..len {
                    ended[count] = start + i;
                    count += usize::from(terminated[i] | truncated[i]);
                }
                for &env in &ended[..count] {
                    prefetch(&self.rngs[env]);
                }
                for &env in &ended[..count] {
                    self.finish_episode(env);
                }
            }
        }
    }

    /// Records the episode environment `i` just ended (its final observation,
    /// length and count) and starts the next.
    fn finish_episode(&mut self, i: usize) {
        let obs_dim = self.obs_dim();
        let lags = self.config.memory.stored();
        let memory = self.config.observed_memory();
        let past = memory.obs_dim();
        let row = &mut self.final_observations[i * obs_dim..(i + 1) * obs_dim];
        row[..4].copy_from_slice(&[self.x[i], self.y[i], self.vx[i], self.vy[i]]);
        let [px, py, pvx, pvy] = &self.previous;
        memory.write_past(
            [px[i], py[i], pvx[i], pvy[i]],
            &self.history[i * lags..(i + 1) * lags],
            &mut row[4..past],
            |v| v,
        );
        // The field of the episode that ended: drawn anew only below.
        let field = self.fields.get(i).unwrap_or(&self.config.disturbance);
        write_probes(field, self.x[i], self.y[i], &mut row[past..], |v| v);
        self.episode_lengths[i] = self.steps[i];
        self.episodes_finished[i] += 1;
        match self.pending.get_mut(i) {
            // Next-step autoreset: it waits at its final state.
            Some(wait) => *wait = true,
            None => self.reset_env(i),
        }
    }

    /// Starts a new episode in every environment, each from its RNG, as if
    /// every episode had just ended (none is counted as finished).
    pub fn reset_all(&mut self) {
        for i in 0..self.n_envs() {
            self.reset_env(i);
        }
        self.pending.fill(false);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.episode_lengths.fill(0);
    }

    /// Starts a new episode in environment `i` from `start`, used as given
    /// (as [`crate::NavEnv::reset_to`]): under domain randomisation its field
    /// is drawn now, from its RNG. Nothing is counted as finished, and the
    /// flags of the last step are left as they are.
    ///
    /// # Panics
    /// If `i` is not below `n_envs`, or `start` is not finite.
    pub fn reset_env_to(&mut self, i: usize, start: State) {
        assert!(
            start.is_finite(),
            "BatchEnv::reset_env_to: start {start:?} of environment {i} is not finite"
        );
        self.start_env(i, start);
        if let Some(wait) = self.pending.get_mut(i) {
            *wait = false;
        }
    }

    /// Starts a new episode in environment `i` from its RNG.
    fn reset_env(&mut self, i: usize) {
        let start = self.config.sample_start(&mut self.rngs[i]);
        self.start_env(i, start);
    }

    /// Starts a new episode in environment `i` from `start`.
    fn start_env(&mut self, i: usize, start: State) {
        (self.x[i], self.y[i], self.vx[i], self.vy[i]) = (start.x, start.y, start.vx, start.vy);
        for (component, value) in self.previous.iter_mut().zip(start.to_array()) {
            component[i] = value;
        }
        let lags = self.config.memory.stored();
        self.config.memory.fresh_past(
            start.to_array(),
            &mut self.history[i * lags..(i + 1) * lags],
        );
        if let Some(field) = self.config.sample_field(&mut self.rngs[i]) {
            self.fields[i] = field;
        }
        if let Some(held) = self.held.get_mut(i) {
            *held = HeldPlan::default();
        }
        self.steps[i] = 0;
    }
}

/// What [`BatchEnv::holding`] keeps of one environment across a step.
struct HeldEnv {
    rng: ChaCha8Rng,
    state: [f64; 4],
    previous: [f64; 4],
    history: Vec<f64>,
    field: Option<Field>,
    plan: Option<HeldPlan>,
    steps: u32,
    disturbance: [f64; 2],
    final_observation: Vec<f64>,
    episodes_finished: u64,
}

/// The largest squared distance `d²` with `√d² ≤ goal_radius`: since the
/// square root is correctly rounded and so monotone, for every `d² ≥ 0`
/// (and NaN) `d² ≤ threshold` holds exactly where `d².sqrt() ≤ goal_radius`
/// does, which spares the arrival test its root.
pub(crate) fn arrival_threshold(goal_radius: f64) -> f64 {
    if goal_radius.is_nan() || goal_radius < 0.0 {
        return f64::NEG_INFINITY;
    }
    if goal_radius == f64::INFINITY {
        return f64::INFINITY;
    }
    let mut threshold = goal_radius * goal_radius;
    while threshold.sqrt() > goal_radius {
        threshold = threshold.next_down();
    }
    while threshold.next_up().sqrt() <= goal_radius {
        threshold = threshold.next_up();
    }
    threshold
}

/// Asks the CPU to bring every cache line of `value` into cache, without
/// waiting for it (a hint: it changes no value, only when memory is read).
#[inline(always)]
fn prefetch<T>(value: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        let start = (value as *const T).cast::<i8>();
        for offset in (0..std::mem::size_of::<T>()).step_by(64) {
            // SAFETY: a prefetch never faults and reads nothing the program
            // sees; the address is within `value`.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(start.wrapping_add(offset)) };
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = value;
}

/// Runs `f` compiled for AVX2 where the CPU has it, so that the loops inlined
/// into it run 4 `f64` wide rather than SSE2's 2. Either way they do the same
/// IEEE operations in the same order (Rust never fuses a multiply and an add of
/// its own accord), so they give the same bits.
#[inline(always)]
pub(crate) fn widest(f: impl FnOnce()) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2, as just checked.
        unsafe { avx2(f) };
        return;
    }
    f();
}

/// Runs `f` compiled for AVX-512 where the CPU has it, else as [`widest`]:
/// for loops of long polynomial arithmetic (the trigonometry of
/// [`crate::baseline_actions`]), which run about twice as fast 8 `f64` wide.
/// The step's loops do not: on an AVX-512 Xeon they ran about 15 % slower
/// at that width than at AVX2's (2026-12-23), so [`widest`] stops at AVX2.
/// The same bits either way, as for [`widest`].
#[inline(always)]
pub(crate) fn widest_arithmetic(f: impl FnOnce()) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx512f") {
        // SAFETY: the CPU has AVX-512F, as just checked.
        unsafe { avx512(f) };
        return;
    }
    widest(f);
}

/// `f()`, compiled with AVX-512F (see [`widest_arithmetic`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn avx512(f: impl FnOnce()) {
    f();
}

/// `f()`, compiled with AVX2 (see [`widest`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn avx2(f: impl FnOnce()) {
    f();
}

/// Panics, naming the row, unless `values` is `n_rows × 2` finite numbers.
#[track_caller]
fn check_finite_rows<T: Copy + Into<f64>>(what: &str, values: &[T], n_rows: usize) {
    assert_eq!(
        values.len(),
        2 * n_rows,
        "BatchEnv::step: {what} hold {} values, expected n_envs × 2 = {} × 2",
        values.len(),
        n_rows
    );
    // A count without an early exit, which vectorises; the search only on failure.
    let non_finite: usize = values
        .iter()
        .map(|&v| usize::from(!v.into().is_finite()))
        .sum();
    if non_finite == 0 {
        return;
    }
    if let Some(index) = values.iter().position(|&v| !v.into().is_finite()) {
        let row = index / 2;
        let (a, b) = (values[2 * row].into(), values[2 * row + 1].into());
        panic!("BatchEnv::step: {what} of environment {row} are not finite: [{a}, {b}]");
    }
}

#[cfg(test)]
mod tests {
    use super::arrival_threshold;
    use rand::{Rng, SeedableRng};

    #[test]
    fn the_arrival_threshold_decides_as_the_root_does() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut radii = vec![1.0, 0.5, 2.0, 3.0, 0.1, 1e-3, 7.25, 1e4, 5e-324, 0.0];
        radii.extend((0..200).map(|_| rng.random_range(0.01..100.0)));
        for r in radii {
            let threshold = arrival_threshold(r);
            // The boundary itself and its neighbours, then random squares nearby.
            let mut d2s = vec![threshold, threshold.next_up(), threshold.next_down(), r * r];
            d2s.extend((0..2000).map(|_| r * r * rng.random_range(0.999_999..1.000_001)));
            // Squared distances are never negative.
            for d2 in d2s.into_iter().filter(|&d2| d2 >= 0.0) {
                assert_eq!(d2 <= threshold, d2.sqrt() <= r, "radius {r:e}, d² {d2:e}");
            }
        }
        assert_eq!(arrival_threshold(-1.0), f64::NEG_INFINITY);
    }
}
