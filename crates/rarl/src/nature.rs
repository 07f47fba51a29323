//! Nature's own settings: how its action becomes a push, how strong and how
//! persistent the push is, and how it learns.

use std::fmt;

use dynamics::unit_heading;
use serde::{Deserialize, Serialize};

/// How nature's action becomes a push.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parametrisation {
    /// The paper's: a 2-D action clipped per component to ±budget, then
    /// scaled to length budget. A wide policy clips onto the diagonals.
    Vector,
    /// One action, an angle from the direction away from the goal; the
    /// push is `budget · R(β) · p̂` ([`crate::angle_push`]), favouring no
    /// direction.
    Angle,
}

impl Parametrisation {
    /// The number of values in nature's action.
    pub fn act_dim(self) -> usize {
        match self {
            Parametrisation::Vector => ppo::ACT_DIM,
            Parametrisation::Angle => 1,
        }
    }
}

/// Nature with settings of its own (`[nature]` beside `[ppo]` in a training
/// config). Without it, nature is the paper's: the vehicle's PPO settings,
/// the vector parametrisation with budget 0.5, one update per vehicle update
/// and no persistence. As TOML (every key optional; unknown keys refused):
///
/// ```toml
/// [nature]
/// ent_coef = 0.0          # nature's entropy bonus
/// log_std_min = -20.0     # nature's log-std is kept within these bounds
/// log_std_max = 2.0
/// parametrisation = "angle"   # or "vector" (the paper's)
/// budget = 0.5            # the length of every push (the thrust is 1)
/// budget_warmup = 0       # iterations over which the budget grows from 0
/// updates = 1             # nature's updates per vehicle update
/// persistence = 0.9       # ρ: d_n = ρ d_{n−1} + (1 − ρ) push_n
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NatureConfig {
    /// The entropy bonus of nature's policy loss (0: nature converges to a
    /// best response instead of widening into noise).
    pub ent_coef: f64,
    /// The lower bound of nature's log-std, applied after every update.
    pub log_std_min: f64,
    /// The upper bound of nature's log-std, applied after every update.
    pub log_std_max: f64,
    /// How nature's action becomes a push.
    pub parametrisation: Parametrisation,
    /// The length of every push (the thrust is 1).
    pub budget: f64,
    /// A curriculum: over the first `budget_warmup` iterations the push
    /// grows linearly to `budget` (`budget · (i + 1) / budget_warmup` in
    /// iteration `i`, from 0), so that a vehicle learning from scratch meets
    /// a strong adversary only once it can reach the goal at all. 0: the
    /// full budget from the start.
    pub budget_warmup: u32,
    /// How many times nature collects and updates per vehicle update.
    pub updates: u32,
    /// ρ in `[0, 1)`: the disturbance follows the pushes slowly,
    /// `d_n = ρ d_{n−1} + (1 − ρ) push_n`, starting from the first push of
    /// each episode. 0 is the paper's independent push at every step.
    pub persistence: f64,
}

impl Default for NatureConfig {
    fn default() -> NatureConfig {
        NatureConfig {
            ent_coef: 0.0,
            log_std_min: -20.0,
            log_std_max: 2.0,
            parametrisation: Parametrisation::Vector,
            budget: dynamics::NATURE_LIMIT,
            budget_warmup: 0,
            updates: 1,
            persistence: 0.0,
        }
    }
}

/// A [`NatureConfig`] key out of its range.
#[derive(Debug, Clone, PartialEq)]
pub struct NatureConfigError {
    /// The key.
    pub parameter: &'static str,
    /// What it must be.
    pub requirement: &'static str,
    /// The value given, as text.
    pub value: String,
}

impl fmt::Display for NatureConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "nature config: `{}` must be {}, got {}",
            self.parameter, self.requirement, self.value
        )
    }
}

impl std::error::Error for NatureConfigError {}

impl NatureConfig {
    /// Checks every key.
    pub fn validate(&self) -> Result<(), NatureConfigError> {
        let invalid = |parameter, requirement, value: f64| {
            Err(NatureConfigError {
                parameter,
                requirement,
                value: value.to_string(),
            })
        };
        if !(self.ent_coef.is_finite() && self.ent_coef >= 0.0) {
            return invalid("ent_coef", "non-negative and finite", self.ent_coef);
        }
        // The vehicle's range: a std from 2e-9 to 148.
        if !(-20.0..=5.0).contains(&self.log_std_min) {
            return invalid("log_std_min", "in [-20, 5]", self.log_std_min);
        }
        if !((-20.0..=5.0).contains(&self.log_std_max) && self.log_std_max >= self.log_std_min) {
            return invalid(
                "log_std_max",
                "in [-20, 5] and at least `log_std_min`",
                self.log_std_max,
            );
        }
        if !(self.budget.is_finite() && self.budget > 0.0 && self.budget <= 10.0) {
            return invalid("budget", "in (0, 10] (the thrust is 1)", self.budget);
        }
        if self.updates == 0 || self.updates > 100 {
            return invalid("updates", "in 1..=100", f64::from(self.updates));
        }
        if !(0.0..1.0).contains(&self.persistence) {
            return invalid("persistence", "in [0, 1)", self.persistence);
        }
        Ok(())
    }
}

