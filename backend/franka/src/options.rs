//! How a Franka arm is driven, and where it is.

use silc_robot::RobotError;

use crate::law::Gains;
use crate::placement::Placement;

/// The FCI's port when the address gives none.
pub const DEFAULT_PORT: u16 = 1337;

/// How the arm is driven.
#[derive(Debug, Clone, PartialEq)]
pub struct FrankaOptions {
    /// The path frame in the arm's base frame; `None`: each path centred
    /// in front of the arm ([`Placement::centred`]).
    pub placement: Option<Placement>,
    /// Forces within this of zero count as none, both for the arm's
    /// admittance and for the force it reports (N): the arm's estimate is
    /// noisy (tenths of a newton) and drifts. The bias at the start is
    /// taken off before (the arm rests at the start pose while it is read).
    pub force_deadband_n: f64,
    /// Check the real-time kernel (SCHED_FIFO) as libfranka does; off, the
    /// loop runs under the normal scheduler (simulators, a first look).
    pub realtime: bool,
    /// The inner loop's gains.
    pub gains: Gains,
    /// The joint motion to the start pose moves no joint faster (rad/s).
    pub approach_rad_s: f64,
    /// The arm's own collision reflexes: contact above the lower
    /// thresholds is flagged, above the upper ones the arm stops
    /// (`cartesian_reflex`, `joint_reflex`). Forces (N) and torques (N·m)
    /// at the stiffness frame, torques (N·m) per joint.
    pub reflex_force_n: [f64; 6],
    pub contact_force_n: [f64; 6],
    pub reflex_torque_nm: [f64; 7],
    pub contact_torque_nm: [f64; 7],
}

impl Default for FrankaOptions {
    fn default() -> Self {
        Self {
            placement: None,
            force_deadband_n: 0.3,
            realtime: false,
            gains: Gains::default(),
            approach_rad_s: 0.5,
            // Above silc's collaborative 40 N along the normals: a push
            // silc sees is stopped by silc first, with its own reason; the
            // arm's reflex takes whatever it does not see.
            reflex_force_n: [50.0, 50.0, 50.0, 20.0, 20.0, 20.0],
            contact_force_n: [25.0, 25.0, 25.0, 10.0, 10.0, 10.0],
            reflex_torque_nm: [60.0, 60.0, 55.0, 55.0, 12.0, 12.0, 12.0],
            contact_torque_nm: [25.0, 25.0, 23.0, 23.0, 8.0, 8.0, 8.0],
        }
    }
}

impl FrankaOptions {
    /// # Errors
    /// The first field out of range, named.
    pub fn validate(&self) -> Result<(), RobotError> {
        if let Some(p) = &self.placement {
            p.validate().map_err(|(f, m)| RobotError::invalid(f, m))?;
        }
        if !(self.force_deadband_n.is_finite() && (0.0..=20.0).contains(&self.force_deadband_n)) {
            return Err(RobotError::invalid(
                "force_deadband_n",
                "must be between 0 and 20 N",
            ));
        }
        if !(self.approach_rad_s.is_finite()
            && self.approach_rad_s > 0.0
            && self.approach_rad_s <= 1.5)
        {
            return Err(RobotError::invalid(
                "approach_rad_s",
                "must be > 0 and at most 1.5 rad/s",
            ));
        }
        Ok(())
    }
}

/// Parses `HOST[:PORT]` into the address franka-rs connects to: HOST an
/// IPv4 address, a bracketed IPv6 address or a host name (RFC 1123 labels).
///
/// # Errors
/// A scheme or path, a host that is neither, a port that is not 1–65535.
pub fn parse_address(text: &str) -> Result<String, String> {
    if let Some((scheme, _)) = text.split_once("://") {
        return Err(format!(
            "{text:?} is a URL: give the arm's HOST[:PORT] alone, without {scheme}://"
        ));
    }
    // A bare IPv6 address (more than one colon, no brackets) has no port.
    if text.matches(':').count() > 1 && !text.starts_with('[') {
        let ip = text
            .parse::<std::net::Ipv6Addr>()
            .map_err(|_| format!("{text:?} is not HOST[:PORT] ([IPv6]:PORT for IPv6)"))?;
        one_host(std::net::IpAddr::V6(ip)).map_err(|why| format!("{text:?}: {why}"))?;
        return Ok(format!("[{ip}]:{DEFAULT_PORT}"));
    }
    let (host, port) = match text.rsplit_once(':') {
        Some((h, p)) if !h.contains(':') || h.starts_with('[') => {
            let port: u16 = p
                .parse()
                .ok()
                .filter(|p| *p > 0)
                .ok_or_else(|| format!("{p:?} is not a port (1-65535)"))?;
            (h, port)
        }
        _ => (text, DEFAULT_PORT),
    };
    if let Some(inner) = host.strip_prefix('[') {
        let ip = inner
            .strip_suffix(']')
            .and_then(|ip| ip.parse::<std::net::Ipv6Addr>().ok())
            .ok_or_else(|| format!("{host:?} is not an IPv6 address in brackets"))?;
        one_host(std::net::IpAddr::V6(ip)).map_err(|why| format!("{text:?}: {why}"))?;
        return Ok(format!("[{ip}]:{port}"));
    }
    check_host(host).map_err(|why| format!("{text:?} is not HOST[:PORT]: {why}"))?;
    Ok(format!("{host}:{port}"))
}

