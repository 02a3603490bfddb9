//! Stereo geometry: the calibrated rig and its rectified frame ([`rig`]), triangulation of one
//! point seen in both views ([`triangulation`]), keypoint pairs along epipolar lines
//! ([`epipolar`]), the face's disparity measured on the images' patches ([`face_align`]), and
//! the transfer of a detection from the view that found the target to the
//! other ([`transfer`]).

pub mod epipolar;
pub mod face_align;
pub mod rig;
pub mod transfer;
pub mod triangulation;