/// How the actions of nature become the disturbances of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Push {
    /// The parametrisation.
    pub parametrisation: Parametrisation,
    /// The length of a push.
    pub budget: f64,
    /// ρ (see [`NatureConfig::persistence`]).
    pub persistence: f64,
}

impl Push {
    /// The paper's nature: vector, 0.5, no persistence.
    pub const PAPER: Push = Push {
        parametrisation: Parametrisation::Vector,
        budget: dynamics::NATURE_LIMIT,
        persistence: 0.0,
    };

    /// The push of a nature with these settings (the paper's without) in
    /// training iteration `iteration` (from 0), its budget warmed up.
    pub fn of(config: Option<&NatureConfig>, iteration: u32) -> Push {
        config.map_or(Push::PAPER, |c| {
            let share = if c.budget_warmup == 0 {
                1.0
            } else {
                (f64::from(iteration + 1) / f64::from(c.budget_warmup)).min(1.0)
            };
            Push {
                parametrisation: c.parametrisation,
                budget: c.budget * share,
                persistence: c.persistence,
            }
        })
    }

    /// The push of one action row at position `(x, y)`.
    #[inline]
    pub fn push(&self, action: &[f32], x: f64, y: f64) -> [f64; 2] {
        match self.parametrisation {
            Parametrisation::Vector => {
                unit_heading([f64::from(action[0]), f64::from(action[1])], self.budget)
            }
            Parametrisation::Angle => crate::angle_push(f64::from(action[0]), self.budget, x, y),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nature_section_reads_with_defaults_and_refuses_bad_keys() {
        let config: NatureConfig =
            toml::from_str("parametrisation = \"angle\"\npersistence = 0.9\n").unwrap();
        assert_eq!(config.parametrisation, Parametrisation::Angle);
        assert_eq!(config.persistence, 0.9);
        assert_eq!(config.budget, 0.5);
        assert_eq!(config.ent_coef, 0.0);
        config.validate().unwrap();
        let err = toml::from_str::<NatureConfig>("persistance = 0.9\n").unwrap_err();
        assert!(
            err.to_string().contains("unknown field `persistance`"),
            "{err}"
        );
        let bad = NatureConfig {
            persistence: 1.0,
            ..NatureConfig::default()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "nature config: `persistence` must be in [0, 1), got 1"
        );
        let bad = NatureConfig {
            log_std_max: -30.0,
            ..NatureConfig::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("`log_std_max`")
        );
        // Within the vehicle's range: a std past 148 diverges.
        let bad = NatureConfig {
            log_std_min: 1000.0,
            log_std_max: 1000.0,
            ..NatureConfig::default()
        };
        assert_eq!(
            bad.validate().unwrap_err().to_string(),
            "nature config: `log_std_min` must be in [-20, 5], got 1000"
        );
    }

    #[test]
    fn the_budget_warms_up_linearly() {
        let config = NatureConfig {
            budget_warmup: 4,
            ..NatureConfig::default()
        };
        let budgets: Vec<f64> = (0..6).map(|i| Push::of(Some(&config), i).budget).collect();
        assert_eq!(budgets, [0.125, 0.25, 0.375, 0.5, 0.5, 0.5]);
        assert_eq!(Push::of(None, 0), Push::PAPER);
        assert_eq!(Push::of(Some(&NatureConfig::default()), 0).budget, 0.5);
    }

    #[test]
    fn the_paper_push_is_the_clipped_heading() {
        let action = [0.9f32, -0.1];
        assert_eq!(
            Push::PAPER.push(&action, 3.0, 4.0),
            unit_heading([0.9f32.into(), (-0.1f32).into()], 0.5)
        );
        let angle = Push {
            parametrisation: Parametrisation::Angle,
            budget: 0.25,
            persistence: 0.0,
        };
        let [dx, dy] = angle.push(&[0.0], 3.0, 4.0);
        assert!((dx - 0.15).abs() < 1e-15 && (dy - 0.2).abs() < 1e-15);
    }
}
