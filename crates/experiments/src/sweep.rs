//! The sweep behind Table 1: every method under every disturbance for every
//! seed, run as independent, resumable jobs.
//!
//! A [`Profile`] (a TOML file such as `configs/quick.toml`) names the methods,
//! disturbances and seeds and the training budgets. [`jobs`] expands it into
//! a fixed list of [`Job`]s; each job trains (if its method learns) in its own
//! run directory and writes one [`JobResult`] file atomically. A job whose
//! result exists is skipped; one interrupted mid-training resumes from its
//! checkpoint. Jobs are independent and own their seeds, so their results do
//! not depend on the number of threads or on how the list is sharded.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use disturbances::{Field, PAPER_DISTURBANCES};
use dynamics::{EnvConfig, Memory, State};
use oracle::{Oracle, OracleOptions};
use ppo::PpoConfig;
use serde::{Deserialize, Serialize};

use crate::agent_policy::evaluate_agent_episodes;
use crate::attack::{AttackConfig, AttackReport, Target, attack};
use crate::authors::{AUTHORS_SEEDS, AuthorsMethod, ImportedAgent};
use crate::eval::{Baseline, Compensator, FieldModel, Intercept, Outcomes, PAPER_GAMMA, evaluate};
use crate::files::resolve_disturbance;
use crate::robustness::{
    Robustness, SuiteOutcomes, disjoint_suite_starts, oracle_suite, score_suite,
};
use crate::starts::paper_test_starts;
use crate::suite::Suite;
use crate::training::{
    Algo, RunOptions, TrainConfig, finished_log, load_checkpoint, run_files, run_training,
};

/// How the authors' agents' method names begin (`authors_ppo`, ...): no
/// variant's may.
pub const AUTHORS_PREFIX: &str = "authors_";

/// A method of Table 1 (and the oracle row), or a variant the profile
/// defines.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Method {
    /// PPO trained on the disturbance it is tested on (the paper's "optimal").
    Ppo,
    /// Robust PPO with memory: observes `[s_n, s_{n−1}]`.
    RobustMemory,
    /// Robust PPO without memory.
    Robust,
    /// The baseline θ = atan2(−y, −x).
    Baseline,
    /// The compensating controller: it steers by the last step's
    /// disturbance estimate as if the field were uniform
    /// ([`dynamics::compensator_heading`]). Not learned, like the baseline.
    Compensator,
    /// An intercepting controller: every step it plans the earliest arrival
    /// of a constant heading under the field its [`FieldModel`] says: the
    /// last step's disturbance estimate as a uniform field (`intercept`,
    /// [`dynamics::intercept_heading`]), the field's change fitted to the
    /// last three measurements along the path (`intercept_path`,
    /// [`dynamics::intercept_heading_along_path`]), or a swirl identified
    /// from them where one fits (`intercept_swirl`,
    /// [`dynamics::intercept_heading_identified`]; with plans that also
    /// turn, `intercept_swirl_turning`,
    /// [`dynamics::intercept_heading_identified_turning`]). Not learned,
    /// like the baseline.
    Intercept(FieldModel),
    /// The planner that knows the field.
    Oracle,
    /// A learned method defined under `[variants.<name>]` of the profile:
    /// robust training with nature's own settings, or domain randomisation,
    /// with any memory. Not tied to one field, like the robust methods.
    Variant(String),
    /// One of the authors' methods, its agents imported from their released
    /// networks (`reproduce --authors DIR`) rather than trained; their seeds
    /// are the authors' ([`AUTHORS_SEEDS`]).
    Authors(AuthorsMethod),
}

impl Method {
    /// The built-in methods, by name.
    const BUILT_IN: [(&'static str, Method); 10] = [
        ("ppo", Method::Ppo),
        ("robust_memory", Method::RobustMemory),
        ("robust", Method::Robust),
        ("baseline", Method::Baseline),
        ("compensator", Method::Compensator),
        ("intercept", Method::Intercept(FieldModel::Uniform)),
        ("intercept_path", Method::Intercept(FieldModel::AlongPath)),
        (
            "intercept_swirl",
            Method::Intercept(FieldModel::IdentifiedSwirl),
        ),
        (
            "intercept_swirl_turning",
            Method::Intercept(FieldModel::IdentifiedSwirlTurning),
        ),
        ("oracle", Method::Oracle),
    ];

    /// The method's name in profiles and job ids.
    pub fn name(&self) -> &str {
        match self {
            Method::Ppo => "ppo",
            Method::RobustMemory => "robust_memory",
            Method::Robust => "robust",
            Method::Baseline => "baseline",
            Method::Compensator => "compensator",
            Method::Intercept(FieldModel::Uniform) => "intercept",
            Method::Intercept(FieldModel::AlongPath) => "intercept_path",
            Method::Intercept(FieldModel::IdentifiedSwirl) => "intercept_swirl",
            Method::Intercept(FieldModel::IdentifiedSwirlTurning) => "intercept_swirl_turning",
            Method::Oracle => "oracle",
            Method::Variant(name) => name,
            Method::Authors(m) => m.name(),
        }
    }

    /// The method called `name`: a built-in one, one of the authors', else a
    /// variant.
    pub fn from_name(name: &str) -> Method {
        if let Some(authors) = AuthorsMethod::from_name(name) {
            return Method::Authors(authors);
        }
        Method::BUILT_IN
            .iter()
            .find(|(n, _)| *n == name)
            .map_or_else(|| Method::Variant(name.to_owned()), |(_, m)| m.clone())
    }

    /// How tables call a built-in method (a variant's title is its
    /// profile's: [`Profile::title`]).
    pub fn title(&self) -> &str {
        match self {
            Method::Ppo => "PPO (trained on the field)",
            Method::RobustMemory => "Robust PPO with memory",
            Method::Robust => "Robust PPO without memory",
            Method::Baseline => "Baseline",
            Method::Compensator => "Compensating controller, d̂",
            Method::Intercept(FieldModel::Uniform) => "Intercepting controller, d̂",
            Method::Intercept(FieldModel::AlongPath) => "Intercepting controller, d̂ along the path",
            Method::Intercept(FieldModel::IdentifiedSwirl) => {
                "Intercepting controller, swirl identified"
            }
            Method::Intercept(FieldModel::IdentifiedSwirlTurning) => {
                "Intercepting controller, swirl identified, turning plans"
            }
            Method::Oracle => "Oracle (knows the field)",
            Method::Variant(name) => name,
            Method::Authors(m) => m.title(),
        }
    }

    /// Whether it is learned (and so has seeds): trained here, or imported.
    pub fn learns(&self) -> bool {
        !matches!(
            self,
            Method::Baseline | Method::Compensator | Method::Intercept(_) | Method::Oracle
        )
    }

    /// Whether its agents are imported, not trained here.
    pub fn is_imported(&self) -> bool {
        matches!(self, Method::Authors(_))
    }

    /// Whether it trains on no single field, so is tested under every one
    /// (the robust methods and the variants).
    pub fn is_general(&self) -> bool {
        matches!(
            self,
            Method::RobustMemory
                | Method::Robust
                | Method::Variant(_)
                | Method::Authors(AuthorsMethod::RobustMemory | AuthorsMethod::Robust)
        )
    }
}

impl Serialize for Method {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Method {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Method, D::Error> {
        let name = String::deserialize(deserializer)?;
        Ok(Method::from_name(&name))
    }
}

/// Which of the profile's PPO sections a variant starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Base {
    /// `[ppo]`.
    Ppo,
    /// `[robust]`.
    Robust,
}

/// A learned method of the profile's own, `[variants.<name>]`:
///
/// ```toml
/// [variants.dr_state_action]
/// title = "PPO, domain randomisation, state+thrust memory"
/// short = "DR, s+u"            # optional: the figure's label
/// algo = "ppo"                 # "ppo" needs `randomized_disturbance`; or "rarl"
/// base = "ppo"                 # start from the profile's [ppo] (or [robust])
/// memory = "state_action"
/// iterations = 300             # optional overrides of the base
/// ent_coef = 0.01
/// log_std_min = -1.6
/// hidden_sizes = [128, 128]
/// normalize_observations = true
/// [variants.dr_state_action.randomized_disturbance]   # the families (defaults)
/// [variants.robust_angle.nature]                      # rarl: nature's settings
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// How tables call it.
    pub title: String,
    /// How figures call it, in a few characters (default: its name).
    #[serde(default)]
    pub short: Option<String>,
    /// `ppo` (domain randomisation) or `rarl` (robust training).
    pub algo: Algo,
    /// The PPO section it starts from.
    pub base: Base,
    /// What the vehicle's observation remembers.
    #[serde(default)]
    pub memory: dynamics::Memory,
    /// Domain randomisation's training families (`algo = "ppo"`).
    #[serde(default)]
    pub randomized_disturbance: Option<dynamics::FieldFamilies>,
    /// Nature's own settings (`algo = "rarl"`; absent: the paper's nature).
    #[serde(default)]
    pub nature: Option<rarl::NatureConfig>,
    /// Training iterations, if not the base's.
    #[serde(default)]
    pub iterations: Option<u32>,
    /// The vehicle's entropy bonus, if not the base's.
    #[serde(default)]
    pub ent_coef: Option<f64>,
    /// The scale of the vehicle's policy output layer at initialisation, if
    /// not the base's (0 for residual learning: see `PpoConfig`).
    #[serde(default)]
    pub policy_head_scale: Option<f64>,
    /// A floor for the vehicle's log-std, if not the base's.
    #[serde(default)]
    pub log_std_min: Option<f64>,
    /// The hidden layers of the vehicle's networks, if not the base's.
    #[serde(default)]
    pub hidden_sizes: Option<Vec<usize>>,
    /// Whether the vehicle normalises its observations, if not as the base.
    #[serde(default)]
    pub normalize_observations: Option<bool>,
    /// The sensing diagnostic: the field at this many points towards the
    /// goal in the observation (`[env] probes`; absent: none).
    #[serde(default)]
    pub probes: usize,
    /// What the environment adds to the vehicle's action (`[env] prior`;
    /// absent: nothing): `"compensator"` makes the policy a correction of
    /// the compensating controller (residual learning).
    #[serde(default)]
    pub prior: dynamics::Prior,
    /// Under a prior, the weight of the vehicle's action in its correction
    /// (`[env] residual_scale`; absent: 1).
    #[serde(default)]
    pub residual_scale: Option<f64>,
    /// Under a prior, whether the vehicle's action is clipped to `[−1, 1]`
    /// per component before it is weighed (`[env] clip_residual`; absent:
    /// false), so that `residual_scale` bounds the correction.
    #[serde(default)]
    pub clip_residual: bool,
    /// Under a prior, whether the vehicle observes the memory that the
    /// prior steers by (`[env] observe_memory`; absent: true). False is the
    /// memoryless counterpart of a residual policy.
    #[serde(default)]
    pub observe_memory: Option<bool>,
    /// Under `prior = "intercept_swirl"` or `"intercept_swirl_turning"`,
    /// the steps a plan under an identified swirl is followed for (`[env]
    /// replan_every`; absent: 1, a plan every step).
    #[serde(default)]
    pub replan_every: Option<u32>,
    /// With `replan_every` above 1, whether a plan whose swirl stops
    /// fitting the measurements is made again at once (`[env]
    /// replan_on_misfit`; absent: false).
    #[serde(default)]
    pub replan_on_misfit: bool,
}

