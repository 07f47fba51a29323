//! A minimal tensor and reverse-mode autodiff tape on `faer`.
//!
//! Nothing is public yet: see the project's issue list.