/// An address one arm can have: not "any" (`0.0.0.0`, `::`, which reach
/// whatever listens on this machine), not a broadcast or multicast group.
fn one_host(ip: std::net::IpAddr) -> Result<(), String> {
    let v4_broadcast = matches!(ip, std::net::IpAddr::V4(v4) if v4.is_broadcast());
    if ip.is_unspecified() {
        Err(format!(
            "{ip} is any address, not an arm's: give the arm's own"
        ))
    } else if ip.is_multicast() || v4_broadcast {
        Err(format!("{ip} is a group of hosts, not an arm"))
    } else {
        Ok(())
    }
}

/// An IPv4 address or a host name: dot-separated labels of 1–63 letters,
/// digits and hyphens, no hyphen at either end, 253 characters at most,
/// the last label not all digits (that is a malformed IPv4 address).
fn check_host(host: &str) -> Result<(), String> {
    if let Ok(ip) = host.parse::<std::net::Ipv4Addr>() {
        return one_host(std::net::IpAddr::V4(ip));
    }
    if host.is_empty() {
        return Err("the host is empty".into());
    }
    if host.len() > 253 {
        return Err(format!(
            "the host has {} characters, at most 253",
            host.len()
        ));
    }
    let host = host.strip_suffix('.').unwrap_or(host);
    for label in host.split('.') {
        let plain = label.chars().all(|c| c.is_ascii_alphanumeric() || c == '-');
        if label.is_empty() || label.len() > 63 || !plain {
            return Err(format!(
                "{label:?} is not a host name's label (1-63 letters, digits or '-')"
            ));
        }
        if label.starts_with('-') || label.ends_with('-') {
            return Err(format!("the label {label:?} begins or ends with '-'"));
        }
    }
    if host
        .rsplit('.')
        .next()
        .is_some_and(|last| last.chars().all(|c| c.is_ascii_digit()))
    {
        return Err(format!(
            "{host:?} is not an IPv4 address (four numbers 0-255)"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_take_a_default_port() {
        assert_eq!(parse_address("172.16.0.2").unwrap(), "172.16.0.2:1337");
        assert_eq!(parse_address("localhost:17411").unwrap(), "localhost:17411");
        assert!(parse_address("").is_err());
        assert!(parse_address("host:0").is_err());
        assert!(parse_address("host:99999").is_err());
        assert!(parse_address("a b:1").is_err());
        assert_eq!(parse_address("::1").unwrap(), "[::1]:1337");
        assert_eq!(parse_address("[::1]:7").unwrap(), "[::1]:7");
        assert!(parse_address("::zz").is_err());
    }

    #[test]
    fn a_host_is_an_ip_address_or_a_host_name() {
        assert_eq!(
            parse_address("fr3.lab.local").unwrap(),
            "fr3.lab.local:1337"
        );
        assert_eq!(parse_address("fr3-arm:1338").unwrap(), "fr3-arm:1338");
        for (bad, why) in [
            ("http://172.16.0.2", "without http://"),
            ("256.1.1.1", "not an IPv4 address"),
            ("172.16.0", "not an IPv4 address"),
            ("-host", "begins or ends with '-'"),
            ("a..b", "label"),
            ("h_st", "label"),
            ("[fe80::1", "IPv6"),
            ("[::1]x:5", "IPv6"),
            ("0.0.0.0:1337", "any address"),
            ("[::]:1337", "any address"),
            ("::", "any address"),
            ("255.255.255.255", "group"),
            ("224.0.0.1", "group"),
        ] {
            let e = parse_address(bad).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
        let long = format!("{}.com", "a".repeat(64));
        assert!(parse_address(&long).unwrap_err().contains("label"));
        let longer = ["a"; 130].join(".");
        assert!(parse_address(&longer).unwrap_err().contains("at most 253"));
    }

    #[test]
    fn options_name_the_field_they_refuse() {
        let bad = FrankaOptions {
            force_deadband_n: -1.0,
            ..FrankaOptions::default()
        };
        assert!(
            matches!(bad.validate(), Err(RobotError::Invalid { field, .. }) if field == "force_deadband_n")
        );
        let far = FrankaOptions {
            placement: Some(Placement {
                translation_m: [0.0, 0.0, f64::INFINITY],
                rotation_rpy_rad: [0.0; 3],
            }),
            ..FrankaOptions::default()
        };
        assert!(
            matches!(far.validate(), Err(RobotError::Invalid { field, .. }) if field == "placement.translation_m[2]")
        );
    }
}
