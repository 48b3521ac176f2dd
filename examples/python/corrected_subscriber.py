"""A client of mimu's corrected stream in Python, written from docs/pipeline.md's wire
section alone: iceoryx2's Python bindings (`pip install iceoryx2==0.10.0`) and ctypes.

    python3 corrected_subscriber.py INSTANCE [IOX2_ROOT]

IOX2_ROOT is the instance's private iceoryx2 directory, as `mimu info` prints it
("iceoryx2 root"); without it the script guesses mimu's default.

Start it after `mimu compensate --instance INSTANCE` (which creates the service) and
before the publisher; it prints how many samples arrived, the gaps in the sequence
numbers, and the first batch's header and first corrected sample (rad/s, m/s²).
Not part of the test suite (it needs the Python package)."""
import ctypes
import os
import sys
import time

import iceoryx2 as iox2

N = 1024


class CorrectedBatch(ctypes.Structure):
    _fields_ = [
        ("first_seq", ctypes.c_uint64),
        ("raw_publish_ns", ctypes.c_uint64),
        ("count", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("receive_ns", ctypes.c_uint64),
        ("done_ns", ctypes.c_uint64),
        ("compute_ns", ctypes.c_uint64),
        ("method", ctypes.c_uint32),
        ("timer_overhead_ns", ctypes.c_uint32),
        ("stream_id", ctypes.c_uint64),
        ("coeffs_id", ctypes.c_uint64),
        ("reserved", ctypes.c_uint64 * 7),
        ("sample_ns", ctypes.c_uint64 * N),
        ("gyro_rad_s", (ctypes.c_float * N) * 3),
        ("accel_m_s2", (ctypes.c_float * N) * 3),
        ("status", ctypes.c_uint8 * N),
    ]

    @staticmethod
    def type_name() -> str:
        return "mimu::CorrectedBatch/2"


def default_root() -> str:
    """mimu's default root directory for this user (docs/pipeline.md, "Who can open an
    instance"); MIMU_IPC_DIR overrides it."""
    if os.environ.get("MIMU_IPC_DIR"):
        return os.environ["MIMU_IPC_DIR"]
    if os.geteuid() == 0:
        return "/run/mimu"
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    return f"{runtime}/mimu" if runtime else f"/tmp/mimu-{os.geteuid()}"


def main() -> None:
    instance = sys.argv[1]
    assert ctypes.sizeof(CorrectedBatch) == 33920, ctypes.sizeof(CorrectedBatch)
    cfg = iox2.config.default()
    cfg.global_cfg.prefix = iox2.FileName.new(f"mimu_{instance}_")
    # The instance's private iceoryx2 root: what `mimu info` prints as "iceoryx2 root".
    root = sys.argv[2] if len(sys.argv) > 2 else default_root()
    cfg.global_cfg.root_path = iox2.Path.new(root)
    node = iox2.NodeBuilder.new().config(cfg).create(iox2.ServiceType.Ipc)
    service = (
        node.service_builder(iox2.ServiceName.new(f"mimu/{instance}/corrected"))
        .publish_subscribe(CorrectedBatch)
        .open()
    )
    sub = service.subscriber_builder().buffer_size(1024).create()
    received, expected, gaps, deadline = 0, None, 0, time.time() + 60
    first = None
    # Poll: a client may also wait on the event service of the same name.
    while time.time() < deadline:
        sample = sub.receive()
        if sample is None:
            time.sleep(0.0005)
            continue
        b = sample.payload().contents
        if b.flags & 1:  # end of stream
            break
        if expected is not None and b.first_seq != expected:
            gaps += 1
        expected = b.first_seq + b.count
        received += b.count
        if first is None:
            first = (b.first_seq, b.count, b.method, b.gyro_rad_s[2][0], b.accel_m_s2[2][0], b.status[0])
    print(f"received {received} samples, gaps {gaps}, first batch {first}")


if __name__ == "__main__":
    main()