/// The validation starts: drawn from the start distribution with a fixed seed,
/// used only to choose a best seed honestly (never the test starts).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidationStarts {
    /// How many.
    pub count: usize,
    /// The seed they are drawn from.
    pub seed: u64,
}

/// A sweep profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// The profile's name: results go to `results/<name>/`, runs to `runs/<name>/`.
    pub name: String,
    /// The seeds of every learned method.
    pub seeds: Vec<u64>,
    /// The disturbances (names, or TOML files), in table order.
    pub disturbances: Vec<String>,
    /// The methods, in table order.
    pub methods: Vec<Method>,
    /// Checkpoint every this many iterations.
    pub checkpoint_every: u32,
    /// How many test starts Figure 1 draws (the first ones).
    pub figure_starts: usize,
    /// The validation starts.
    pub validation: ValidationStarts,
    /// The environment of every job (its disturbance must be `zero`: jobs set it).
    #[serde(default)]
    pub env: EnvConfig,
    /// PPO's config for the `ppo` method (its seed is replaced by each job's).
    pub ppo: PpoConfig,
    /// PPO's config for both players of the robust methods (may be left out
    /// by a profile without them; `PpoConfig`'s defaults then).
    #[serde(default)]
    pub robust: PpoConfig,
    /// The oracle's options.
    #[serde(default)]
    pub oracle: OracleOptions,
    /// The held-out suite and the attack, if the sweep measures robustness.
    #[serde(default)]
    pub robustness: Option<Robustness>,
    /// Learned methods of the profile's own, by name (listed in `methods`).
    #[serde(default)]
    pub variants: std::collections::BTreeMap<String, Variant>,
    /// The folder that files named in the profile (the suite, disturbance
    /// files) are read from: the profile's own folder when it was read from
    /// a file, the current directory if empty. Not part of the TOML.
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The file the profile was read from, if it was. Not part of the TOML.
    #[serde(skip)]
    pub file: Option<PathBuf>,
}

impl Profile {
    /// Reads a profile, refusing unknown keys, methods and disturbances.
    /// Files it names are read relative to its folder.
    pub fn from_file(path: &Path) -> Result<Profile, String> {
        let text = disturbances::read_input_text(path)
            .map_err(|e| format!("cannot read profile {}: {e}", path.display()))?;
        let base_dir = path.parent().map(Path::to_owned).unwrap_or_default();
        let mut profile = Profile::parse(&text, &format!("profile {}", path.display()), &base_dir)?;
        profile.file = Some(path.to_owned());
        Ok(profile)
    }

    /// The profile's file as the commands that made its results name it:
    /// relative to the current directory where it lies inside it (so
    /// `./configs/quick.toml` and an absolute path to it both read
    /// `configs/quick.toml`), as given otherwise; `configs/<name>.toml` for
    /// a profile not read from a file.
    pub fn file_label(&self) -> String {
        let Some(file) = &self.file else {
            return format!("configs/{}.toml", self.name);
        };
        let relative = std::env::current_dir()
            .ok()
            .and_then(|cwd| {
                let absolute = std::path::absolute(file).ok()?;
                Some(absolute.strip_prefix(&cwd).ok()?.to_owned())
            })
            .unwrap_or_else(|| file.clone());
        let tidy: PathBuf = relative
            .components()
            .filter(|c| !matches!(c, std::path::Component::CurDir))
            .collect();
        tidy.display().to_string()
    }

    /// Parses and validates the text of a profile; `origin` names it in
    /// errors, and files it names are read relative to `base_dir`.
    pub fn parse(text: &str, origin: &str, base_dir: &Path) -> Result<Profile, String> {
        let mut profile: Profile =
            toml::from_str(text).map_err(|e| crate::files::toml_error(origin, text, &e))?;
        profile.base_dir = base_dir.to_owned();
        profile.validate().map_err(|e| format!("{origin}: {e}"))?;
        Ok(profile)
    }

    /// A file the profile names, relative to its folder.
    fn path(&self, name: &Path) -> PathBuf {
        self.base_dir.join(name)
    }

