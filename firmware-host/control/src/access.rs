//! Who may drive the rig: the listening rules of the control surfaces.
//!
//! - A surface listens on loopback unless told otherwise.
//! - A non-loopback listening address needs the senders it accepts to be named
//!   ([`SenderRule::allow`], `--osc-allow ADDR`); starting without them is refused, with
//!   one line saying what to add.
//! - With senders named, a packet from anyone else is refused and counted — loopback
//!   included (name `127.0.0.1` to keep it); with none named, only loopback senders are
//!   accepted.

use std::net::{IpAddr, SocketAddr};

/// A listening address refused by the rules.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AccessError {
    /// A non-loopback address with no senders named.
    #[error(
        "{flag} {addr} listens beyond this machine: name the senders allowed to drive the rig \
         with {allow_flag} ADDR (or listen on 127.0.0.1)"
    )]
    NotLoopback {
        /// The flag that gave the address (`--osc`).
        flag: &'static str,
        /// The address.
        addr: SocketAddr,
        /// The flag that names senders (`--osc-allow`).
        allow_flag: &'static str,
    },
}

/// Which senders a listener accepts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SenderRule {
    allow: Vec<IpAddr>,
}

impl SenderRule {
    /// The rule for a listener on `addr` (given by `flag`) accepting exactly `allow`, or
    /// loopback senders when `allow` is empty; refused when `addr` is not loopback and
    /// `allow` is empty.
    pub fn new(
        flag: &'static str,
        allow_flag: &'static str,
        addr: SocketAddr,
        allow: &[IpAddr],
    ) -> Result<Self, AccessError> {
        if !addr.ip().is_loopback() && allow.is_empty() {
            return Err(AccessError::NotLoopback {
                flag,
                addr,
                allow_flag,
            });
        }
        Ok(Self {
            allow: allow.to_vec(),
        })
    }

    /// The senders named (empty: loopback only).
    pub fn allow(&self) -> &[IpAddr] {
        &self.allow
    }

    /// Whether a packet from `from` may drive the rig.
    pub fn accepts(&self, from: &SocketAddr) -> bool {
        let ip = canonical(from.ip());
        if self.allow.is_empty() {
            ip.is_loopback()
        } else {
            self.allow.iter().any(|a| canonical(*a) == ip)
        }
    }
}

/// IPv4-mapped IPv6 addresses as IPv4, so `::ffff:10.0.0.2` matches `10.0.0.2`.
fn canonical(ip: IpAddr) -> IpAddr {
    match ip {
        IpAddr::V6(v6) => v6.to_ipv4_mapped().map_or(IpAddr::V6(v6), IpAddr::V4),
        v4 => v4,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sa(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    #[test]
    fn a_non_loopback_listener_without_senders_is_refused_in_one_line() {
        let e = SenderRule::new("--osc", "--osc-allow", sa("0.0.0.0:9000"), &[]).unwrap_err();
        let msg = e.to_string();
        assert!(!msg.contains('\n'), "{msg}");
        assert!(
            msg.contains("--osc 0.0.0.0:9000") && msg.contains("--osc-allow"),
            "{msg}"
        );
        assert!(SenderRule::new("--osc", "--osc-allow", sa("127.0.0.1:9000"), &[]).is_ok());
        assert!(SenderRule::new("--osc", "--osc-allow", sa("[::1]:9000"), &[]).is_ok());
    }

    #[test]
    fn only_named_senders_are_accepted_once_any_are_named() {
        let allow = ["10.0.0.2".parse().unwrap()];
        let r = SenderRule::new("--osc", "--osc-allow", sa("0.0.0.0:9000"), &allow).unwrap();
        assert!(r.accepts(&sa("10.0.0.2:5555")));
        assert!(r.accepts(&sa("[::ffff:10.0.0.2]:5555")));
        assert!(!r.accepts(&sa("127.0.0.1:1")));
        assert!(!r.accepts(&sa("10.0.0.3:5555")));
        let local = SenderRule::new("--osc", "--osc-allow", sa("127.0.0.1:9000"), &[]).unwrap();
        assert!(local.accepts(&sa("127.0.0.1:1")));
        assert!(!local.accepts(&sa("10.0.0.2:1")));
    }
}
