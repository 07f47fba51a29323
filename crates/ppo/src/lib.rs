//! Proximal Policy Optimization for the navigation environment.
//!
//! This crate will hold the paper's PPO agent (separate policy and value MLPs,
//! a Gaussian policy with a state-independent log-std, GAE, the clipped
//! objective), written on `nn` and rolled out through the batched environment
//! of `dynamics`. Nothing is public yet: see the project's issue list.
