//! What an observation remembers of the past: nothing, the paper's previous
//! state, the last `k` states with the thrusts executed from them, or the
//! disturbance of the last step that these identify.

use std::fmt;

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use crate::vehicle::{State, Vehicle};

/// The memory of an observation.
///
/// | variant | observation | values |
/// |---|---|---|
/// | `None` | `s_n` | 4 |
/// | `State` (the paper's) | `[s_n, s_{n−1}]` | 8 |
/// | `History(k)` | `[s_n, s_{n−1}, u_{n−1}, …, s_{n−k}, u_{n−k}]` | 4 + 6k |
/// | `Estimate` | `[s_n, d̂_{n−1}]` | 6 |
/// | `Estimates(k)` | `[s_n, d̂_{n−1}, …, d̂_{n−k}]` | 4 + 2k |
///
/// `u_j` is the thrust the vehicle executed after `s_j` (its action clipped
/// and scaled to unit length). With it the disturbance of the last step is
/// known exactly: by eq. (1), `d_{n−1} = (v_n − v_{n−1}) / Δ + k_f v_{n−1} −
/// u_{n−1}`; without it only up to a circle of radius 1. At the start of an
/// episode the past states are the start and the past thrusts zero.
///
/// `Estimate` hands the network that identification done: `d̂_{n−1}` is the
/// disturbance of the last step computed from `s_{n−1}`, `u_{n−1}` and `s_n`
/// by the formula above (what the vehicle's own sensors give it, not the
/// field), and zero at the start of an episode, before any step.
/// `Estimates(k)` keeps the last `k` of them, newest first (zero for the
/// steps before the start): how the disturbance changes along the path.
///
/// In TOML: `memory = false` (none), `true` (the paper's), `"none"`,
/// `"state"`, `"state_action"` (the history of one step), `"estimate"`, or
/// `{ history = k }` or `{ estimates = k }` with `1 ≤ k ≤`
/// [`Memory::MAX_HISTORY`] (`{ estimates = 1 }` is `"estimate"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Memory {
    /// `s_n` alone.
    #[default]
    None,
    /// The paper's `[s_n, s_{n−1}]`.
    State,
    /// The last `k` states and thrusts; `History(1)` is `"state_action"`.
    History(usize),
    /// `s_n` and the last step's disturbance as the vehicle measures it.
    Estimate,
    /// `s_n` and the last `k ≥ 2` steps' disturbances, newest first.
    Estimates(usize),
}

impl Memory {
    /// The longest history an observation can hold.
    pub const MAX_HISTORY: usize = 8;

    /// The number of values in an observation.
    pub fn obs_dim(self) -> usize {
        match self {
            Memory::None => 4,
            Memory::State => 8,
            Memory::History(k) => 4 + 6 * k,
            Memory::Estimate => 6,
            Memory::Estimates(k) => 4 + 2 * k,
        }
    }

    /// How many past steps it holds, thrusts included (0 for `None` and
    /// `State`, whose previous state is kept apart, and for `Estimate`).
    pub fn history(self) -> usize {
        match self {
            Memory::History(k) => k,
            Memory::None | Memory::State | Memory::Estimate | Memory::Estimates(_) => 0,
        }
    }

    /// How many values an environment keeps for it besides its current and
    /// previous state: `6k` for a history, `2k` for `k` estimates, else 0.
    pub(crate) fn stored(self) -> usize {
        match self {
            Memory::History(k) => 6 * k,
            Memory::Estimate => 2,
            Memory::Estimates(k) => 2 * k,
            Memory::None | Memory::State => 0,
        }
    }

    /// Fills the stored values (see [`Memory::stored`]) at the start of an
    /// episode from `start`: `k` times the start with a zero thrust for a
    /// history, a zero estimate.
    #[inline]
    pub(crate) fn fresh_past(self, start: [f64; 4], past: &mut [f64]) {
        match self {
            Memory::History(_) => {
                for lag in past.chunks_exact_mut(6) {
                    lag[..4].copy_from_slice(&start);
                    lag[4] = 0.0;
                    lag[5] = 0.0;
                }
            }
            Memory::Estimate | Memory::Estimates(_) => past.fill(0.0),
            Memory::None | Memory::State => {}
        }
    }