    /// Checks everything a job will need, so that a bad profile fails before
    /// any job starts.
    pub fn validate(&self) -> Result<(), String> {
        Suite::check_name(&self.name).map_err(|e| format!("`name` {e}"))?;
        if self.methods.is_empty() || self.disturbances.is_empty() {
            return Err("`methods` and `disturbances` must not be empty".into());
        }
        if self.methods.iter().any(|m| m.learns()) && self.seeds.is_empty() {
            return Err("`seeds` must not be empty when a method learns".into());
        }
        for (i, a) in self.methods.iter().enumerate() {
            if self.methods[..i].contains(a) {
                return Err(format!("method `{}` is listed twice", a.name()));
            }
        }
        for (i, seed) in self.seeds.iter().enumerate() {
            if self.seeds[..i].contains(seed) {
                return Err(format!(
                    "seed {seed} is listed twice in `seeds` (each seed is one run)"
                ));
            }
        }
        if !(1..=MAX_VALIDATION_STARTS).contains(&self.validation.count) {
            return Err(format!(
                "`validation.count` must be in [1, {MAX_VALIDATION_STARTS}], got {}",
                self.validation.count
            ));
        }
        let test_starts = paper_test_starts().len();
        if self.figure_starts > test_starts {
            return Err(format!(
                "`figure_starts` must be at most {test_starts} (the test starts), got {}",
                self.figure_starts
            ));
        }
        if self.env.disturbance != Field::Zero
            || self.env.memory.remembers()
            || self.env.randomized_disturbance.is_some()
        {
            return Err(
                "`env` must leave `disturbance`, `memory` and `randomized_disturbance` unset: each job sets them".into(),
            );
        }
        let fields = self.fields()?;
        for (i, (label, _)) in fields.iter().enumerate() {
            if let Some(first) = fields[..i].iter().position(|(other, _)| other == label) {
                let (a, b) = (&self.disturbances[first], &self.disturbances[i]);
                return Err(if a == b {
                    format!("disturbance `{label}` is listed twice in `disturbances`")
                } else {
                    format!(
                        "disturbances `{a}` and `{b}` are both labelled `{label}` (a field file is labelled by its name, which names its jobs and rows): rename one of them"
                    )
                });
            }
        }
        if self.methods.contains(&Method::Authors(AuthorsMethod::Ppo))
            && let Some((label, _)) = fields
                .iter()
                .find(|(label, _)| !PAPER_DISTURBANCES.contains(&label.as_str()))
        {
            return Err(format!(
                "method `authors_ppo`: the authors released PPO agents for the paper's four fields only, and the profile has `{label}`"
            ));
        }
        for (method, ppo) in [(Algo::Ppo, &self.ppo), (Algo::Rarl, &self.robust)] {
            let config = TrainConfig {
                algo: method,
                checkpoint_every: self.checkpoint_every,
                env: self.env.clone(),
                ppo: ppo.clone(),
                nature: None,
            };
            config.validate()?;
        }
        for method in &self.methods {
            if let Method::Variant(name) = method
                && !self.variants.contains_key(name)
            {
                return Err(format!(
                    "method `{name}` is neither built in (ppo, robust_memory, robust, baseline, oracle) nor defined under `[variants.{name}]`"
                ));
            }
        }
        // Every variant defined is checked, used or not.
        for (name, variant) in &self.variants {
            if !matches!(Method::from_name(name), Method::Variant(_)) {
                return Err(format!(
                    "`[variants.{name}]`: `{name}` is a built-in method, which a variant cannot redefine; give the variant another name"
                ));
            }
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                return Err(format!(
                    "variant name `{name}` must be letters, digits or _"
                ));
            }
            if name.starts_with(AUTHORS_PREFIX) {
                return Err(format!(
                    "variant name `{name}`: names beginning with `{AUTHORS_PREFIX}` are the authors' agents' (`import-authors`); give the variant another name"
                ));
            }
            let short = variant.short.as_deref().unwrap_or_default();
            for (what, text) in [("title", variant.title.as_str()), ("short", short)] {
                if text.chars().any(|c| c.is_control() && c != '\t') {
                    return Err(format!(
                        "`variants.{name}.{what}` must be one line (no line breaks or other control characters but tabs), got {text:?}"
                    ));
                }
            }
            if variant.algo == Algo::Ppo && variant.randomized_disturbance.is_none() {
                return Err(format!(
                    "`variants.{name}`: algo `ppo` needs `randomized_disturbance` (a variant is tested under every field, so it trains on none in particular)"
                ));
            }
            self.variant_config(variant, 0)
                .validate()
                .map_err(|e| format!("`variants.{name}`: {e}"))?;
        }
        // Two jobs of one id would share their files (a field file called
        // `suite.toml` and the held-out suite's jobs).
        let ids: Vec<(String, Job)> = jobs(self).into_iter().map(|job| (job.id(), job)).collect();
        for (i, (id, job)) in ids.iter().enumerate() {
            if let Some((_, other)) = ids[..i].iter().find(|(other, _)| other == id) {
                let what = |job: &Job| match &job.disturbance {
                    Some(label) => format!("`{}` on disturbance `{label}`", job.method.name()),
                    None => format!("`{}` on the held-out suite", job.method.name()),
                };
                return Err(format!(
                    "the jobs of {} and of {} would both be `{id}` and share their files: rename a disturbance's file",
                    what(other),
                    what(job)
                ));
            }
        }
        Oracle::new(self.env.clone(), self.oracle.clone()).map_err(|e| e.to_string())?;
        if let Some(robustness) = &self.robustness {
            // The Robustness tables measure every method against the oracle.
            if !self.methods.contains(&Method::Oracle) {
                return Err(
                    "a `[robustness]` section measures every method against the oracle: add \"oracle\" to `methods`, or remove the section".into(),
                );
            }
            let suite = self.suite()?.expect("the profile has a suite");
            disjoint_suite_starts(&suite, &self.env, &self.validation_starts())?;
            robustness
                .attack
                .validate()
                .map_err(|e| format!("`robustness.attack`: {e}"))?;
            if let Some(seeds) = &robustness.attack_seeds
                && let Some(seed) = seeds.iter().find(|s| !self.seeds.contains(s))
            {
                return Err(format!(
                    "`robustness.attack_seeds` lists seed {seed}, which is not in `seeds`"
                ));
            }
        }
        Ok(())
    }

    /// The held-out suite of the `[robustness]` section, read from its file.
    pub fn suite(&self) -> Result<Option<Suite>, String> {
        self.robustness
            .as_ref()
            .map(|r| Suite::from_file(&self.path(&r.suite)))
            .transpose()
    }

    /// How the job is attacked, if it is: learned jobs whose seed is in
    /// `attack_seeds` (every seed if absent), and the baseline's suite job.
    /// The attack's seed is the job's (0 for the baseline).
    pub fn attack_config(&self, job: &Job) -> Option<AttackConfig> {
        let robustness = self.robustness.as_ref()?;
        let attacked = match job.method {
            Method::Ppo
            | Method::RobustMemory
            | Method::Robust
            | Method::Variant(_)
            | Method::Authors(_) => {
                let seed = job.seed.expect("learned jobs have a seed");
                robustness
                    .attack_seeds
                    .as_ref()
                    .is_none_or(|seeds| seeds.contains(&seed))
            }
            Method::Baseline | Method::Compensator | Method::Intercept(_) => {
                job.disturbance.is_none()
            }
            Method::Oracle => false,
        };
        attacked.then(|| AttackConfig {
            seed: job.seed.unwrap_or(0),
            ..robustness.attack.clone()
        })
    }

    /// Whether the job scores an agent over the held-out suite: every
    /// learned job, and the baseline's and the oracle's suite jobs.
    fn scores_suite(&self, job: &Job) -> bool {
        self.robustness.is_some() && (job.method.learns() || job.disturbance.is_none())
    }

    /// The disturbances, resolved.
    pub fn fields(&self) -> Result<Vec<(String, Field)>, String> {
        self.disturbances
            .iter()
            .map(|argument| {
                // A file beside the profile, else a name or a file from here.
                let beside = self.path(Path::new(argument));
                let argument = match beside.to_str() {
                    Some(path) if beside.is_file() => path,
                    // Not read from here in its place: it would be another.
                    None if beside.is_file() => {
                        return Err(format!(
                            "disturbance `{argument}`: its path beside the profile, {}, is not UTF-8, which a disturbance's path must be",
                            beside.display()
                        ));
                    }
                    _ => argument.as_str(),
                };
                resolve_disturbance(argument).map(|named| (named.label, named.field))
            })
            .collect()
    }

    /// The validation starts (deterministic from the profile).
    pub fn validation_starts(&self) -> Vec<State> {
        self.env
            .sample_starts(self.validation.seed, self.validation.count)
    }

    /// How tables call `method`: its title, or its variant's.
    pub fn title(&self, method: &Method) -> String {
        match method {
            Method::Variant(name) => self
                .variants
                .get(name)
                .map_or_else(|| name.clone(), |v| v.title.clone()),
            builtin => builtin.title().to_owned(),
        }
    }

    /// The environment the authors' agents of `method` act in: the
    /// profile's, with the method's memory.
    pub fn authors_env(&self, method: AuthorsMethod) -> EnvConfig {
        EnvConfig {
            memory: method.memory(),
            ..self.env.clone()
        }
    }

    /// Adds the authors' three methods (after the learned ones, before the
    /// baseline and the oracle), unless the profile lists them already.
    pub fn add_authors(&mut self) {
        let at = self
            .methods
            .iter()
            .position(|m| !m.learns())
            .unwrap_or(self.methods.len());
        let new: Vec<Method> = AuthorsMethod::ALL
            .into_iter()
            .map(Method::Authors)
            .filter(|m| !self.methods.contains(m))
            .collect();
        self.methods.splice(at..at, new);
    }

    /// What `job` trains under (its run's `config.toml`), for a job this
    /// profile trains; `None` for one that trains nothing (a controller,
    /// the oracle, the authors' imported agents).
    ///
    /// # Errors
    /// If the job's field cannot be read (its file).
    pub fn job_train_config(&self, job: &Job) -> Result<Option<TrainConfig>, String> {
        if !job.method.learns() || job.method.is_imported() {
            return Ok(None);
        }
        let field = job_field(self, job)?;
        Ok(Some(self.train_config(job, field.as_ref())))
    }

    /// The training config of a learned job.
    fn train_config(&self, job: &Job, field: Option<&Field>) -> TrainConfig {
        let seed = job.seed.expect("learned jobs have a seed");
        let (algo, memory, ppo) = match &job.method {
            Method::Ppo => (Algo::Ppo, Memory::None, &self.ppo),
            Method::RobustMemory => (Algo::Rarl, Memory::State, &self.robust),
            Method::Robust => (Algo::Rarl, Memory::None, &self.robust),
            Method::Variant(name) => return self.variant_config(&self.variants[name], seed),
            Method::Baseline
            | Method::Compensator
            | Method::Intercept(_)
            | Method::Oracle
            | Method::Authors(_) => {
                unreachable!("only learned jobs train")
            }
        };
        TrainConfig {
            algo,
            checkpoint_every: self.checkpoint_every,
            env: EnvConfig {
                disturbance: field.cloned().unwrap_or(Field::Zero),
                memory,
                ..self.env.clone()
            },
            ppo: PpoConfig {
                seed,
                ..ppo.clone()
            },
            nature: None,
        }
    }

    /// The training config of a variant's job with `seed`.
    fn variant_config(&self, variant: &Variant, seed: u64) -> TrainConfig {
        let base = match variant.base {
            Base::Ppo => &self.ppo,
            Base::Robust => &self.robust,
        };
        TrainConfig {
            algo: variant.algo,
            checkpoint_every: self.checkpoint_every,
            env: EnvConfig {
                memory: variant.memory,
                randomized_disturbance: variant.randomized_disturbance.clone(),
                probes: variant.probes,
                prior: variant.prior,
                residual_scale: variant.residual_scale.unwrap_or(1.0),
                clip_residual: variant.clip_residual,
                observe_memory: variant.observe_memory.unwrap_or(true),
                replan_every: variant.replan_every.unwrap_or(1),
                replan_on_misfit: variant.replan_on_misfit,
                ..self.env.clone()
            },
            ppo: PpoConfig {
                seed,
                iterations: variant.iterations.unwrap_or(base.iterations),
                ent_coef: variant.ent_coef.unwrap_or(base.ent_coef),
                log_std_min: variant.log_std_min.or(base.log_std_min),
                policy_head_scale: variant.policy_head_scale.unwrap_or(base.policy_head_scale),
                hidden_sizes: variant
                    .hidden_sizes
                    .clone()
                    .unwrap_or_else(|| base.hidden_sizes.clone()),
                normalize_observations: variant
                    .normalize_observations
                    .unwrap_or(base.normalize_observations),
                ..base.clone()
            },
            nature: variant.nature.clone(),
        }
    }
}

