//! surfgrasp: find a known, textured object with a stereo camera and hand its position and
//! pose to a robot arm (after N. H. Remeli et al., "SURF Based 3D Object Recognition for Robot
//! Hand Grasping", Pertanika J. Sci. & Technol. 25 (S), 2017).
//!
//! A robot application builds a [`Locator`] once (the target's model, the calibrated rig with
//! its robot transform, the settings) and calls [`Locator::locate`] on every stereo pair:
//!
//! ```
//! # fn main() -> surfgrasp::Result<()> {
//! # let sample = surfgrasp_synth::stereo_sample::paper_sample()?;
//! # let (target_image, rig, left, right) = (sample.target, sample.rig, sample.left, sample.right);
//! use surfgrasp::{LocateParams, Locator, Outcome, TargetModel};
//! let model = TargetModel::build(&target_image, &Default::default(), "target")?;
//! let locator = Locator::new(model, rig, LocateParams::default())?;
//! if let Outcome::Found(found) = locator.locate(&left, &right)?.outcome() {
//!     println!("the target is at {:?} m in the robot frame", found.robot_xyz);
//! }
//! # Ok(())
//! # }
//! ```
//!
//! With files: [`TargetModel::load_or_build`], [`calib_io::load_rig`] (OpenCV, ROS, Middlebury
//! or the project's YAML) and [`image_io::load_gray`]:
//!
//! ```no_run
//! # fn main() -> surfgrasp::Result<()> {
//! use surfgrasp::{calib_io, image_io, LocateParams, Locator, Outcome, TargetModel};
//!
//! let (model, _) = TargetModel::load_or_build("target.png", &Default::default())?;
//! let rig = calib_io::load_rig(&["rig.yaml"])?; // OpenCV, ROS, Middlebury or our YAML
//! let locator = Locator::new(model, rig, LocateParams::default())?;
//! let (left, right) = (image_io::load_gray("left.png")?, image_io::load_gray("right.png")?);
//! match locator.locate(&left, &right)?.outcome() {
//!     Outcome::Found(f) => println!("robot frame {:?} m, pose {:?}", f.robot_xyz, f.pose),
//!     Outcome::NotFound(why) => println!("not found: {why}"),
//! }
//! # Ok(())
//! # }
//! ```
//!
//! For a stream of pairs, [`Locator::stream`]. A target that is not found is a result, [`Outcome::NotFound`], whose
//! reason ([`localisation::NotFound`]) says why; errors ([`Error`]) are for inputs that
//! cannot be used.
//!
//! The pipeline, one module per stage, data flowing one way:
//!
//! ```text
//! image file --image_io--> GrayImage --features (SURF, the surfgrasp-surf crate)--> Features
//! target image --model--> TargetModel (built once, saved, loaded)
//! (TargetModel, scene Features) --matching--> Vec<Match>
//!   --homography (RANSAC + refinement) + detection checks--> Detection   (left and right)
//! (Detection x 2, StereoRig from calib_io) --localisation (stereo: triangulation,
//!   epipolar pairs, transfer)--> the centre in the left camera's frame --robot transform-->
//!   the robot frame; --pose--> the face's 6-DoF pose and grasp points
//! ```
//!
//! [`locator`] runs the stages on two images, with a second look at twice the resolution when
//! the first finds nothing; [`report`] holds the serialisable results; [`calibration`]
//! calibrates the rig and the robot transform with the tool itself; [`geometry`] holds the
//! types every stage shares. No module here prints or knows about the command line.

pub mod calib_io;
pub mod calibration;
pub mod detection;
pub mod error;
pub mod features;
pub mod geometry;
pub mod homography;
pub mod identities;
pub mod image_io;
pub mod limits;
pub mod localisation;
pub mod locator;
pub mod matching;
pub mod model;
pub mod moment;
pub mod npy;
pub mod objects;
pub mod pose;
pub mod report;
pub mod stereo;
pub mod util;

pub use error::{Error, Result};
pub use image_io::GrayImage;
pub use localisation::{Found, LocateParams, NotFound, Outcome};
pub use locator::{Frame, Locator, StereoPair, Stream};
pub use model::TargetModel;
pub use stereo::rig::StereoRig;
pub use surfgrasp_surf;
