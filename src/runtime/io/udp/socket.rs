//! The sockets: a receiver that decodes and accounts, a sender that numbers.

use super::datagram::{
    decode, encode, DatagramHeader, DatagramTrack, UdpSample, FLAG_END, MAX_SAMPLES,
};
use thiserror::Error;

/// Receives datagrams on a UDP socket and accounts for them. The first datagram's
/// source address (IP and port) becomes the stream's sender: datagrams from any other
/// address are refused unread and counted as foreign, so a stray or hostile sender can
/// neither end nor take over the stream.
pub struct UdpReceiver {
    socket: std::net::UdpSocket,
    buf: Vec<u8>,
    samples: Vec<UdpSample>,
    sender: Option<std::net::SocketAddr>,
    /// The datagram accounting.
    pub track: DatagramTrack,
}

/// A UDP socket could not be set up or read.
#[derive(Debug, Error)]
#[error("UDP {what} {addr}")]
pub struct UdpError {
    /// What was being done.
    pub what: &'static str,
    /// The address.
    pub addr: String,
    /// The OS error.
    #[source]
    pub source: std::io::Error,
}

impl UdpReceiver {
    /// Bind to `addr` (`ADDR:PORT`); a read waits at most `timeout` (so the caller can
    /// check for a stop request).
    pub fn bind(addr: &str, timeout: std::time::Duration) -> Result<Self, UdpError> {
        let err = |what| {
            move |source| UdpError {
                what,
                addr: addr.to_string(),
                source,
            }
        };
        let socket = std::net::UdpSocket::bind(addr).map_err(err("bind"))?;
        enlarge_receive_buffer(&socket);
        socket
            .set_read_timeout(Some(timeout))
            .map_err(err("set the read timeout of"))?;
        Ok(Self {
            socket,
            buf: vec![0; 65_536],
            samples: Vec::with_capacity(MAX_SAMPLES),
            sender: None,
            track: DatagramTrack::default(),
        })
    }

    /// The bound address (the port, when bound to port 0).
    pub fn local_addr(&self) -> std::io::Result<std::net::SocketAddr> {
        self.socket.local_addr()
    }

    /// The stream's sender: the source of the first datagram from which one decoded
    /// (none before).
    pub fn sender(&self) -> Option<std::net::SocketAddr> {
        self.sender
    }

    /// The next accepted datagram, or `None` after the timeout (foreign, malformed and
    /// late datagrams are counted and skipped).
    pub fn recv(&mut self) -> Result<Option<(DatagramHeader, &[UdpSample])>, UdpError> {
        loop {
            let (len, from) = match self.socket.recv_from(&mut self.buf) {
                Ok(got) => got,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(None)
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => return Ok(None),
                Err(source) => {
                    return Err(UdpError {
                        what: "receive on",
                        addr: self
                            .socket
                            .local_addr()
                            .map(|a| a.to_string())
                            .unwrap_or_default(),
                        source,
                    })
                }
            };
            if self.sender.is_some_and(|s| s != from) {
                self.track.foreign();
                continue;
            }
            match decode(&self.buf[..len], &mut self.samples) {
                Ok(h) => {
                    // The sender is the first source of a well-formed datagram: a
                    // malformed one does not take the stream.
                    self.sender.get_or_insert(from);
                    if self.track.accept(&h) {
                        return Ok(Some((h, &self.samples)));
                    }
                }
                Err(_) => self.track.malformed(),
            }
        }
    }
}

/// Bytes of datagrams the kernel may queue for a receiver that is off its core: the
/// default (~208 KiB, about 4 ms at 10⁶ samples/s) is shorter than the stalls of a
/// busy machine. The kernel caps it at `net.core.rmem_max` unless the process may
/// force it (root).
pub const RECEIVE_BUFFER_BYTES: usize = 16 << 20;

/// Ask for [`RECEIVE_BUFFER_BYTES`] (forced where permitted); the default stays if
/// both are refused.
fn enlarge_receive_buffer(socket: &std::net::UdpSocket) {
    use std::os::fd::AsRawFd;
    let size = RECEIVE_BUFFER_BYTES as libc::c_int;
    for option in [libc::SO_RCVBUFFORCE, libc::SO_RCVBUF] {
        // SAFETY: setsockopt on our own socket with a valid int and its size.
        let done = unsafe {
            libc::setsockopt(
                socket.as_raw_fd(),
                libc::SOL_SOCKET,
                option,
                &size as *const libc::c_int as *const libc::c_void,
                std::mem::size_of::<libc::c_int>() as libc::socklen_t,
            )
        } == 0;
        if done {
            return;
        }
    }
}

/// Sends a stream of samples as datagrams, numbering datagrams and samples.
pub struct UdpSender {
    socket: std::net::UdpSocket,
    buf: Vec<u8>,
    datagram_seq: u64,
    next_sample: u64,
    /// Datagrams sent.
    pub sent: u64,
    /// Datagrams left out on purpose (`skip`), to test loss accounting.
    pub skipped: u64,
}

