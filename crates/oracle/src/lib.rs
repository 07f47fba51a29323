//! A minimum-time planner that knows the dynamics and the field.
//!
//! Nothing is public yet: see the project's issue list.
