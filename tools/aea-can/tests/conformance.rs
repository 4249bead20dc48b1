//! The backend conformance suite against every backend.
//!
//! - `hub_socketcand`, `hub_via_url`: the socketcand client against an
//!   in-process hub (one hub per test, so tests can run in parallel).
//! - `socketcan_kernel`: SocketCAN on a kernel interface, run only when
//!   `AEA_CAN_SOCKETCAN=IFACE` is set (vcan0 up); tests share the interface,
//!   so run them with `--test-threads=1`. `scripts/vm/run-vm-tests.sh` does
//!   that inside a VM whose stock kernel has vcan.

use aea_can::SocketcandBackend;
use aea_can::hub::{Hub, HubConfig};

fn hub() -> Hub {
    Hub::start(HubConfig {
        listen: "127.0.0.1:0".parse().expect("addr"),
        ..HubConfig::default()
    })
    .expect("hub starts")
}

fn hub_factory() -> impl Fn() -> SocketcandBackend {
    let hub = hub();
    move || {
        let a = hub.local_addr();
        SocketcandBackend::connect(&a.ip().to_string(), a.port(), hub.channel()).expect("connect")
    }
}

fn hub_url_factory() -> impl Fn() -> Box<dyn aea_can::CanBackend> {
    let hub = hub();
    move || aea_can::open(&hub.url()).expect("open url")
}

aea_can::conformance_suite!(hub_socketcand, None, hub_factory());
aea_can::conformance_suite!(hub_via_url, None, hub_url_factory());

#[cfg(target_os = "linux")]
fn socketcan_iface() -> Result<String, String> {
    std::env::var("AEA_CAN_SOCKETCAN").map_err(|_| {
        "set AEA_CAN_SOCKETCAN=vcan0 with a kernel vcan0 up (scripts/vm/run-vm-tests.sh does this in a VM)".to_string()
    })
}

#[cfg(target_os = "linux")]
aea_can::conformance_suite!(socketcan_kernel, socketcan_iface().err(), || {
    let iface = socketcan_iface().unwrap_or_default();
    aea_can::SocketCanBackend::open(&iface).expect("open socketcan interface")
});
