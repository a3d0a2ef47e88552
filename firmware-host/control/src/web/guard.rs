//! Who may drive the rig from a browser: the token and the origin rules of the control
//! page.
//!
//! - A page listening beyond loopback needs a token (`--ui-token`); starting without one
//!   is refused in one line. With a token, the WebSocket (which carries every control)
//!   is only opened with it (`/ws?token=…`), compared in constant time.
//! - A browser on another origin cannot drive the rig: a WebSocket upgrade whose `Origin`
//!   is not this page's own (`http://` + the `Host` it was asked for) is refused, and no
//!   CORS header is ever sent. A request without `Origin` is not from a page (a script,
//!   the bench) and passes this rule (the token rule still applies).
//! - On loopback the `Host` must be a loopback name (`localhost`, `127.x.y.z`, `[::1]`):
//!   a page on a foreign domain that rebinds its name to 127.0.0.1 (DNS rebinding) has
//!   its own name as `Host` and `Origin`, and is refused.

use std::net::{IpAddr, SocketAddr};

/// A listening address refused by the rules.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UiAccessError {
    /// A non-loopback address without a token.
    #[error(
        "--ui {0} listens beyond this machine: give --ui-token TOKEN (then every control \
         needs it) or listen on 127.0.0.1"
    )]
    NotLoopback(SocketAddr),
    /// An empty token.
    #[error("--ui-token: the token must not be empty")]
    EmptyToken,
}

/// Why a WebSocket upgrade was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// No token, or the wrong one (HTTP 401).
    Token,
    /// A foreign `Origin`, or a `Host` that is not this machine on loopback (HTTP 403).
    Origin,
}

/// The rules of one page (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PageRule {
    token: Option<String>,
    loopback: bool,
}

impl PageRule {
    /// The rule for a page on `addr` with `token`: refused beyond loopback without one.
    pub fn new(addr: SocketAddr, token: Option<String>) -> Result<Self, UiAccessError> {
        if token.as_deref().is_some_and(str::is_empty) {
            return Err(UiAccessError::EmptyToken);
        }
        let loopback = addr.ip().is_loopback();
        if !loopback && token.is_none() {
            return Err(UiAccessError::NotLoopback(addr));
        }
        Ok(Self { token, loopback })
    }

    /// Whether a token is needed.
    pub fn needs_token(&self) -> bool {
        self.token.is_some()
    }

    /// Checks an upgrade request: its `Host` and `Origin` headers and the token it gave.
    pub fn check(
        &self,
        host: Option<&str>,
        origin: Option<&str>,
        token: Option<&str>,
    ) -> Result<(), Refusal> {
        if self.loopback && !host.is_some_and(is_loopback_host) {
            return Err(Refusal::Origin);
        }
        if let Some(origin) = origin {
            let same = host.is_some_and(|h| origin.eq_ignore_ascii_case(&format!("http://{h}")));
            if !same {
                return Err(Refusal::Origin);
            }
        }
        match &self.token {
            None => Ok(()),
            Some(want) => match token {
                Some(got) if constant_time_eq(want.as_bytes(), got.as_bytes()) => Ok(()),
                _ => Err(Refusal::Token),
            },
        }
    }
}

/// `localhost`, an IPv4 loopback or `[::1]`, with or without a port.
fn is_loopback_host(host: &str) -> bool {
    let name = if let Some(rest) = host.strip_prefix('[') {
        rest.split(']').next().unwrap_or("")
    } else {
        host.rsplit_once(':').map_or(host, |(h, _)| h)
    };
    name.eq_ignore_ascii_case("localhost")
        || name.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

/// Equal bytes, in time that depends only on the lengths.
fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sa(s: &str) -> SocketAddr {
        s.parse().unwrap()
    }

    #[test]
    fn beyond_loopback_a_token_is_needed_in_one_line() {
        let e = PageRule::new(sa("0.0.0.0:7380"), None).unwrap_err();
        let msg = e.to_string();
        assert!(!msg.contains('\n') && msg.contains("--ui-token"), "{msg}");
        assert!(PageRule::new(sa("0.0.0.0:7380"), Some("s3cret".into())).is_ok());
        assert!(PageRule::new(sa("127.0.0.1:7380"), None).is_ok());
        assert_eq!(
            PageRule::new(sa("127.0.0.1:7380"), Some(String::new())),
            Err(UiAccessError::EmptyToken)
        );
    }

    #[test]
    fn only_the_pages_own_origin_on_a_loopback_host_passes() {
        let r = PageRule::new(sa("127.0.0.1:7380"), None).unwrap();
        let host = Some("127.0.0.1:7380");
        assert_eq!(r.check(host, Some("http://127.0.0.1:7380"), None), Ok(()));
        assert_eq!(
            r.check(Some("localhost:7380"), Some("http://localhost:7380"), None),
            Ok(())
        );
        assert_eq!(r.check(Some("[::1]:7380"), None, None), Ok(()));
        assert_eq!(
            r.check(host, Some("http://evil.example"), None),
            Err(Refusal::Origin)
        );
        assert_eq!(r.check(host, Some("null"), None), Err(Refusal::Origin));
        // DNS rebinding: the attacker's own name as Host and Origin.
        assert_eq!(
            r.check(
                Some("evil.example:7380"),
                Some("http://evil.example:7380"),
                None
            ),
            Err(Refusal::Origin)
        );
        assert_eq!(r.check(None, None, None), Err(Refusal::Origin));
    }

    #[test]
    fn with_a_token_only_the_right_one_passes() {
        let r = PageRule::new(sa("0.0.0.0:7380"), Some("s3cret".into())).unwrap();
        let host = Some("10.0.0.5:7380");
        let origin = Some("http://10.0.0.5:7380");
        assert_eq!(r.check(host, origin, Some("s3cret")), Ok(()));
        assert_eq!(r.check(host, origin, Some("s3cre")), Err(Refusal::Token));
        assert_eq!(r.check(host, origin, None), Err(Refusal::Token));
        assert_eq!(
            r.check(host, Some("http://10.0.0.6:7380"), Some("s3cret")),
            Err(Refusal::Origin)
        );
    }
}