/// One unit of a sweep.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// The method.
    pub method: Method,
    /// The disturbance, for methods tied to one (PPO, baseline, oracle).
    /// The baseline's and the oracle's jobs without one score the held-out
    /// suite (their id ends in `-suite`).
    pub disturbance: Option<String>,
    /// The seed, for learned methods.
    pub seed: Option<u64>,
}

impl Job {
    /// The job's file-name id, e.g. `ppo-swirl-seed3`, `robust_memory-seed0`,
    /// `oracle-suite`. A disturbance's label enters it as one path
    /// component ([`crate::path_component`]): a field called by its path
    /// (`fields/swirl.toml`) names no folder.
    pub fn id(&self) -> String {
        let mut id = self.method.name().to_owned();
        if let Some(disturbance) = &self.disturbance {
            id.push('-');
            id.push_str(&crate::files::path_component(disturbance));
        } else if !self.method.learns() {
            id.push_str("-suite");
        }
        if let Some(seed) = self.seed {
            id.push_str(&format!("-seed{seed}"));
        }
        id
    }
}

impl fmt::Display for Job {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.id())
    }
}

/// The profile's jobs, in a fixed order: methods in profile order; PPO per
/// disturbance per seed, robust methods per seed, baseline and oracle per
/// disturbance and, with a `[robustness]` section, one more each for the
/// held-out suite (first, as the oracle's is the longest).
pub fn jobs(profile: &Profile) -> Vec<Job> {
    let labels: Vec<String> = profile
        .fields()
        .map(|f| f.into_iter().map(|(l, _)| l).collect())
        .unwrap_or_default();
    let mut jobs = Vec::new();
    for method in &profile.methods {
        let mut push = |disturbance: Option<&String>, seed: Option<u64>| {
            jobs.push(Job {
                method: method.clone(),
                disturbance: disturbance.cloned(),
                seed,
            })
        };
        match method {
            Method::Ppo => {
                for label in &labels {
                    for &seed in &profile.seeds {
                        push(Some(label), Some(seed));
                    }
                }
            }
            Method::Authors(AuthorsMethod::Ppo) => {
                for label in &labels {
                    for seed in AUTHORS_SEEDS {
                        push(Some(label), Some(seed));
                    }
                }
            }
            Method::Authors(_) => {
                for seed in AUTHORS_SEEDS {
                    push(None, Some(seed));
                }
            }
            Method::RobustMemory | Method::Robust | Method::Variant(_) => {
                for &seed in &profile.seeds {
                    push(None, Some(seed));
                }
            }
            Method::Baseline | Method::Compensator | Method::Intercept(_) | Method::Oracle => {
                if profile.robustness.is_some() {
                    push(None, None);
                }
                for label in &labels {
                    push(Some(label), None);
                }
            }
        }
    }
    jobs
}

/// The most validation starts a profile may ask for (each is an episode
/// per agent and field).
pub const MAX_VALIDATION_STARTS: usize = 1_000_000;

/// A slice `k` of `n` (1-based, `k ≤ n`) of a job list: the jobs whose index
/// is `k − 1` modulo `n`. The `n` shards cover every job exactly once.
pub fn shard(jobs: &[Job], k: usize, n: usize) -> Vec<Job> {
    assert!(
        n >= 1 && (1..=n).contains(&k),
        "shard {k}/{n}: need 1 ≤ k ≤ n"
    );
    jobs.iter().skip(k - 1).step_by(n).cloned().collect()
}

/// A job's evaluation under one disturbance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobEvaluation {
    /// The disturbance's label.
    pub disturbance: String,
    /// On the test starts, acting with the policy's mean.
    pub test_deterministic: Outcomes,
    /// On the test starts, sampling actions (the authors' protocol).
    pub test_stochastic: Outcomes,
    /// On the validation starts, mean actions.
    pub validation_deterministic: Outcomes,
    /// On the validation starts, sampled actions.
    pub validation_stochastic: Outcomes,
    /// Positions `[x, y]` (rounded to mm) of the first test starts' episodes
    /// with mean actions, for Figure 1.
    pub figure_trajectories: Vec<Vec<[f64; 2]>>,
}

/// What a job leaves behind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobResult {
    /// The job.
    pub job: Job,
    /// The training config of a learned job (a changed profile makes the
    /// result stale).
    pub config: Option<TrainConfig>,
    /// The mean training return of the vehicle per iteration (`None` where
    /// no episode ended).
    pub curve: Vec<Option<f64>>,
    /// One evaluation per disturbance it was tested under.
    pub evaluations: Vec<JobEvaluation>,
    /// Its robustness: the held-out suite (and the attack), for the jobs
    /// that score it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<JobRobustness>,
    /// Where an imported agent came from, and the environment it was
    /// evaluated in (another makes the result stale).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imported: Option<ImportedFrom>,
    /// What its scores were made under beyond its training config and its
    /// robustness settings (another makes the result stale). Results
    /// written before this was recorded lack it, and are checked without it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluated: Option<Evaluated>,
}

/// What a job's scores were made under, beyond its training config and its
/// robustness settings: the environment of a job that does not train, the
/// fields' parameters and the validation starts, the oracle's options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluated {
    /// The environment the vehicle acted in (or the oracle planned in),
    /// each evaluation's field in place of its disturbance.
    pub env: EnvConfig,
    /// Each evaluation's field, in their order (none for a job that scores
    /// only the held-out suite, whose fingerprint covers its fields).
    pub fields: Vec<EvaluatedField>,
    /// The validation starts (for a job with evaluations).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<ValidationStarts>,
    /// The oracle's options (the oracle's jobs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub oracle: Option<OracleOptions>,
}

/// One evaluated field, as [`Evaluated`] records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluatedField {
    /// The disturbance's label in the profile.
    pub label: String,
    /// Its parameters.
    pub field: Field,
}

impl Evaluated {
    /// What `job` is scored under in `profile`: what [`run_job`] records,
    /// and what a stored result must match.
    pub fn of(profile: &Profile, job: &Job) -> Result<Evaluated, String> {
        let field = job_field(profile, job)?;
        let env = match &job.method {
            Method::Baseline | Method::Oracle => profile.env.clone(),
            Method::Compensator => Compensator::env(&profile.env),
            Method::Intercept(model) => {
                Intercept::with_model(&profile.env, *model).env(&profile.env)
            }
            Method::Authors(method) => profile.authors_env(*method),
            Method::Ppo | Method::RobustMemory | Method::Robust | Method::Variant(_) => {
                profile.train_config(job, field.as_ref()).env
            }
        };
        let fields: Vec<EvaluatedField> = match (&job.disturbance, field) {
            (Some(label), Some(field)) => vec![EvaluatedField {
                label: label.clone(),
                field,
            }],
            // A learned agent without a field of its own is evaluated on
            // every field of the profile.
            _ if job.method.learns() => profile
                .fields()?
                .into_iter()
                .map(|(label, field)| EvaluatedField { label, field })
                .collect(),
            _ => Vec::new(),
        };
        Ok(Evaluated {
            env,
            validation: (!fields.is_empty()).then(|| profile.validation.clone()),
            fields,
            oracle: (job.method == Method::Oracle).then(|| profile.oracle.clone()),
        })
    }

    /// Where `self` (a stored result's) differs from `expected` (the
    /// profile's), as dotted paths with both values.
    pub fn differences(&self, expected: &Evaluated) -> Vec<String> {
        let as_json = |e: &Evaluated| serde_json::to_value(e).expect("settings serialise");
        let mut out = Vec::new();
        crate::training::json_differences("", &as_json(self), &as_json(expected), &mut out);
        out
    }
}

/// The provenance of an imported job's agent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImportedFrom {
    /// The file's name in the authors' `res/`.
    pub source: String,
    /// FNV-1a of its bytes.
    pub source_checksum: String,
    /// The environment the agent acted in (the profile's, with the
    /// method's memory).
    pub env: EnvConfig,
}

