//! Pictures of what surfgrasp saw, for people: keypoint, match and pose overlays ([`draw`]),
//! plots with axes and legends ([`plot`]), and the calibration report's drawings
//! ([`calibration`]). Kept out of the core library so that a robot application links none of
//! the drawing and font code.

pub mod calibration;
pub mod draw;
pub mod plot;
