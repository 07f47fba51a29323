//! The worst case of a vehicle: how much a push of a given length can hurt
//! it, from no push at all to an attacker trained to best response.
//!
//! [`attack`] freezes a vehicle ([`Target`]), trains a fresh attacker against
//! it with PPO (no entropy bonus; one action, an angle measured from the
//! direction away from the goal, so that the push `budget · R(β) · p̂` favours
//! no direction of the sea) and scores the vehicle on the given starts under
//! four attackers ([`AttackReport`]):
//! - none: no disturbance at all;
//! - random: a push of the budget's length in a uniform direction, drawn
//!   afresh every step;
//! - analytic: the push straight away from the goal (β = 0);
//! - trained: the trained attacker's mean angle.
//!
//! The attacker starts as the analytic one (its policy's output layer is
//! zero, so its mean angle is 0 everywhere) and PPO improves on it from
//! there. Every [`AttackConfig::select_every`] iterations its mean is scored
//! on validation starts of its own (drawn from the start distribution, never
//! the starts it is reported on); the most harmful iterate is the trained
//! attacker, iteration 0 (the analytic attack itself) included, and an
//! iterate counts only if it beats the analytic attack there by more than
//! two standard errors of the paired difference.
//!
//! The worst of them is the vehicle's worst-case return. A trained attacker
//! that hurts less than the analytic one has not learnt
//! ([`AttackReport::trained_learnt`]).

use std::f64::consts::TAU;

use disturbances::Field;
use dynamics::{BatchEnv, EnvConfig, State};
use ppo::{ActorCritic, EpisodeTracker, IterationLog, Learner, PpoConfig, VecEnv, derive_seed};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rarl::angle_push;
use serde::{Deserialize, Serialize};

use crate::agent_policy::{ActionMode, AgentPolicy, EVAL_NOISE_SEED};
use crate::eval::{
    Baseline, Compensator, Disturber, Episode, Intercept, Outcomes, PAPER_GAMMA, Policy,
    evaluate_disturbed, evaluate_untraced, mean_of,
};

/// The attacker's action: one angle.
const ATTACKER_ACT_DIM: usize = 1;

/// Seeds of an attack, derived from [`AttackConfig::seed`] (the attacker's
/// own initialisation and sampling use [`ppo::seed_purpose`]'s).
pub mod attack_seed_purpose {
    /// The starts of the training environments.
    pub const ENV: u64 = 201;
    /// The directions of the random attacker.
    pub const RANDOM_PUSH: u64 = 202;
    /// The vehicle's action noise during training, when it samples.
    pub const VEHICLE_NOISE: u64 = 203;
    /// The validation starts that choose the trained attacker's iterate.
    pub const VALIDATION: u64 = 204;
}

/// How to attack. As TOML (every key optional; unknown keys refused):
///
/// ```toml
/// budget = 0.5        # the length of every push (the paper's nature: 0.5)
/// seed = 0
/// iterations = 100    # PPO iterations of 10000 steps
/// select_every = 5    # score the iterate on validation starts this often
/// validation_starts = 200
/// vehicle_stochastic = false
/// n_envs = 50         # the attacker's rollout: n_envs × n_steps steps
/// n_steps = 200
/// hidden_sizes = [64, 64]
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AttackConfig {
    /// The length of every push, in the units of the thrust (1). From 1 on,
    /// an attacker can cancel the vehicle's thrust.
    pub budget: f64,
    /// Seeds the attacker's networks, its sampling, the training starts and
    /// the random attacker.
    pub seed: u64,
    /// PPO iterations of the attacker's training.
    pub iterations: u32,
    /// Score the attacker's iterate on the validation starts every this many
    /// iterations (and at the start and the end); the most harmful is kept.
    pub select_every: u32,
    /// How many validation starts.
    pub validation_starts: usize,
    /// Whether the vehicle samples its actions (the authors' protocol) rather
    /// than taking its policy's mean, in training and in scoring.
    pub vehicle_stochastic: bool,
    /// Environments in the attacker's rollouts.
    pub n_envs: usize,
    /// Steps per environment per iteration (10 minibatches must divide
    /// `n_envs × n_steps`).
    pub n_steps: usize,
    /// Hidden layer widths of the attacker's networks (tanh).
    pub hidden_sizes: Vec<usize>,
}