impl JobResult {
    /// Checks that the stored outcomes are ones the profile's protocol can
    /// make: one per start of each set, every length in `1..=max_episode_steps`.
    pub fn check(&self, profile: &Profile) -> Result<(), String> {
        let max_steps = profile.env.max_episode_steps;
        let check = |what: &str, outcomes: &Outcomes, starts: usize| -> Result<(), String> {
            if outcomes.lengths.len() != starts || outcomes.reached.len() != starts {
                return Err(format!(
                    "{what} holds {} lengths and {} arrivals for {starts} starts",
                    outcomes.lengths.len(),
                    outcomes.reached.len()
                ));
            }
            if let Some(length) = outcomes.lengths.iter().find(|&&l| l == 0 || l > max_steps) {
                return Err(format!(
                    "{what} holds an episode of {length} steps (possible: 1 to {max_steps})"
                ));
            }
            // An episode ends at the goal or at the time limit.
            if let Some(length) = outcomes
                .lengths
                .iter()
                .zip(&outcomes.reached)
                .find_map(|(&l, &reached)| (!reached && l != max_steps).then_some(l))
            {
                return Err(format!(
                    "{what} holds an episode that ended after {length} steps without reaching the goal (one that does not reach it runs {max_steps})"
                ));
            }
            Ok(())
        };
        let test = paper_test_starts().len();
        for e in &self.evaluations {
            let label = &e.disturbance;
            check(
                &format!("{label}, test, mean actions"),
                &e.test_deterministic,
                test,
            )?;
            check(&format!("{label}, test, sampled"), &e.test_stochastic, test)?;
            let validation = profile.validation.count;
            check(
                &format!("{label}, validation, mean actions"),
                &e.validation_deterministic,
                validation,
            )?;
            check(
                &format!("{label}, validation, sampled"),
                &e.validation_stochastic,
                validation,
            )?;
        }
        // What the job is scored on: its evaluations' fields, its suite's
        // fields, its attack, and its training curve, as the job makes them
        // (a result cut or doubled by hand would count its seed wrongly).
        let expected: Vec<String> = Evaluated::of(profile, &self.job)?
            .fields
            .into_iter()
            .map(|f| f.label)
            .collect();
        let stored: Vec<&String> = self.evaluations.iter().map(|e| &e.disturbance).collect();
        if stored.iter().copied().ne(expected.iter()) {
            return Err(format!(
                "it holds evaluations under {stored:?}; the job evaluates under {expected:?}"
            ));
        }
        if let Some(config) = &self.config {
            if self.curve.len() != config.ppo.iterations as usize {
                return Err(format!(
                    "its training curve has {} iterations, its config {}",
                    self.curve.len(),
                    config.ppo.iterations
                ));
            }
            // A return is STEP_REWARD per step, at most max_episode_steps.
            let worst = f64::from(config.env.max_episode_steps) * dynamics::STEP_REWARD;
            if let Some(value) = self
                .curve
                .iter()
                .flatten()
                .find(|v| !(worst..=0.0).contains(*v))
            {
                return Err(format!(
                    "its training curve holds the return {}, outside [{worst}, 0]",
                    disturbances::short_number(*value)
                ));
            }
        } else if !self.curve.is_empty() {
            return Err("it holds a training curve, but it trained nothing".into());
        }
        if let Some(robustness) = &self.robustness {
            let suite = profile.suite()?;
            let count = suite.as_ref().map_or(0, |s| s.starts.count);
            let names: Vec<&String> = suite
                .iter()
                .flat_map(|s| &s.fields)
                .map(|f| &f.name)
                .collect();
            if robustness
                .suite
                .iter()
                .map(|o| &o.field)
                .ne(names.iter().copied())
            {
                return Err(format!(
                    "its held-out scores are for the fields {:?}, not the suite's",
                    robustness
                        .suite
                        .iter()
                        .map(|o| &o.field)
                        .collect::<Vec<_>>()
                ));
            }
            match (&robustness.attack_config, &robustness.attack) {
                (Some(config), Some(attack)) if attack.budget != config.budget => {
                    return Err(format!(
                        "its attack pushed with budget {}, its attack config says {}",
                        attack.budget, config.budget
                    ));
                }
                (Some(_), None) => {
                    return Err("it was to be attacked, and holds no attack".into());
                }
                (None, Some(_)) => return Err("it holds an attack it was not to have".into()),
                _ => {}
            }
            for o in &robustness.suite {
                check(
                    &format!("suite field {}, mean actions", o.field),
                    &o.deterministic,
                    count,
                )?;
                check(
                    &format!("suite field {}, sampled", o.field),
                    &o.stochastic,
                    count,
                )?;
            }
            if let Some(attack) = &robustness.attack {
                for name in crate::attack::ATTACKERS {
                    check(&format!("attack `{name}`"), attack.outcomes(name), test)?;
                }
            }
        }
        Ok(())
    }
}

/// A job's scores over the held-out suite and under attack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobRobustness {
    /// The [`Suite::fingerprint`] of the suite it was scored on (another
    /// suite makes the result stale).
    pub suite_fingerprint: String,
    /// One entry per field of the suite, in its order.
    pub suite: Vec<SuiteOutcomes>,
    /// How it was attacked (`None`: it was not).
    pub attack_config: Option<AttackConfig>,
    /// The attack's report.
    pub attack: Option<AttackReport>,
}

/// Where a profile's results and runs go.
#[derive(Debug, Clone)]
pub struct SweepPaths {
    /// `results/<name>`: tables, figures and `jobs/`.
    pub results: PathBuf,
    /// `runs/<name>`: run directories with checkpoints (not committed).
    pub runs: PathBuf,
    /// The authors' released files (their `res/` folder), which the jobs of
    /// [`Method::Authors`] import their agents from.
    pub authors: Option<PathBuf>,
}

impl SweepPaths {
    /// The usual layout under `root`.
    pub fn new(root: &Path, profile: &Profile) -> SweepPaths {
        SweepPaths {
            results: root.join("results").join(&profile.name),
            runs: root.join("runs").join(&profile.name),
            authors: None,
        }
    }

    /// The result file of a job.
    pub fn job_result(&self, job: &Job) -> PathBuf {
        self.results.join("jobs").join(format!("{}.json", job.id()))
    }

    /// The run directory of a learned job.
    pub fn run_dir(&self, job: &Job) -> PathBuf {
        self.runs.join(job.id())
    }
}

/// Reads a job's result, if it exists and is current for `profile`.
pub fn read_job_result(
    paths: &SweepPaths,
    profile: &Profile,
    job: &Job,
) -> Result<Option<JobResult>, String> {
    Ok(match job_status(paths, profile, job)? {
        JobStatus::Current(result) => Some(*result),
        JobStatus::Missing | JobStatus::Stale(_) => None,
    })
}

/// Where a job's result stands.
#[derive(Debug)]
pub enum JobStatus {
    /// There is none.
    Missing,
    /// There is one, made under other settings than the profile's: the
    /// message says which.
    Stale(String),
    /// There is a current one.
    Current(Box<JobResult>),
}

