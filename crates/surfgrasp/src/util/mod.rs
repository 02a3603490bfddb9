//! Small tools the stages share.

pub mod rng;

pub use rng::Rng;
