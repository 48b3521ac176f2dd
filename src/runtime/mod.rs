//! The run time, in the order of its data: the batch kernels that apply the
//! coefficients ([`kernel`]), the shared-memory payloads ([`wire`]), the roles and
//! their orchestration ([`pipeline`]), the files and datagrams streams come from and
//! go to ([`io`]), the clients of a user's own processes ([`client`]) and, with the
//! cargo feature `bridge`, the streams across hosts (`bridge`).

#[cfg(feature = "bridge")]
pub mod bridge;
pub mod client;
pub mod io;
pub mod kernel;
pub mod pipeline;
pub mod wire;