/// Reads a job's result and says whether it is current for `profile`, and
/// if not, why. A result the protocol cannot have made (hand-edited) is an
/// error.
pub fn job_status(paths: &SweepPaths, profile: &Profile, job: &Job) -> Result<JobStatus, String> {
    let path = paths.job_result(job);
    if !path.exists() {
        return Ok(JobStatus::Missing);
    }
    let text =
        disturbances::read_input_text(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let result: JobResult = serde_json::from_str(&text)
        .map_err(|e| format!("{}: corrupt job result ({e})", path.display()))?;
    let expected_config = if job.method.learns() && !job.method.is_imported() {
        let field = job_field(profile, job)?;
        Some(profile.train_config(job, field.as_ref()))
    } else {
        None
    };
    let settings = |r: &JobRobustness| (r.suite_fingerprint.clone(), r.attack_config.clone());
    let expected_robustness = robustness_settings(profile, job)?;
    let figure_count = profile.figure_starts.min(paper_test_starts().len());
    let evaluation_differences = match &result.evaluated {
        Some(stored) => stored.differences(&Evaluated::of(profile, job)?),
        None => Vec::new(),
    };
    let validation_count = profile.validation.count;
    let stale = if result.job != *job {
        Some(format!("it is the result of job {}", result.job))
    } else if let (Some(stored), Some(expected)) = (&result.config, &expected_config)
        && !stored.same_results(expected)
    {
        Some(format!(
            "its training settings differ from the profile's in {} (the result's against the profile's)",
            stored.result_differences(expected).join(", ")
        ))
    } else if result.config.is_some() != expected_config.is_some()
        || result.imported.is_some() != job.method.is_imported()
    {
        Some("it is not the result of a job of this method".to_owned())
    } else if let (Some(imported), Method::Authors(method)) = (&result.imported, &job.method)
        && imported.env != profile.authors_env(*method)
    {
        Some("its agent acted in another environment than the profile's `[env]`".to_owned())
    } else if result.robustness.as_ref().map(settings) != expected_robustness {
        Some(
            "it was scored on another held-out suite or attack than the profile's `[robustness]`"
                .to_owned(),
        )
    } else if !evaluation_differences.is_empty() {
        Some(format!(
            "it was scored under other settings than the profile's: {} (the result's against the profile's)",
            evaluation_differences.join(", ")
        ))
    } else if let Some(e) = result
        .evaluations
        .iter()
        .find(|e| e.validation_deterministic.lengths.len() != validation_count)
    {
        // What a result that does not record its settings still shows.
        Some(format!(
            "it was evaluated on {} validation starts, the profile's `[validation]` has {validation_count}",
            e.validation_deterministic.lengths.len()
        ))
    } else {
        result
            .evaluations
            .iter()
            .find(|e| e.figure_trajectories.len() != figure_count)
            .map(|e| {
                format!(
                    "it holds {} figure trajectories, the profile's `figure_starts` asks for {figure_count}",
                    e.figure_trajectories.len()
                )
            })
    };
    if let Some(reason) = stale {
        return Ok(JobStatus::Stale(format!("{}: {reason}", path.display())));
    }
    result
        .check(profile)
        .map_err(|e| format!("{}: {e} (hand-edited? rerun the job)", path.display()))?;
    Ok(JobStatus::Current(Box::new(result)))
}

/// What a job's robustness result must have been made under: the suite's
/// fingerprint and the attack config, for the jobs that score the suite.
fn robustness_settings(
    profile: &Profile,
    job: &Job,
) -> Result<Option<(String, Option<AttackConfig>)>, String> {
    if !profile.scores_suite(job) {
        return Ok(None);
    }
    let suite = profile
        .suite()?
        .expect("a profile that scores the suite has one");
    Ok(Some((suite.fingerprint(), profile.attack_config(job))))
}

/// Scores `target` over the profile's suite and attacks it if the profile
/// says so. `env` is the vehicle's environment (its memory flag matters).
fn job_robustness(
    profile: &Profile,
    job: &Job,
    target: Target<'_>,
    env: &EnvConfig,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Option<JobRobustness>, String> {
    if !profile.scores_suite(job) {
        return Ok(None);
    }
    let suite = profile
        .suite()?
        .expect("a profile that scores the suite has one");
    let attack_config = profile.attack_config(job);
    let report = match &attack_config {
        Some(config) => Some(attack(target, env, &paper_test_starts(), config, progress)?.report),
        None => None,
    };
    Ok(Some(JobRobustness {
        suite_fingerprint: suite.fingerprint(),
        suite: score_suite(target, &suite, env)?,
        attack_config,
        attack: report,
    }))
}

fn job_field(profile: &Profile, job: &Job) -> Result<Option<Field>, String> {
    match &job.disturbance {
        None => Ok(None),
        Some(label) => profile
            .fields()?
            .into_iter()
            .find(|(l, _)| l == label)
            .map(|(_, field)| Some(field))
            .ok_or_else(|| format!("job {job}: disturbance `{label}` is not in the profile")),
    }
}

/// Runs one job (training or resuming it if it learns) and writes its result.
pub fn run_job(
    paths: &SweepPaths,
    profile: &Profile,
    job: &Job,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<JobResult, String> {
    let test = paper_test_starts();
    let validation = profile.validation_starts();
    let figure_count = profile.figure_starts.min(test.len());
    let field = job_field(profile, job)?;
    let evaluated = Evaluated::of(profile, job)?;
    let result = match job.method {
        Method::Baseline | Method::Compensator | Method::Intercept(_) | Method::Oracle
            if field.is_none() =>
        {
            JobResult {
                job: job.clone(),
                config: None,
                curve: Vec::new(),
                evaluations: Vec::new(),
                robustness: match job.method {
                    Method::Baseline => {
                        job_robustness(profile, job, Target::Baseline, &profile.env, progress)?
                    }
                    Method::Compensator => {
                        let env = Compensator::env(&profile.env);
                        let target = Target::Compensator(Compensator::new(&env));
                        job_robustness(profile, job, target, &env, progress)?
                    }
                    Method::Intercept(model) => {
                        let controller = Intercept::with_model(&profile.env, model);
                        let env = controller.env(&profile.env);
                        job_robustness(profile, job, Target::Intercept(controller), &env, progress)?
                    }
                    _ => Some(oracle_robustness(profile)?),
                },
                imported: None,
                evaluated: Some(evaluated),
            }
        }
        Method::Baseline | Method::Compensator | Method::Intercept(_) | Method::Oracle => {
            let field = field.expect("baseline, compensator and oracle jobs have a disturbance");
            let config = match job.method {
                Method::Compensator => Compensator::env(&profile.env).under(field),
                Method::Intercept(model) => Intercept::with_model(&profile.env, model)
                    .env(&profile.env)
                    .under(field),
                _ => profile.env.under(field),
            };
            let outcomes = |starts: &[State]| -> Result<(Outcomes, Vec<Path2>), String> {
                if job.method != Method::Oracle {
                    let episodes = match job.method {
                        Method::Baseline => evaluate(&mut Baseline, starts, &config, PAPER_GAMMA),
                        Method::Intercept(model) => evaluate(
                            &mut Intercept::with_model(&config, model),
                            starts,
                            &config,
                            PAPER_GAMMA,
                        ),
                        _ => evaluate(&mut Compensator::new(&config), starts, &config, PAPER_GAMMA),
                    }
                    .map_err(|e| format!("{}: {e}", job.method.name()))?;
                    Ok((
                        Outcomes::of(&episodes),
                        episodes.iter().map(|e| positions(&e.trajectory)).collect(),
                    ))
                } else {
                    let planner = Oracle::new(config.clone(), profile.oracle.clone())
                        .map_err(|e| e.to_string())?;
                    let plans = planner.plan_all(starts);
                    let outcomes = Outcomes {
                        lengths: plans.iter().map(|p| p.steps).collect(),
                        reached: plans.iter().map(|p| p.reached()).collect(),
                    };
                    Ok((
                        outcomes,
                        plans.iter().map(|p| positions(&p.trajectory)).collect(),
                    ))
                }
            };
            let (test_outcomes, trajectories) = outcomes(&test)?;
            let (validation_outcomes, _) = outcomes(&validation)?;
            JobResult {
                job: job.clone(),
                config: None,
                curve: Vec::new(),
                evaluations: vec![JobEvaluation {
                    disturbance: job.disturbance.clone().expect("has a disturbance"),
                    test_stochastic: test_outcomes.clone(),
                    test_deterministic: test_outcomes,
                    validation_stochastic: validation_outcomes.clone(),
                    validation_deterministic: validation_outcomes,
                    figure_trajectories: trajectories.into_iter().take(figure_count).collect(),
                }],
                robustness: None,
                imported: None,
                evaluated: Some(evaluated),
            }
        }
        Method::Ppo | Method::RobustMemory | Method::Robust | Method::Variant(_) => {
            let config = profile.train_config(job, field.as_ref());
            let dir = paths.run_dir(job);
            let has_config = dir.join(run_files::CONFIG).exists();
            let mut extends = false;
            if has_config {
                // A run made under other settings is another experiment's:
                // never deleted without --fresh. One the profile only makes
                // longer trains on.
                let stored = TrainConfig::from_file(&dir.join(run_files::CONFIG))?;
                let differences = stored.result_differences(&config);
                extends = stored.extends_to(&config);
                if !differences.is_empty() && !extends {
                    return Err(format!(
                        "{} was trained under other settings than the profile's: {} (the run's against the profile's); restore them, or start the job over with --fresh",
                        dir.display(),
                        differences.join(", ")
                    ));
                }
            }
            // A summary emptied or cut (a disk error) marks no finished
            // run: resuming the finished checkpoint writes it again.
            let finished = crate::training::summary_is_whole(&dir) && !extends;
            if !finished {
                if !has_config && dir.exists() {
                    // Made but never configured (killed before its first
                    // write), it holds at most a lock or a temporary, and
                    // trains afresh. Anything else is not ours to delete.
                    if let Some(name) = crate::files::own_file_in(&dir)? {
                        return Err(format!(
                            "{} holds {name} but no {}: restore the run's {}, or start the job over with --fresh",
                            dir.display(),
                            run_files::CONFIG,
                            run_files::CONFIG
                        ));
                    }
                }
                // Resuming continues from the checkpoint, or starts over a
                // run killed before its first one.
                let options = RunOptions {
                    resume: has_config,
                    quiet: true,
                };
                run_training(&dir, &config, options, progress)?;
            } else if let Some(bar) = progress {
                bar.inc(u64::from(config.ppo.iterations));
            }
            let training = load_checkpoint(&dir)?;
            if !training.matches(&config) {
                return Err(format!(
                    "{}: trained under another config (run with --fresh)",
                    dir.display()
                ));
            }
            // Every player's log whole before anything is made of it.
            let logs = training
                .players()
                .iter()
                .map(|player| finished_log(&dir, player, training.iteration()))
                .collect::<Result<Vec<_>, String>>()?;
            let curve = logs[0]
                .iter()
                .map(|row| row.return_mean.is_finite().then_some(row.return_mean))
                .collect();
            let agent = training.vehicle();
            let evaluations = evaluate_learned(profile, job, agent, &evaluated)?;
            JobResult {
                job: job.clone(),
                curve,
                robustness: job_robustness(
                    profile,
                    job,
                    Target::Agent(agent),
                    &config.env,
                    progress,
                )?,
                config: Some(config),
                evaluations,
                imported: None,
                evaluated: Some(evaluated),
            }
        }
        Method::Authors(method) => {
            let res = paths.authors.as_deref().ok_or_else(|| {
                format!(
                    "job {job} imports one of the authors' released agents: give their files with --authors DIR"
                )
            })?;
            let env = profile.authors_env(method);
            let seed = job.seed.expect("learned jobs have a seed");
            let imported =
                ImportedAgent::read(res, method, seed, job.disturbance.as_deref(), &env)?;
            let agent = &imported.agent;
            JobResult {
                job: job.clone(),
                config: None,
                curve: Vec::new(),
                evaluations: evaluate_learned(profile, job, agent, &evaluated)?,
                robustness: job_robustness(profile, job, Target::Agent(agent), &env, progress)?,
                imported: Some(ImportedFrom {
                    source: imported.source.clone(),
                    source_checksum: imported.source_checksum.clone(),
                    env,
                }),
                evaluated: Some(evaluated),
            }
        }
    };
    // What the tables would refuse is never written.
    let path = paths.job_result(job);
    result
        .check(profile)
        .map_err(|e| format!("{}: {e} (not written)", path.display()))?;
    let json = serde_json::to_string(&result).expect("a job result serialises");
    crate::write_atomic(&path, json.as_bytes()).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(result)
}

/// Evaluates a learned job's `agent` on the test and validation starts,
/// with mean and sampled actions, in the environment and under each of the
/// fields that `evaluated` ([`Evaluated::of`]) records: its own field, or
/// every field of the profile.
fn evaluate_learned(
    profile: &Profile,
    job: &Job,
    agent: &ppo::ActorCritic,
    evaluated: &Evaluated,
) -> Result<Vec<JobEvaluation>, String> {
    let test = paper_test_starts();
    let validation = profile.validation_starts();
    let figure_count = profile.figure_starts.min(test.len());
    evaluated
        .fields
        .iter()
        .map(|EvaluatedField { label, field }| {
            let label = label.clone();
            let env = evaluated.env.under(field.clone());
            let context = format!("{}, evaluated on {label}", job.id());
            let run = |starts: &[State], stochastic: bool| {
                evaluate_agent_episodes(agent, starts, &env, stochastic)
                    .map_err(|e| format!("{context}: {e}"))
            };
            let test_deterministic = run(&test, false)?;
            Ok(JobEvaluation {
                disturbance: label,
                figure_trajectories: test_deterministic
                    .iter()
                    .take(figure_count)
                    .map(|e| positions(&e.trajectory))
                    .collect(),
                test_deterministic: Outcomes::of(&test_deterministic),
                test_stochastic: Outcomes::of(&run(&test, true)?),
                validation_deterministic: Outcomes::of(&run(&validation, false)?),
                validation_stochastic: Outcomes::of(&run(&validation, true)?),
            })
        })
        .collect::<Result<Vec<_>, String>>()
}

/// The oracle over the profile's suite (one thread: the sweep runs jobs in
/// parallel already).
fn oracle_robustness(profile: &Profile) -> Result<JobRobustness, String> {
    let suite = profile
        .suite()?
        .expect("the oracle's suite job has a suite");
    let planned = oracle_suite(&suite, &profile.env, &profile.oracle, 1, None)?;
    Ok(JobRobustness {
        suite_fingerprint: suite.fingerprint(),
        suite: suite
            .fields
            .iter()
            .zip(planned)
            .map(|(field, outcomes)| SuiteOutcomes {
                field: field.name.clone(),
                deterministic: outcomes.clone(),
                stochastic: outcomes,
            })
            .collect(),
        attack_config: None,
        attack: None,
    })
}

/// A trajectory's positions `[x, y]`.
type Path2 = Vec<[f64; 2]>;

/// Positions rounded to the millimetre (figures need no more, and the files
/// stay small).
fn positions(trajectory: &[State]) -> Vec<[f64; 2]> {
    let round = |v: f64| (v * 1000.0).round() / 1000.0;
    trajectory
        .iter()
        .map(|s| [round(s.x), round(s.y)])
        .collect()
}

/// The lock of `job`'s run, for `--fresh` to empty it, if it has a run
/// folder: a run that another process is training is refused, naming it.
fn fresh_lock(paths: &SweepPaths, job: &Job) -> Result<Option<crate::files::FolderLock>, String> {
    let dir = paths.run_dir(job);
    if !dir.exists() {
        return Ok(None);
    }
    crate::files::FolderLock::acquire(
        &dir,
        &format!("run {} (to start it over with --fresh)", dir.display()),
    )
    .map(Some)
}

/// Deletes a job's result and, under its `lock` ([`fresh_lock`]), its run,
/// for `--fresh`. Errors name the path.
fn clear_job(
    paths: &SweepPaths,
    job: &Job,
    lock: Option<&crate::files::FolderLock>,
) -> Result<(), String> {
    let result = paths.job_result(job);
    let dir = paths.run_dir(job);
    match std::fs::remove_file(&result) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(format!("{}: {e}", result.display()));
        }
        _ => {}
    }
    if lock.is_some() {
        // Everything but the lock, which is held until the run is empty.
        for entry in std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))? {
            let entry = entry.map_err(|e| format!("{}: {e}", dir.display()))?;
            if entry.file_name() == crate::files::LOCK_FILE {
                continue;
            }
            let path = entry.path();
            let removed = if path.is_dir() {
                std::fs::remove_dir_all(&path)
            } else {
                std::fs::remove_file(&path)
            };
            removed.map_err(|e| {
                format!(
                    "cannot start {} over: {}: {e}",
                    dir.display(),
                    path.display()
                )
            })?;
        }
    }
    Ok(())
}