    /// Updates the stored values after a step of `vehicle` from `state`
    /// under `thrust` to `next`: a history takes `(state, thrust)` in front,
    /// its oldest step falling off; an estimate becomes the disturbance that
    /// step felt, solved from eq. (1).
    #[inline]
    pub(crate) fn push_past(
        self,
        vehicle: &Vehicle,
        state: &State,
        thrust: [f64; 2],
        next: &State,
        past: &mut [f64],
    ) {
        match self {
            Memory::History(_) => {
                let len = past.len();
                past.copy_within(0..len - 6, 6);
                past[..4].copy_from_slice(&state.to_array());
                past[4..6].copy_from_slice(&thrust);
            }
            Memory::Estimate | Memory::Estimates(_) => {
                let len = past.len();
                past.copy_within(0..len - 2, 2);
                [past[0], past[1]] = disturbance_felt(vehicle, state, thrust, next);
            }
            Memory::None | Memory::State => {}
        }
    }

    /// Whether it remembers anything.
    pub fn remembers(self) -> bool {
        self != Memory::None
    }

    /// The name tables and run directories use: `none`, `state`,
    /// `state_action`, `history<k>`.
    pub fn name(self) -> String {
        match self {
            Memory::None => "none".into(),
            Memory::State => "state".into(),
            Memory::History(1) => "state_action".into(),
            Memory::History(k) => format!("history{k}"),
            Memory::Estimate => "estimate".into(),
            Memory::Estimates(k) => format!("estimates{k}"),
        }
    }

    /// Checks the history length.
    pub fn validate(self) -> Result<(), String> {
        match self {
            Memory::History(k) if k == 0 || k > Memory::MAX_HISTORY => Err(format!(
                "`memory.history` must be in 1..={}, got {k}",
                Memory::MAX_HISTORY
            )),
            Memory::Estimates(k) if !(2..=Memory::MAX_HISTORY).contains(&k) => Err(format!(
                "`memory.estimates` must be in 1..={} (1 is \"estimate\"), got {k}",
                Memory::MAX_HISTORY
            )),
            _ => Ok(()),
        }
    }

    /// Writes the memory part of an observation (everything after `s_n`):
    /// `previous` is `s_{n−1}` (for `State`), `past` the stored values
    /// ([`Memory::stored`]): `[s_{n−1}, u_{n−1}, …]` for `History(k)`, `d̂_{n−1}`
    /// for `Estimate`.
    #[inline]
    pub(crate) fn write_past<T: Copy>(
        self,
        previous: [f64; 4],
        past: &[f64],
        out: &mut [T],
        from: impl Fn(f64) -> T,
    ) {
        match self {
            Memory::None => {}
            Memory::State => {
                for (slot, &value) in out.iter_mut().zip(&previous) {
                    *slot = from(value);
                }
            }
            Memory::History(_) | Memory::Estimate | Memory::Estimates(_) => {
                for (slot, &value) in out.iter_mut().zip(past) {
                    *slot = from(value);
                }
            }
        }
    }
}

/// The disturbance the step of `vehicle` from `state` under `thrust` to
/// `next` felt, solved from eq. (1): `(v_{n+1} − v_n) / Δ + k_f v_n − u_n`.
/// Every estimate an observation holds is computed here.
#[inline]
fn disturbance_felt(vehicle: &Vehicle, state: &State, thrust: [f64; 2], next: &State) -> [f64; 2] {
    [
        (next.vx - state.vx) / vehicle.dt + vehicle.friction * state.vx - thrust[0],
        (next.vy - state.vy) / vehicle.dt + vehicle.friction * state.vy - thrust[1],
    ]
}

/// A disturbance the vehicle measured, and where it was felt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The position the step started from, `(x, y)`.
    pub position: [f64; 2],
    /// The disturbance that step felt, `(d_x, d_y)`, as [`Memory::Estimate`]
    /// computes it from eq. (1).
    pub disturbance: [f64; 2],
}

