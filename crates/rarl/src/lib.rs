//! Robust adversarial reinforcement learning (Pinto et al., 2017) as the paper
//! adapts it: the vehicle and nature, two PPO agents with opposite rewards,
//! trained in turn, with or without memory of the previous state.
//!
//! Nothing is public yet: see the project's issue list.
