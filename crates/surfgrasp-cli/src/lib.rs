//! The flags the `surfgrasp` command line shares with the project's other front ends (the
//! ROS 2 node takes `locate`'s target, rig, robot and SURF flags), mapped onto the library's
//! parameters. The subcommands themselves live in the binary (`main.rs`).

pub mod args;
pub mod locator_args;
