//! Small tools the stages share.

pub mod rng;

pub use rng::Rng;

/// Milliseconds since `t`.
pub fn elapsed_ms(t: std::time::Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
