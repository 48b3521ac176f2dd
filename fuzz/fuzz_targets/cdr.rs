//! The CDR `sensor_msgs/msg/Imu` decoder used by the MCAP replay: never panics; a
//! little-endian message it accepts re-encodes (with its stamp, frame id and vectors)
//! to a message that decodes to the same values.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mimu::io::cdr::{decode_imu, encode_imu};

fuzz_target!(|data: &[u8]| {
    let Ok(msg) = decode_imu(data) else {
        return;
    };
    let mut again = Vec::new();
    encode_imu(&msg, &mut again);
    let back = decode_imu(&again).expect("an encoded message decodes");
    assert_eq!(
        back.stamp_ns,
        msg.stamp_ns
            .min(i32::MAX as u64 * 1_000_000_000 + 999_999_999)
    );
    assert_eq!(back.frame_id, msg.frame_id);
    let bits = |v: [f64; 3]| v.map(f64::to_bits);
    assert_eq!(
        bits(back.angular_velocity_rad_s),
        bits(msg.angular_velocity_rad_s)
    );
    assert_eq!(
        bits(back.linear_acceleration_m_s2),
        bits(msg.linear_acceleration_m_s2)
    );
    assert_eq!(back.angular_velocity_invalid, msg.angular_velocity_invalid);
    assert_eq!(
        back.linear_acceleration_invalid,
        msg.linear_acceleration_invalid
    );
});