impl Default for AttackConfig {
    fn default() -> AttackConfig {
        AttackConfig {
            budget: 0.5,
            seed: 0,
            iterations: 100,
            select_every: 5,
            validation_starts: 200,
            vehicle_stochastic: false,
            n_envs: 50,
            n_steps: 200,
            hidden_sizes: vec![64, 64],
        }
    }
}

impl AttackConfig {
    /// Checks every key (the attacker's PPO config included); the error names
    /// the key.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.budget.is_finite() && self.budget > 0.0 && self.budget <= 10.0) {
            return Err(format!(
                "`budget` must be in (0, 10] (the thrust is 1), got {}",
                disturbances::short_number(self.budget)
            ));
        }
        if self.iterations == 0 {
            return Err("`iterations` must be at least 1, got 0".into());
        }
        if self.select_every == 0 {
            return Err("`select_every` must be at least 1, got 0".into());
        }
        let most = crate::sweep::MAX_VALIDATION_STARTS;
        if !(1..=most).contains(&self.validation_starts) {
            return Err(format!(
                "`validation_starts` must be in [1, {most}] (a profile's validation starts are bounded alike), got {}",
                self.validation_starts
            ));
        }
        self.ppo()
            .validate()
            .map_err(|e| e.to_string().trim_start_matches("ppo config: ").to_owned())
    }

    /// The attacker's PPO config: the fast preset (minibatch updates,
    /// annealed learning rates) with no entropy bonus, so that it converges
    /// to a best response, and an initial std of 1 rad.
    pub fn ppo(&self) -> PpoConfig {
        PpoConfig {
            seed: self.seed,
            iterations: self.iterations,
            n_envs: self.n_envs,
            n_steps: self.n_steps,
            hidden_sizes: self.hidden_sizes.clone(),
            ent_coef: 0.0,
            // A wide start (std 1 rad) explores around the analytic attack.
            log_std_init: 0.0,
            ..PpoConfig::fast()
        }
    }
}

/// The vehicle under attack.
#[derive(Debug, Clone, Copy)]
pub enum Target<'a> {
    /// A trained agent.
    Agent(&'a ActorCritic),
    /// The paper's baseline, θ = atan2(−y, −x).
    Baseline,
    /// The compensating controller ([`Compensator`]), under an environment
    /// whose memory holds the estimate it reads ([`Compensator::env`]).
    Compensator(Compensator),
    /// The intercepting controller ([`Intercept`]), under the compensator's
    /// environment.
    Intercept(Intercept),
}

impl<'a> Target<'a> {
    /// The vehicle as a policy: its mean action, or, if `noise_seed` is
    /// given, actions sampled with noise from that seed.
    pub(crate) fn policy(self, noise_seed: Option<u64>) -> Box<dyn Policy + 'a> {
        match self {
            Target::Baseline => Box::new(Baseline),
            Target::Compensator(controller) => Box::new(controller),
            Target::Intercept(controller) => Box::new(controller),
            Target::Agent(agent) => {
                let mode = match noise_seed {
                    Some(seed) => ActionMode::Stochastic(Box::new(ChaCha8Rng::seed_from_u64(seed))),
                    None => ActionMode::Deterministic,
                };
                Box::new(AgentPolicy::new(agent, mode))
            }
        }
    }
}

/// A push of length `budget` in a direction drawn uniformly every step.
pub struct RandomPush {
    /// The push's length.
    pub budget: f64,
    /// Draws the directions.
    pub rng: ChaCha8Rng,
}

impl Disturber for RandomPush {
    fn disturb(&mut self, observations: &[f64], obs_dim: usize, disturbances: &mut [f64]) {
        for (_, push) in observations
            .chunks_exact(obs_dim)
            .zip(disturbances.chunks_exact_mut(2))
        {
            let angle = self.rng.random::<f64>() * TAU;
            push.copy_from_slice(&[self.budget * angle.cos(), self.budget * angle.sin()]);
        }
    }
}

/// The push straight away from the goal, of length `budget`.
pub struct AwayFromGoal {
    /// The push's length.
    pub budget: f64,
}

impl Disturber for AwayFromGoal {
    fn disturb(&mut self, observations: &[f64], obs_dim: usize, disturbances: &mut [f64]) {
        for (obs, push) in observations
            .chunks_exact(obs_dim)
            .zip(disturbances.chunks_exact_mut(2))
        {
            push.copy_from_slice(&angle_push(0.0, self.budget, obs[0], obs[1]));
        }
    }
}

