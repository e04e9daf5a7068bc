//! The robot kinds this server knows: one line each. A kind is its own
//! crate's (its name, options, checks, how it opens and is lent); the rest
//! of the server knows kinds only through this registry.

use silc_robot::Registry;

/// Every kind, Franka arms driven by `franka` where their own options do
/// not say otherwise.
pub fn registry(franka: silc_franka::FrankaOptions) -> Registry {
    Registry::new()
        .with(silc_sim::SIM_KIND)
        .with(silc_sim::ARM_KIND)
        .with(silc_robot::BridgeKind)
        .with(silc_franka::FrankaKind::new(franka))
}
