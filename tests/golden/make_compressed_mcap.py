#!/usr/bin/env python3
"""Writes imu_zstd.mcap and imu_lz4.mcap, the compressed MCAP fixtures of
tests/replay_mcap.rs, with the Python `mcap` and `mcap-ros2-support` packages (an MCAP
writer independent of mimu's): 600 sensor_msgs/msg/Imu messages each on /imu0, 200 Hz,
in chunks of at most 4 KiB (so a file has many chunks), zstd or lz4 compressed.

Values are small integers times 2^-10 (exact in binary), so the Rust test recomputes
them bit for bit:
    t_ns   = T0 + i * 5_000_000
    gyro   = ((i % 61) - 30, (i % 37) - 18, (i % 23) - 11) * 2^-10   rad/s
    accel  = ((i % 11) - 5, (i % 13) - 6, 10042 + (i % 17)) * 2^-10  m/s^2

Run:  pip install mcap mcap-ros2-support && python3 make_compressed_mcap.py
(mcap 1.6.0, mcap-ros2-support 0.6.0 wrote the checked-in files.)
"""
from pathlib import Path

from mcap.writer import CompressionType
from mcap_ros2.writer import Writer

T0 = 1_403_715_273_262_142_976  # EuRoC V1_01_easy's first IMU stamp
N = 600
SCALE = 2.0 ** -10

IMU_DEF = """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""


def sample(i):
    gyro = [((i % 61) - 30) * SCALE, ((i % 37) - 18) * SCALE, ((i % 23) - 11) * SCALE]
    accel = [((i % 11) - 5) * SCALE, ((i % 13) - 6) * SCALE, (10042 + (i % 17)) * SCALE]
    return T0 + i * 5_000_000, gyro, accel


def write(path, compression):
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=4096, compression=compression)
        schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU_DEF)
        for i in range(N):
            t, g, a = sample(i)
            msg = {
                "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "imu4"},
                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                "orientation_covariance": [-1.0] + [0.0] * 8,
                "angular_velocity": {"x": g[0], "y": g[1], "z": g[2]},
                "angular_velocity_covariance": [0.0] * 9,
                "linear_acceleration": {"x": a[0], "y": a[1], "z": a[2]},
                "linear_acceleration_covariance": [0.0] * 9,
            }
            w.write_message("/imu0", schema, msg, log_time=t, publish_time=t, sequence=i)
        w.finish()


here = Path(__file__).resolve().parent
write(here / "imu_zstd.mcap", CompressionType.ZSTD)
write(here / "imu_lz4.mcap", CompressionType.LZ4)