/// A trained attacker acting with its mean angle.
pub struct TrainedAttacker<'a> {
    /// Its networks (one output: the angle from the direction away from the goal).
    pub agent: &'a ActorCritic,
    /// The push's length.
    pub budget: f64,
}

impl Disturber for TrainedAttacker<'_> {
    fn disturb(&mut self, observations: &[f64], obs_dim: usize, disturbances: &mut [f64]) {
        let input: Vec<f32> = observations.iter().map(|&v| v as f32).collect();
        let angles = self.agent.mean_action(&self.agent.input(&input));
        for ((obs, push), &angle) in observations
            .chunks_exact(obs_dim)
            .zip(disturbances.chunks_exact_mut(2))
            .zip(angles.as_slice())
        {
            push.copy_from_slice(&angle_push(f64::from(angle), self.budget, obs[0], obs[1]));
        }
    }
}

/// The attacker's training environment: a batch of vehicles acting from
/// their frozen policy, pushed by the attacker's angles, the attacker
/// rewarded +1 for every step the vehicle takes.
struct AttackEnv<'a> {
    batch: BatchEnv,
    vehicle: Box<dyn Policy + 'a>,
    budget: f64,
    observations: Vec<f64>,
    vehicle_actions: Vec<f64>,
    pushes: Vec<f64>,
}

impl VecEnv for AttackEnv<'_> {
    fn n_envs(&self) -> usize {
        self.batch.n_envs()
    }

    fn obs_dim(&self) -> usize {
        self.batch.obs_dim()
    }

    fn observations(&self, out: &mut [f32]) {
        self.batch.observations_into(out);
    }

    fn step(&mut self, angles: &[f32]) {
        let obs_dim = self.batch.obs_dim();
        self.batch.observations_into(&mut self.observations);
        self.vehicle
            .act(&self.observations, obs_dim, &mut self.vehicle_actions);
        for ((obs, push), &angle) in self
            .observations
            .chunks_exact(obs_dim)
            .zip(self.pushes.chunks_exact_mut(2))
            .zip(angles)
        {
            push.copy_from_slice(&angle_push(f64::from(angle), self.budget, obs[0], obs[1]));
        }
        self.batch
            .step_with_disturbance(&self.vehicle_actions, &self.pushes);
    }

    fn reward(&self, _i: usize) -> f32 {
        -dynamics::STEP_REWARD as f32
    }

    fn terminated(&self) -> &[bool] {
        self.batch.terminated()
    }

    fn truncated(&self) -> &[bool] {
        self.batch.truncated()
    }

    fn final_observation(&self, i: usize, out: &mut [f32]) {
        for (slot, value) in out.iter_mut().zip(self.batch.final_observation(i)) {
            *slot = *value as f32;
        }
    }

    /// An angle is never clipped.
    fn action_bound(&self) -> Option<f32> {
        None
    }

    fn reset_all(&mut self) {
        self.batch.reset_all();
    }
}

/// The vehicle's outcomes under each attacker, on the same starts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttackReport {
    /// The length of every push.
    pub budget: f64,
    /// Whether the vehicle sampled its actions.
    pub vehicle_stochastic: bool,
    /// No disturbance.
    pub none: Outcomes,
    /// A push in a uniform direction every step.
    pub random: Outcomes,
    /// The push straight away from the goal.
    pub analytic: Outcomes,
    /// The trained attacker's mean angle.
    pub trained: Outcomes,
    /// The training iteration whose attacker is `trained` (0: the analytic
    /// attacker it started as was never beaten on the validation starts).
    pub selected_iteration: u32,
    /// The vehicle's mean episode length in each iteration of the attacker's
    /// training (`None` where no episode ended).
    pub curve: Vec<Option<f64>>,
}

/// The attackers of a report, in the order tables list them.
pub const ATTACKERS: [&str; 4] = ["none", "random", "analytic", "trained"];

impl AttackReport {
    /// The vehicle's outcomes under the attacker called `name` (one of
    /// [`ATTACKERS`]).
    pub fn outcomes(&self, name: &str) -> &Outcomes {
        match name {
            "none" => &self.none,
            "random" => &self.random,
            "analytic" => &self.analytic,
            "trained" => &self.trained,
            other => panic!("AttackReport::outcomes: no attacker `{other}`"),
        }
    }

