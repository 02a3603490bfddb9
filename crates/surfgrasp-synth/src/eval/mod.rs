//! Evaluation against ground truth that ships with public datasets.

pub mod homography_file;
pub mod mapping_error;
pub mod middlebury;
pub mod objects;
pub mod pfm;
pub mod repeatability;
pub mod report;
pub mod stats;
pub mod synthetic;