/// The disturbances of the last three steps and where they were felt,
/// newest first, read from the values a [`Memory::History`] holds after
/// `s_n` (`past = [s_{n−1}, u_{n−1}, s_{n−2}, u_{n−2}, …]`, the tail of an
/// observation) with `state = s_n`, for `vehicle`. A step of the history
/// that has not happened (before the start of the episode, where the thrust
/// is zero, which no executed thrust is) measures nothing, and neither does
/// a history shorter than the step.
///
/// ```
/// use dynamics::{Memory, NavEnv, EnvConfig, State, measurements};
/// let config = EnvConfig { memory: Memory::History(3), ..EnvConfig::default() };
/// let mut env = NavEnv::new(config.clone(), 0).unwrap();
/// env.reset_to(State { x: 5.0, y: 1.0, vx: 0.0, vy: 0.0 });
/// env.step([-1.0, 0.0]);
/// let obs = env.step([-1.0, 0.0]).observation;
/// let [newest, older, none] = measurements(&env.state(), &obs.as_slice()[4..], &config.vehicle());
/// // The second step felt the swirl at the position the first step reached.
/// let newest = newest.unwrap();
/// let field = config.disturbance.at(newest.position[0], newest.position[1]);
/// assert!((newest.disturbance[0] - field[0]).abs() < 1e-12);
/// assert_eq!(older.unwrap().position, [5.0, 1.0]);
/// // Two steps in, the third step of the history is before the start.
/// assert_eq!(none, None);
/// ```
pub fn measurements(state: &State, past: &[f64], vehicle: &Vehicle) -> [Option<Measurement>; 3] {
    let lag = |k: usize| {
        past.get(6 * k..6 * k + 6)
            .map(|v| (State::from_array([v[0], v[1], v[2], v[3]]), [v[4], v[5]]))
    };
    let measured = |before: Option<(State, [f64; 2])>, after: Option<State>| {
        let ((before, thrust), after) = (before?, after?);
        (thrust != [0.0, 0.0]).then(|| Measurement {
            position: [before.x, before.y],
            disturbance: disturbance_felt(vehicle, &before, thrust, &after),
        })
    };
    let (newest, middle, oldest) = (lag(0), lag(1), lag(2));
    [
        measured(newest, Some(*state)),
        measured(middle, newest.map(|(s, _)| s)),
        measured(oldest, middle.map(|(s, _)| s)),
    ]
}