    /// The vehicle's mean discounted return under the attacker `name`.
    pub fn mean_return(&self, name: &str) -> f64 {
        self.outcomes(name).mean_discounted()
    }

    /// The worst case: the attacker under which the vehicle's mean
    /// discounted return is lowest, and that return (the first of ties in
    /// [`ATTACKERS`]'s order).
    pub fn worst(&self) -> (&'static str, f64) {
        ATTACKERS
            .iter()
            .map(|&name| (name, self.mean_return(name)))
            .fold(("none", f64::INFINITY), |worst, candidate| {
                if candidate.1 < worst.1 {
                    candidate
                } else {
                    worst
                }
            })
    }

    /// Whether the trained attacker hurts at least as much as the analytic
    /// one: costs the vehicle at least as many steps over the starts (an
    /// exact count, where means of discounted returns can differ in their
    /// last digits for the same steps in another order). If not, it has not
    /// learnt a best response.
    pub fn trained_learnt(&self) -> bool {
        self.steps("trained") >= self.steps("analytic")
    }

    /// Whether the trained attacker is the analytic attack it starts as
    /// (iteration 0 kept: no iterate beat it on the validation starts), for
    /// which [`AttackReport::trained_learnt`] holds trivially.
    pub fn kept_analytic(&self) -> bool {
        self.selected_iteration == 0
    }

    /// The steps the vehicle took under the attacker `name`, over all the
    /// starts.
    pub fn steps(&self, name: &str) -> u64 {
        self.outcomes(name)
            .lengths
            .iter()
            .map(|&l| u64::from(l))
            .sum()
    }
}

/// Whether the vehicle's returns under a candidate attacker are lower than
/// under the analytic one by more than two standard errors of their paired
/// difference, start by start. Against a vehicle for which pushing straight
/// away from the goal is already (nearly) the best attack, an iterate that
/// differs from it a little wins on some starts and loses on others; such
/// a tie is not a better attack, and the analytic one is kept.
fn significantly_more_harmful(candidate: &[f64], analytic: &[f64]) -> bool {
    let differences: Vec<f64> = candidate.iter().zip(analytic).map(|(c, a)| c - a).collect();
    let n = differences.len() as f64;
    let mean = mean_of(&differences);
    let variance = differences.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    mean < 0.0 && -mean > 2.0 * (variance / n).sqrt()
}

/// What [`attack`] returns: the report, the trained attacker and its
/// training log (one row per iteration; the return is the vehicle's length).
pub struct Attack {
    /// The vehicle's outcomes under each attacker.
    pub report: AttackReport,
    /// The trained attacker.
    pub attacker: ActorCritic,
    /// Its training log.
    pub log: Vec<IterationLog>,
}

