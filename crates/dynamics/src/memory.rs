//! What an observation remembers of the past: nothing, the paper's previous
//! state, or the last `k` states with the thrusts executed from them.

use std::fmt;

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

/// The memory of an observation.
///
/// | variant | observation | values |
/// |---|---|---|
/// | `None` | `s_n` | 4 |
/// | `State` (the paper's) | `[s_n, s_{n−1}]` | 8 |
/// | `History(k)` | `[s_n, s_{n−1}, u_{n−1}, …, s_{n−k}, u_{n−k}]` | 4 + 6k |
///
/// `u_j` is the thrust the vehicle executed after `s_j` (its action clipped
/// and scaled to unit length). With it the disturbance of the last step is
/// known exactly: by eq. (1), `d_{n−1} = (v_n − v_{n−1}) / Δ + k_f v_{n−1} −
/// u_{n−1}`; without it only up to a circle of radius 1. At the start of an
/// episode the past states are the start and the past thrusts zero.
///
/// In TOML: `memory = false` (none), `true` (the paper's), `"none"`,
/// `"state"`, `"state_action"` (the history of one step), or
/// `{ history = k }` with `1 ≤ k ≤` [`Memory::MAX_HISTORY`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Memory {
    /// `s_n` alone.
    #[default]
    None,
    /// The paper's `[s_n, s_{n−1}]`.
    State,
    /// The last `k` states and thrusts; `History(1)` is `"state_action"`.
    History(usize),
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
        }
    }

    /// How many past steps it holds, thrusts included (0 for `None` and
    /// `State`, whose previous state is kept apart).
    pub fn history(self) -> usize {
        match self {
            Memory::History(k) => k,
            Memory::None | Memory::State => 0,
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
        }
    }

    /// Checks the history length.
    pub fn validate(self) -> Result<(), String> {
        match self {
            Memory::History(k) if k == 0 || k > Memory::MAX_HISTORY => Err(format!(
                "`memory.history` must be in 1..={}, got {k}",
                Memory::MAX_HISTORY
            )),
            _ => Ok(()),
        }
    }

    /// Writes the memory part of an observation (everything after `s_n`):
    /// `previous` is `s_{n−1}` (for `State`), `history` the `6k` values
    /// `[s_{n−1}, u_{n−1}, …]` (for `History(k)`).
    #[inline]
    pub(crate) fn write_past<T: Copy>(
        self,
        previous: [f64; 4],
        history: &[f64],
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
            Memory::History(_) => {
                for (slot, &value) in out.iter_mut().zip(history) {
                    *slot = from(value);
                }
            }
        }
    }
}

/// A history of `k` steps at the start of an episode from `start`: `k` times
/// the start and a zero thrust.
pub(crate) fn fresh_history(start: [f64; 4], k: usize, out: &mut [f64]) {
    for lag in out.chunks_exact_mut(6).take(k) {
        lag[..4].copy_from_slice(&start);
        lag[4] = 0.0;
        lag[5] = 0.0;
    }
}

/// Pushes `(state, thrust)` into a history of `6k` values, the oldest step
/// falling off its end.
#[inline]
pub(crate) fn push_history(history: &mut [f64], state: [f64; 4], thrust: [f64; 2]) {
    let len = history.len();
    history.copy_within(0..len - 6, 6);
    history[..4].copy_from_slice(&state);
    history[4..6].copy_from_slice(&thrust);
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
            Memory::History(k) => {
                use serde::ser::SerializeMap;
                let mut map = serializer.serialize_map(Some(1))?;
                map.serialize_entry("history", &k)?;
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
            "a memory: false, true, \"none\", \"state\", \"state_action\" or { history = k }",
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
            other => Err(E::custom(format!(
                "unknown memory `{other}`: expected \"none\", \"state\", \"state_action\" or {{ history = k }}"
            ))),
        }
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Memory, A::Error> {
        let mut history = None;
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "history" => history = Some(map.next_value::<usize>()?),
                other => {
                    return Err(de::Error::custom(format!(
                        "unknown memory key `{other}`: expected `history`"
                    )));
                }
            }
        }
        let k = history.ok_or_else(|| de::Error::custom("memory: missing key `history`"))?;
        let memory = Memory::History(k);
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
        let err = parse("memory = 3").unwrap_err();
        assert!(err.contains("a memory: false, true"), "{err}");
    }

    #[test]
    fn histories_shift_and_start_from_the_start() {
        let mut history = vec![f64::NAN; 12];
        fresh_history([1.0, 2.0, 3.0, 4.0], 2, &mut history);
        assert_eq!(
            history,
            [1.0, 2.0, 3.0, 4.0, 0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 0.0, 0.0]
        );
        push_history(&mut history, [5.0, 6.0, 7.0, 8.0], [0.6, 0.8]);
        assert_eq!(
            history,
            [5.0, 6.0, 7.0, 8.0, 0.6, 0.8, 1.0, 2.0, 3.0, 4.0, 0.0, 0.0]
        );
        assert_eq!(Memory::History(2).obs_dim(), 16);
        assert_eq!(Memory::History(1).name(), "state_action");
    }
}
