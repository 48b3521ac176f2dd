//! Sources and sinks at the edge of the pipeline: what comes in from outside (a live
//! sensor over UDP, an MCAP file's IMU messages for replay) and what goes out to files
//! (MCAP recordings of the corrected stream, docs/formats.md §7, as
//! `sensor_msgs/msg/Imu` messages in CDR that the MCAP tools and ROS 2 tooling read).

pub mod cdr;
pub mod mcap_record;
pub mod mcap_replay;
pub mod udp;
