//! Files the pipeline writes while it streams: MCAP recordings of the corrected
//! stream (contracts.md §7), as `sensor_msgs/msg/Imu` messages in CDR that the MCAP
//! tools and ROS 2 tooling read.

pub mod cdr;
pub mod mcap_record;