/// The training iterations of `job` (per player) and those of its attack:
/// what its progress bar counts.
fn job_iterations(profile: &Profile, job: &Job) -> (u32, u32) {
    let training = if job.method.learns() && !job.method.is_imported() {
        profile.train_config(job, None).ppo.iterations
    } else {
        0
    };
    (
        training,
        profile.attack_config(job).map_or(0, |a| a.iterations),
    )
}

/// What the oracle's planning of the held-out suite costs, in training
/// iterations of one player: on the 2-core machine about 17 s, an attack's
/// worth. A rough figure, used only to order the jobs.
const ORACLE_SUITE_COST: u64 = 100;

/// Puts the jobs likely to take longest first (a stable sort on a rough
/// cost: training iterations times players, plus the attack's, plus the
/// oracle's suite), so that the threads run out of work together rather
/// than one finishing a long job alone. Each job's result depends on its
/// own config and seed only, never on when it runs.
fn start_longest_first(profile: &Profile, pending: &mut [Job]) {
    pending.sort_by_cached_key(|job| {
        let (training, attack) = job_iterations(profile, job);
        let players = if training > 0 && profile.train_config(job, None).algo == Algo::Rarl {
            2
        } else {
            1
        };
        let oracle_suite = if job.method == Method::Oracle && job.disturbance.is_none() {
            ORACLE_SUITE_COST
        } else {
            0
        };
        std::cmp::Reverse(players * u64::from(training) + u64::from(attack) + oracle_suite)
    });
}