impl UdpSender {
    /// A sender to `to` (`ADDR:PORT`) from an ephemeral local port.
    pub fn connect(to: &str) -> Result<Self, UdpError> {
        let err = |what| {
            move |source| UdpError {
                what,
                addr: to.to_string(),
                source,
            }
        };
        let any = if to.starts_with('[') {
            "[::]:0"
        } else {
            "0.0.0.0:0"
        };
        let socket = std::net::UdpSocket::bind(any).map_err(err("bind a sender for"))?;
        socket.connect(to).map_err(err("connect to"))?;
        Ok(Self {
            socket,
            buf: Vec::with_capacity(65_536),
            datagram_seq: 0,
            next_sample: 0,
            sent: 0,
            skipped: 0,
        })
    }

    /// Send `samples` as one datagram (at most [`MAX_SAMPLES`]); with `skip`, number it
    /// but do not send it (a datagram lost on the way).
    pub fn send(&mut self, samples: &[UdpSample], skip: bool) -> Result<(), UdpError> {
        let h = DatagramHeader {
            flags: 0,
            count: samples.len(),
            datagram_seq: self.datagram_seq,
            first_sample: self.next_sample,
        };
        self.datagram_seq += 1;
        self.next_sample += samples.len() as u64;
        if skip {
            self.skipped += 1;
            return Ok(());
        }
        encode(&h, samples, &mut self.buf);
        self.transmit()
    }

    /// Send the end-of-stream datagram (no samples).
    pub fn finish(&mut self) -> Result<(), UdpError> {
        let h = DatagramHeader {
            flags: FLAG_END,
            count: 0,
            datagram_seq: self.datagram_seq,
            first_sample: self.next_sample,
        };
        self.datagram_seq += 1;
        encode(&h, &[], &mut self.buf);
        self.transmit()
    }

    fn transmit(&mut self) -> Result<(), UdpError> {
        self.socket.send(&self.buf).map_err(|source| UdpError {
            what: "send to",
            addr: self
                .socket
                .peer_addr()
                .map(|a| a.to_string())
                .unwrap_or_default(),
            source,
        })?;
        self.sent += 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::udp::UdpSample;
    use std::time::Duration;

    #[test]
    fn a_sender_and_a_receiver_on_loopback_count_exactly_the_skipped_datagrams() {
        let mut rx = UdpReceiver::bind("127.0.0.1:0", Duration::from_millis(200)).unwrap();
        let to = rx.local_addr().unwrap().to_string();
        let mut tx = UdpSender::connect(&to).unwrap();
        let batch: Vec<UdpSample> = (0..10)
            .map(|i| UdpSample {
                t_ns: i,
                ..Default::default()
            })
            .collect();
        for d in 0..50u64 {
            tx.send(&batch, d % 7 == 3).unwrap();
        }
        tx.finish().unwrap();
        let mut firsts = Vec::new();
        let mut ended = false;
        while let Some((h, samples)) = rx.recv().unwrap() {
            assert_eq!(samples.len(), h.count);
            if h.is_end() {
                ended = true;
                break;
            }
            firsts.push(h.first_sample);
        }
        assert!(ended);
        // Datagrams 3, 10, 17, 24, 31, 38, 45 were skipped: 7 lost in 7 gaps.
        assert_eq!(tx.skipped, 7);
        assert_eq!(rx.track.counts.lost, 7);
        assert_eq!(rx.track.counts.gaps, 7);
        assert_eq!(rx.track.counts.received, 44);
        assert!(firsts.iter().all(|f| f % 10 == 0 && (f / 10) % 7 != 3));
    }

    #[test]
    fn the_first_well_formed_datagrams_source_is_the_sender_and_others_are_foreign() {
        let mut rx = UdpReceiver::bind("127.0.0.1:0", Duration::from_millis(200)).unwrap();
        let to = rx.local_addr().unwrap().to_string();
        let intruder = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut tx = UdpSender::connect(&to).unwrap();
        let mut end = Vec::new();
        let h = DatagramHeader {
            flags: FLAG_END,
            count: 0,
            datagram_seq: 1,
            first_sample: 1,
        };
        encode(&h, &[], &mut end);
        // A malformed datagram first does not take the stream.
        intruder.send_to(b"junk", &to).unwrap();
        tx.send(&[UdpSample::default()], false).unwrap();
        intruder.send_to(&end, &to).unwrap();
        tx.send(&[UdpSample::default()], false).unwrap();
        let (h, _) = rx.recv().unwrap().expect("the sender's first datagram");
        assert_eq!((h.datagram_seq, h.is_end()), (0, false));
        let (h, _) = rx.recv().unwrap().expect("the sender's second datagram");
        assert_eq!((h.datagram_seq, h.is_end()), (1, false));
        let c = rx.track.counts;
        assert_eq!((c.malformed, c.foreign, c.received), (1, 1, 2));
        // The sender socket is bound to 0.0.0.0: its port names it.
        let port = tx.socket.local_addr().unwrap().port();
        assert_eq!(rx.sender().map(|a| a.port()), Some(port));
    }
}
