//! What a sweep profile says: its methods (the built-in ones and the
//! variants a profile defines), fields, seeds and budgets, read from TOML
//! and checked whole before any job runs, and the training config each job
//! gets from it.

use std::path::{Path, PathBuf};

use disturbances::{Field, PAPER_DISTURBANCES};
use dynamics::{EnvConfig, Memory, State};
use oracle::{Oracle, OracleOptions};
use ppo::PpoConfig;
use serde::{Deserialize, Serialize};

use super::{Job, MAX_VALIDATION_STARTS, job_field, jobs};
use crate::attack::AttackConfig;
use crate::authors::AuthorsMethod;
use crate::eval::FieldModel;
use crate::files::resolve_disturbance;
use crate::robustness::{Robustness, disjoint_suite_starts};
use crate::starts::paper_test_starts;
use crate::suite::Suite;
use crate::training::{Algo, TrainConfig};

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
    /// are the authors' ([`crate::AUTHORS_SEEDS`]).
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

impl Base {
    /// The profile's section of this base, as written in TOML.
    pub fn section(self) -> &'static str {
        match self {
            Base::Ppo => "ppo",
            Base::Robust => "robust",
        }
    }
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
    /// PPO's config for the `ppo` method and the variants based on it (its
    /// seed is replaced by each job's). A profile none of whose methods
    /// trains with it may leave it out (`PpoConfig`'s defaults then); one
    /// that needs it is refused without it ([`Profile::parse`]).
    #[serde(default)]
    pub ppo: PpoConfig,
    /// PPO's config for both players of the robust methods and the variants
    /// based on it; left out as `[ppo]` may be.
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
        // Relative to the current folder if it is inside it, else absolute:
        // both canonical, so that every spelling of one file (`../x/p.toml`,
        // `/abs/x/p.toml`) labels it alike (the README quotes it, and
        // `table --check` compared the spellings).
        let canonical = std::fs::canonicalize(file).ok();
        let cwd = std::env::current_dir()
            .ok()
            .and_then(|cwd| std::fs::canonicalize(cwd).ok());
        let relative = match (canonical, cwd) {
            (Some(file), Some(cwd)) => match file.strip_prefix(&cwd) {
                Ok(inside) => inside.to_owned(),
                Err(_) => file,
            },
            _ => file.clone(),
        };
        let tidy: PathBuf = relative
            .components()
            .filter(|c| !matches!(c, std::path::Component::CurDir))
            .collect();
        tidy.display().to_string()
    }

    /// Parses and validates the text of a profile; `origin` names it in
    /// errors, and files it names are read relative to `base_dir`.
    ///
    /// A profile whose methods train with `[ppo]` or `[robust]` must hold
    /// that section: its defaults, taken unnoticed, are not what a quick
    /// profile means (an empty section takes them on purpose).
    pub fn parse(text: &str, origin: &str, base_dir: &Path) -> Result<Profile, String> {
        let mut profile: Profile =
            toml::from_str(text).map_err(|e| crate::files::toml_error(origin, text, &e))?;
        profile.base_dir = base_dir.to_owned();
        let table: toml::Table =
            toml::from_str(text).map_err(|e| crate::files::toml_error(origin, text, &e))?;
        // A seed that each job replaces: accepted, it would change nothing.
        let seed_of = |path: &[&str]| {
            let mut value = table.get(path[0]);
            for key in &path[1..] {
                value = value.and_then(|v| v.get(key));
            }
            value.and_then(|v| v.get("seed")).is_some()
        };
        for (path, why) in [
            (&["ppo"][..], "each job's seed (`seeds`) replaces it"),
            (&["robust"][..], "each job's seed (`seeds`) replaces it"),
            (
                &["robustness", "attack"][..],
                "each attack takes its job's seed (`seeds`; `robustness.attack_seeds` picks the attacked ones)",
            ),
        ] {
            if seed_of(path) {
                return Err(format!(
                    "{origin}: `{}.seed` has no effect in a profile: {why}; remove it",
                    path.join(".")
                ));
            }
        }
        for base in [Base::Ppo, Base::Robust] {
            let section = base.section();
            if let Some(user) = profile.trains_with(base)
                && !table.contains_key(section)
            {
                let defaults = PpoConfig::default();
                return Err(format!(
                    "{origin}: {user} needs `[{section}]`, which the profile lacks: add the section (an empty `[{section}]` takes the defaults, {} iterations of {} environments × {} steps)",
                    defaults.iterations, defaults.n_envs, defaults.n_steps
                ));
            }
        }
        profile.validate().map_err(|e| format!("{origin}: {e}"))?;
        // A set: listed in any order, the same jobs, the same shards and the
        // same tables (a tie between seeds goes to the lowest).
        profile.seeds.sort_unstable();
        Ok(profile)
    }

    /// The first method that trains with `base`'s section, or else the first
    /// variant based on it (checked whether listed or not, as every
    /// variant is), as an error names it.
    fn trains_with(&self, base: Base) -> Option<String> {
        let method = self.methods.iter().find(|m| match m {
            Method::Ppo => base == Base::Ppo,
            Method::RobustMemory | Method::Robust => base == Base::Robust,
            _ => false,
        });
        if let Some(method) = method {
            return Some(format!("method `{}`", method.name()));
        }
        self.variants
            .iter()
            .find(|(_, v)| v.base == base)
            .map(|(name, _)| format!("`[variants.{name}]` (base = \"{}\")", base.section()))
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
        if !(1..=test_starts).contains(&self.figure_starts) {
            return Err(format!(
                "`figure_starts` must be in [1, {test_starts}] (Figure 1's trajectories, from the first test starts), got {}",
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
        // What a method observes and how it acts: a variant sets each of
        // these by its own keys (its defaults where it leaves one out), so
        // `[env]`'s would reach the built-in methods and not the variants.
        let plain = EnvConfig::default();
        let env = &self.env;
        let own = [
            ("probes", env.probes != plain.probes),
            ("prior", env.prior != plain.prior),
            ("residual_scale", env.residual_scale != plain.residual_scale),
            ("clip_residual", env.clip_residual != plain.clip_residual),
            ("observe_memory", env.observe_memory != plain.observe_memory),
            ("replan_every", env.replan_every != plain.replan_every),
            (
                "replan_on_misfit",
                env.replan_on_misfit != plain.replan_on_misfit,
            ),
        ];
        if let Some((key, _)) = own.iter().find(|(_, set)| *set) {
            return Err(format!(
                "`env.{key}` is a method's setting, not the environment's: set it in a variant (`[variants.NAME] {key} = ...`), which the built-in methods, the controllers and the oracle do not take"
            ));
        }
        let fields = self.fields()?;
        for (i, (label, field)) in fields.iter().enumerate() {
            if let Some(first) = fields[..i]
                .iter()
                .position(|(other, f)| other != label && f == field)
            {
                // Two rows of one field (`zero` and `none`, or a file of a
                // named field's parameters): a table that reads as two.
                return Err(format!(
                    "disturbances `{}` and `{}` are the same field: list it once",
                    self.disturbances[first], self.disturbances[i]
                ));
            }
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
    pub(crate) fn scores_suite(&self, job: &Job) -> bool {
        self.robustness.is_some() && (job.method.learns() || job.disturbance.is_none())
    }

    /// The disturbances, resolved.
    pub fn fields(&self) -> Result<Vec<(String, Field)>, String> {
        self.disturbances
            .iter()
            .map(|argument| {
                // A file beside the profile, else a name or a file from here.
                let own = argument;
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
                resolve_disturbance(argument).map(|named| {
                    // A file named for a field (`swirl.toml`) is labelled by
                    // its path: the profile's own words for it, not the path
                    // joined to the profile's folder, which depends on how
                    // the profile was named on the command line.
                    let label = if named.label == argument {
                        own.clone()
                    } else {
                        named.label
                    };
                    (label, named.field)
                })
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
    pub(crate) fn train_config(&self, job: &Job, field: Option<&Field>) -> TrainConfig {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_named_for_a_field_is_labelled_as_the_profile_names_it() {
        // Labelled by its path joined to the profile's folder, which
        // changed with how the profile was named on the command line (and
        // with it every job's id).
        let dir = crate::temp_dir::TempDir::new("experiments-file-label");
        std::fs::write(
            dir.join("swirl.toml"),
            "kind = \"swirl\"\nb = 0.3\nx0 = 0.0\ny0 = 0.0\n",
        )
        .unwrap();
        let absolute = std::fs::canonicalize(&*dir).unwrap();
        let relative = absolute.join("..").join(absolute.file_name().unwrap());
        for base in [absolute.clone(), relative] {
            let labels: Vec<String> = Profile::parse(
                "name = \"p\"\nseeds = [0]\ndisturbances = [\"swirl.toml\", \"swirl\"]\n\
                 methods = [\"ppo\"]\ncheckpoint_every = 1\nfigure_starts = 1\n\
                 [validation]\ncount = 2\nseed = 3\n[ppo]\niterations = 1\n",
                "p",
                &base,
            )
            .unwrap()
            .fields()
            .unwrap()
            .into_iter()
            .map(|(label, _)| label)
            .collect();
            assert_eq!(labels, ["swirl.toml", "swirl"], "{}", base.display());
        }
    }

    #[test]
    fn two_disturbances_of_one_field_are_refused() {
        let dir = crate::temp_dir::TempDir::new("experiments-same-field");
        // The paper's constant field, written out.
        std::fs::write(
            dir.join("mine.toml"),
            format!(
                "kind = \"constant\"\na = 0.1\nalpha = {:?}\n",
                std::f64::consts::FRAC_PI_4
            ),
        )
        .unwrap();
        let profile = |disturbances: &str| {
            Profile::parse(
                &format!(
                    "name = \"p\"\nseeds = [0]\ndisturbances = {disturbances}\n\
                     methods = [\"ppo\"]\ncheckpoint_every = 1\nfigure_starts = 1\n\
                     [validation]\ncount = 2\nseed = 3\n[ppo]\niterations = 1\n"
                ),
                "p",
                &dir,
            )
            .map(|_| ())
        };
        assert_eq!(
            profile("[\"zero\", \"swirl\", \"none\"]"),
            Err("p: disturbances `zero` and `none` are the same field: list it once".into())
        );
        assert_eq!(
            profile("[\"constant\", \"mine.toml\"]"),
            Err(
                "p: disturbances `constant` and `mine.toml` are the same field: list it once"
                    .into()
            )
        );
        assert_eq!(profile("[\"zero\", \"swirl\", \"mine.toml\"]"), Ok(()));
    }
}

#[cfg(test)]
mod setting_tests {
    use super::*;

    /// A profile of PPO and a robust variant, `ppo` and `robust` appended to
    /// those sections and `extra` at the end.
    fn parse_with(ppo: &str, robust: &str, extra: &str) -> Result<Profile, String> {
        Profile::parse(
            &format!(
                "name = \"p\"\nseeds = [0]\ndisturbances = [\"swirl\"]\n\
                 methods = [\"ppo\", \"rarl_v\", \"baseline\", \"oracle\"]\n\
                 checkpoint_every = 1\nfigure_starts = 1\n[validation]\ncount = 2\nseed = 3\n\
                 [ppo]\niterations = 1\n{ppo}[robust]\niterations = 1\n{robust}\
                 [variants.rarl_v]\ntitle = \"v\"\nalgo = \"rarl\"\nbase = \"robust\"\n{extra}"
            ),
            "p",
            Path::new("."),
        )
    }

    fn parse(extra: &str) -> Result<Profile, String> {
        parse_with("", "", extra)
    }

    #[test]
    fn seeds_are_taken_in_order_however_they_are_listed() {
        // Their order broke ties in the tables (the validation-best seed).
        let text = |seeds: &str| {
            format!(
                "name = \"p\"\nseeds = {seeds}\ndisturbances = [\"swirl\"]\nmethods = [\"ppo\"]\n\
                 checkpoint_every = 1\nfigure_starts = 1\n[validation]\ncount = 2\nseed = 3\n[ppo]\n"
            )
        };
        let parse = |seeds: &str| Profile::parse(&text(seeds), "p", Path::new(".")).unwrap();
        assert_eq!(parse("[4, 0, 2]").seeds, [0, 2, 4]);
        assert_eq!(parse("[4, 0, 2]"), parse("[0, 2, 4]"));
    }

    #[test]
    fn seeds_that_each_job_replaces_are_refused() {
        assert!(parse("").is_ok());
        let err = parse_with("seed = 5\n", "", "").unwrap_err();
        assert!(
            err.contains(
                "`ppo.seed` has no effect in a profile: each job's seed (`seeds`) replaces it"
            ),
            "{err}"
        );
        let err = parse_with("", "seed = 5\n", "").unwrap_err();
        assert!(err.contains("`robust.seed` has no effect"), "{err}");
        // Refused before the suite is read (it does not exist here).
        let err = parse("[robustness]\nsuite = \"none.toml\"\n[robustness.attack]\nseed = 7\n")
            .unwrap_err();
        assert!(
            err.contains("`robustness.attack.seed` has no effect in a profile: each attack takes its job's seed"),
            "{err}"
        );
    }

    #[test]
    fn a_methods_own_settings_in_env_are_refused() {
        for (key, value) in [
            ("probes", "2"),
            ("prior", "\"intercept\""),
            ("residual_scale", "0.5"),
            ("clip_residual", "true"),
            ("observe_memory", "false"),
            ("replan_every", "4"),
            ("replan_on_misfit", "true"),
        ] {
            let err = parse(&format!("[env]\n{key} = {value}\n")).unwrap_err();
            assert!(
                err.contains(&format!("`env.{key}` is a method's setting")),
                "{key}: {err}"
            );
        }
        // The environment's own keys stay allowed.
        assert!(parse("[env]\nfriction = 0.6\n").is_ok());
    }
}