/// Trains an attacker against `target` acting in `env` (whose field is
/// replaced by the pushes; its `memory` decides what both observe), then
/// scores the vehicle from each of `starts` under the four attackers.
/// Progress advances by one per training iteration.
pub fn attack(
    target: Target<'_>,
    env: &EnvConfig,
    starts: &[State],
    config: &AttackConfig,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Attack, String> {
    config.validate().map_err(|e| format!("attack: {e}"))?;
    let env = env.under(Field::Zero);
    if let Target::Agent(agent) = target
        && agent.obs_dim != env.obs_dim()
    {
        return Err(format!(
            "attack: the vehicle observes {} values but its environment gives {}",
            agent.obs_dim,
            env.obs_dim()
        ));
    }
    let ppo = config.ppo();
    let seed = config.seed;
    let vehicle_noise = |purpose_seed: u64| config.vehicle_stochastic.then_some(purpose_seed);

    // Training.
    let batch = BatchEnv::new(
        env.clone(),
        ppo.n_envs,
        derive_seed(seed, attack_seed_purpose::ENV),
    )
    .map_err(|e| e.to_string())?;
    let n_envs = batch.n_envs();
    let obs_dim = batch.obs_dim();
    let mut training_env = AttackEnv {
        batch,
        vehicle: target.policy(vehicle_noise(derive_seed(
            seed,
            attack_seed_purpose::VEHICLE_NOISE,
        ))),
        budget: config.budget,
        observations: vec![0.0; n_envs * obs_dim],
        vehicle_actions: vec![0.0; n_envs * 2],
        pushes: vec![0.0; n_envs * 2],
    };
    let mut learner = Learner::new(obs_dim, ATTACKER_ACT_DIM, &ppo, seed);
    // Start as the analytic attacker: a zero output layer means angle 0.
    let output = learner
        .agent
        .policy
        .layers
        .last()
        .expect("an MLP has layers")
        .clone();
    for id in [output.weight, output.bias] {
        learner
            .agent
            .pi_params
            .value_mut(id)
            .as_mut_slice()
            .fill(0.0);
    }
    let validation = env.sample_starts(
        derive_seed(seed, attack_seed_purpose::VALIDATION),
        config.validation_starts,
    );
    // The vehicle's returns under an attacker's mean, on the validation starts.
    let validate = |attacker: &ActorCritic| {
        let mut vehicle = target.policy(vehicle_noise(EVAL_NOISE_SEED));
        let mut disturber = TrainedAttacker {
            agent: attacker,
            budget: config.budget,
        };
        evaluate_disturbed(
            vehicle.as_mut(),
            &mut disturber,
            &validation,
            &env,
            PAPER_GAMMA,
        )
        .map(|episodes| Outcomes::of(&episodes).discounted())
        .map_err(|e| format!("attack, validation: {e}"))
    };
    // Iteration 0 is the analytic attack itself; an iterate replaces the best
    // so far only if it is more harmful than the analytic attack beyond the
    // noise of the validation starts (see `significantly_more_harmful`).
    let analytic = validate(&learner.agent)?;
    let mut best = (0, mean_of(&analytic), learner.agent.clone());
    let mut tracker = EpisodeTracker::new(n_envs);
    let mut log = Vec::new();
    for iteration in 0..ppo.iterations {
        let started = std::time::Instant::now();
        let rollout = learner.collect(&mut training_env, &mut tracker, &ppo);
        let rollout_seconds = started.elapsed().as_secs_f64();
        let started = std::time::Instant::now();
        let info = learner.learn(&rollout, &ppo, iteration).map_err(|e| {
            format!(
                "attack: the attacker's training diverged at iteration {}: its {} is {}",
                iteration + 1,
                e.quantity,
                e.value
            )
        })?;
        log.push(IterationLog::new(
            iteration + 1,
            (u64::from(iteration) + 1) * ppo.batch_size() as u64,
            &rollout,
            &info,
            (rollout_seconds, started.elapsed().as_secs_f64()),
        ));
        let done = iteration + 1;
        if done % config.select_every == 0 || done == ppo.iterations {
            let returns = validate(&learner.agent)?;
            let score = mean_of(&returns);
            if score < best.1 && significantly_more_harmful(&returns, &analytic) {
                best = (done, score, learner.agent.clone());
            }
        }
        if let Some(bar) = progress {
            bar.inc(1);
        }
    }
    let (selected_iteration, _, attacker) = best;

    // Scoring, every attacker against the same vehicle noise.
    let noise = vehicle_noise(EVAL_NOISE_SEED);
    let score = |disturber: Option<&mut dyn Disturber>| -> Result<Outcomes, String> {
        let mut vehicle = target.policy(noise);
        // Lengths alone: no trajectory kept.
        let episodes: Vec<Episode> =
            evaluate_untraced(vehicle.as_mut(), disturber, starts, &env, PAPER_GAMMA)
                .map_err(|e| format!("attack, scoring: {e}"))?;
        Ok(Outcomes::of(&episodes))
    };
    let budget = config.budget;
    let report = AttackReport {
        budget,
        vehicle_stochastic: config.vehicle_stochastic,
        none: score(None)?,
        random: score(Some(&mut RandomPush {
            budget,
            rng: ChaCha8Rng::seed_from_u64(derive_seed(seed, attack_seed_purpose::RANDOM_PUSH)),
        }))?,
        analytic: score(Some(&mut AwayFromGoal { budget }))?,
        trained: score(Some(&mut TrainedAttacker {
            agent: &attacker,
            budget,
        }))?,
        selected_iteration,
        curve: log
            .iter()
            .map(|row| row.return_mean.is_finite().then_some(row.return_mean))
            .collect(),
    };
    Ok(Attack {
        report,
        attacker,
        log,
    })
}