impl fmt::Display for Memory {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

/// Serialises as the TOML a user writes: `false`, `true`, `"state_action"`,
/// `{ history = k }`; so configs written before the variants existed read
/// and write the same.
impl Serialize for Memory {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match *self {
            Memory::None => serializer.serialize_bool(false),
            Memory::State => serializer.serialize_bool(true),
            Memory::History(1) => serializer.serialize_str("state_action"),
            Memory::Estimate => serializer.serialize_str("estimate"),
            Memory::History(k) | Memory::Estimates(k) => {
                use serde::ser::SerializeMap;
                let key = if let Memory::History(_) = self {
                    "history"
                } else {
                    "estimates"
                };
                let mut map = serializer.serialize_map(Some(1))?;
                map.serialize_entry(key, &k)?;
                map.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for Memory {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Memory, D::Error> {
        deserializer.deserialize_any(MemoryVisitor)
    }
}

struct MemoryVisitor;

impl<'de> Visitor<'de> for MemoryVisitor {
    type Value = Memory;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(
            "a memory: false, true, \"none\", \"state\", \"state_action\", \"estimate\", { history = k } or { estimates = k }",
        )
    }

    fn visit_bool<E: de::Error>(self, value: bool) -> Result<Memory, E> {
        Ok(if value { Memory::State } else { Memory::None })
    }

    fn visit_str<E: de::Error>(self, value: &str) -> Result<Memory, E> {
        match value {
            "none" => Ok(Memory::None),
            "state" => Ok(Memory::State),
            "state_action" => Ok(Memory::History(1)),
            "estimate" => Ok(Memory::Estimate),
            other => Err(E::custom(format!(
                "unknown memory `{other}`: expected \"none\", \"state\", \"state_action\", \"estimate\", {{ history = k }} or {{ estimates = k }}"
            ))),
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Memory, A::Error> {
        let mut memory = None;
        while let Some(key) = map.next_key::<String>()? {
            let make: fn(usize) -> Memory = match key.as_str() {
                "history" => Memory::History,
                // One estimate is `"estimate"`.
                "estimates" => |k| {
                    if k == 1 {
                        Memory::Estimate
                    } else {
                        Memory::Estimates(k)
                    }
                },
                other => {
                    return Err(de::Error::custom(format!(
                        "unknown memory key `{other}`: expected `history` or `estimates`"
                    )));
                }
            };
            if memory.is_some() {
                return Err(de::Error::custom(
                    "memory: give one of `history` and `estimates`",
                ));
            }
            memory = Some(make(map.next_value::<usize>()?));
        }
        let memory = memory
            .ok_or_else(|| de::Error::custom("memory: missing key `history` or `estimates`"))?;
        memory.validate().map_err(de::Error::custom)?;
        Ok(memory)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Config {
        memory: Memory,
    }

    fn parse(text: &str) -> Result<Memory, String> {
        toml::from_str::<Config>(text)
            .map(|c| c.memory)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn every_spelling_reads_and_round_trips() {
        let cases = [
            ("memory = false", Memory::None),
            ("memory = true", Memory::State),
            ("memory = \"none\"", Memory::None),
            ("memory = \"state\"", Memory::State),
            ("memory = \"state_action\"", Memory::History(1)),
            ("memory = { history = 1 }", Memory::History(1)),
            ("memory = { history = 4 }", Memory::History(4)),
            ("memory = \"estimate\"", Memory::Estimate),
            ("memory = { estimates = 1 }", Memory::Estimate),
            ("memory = { estimates = 3 }", Memory::Estimates(3)),
        ];
        for (text, memory) in cases {
            assert_eq!(parse(text).unwrap(), memory, "{text}");
            let written = toml::to_string(&Config { memory }).unwrap();
            assert_eq!(parse(&written).unwrap(), memory, "{written}");
        }
        // The paper's two settings are written as before the variants.
        assert_eq!(
            toml::to_string(&Config {
                memory: Memory::State
            })
            .unwrap()
            .trim(),
            "memory = true"
        );
    }

    #[test]
    fn bad_memories_are_refused_by_name() {
        let err = parse("memory = \"states\"").unwrap_err();
        assert!(err.contains("unknown memory `states`"), "{err}");
        let err = parse("memory = { history = 0 }").unwrap_err();
        assert!(
            err.contains("`memory.history` must be in 1..=8, got 0"),
            "{err}"
        );
        let err = parse("memory = { history = 9 }").unwrap_err();
        assert!(err.contains("got 9"), "{err}");
        let err = parse("memory = { depth = 2 }").unwrap_err();
        assert!(err.contains("unknown memory key `depth`"), "{err}");
        let err = parse("memory = { estimates = 0 }").unwrap_err();
        assert!(err.contains("`memory.estimates` must be in 1..=8"), "{err}");
        let err = parse("memory = { estimates = 9 }").unwrap_err();
        assert!(err.contains("got 9"), "{err}");
        let err = parse("memory = { estimates = 2, history = 2 }").unwrap_err();
        assert!(err.contains("one of `history` and `estimates`"), "{err}");
        let err = parse("memory = 3").unwrap_err();
        assert!(err.contains("a memory: false, true"), "{err}");
    }

    #[test]
    fn histories_shift_and_start_from_the_start() {
        let memory = Memory::History(2);
        let mut history = vec![f64::NAN; memory.stored()];
        memory.fresh_past([1.0, 2.0, 3.0, 4.0], &mut history);
        assert_eq!(
            history,
            [1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 0.0, 0.0]
        );
        let (state, next) = (State::from_array([5.0, 6.0, 7.0, 8.0]), State::default());
        memory.push_past(&Vehicle::default(), &state, [0.6, 0.8], &next, &mut history);
        assert_eq!(
            history,
            [5.0, 6.0, 7.0, 8.0, 0.6, 0.8, 1.0, 2.0, 3.0, 4.0, 0.0, 0.0]
        );
        assert_eq!(Memory::History(2).obs_dim(), 16);
        assert_eq!(Memory::History(1).name(), "state_action");
    }
}