/// Runs `jobs` on `threads` threads (skipping those with a current result,
/// unless `fresh`), the longest first (`start_longest_first`), with one
/// progress bar over all their training iterations.
/// Returns the ids of the jobs that failed, with their errors.
pub fn run_sweep(
    paths: &SweepPaths,
    profile: &Profile,
    jobs: &[Job],
    threads: usize,
    fresh: bool,
    quiet: bool,
) -> Result<Vec<(String, String)>, String> {
    profile.validate()?;
    if fresh {
        // Every run's lock first: a run another process trains refuses the
        // whole --fresh before anything is deleted.
        let locks = jobs
            .iter()
            .map(|job| fresh_lock(paths, job))
            .collect::<Result<Vec<_>, String>>()?;
        for (job, lock) in jobs.iter().zip(&locks) {
            clear_job(paths, job, lock.as_ref())?;
        }
    }
    let mut pending = Vec::new();
    for job in jobs {
        if read_job_result(paths, profile, job)?.is_none() {
            pending.push(job.clone());
        }
    }
    // Where every result goes, before any job trains for it.
    if let Some(job) = pending.first() {
        crate::files::check_writable(&paths.job_result(job))?;
    }
    start_longest_first(profile, &mut pending);
    let total_iterations: u64 = pending
        .iter()
        .map(|job| {
            let (training, attack) = job_iterations(profile, job);
            u64::from(training) + u64::from(attack)
        })
        .sum();
    let bar = crate::training::progress_bar(total_iterations, quiet);
    bar.set_message(format!(
        "{} jobs to run, {} already done",
        pending.len(),
        jobs.len() - pending.len()
    ));
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        // No more workers than jobs.
        for _ in 0..threads.clamp(1, pending.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = pending.get(index) else { break };
                    if let Err(err) = run_job(paths, profile, job, Some(&bar)) {
                        failures
                            .lock()
                            .expect("no thread panicked")
                            .push((job.id(), err));
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    Ok(failures.into_inner().expect("no thread panicked"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny_profile() -> Profile {
        Profile::parse(TINY, "tiny", Path::new("tests/data")).unwrap()
    }

    /// A profile small enough for tests (shared with tests/sweep.rs).
    const TINY: &str = include_str!("../tests/data/tiny.toml");

    #[test]
    fn jobs_cover_the_profile_in_order() {
        let ids: Vec<String> = jobs(&tiny_profile()).iter().map(Job::id).collect();
        assert_eq!(
            ids,
            [
                "ppo-swirl-seed0",
                "ppo-swirl-seed1",
                "ppo-constant-seed0",
                "ppo-constant-seed1",
                "robust_memory-seed0",
                "robust_memory-seed1",
                "dr_state_action-seed0",
                "dr_state_action-seed1",
                "rarl_angle-seed0",
                "rarl_angle-seed1",
                "baseline-suite",
                "baseline-swirl",
                "baseline-constant",
                "oracle-suite",
                "oracle-swirl",
                "oracle-constant",
            ]
        );
    }

    #[test]
    fn the_longest_jobs_start_first() {
        // In the quick profile: robust training (two players of 300
        // iterations, and an attack) first, then PPO (200 and an attack),
        // then the jobs that score the held-out suite, then the paper's
        // fields; the profile's order within each.
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let profile = Profile::from_file(&root.join("configs/quick.toml")).unwrap();
        let all = jobs(&profile);
        let mut pending = all.clone();
        start_longest_first(&profile, &mut pending);
        let position = |id: &str| pending.iter().position(|job| job.id() == id).unwrap();
        let robust: Vec<&Job> = all
            .iter()
            .filter(|job| {
                matches!(
                    job.method,
                    Method::RobustMemory | Method::Robust | Method::Variant(_)
                )
            })
            .collect();
        assert_eq!(robust.len(), 15);
        assert!(robust.iter().zip(&pending).all(|(a, b)| *a == b));
        let ppo: Vec<&Job> = all.iter().filter(|job| job.method == Method::Ppo).collect();
        assert!(ppo.iter().zip(&pending[15..]).all(|(a, b)| *a == b));
        let suite = [
            "baseline-suite",
            "intercept-suite",
            "intercept_swirl_turning-suite",
            "oracle-suite",
        ];
        assert_eq!(suite.map(position), [35, 36, 37, 38]);
        assert_eq!(position("baseline-swirl"), 39);
        assert_eq!(position("oracle-constant"), all.len() - 1);
        let mut sorted: Vec<String> = pending.iter().map(Job::id).collect();
        let mut expected: Vec<String> = all.iter().map(Job::id).collect();
        sorted.sort();
        expected.sort();
        assert_eq!(sorted, expected);
    }

    #[test]
    fn shards_cover_every_job_exactly_once() {
        let all = jobs(&tiny_profile());
        for n in 1..=12 {
            let mut seen: Vec<String> = (1..=n)
                .flat_map(|k| shard(&all, k, n))
                .map(|j| j.id())
                .collect();
            seen.sort();
            let mut expected: Vec<String> = all.iter().map(Job::id).collect();
            expected.sort();
            assert_eq!(seen, expected, "n = {n}");
        }
    }

    #[test]
    fn bad_profiles_fail_before_any_job() {
        let with = |from: &str, to: &str| TINY.replacen(from, to, 1);
        let err = Profile::parse(
            &with("\"baseline\"", "\"dqn\""),
            "tiny",
            Path::new("tests/data"),
        )
        .unwrap_err();
        assert!(
            err.contains("method `dqn` is neither built in") && err.contains("`[variants.dqn]`"),
            "{err}"
        );
        let profile: Profile = toml::from_str(&with("\"constant\"]", "\"tornado\"]")).unwrap();
        assert!(
            profile
                .validate()
                .unwrap_err()
                .contains("unknown disturbance `tornado`")
        );
        let err = toml::from_str::<Profile>(&with(
            "figure_starts = 2",
            "figure_starts = 2\nfigure_start = 3",
        ))
        .unwrap_err();
        assert!(
            err.to_string().contains("unknown field `figure_start`"),
            "{err}"
        );
        let profile: Profile = toml::from_str(&with("iterations = 2", "iterations = 0")).unwrap();
        assert!(
            profile
                .validate()
                .unwrap_err()
                .contains("`iterations` must be from 1 to 1000000, got 0")
        );
        let profile: Profile = toml::from_str(&with("seeds = [0, 1]", "seeds = []")).unwrap();
        assert!(
            profile
                .validate()
                .unwrap_err()
                .contains("`seeds` must not be empty")
        );
        // A seed or field twice would be one run counted twice (and two
        // threads writing one job's files).
        for (from, to, expected) in [
            (
                "seeds = [0, 1]",
                "seeds = [0, 1, 0]",
                "seed 0 is listed twice",
            ),
            (
                "\"swirl\", \"constant\"]",
                "\"swirl\", \"constant\", \"swirl\"]",
                "disturbance `swirl` is listed twice",
            ),
            (
                "count = 5",
                "count = 1000000000000",
                "`validation.count` must be in [1, 1000000]",
            ),
            (
                "figure_starts = 2",
                "figure_starts = 1000",
                "`figure_starts` must be at most 100",
            ),
            // A variant may not take a built-in method's name, nor go
            // unchecked because no method uses it.
            (
                "[validation]",
                "[variants.robust]\ntitle = \"x\"\nalgo = \"ppo\"\nbase = \"ppo\"\n[validation]",
                "`robust` is a built-in method",
            ),
            (
                "[validation]",
                "[variants.unused]\ntitle = \"x\"\nalgo = \"ppo\"\nbase = \"ppo\"\n[validation]",
                "`variants.unused`: algo `ppo` needs `randomized_disturbance`",
            ),
        ] {
            let text = with(from, to);
            assert_ne!(text, TINY, "{from} is not in the tiny profile");
            let err = toml::from_str::<Profile>(&text)
                .map_err(|e| e.to_string())
                .and_then(|p| p.validate())
                .unwrap_err();
            assert!(err.contains(expected), "{to}: {err}");
        }
    }

    #[test]
    fn two_field_files_of_one_name_are_refused_naming_both() {
        let dir = crate::temp_dir::TempDir::new("experiments-sweep-one-name");
        let field = "kind = \"constant\"\na = 0.3\nalpha = 2.0\n";
        for folder in ["atlantic", "pacific"] {
            std::fs::create_dir_all(dir.join(folder)).unwrap();
            std::fs::write(dir.join(folder).join("field.toml"), field).unwrap();
        }
        std::fs::copy("tests/data/tiny_suite.toml", dir.join("tiny_suite.toml")).unwrap();
        let text = TINY.replace(
            "disturbances = [\"swirl\", \"constant\"]",
            "disturbances = [\"atlantic/field.toml\", \"pacific/field.toml\"]",
        );
        assert_ne!(text, TINY);
        let err = Profile::parse(&text, "tiny", &dir)
            .and_then(|p| p.validate())
            .unwrap_err();
        assert!(
            err.contains(
                "`atlantic/field.toml` and `pacific/field.toml` are both labelled `field`"
            ),
            "{err}"
        );
        // Renamed, they are two fields.
        std::fs::rename(
            dir.join("pacific/field.toml"),
            dir.join("pacific/pacific_field.toml"),
        )
        .unwrap();
        let text = text.replace("pacific/field.toml", "pacific/pacific_field.toml");
        let profile = Profile::parse(&text, "tiny", &dir).unwrap();
        profile.validate().unwrap();
        let labels: Vec<String> = profile
            .fields()
            .unwrap()
            .into_iter()
            .map(|(l, _)| l)
            .collect();
        assert_eq!(labels, ["field", "pacific_field"]);
    }

    #[test]
    fn variants_train_as_their_sections_say() {
        let profile = tiny_profile();
        let job = |name: &str| Job {
            method: Method::from_name(name),
            disturbance: None,
            seed: Some(1),
        };
        let dr = profile.train_config(&job("dr_state_action"), None);
        assert_eq!(dr.algo, Algo::Ppo);
        assert_eq!(dr.env.memory, Memory::History(1));
        assert!(dr.env.randomized_disturbance.is_some() && dr.nature.is_none());
        assert_eq!(
            (dr.ppo.seed, dr.ppo.iterations),
            (1, profile.ppo.iterations)
        );
        let robust = profile.train_config(&job("rarl_angle"), None);
        assert_eq!(robust.algo, Algo::Rarl);
        assert_eq!(robust.ppo.iterations, 3);
        let nature = robust.nature.expect("its own nature");
        assert_eq!(nature.parametrisation, rarl::Parametrisation::Angle);
        assert_eq!(
            profile.title(&job("rarl_angle").method),
            "Robust, angle nature"
        );
        // The network and the normaliser may be the variant's own, and a
        // robust variant may train on domain randomisation's fields (nature
        // pushing on top of them).
        let own = Profile::parse(
            &TINY
                .replacen(
                    "randomized_disturbance = {}\n",
                    "randomized_disturbance = {}\nhidden_sizes = [16, 8]\nnormalize_observations = true\n",
                    1,
                )
                .replacen("iterations = 3\n", "iterations = 3\nrandomized_disturbance = {}\n", 1),
            "tiny",
            Path::new("tests/data"),
        )
        .unwrap();
        let dr = own.train_config(&job("dr_state_action"), None);
        assert_eq!(dr.ppo.hidden_sizes, vec![16, 8]);
        assert!(dr.ppo.normalize_observations);
        assert_ne!(profile.ppo.hidden_sizes, vec![16, 8]);
        assert!(!profile.ppo.normalize_observations);
        let robust_dr = own.train_config(&job("rarl_angle"), None);
        assert!(robust_dr.env.randomized_disturbance.is_some());
        assert_eq!(robust_dr.ppo.hidden_sizes, profile.robust.hidden_sizes);
        robust_dr.validate().unwrap();
        // A variant's name travels through job files as its name.
        let json = serde_json::to_string(&job("rarl_angle")).unwrap();
        assert!(json.contains("\"method\":\"rarl_angle\""), "{json}");
        assert_eq!(
            serde_json::from_str::<Job>(&json).unwrap(),
            job("rarl_angle")
        );
    }

    #[test]
    fn bad_variants_are_refused_by_name() {
        let base = Path::new("tests/data");
        let err = Profile::parse(
            &TINY.replace("randomized_disturbance = {}\n", ""),
            "tiny",
            base,
        )
        .unwrap_err();
        assert!(
            err.contains("`variants.dr_state_action`: algo `ppo` needs `randomized_disturbance`"),
            "{err}"
        );
        let err = Profile::parse(
            &TINY.replace("persistence = 0.5", "persistence = 1.5"),
            "tiny",
            base,
        )
        .unwrap_err();
        assert!(
            err.contains("`variants.rarl_angle`: nature config: `persistence` must be in [0, 1)"),
            "{err}"
        );
        let err = Profile::parse(
            &TINY.replace("[variants.rarl_angle]", "[variants.rarl_angle]\ncolour = 1"),
            "tiny",
            base,
        )
        .unwrap_err();
        assert!(err.contains("unknown field `colour`"), "{err}");
    }

    #[test]
    fn validation_starts_are_fixed_and_not_the_test_starts() {
        let profile = tiny_profile();
        let a = profile.validation_starts();
        assert_eq!(a, profile.validation_starts());
        let test = paper_test_starts();
        assert!(a.iter().all(|s| !test.contains(s)));
    }
}
