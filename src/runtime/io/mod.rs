//! Sources and sinks at the edge of the pipeline: what comes in from outside (a live
//! sensor over UDP, an MCAP file's IMU messages for replay) and the encoding of what
//! goes out to files: `sensor_msgs/msg/Imu` messages in CDR ([`cdr`]), which the
//! recorder role (`crate::pipeline::recorder`) writes into MCAP files (docs/formats.md
//! §7) that the MCAP tools and ROS 2 tooling read.

pub mod cdr;
pub mod mcap_replay;
pub mod udp;
