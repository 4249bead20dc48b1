//! `aea run --view ADDR`: the live view ([`aea_view`]) served by threads of `aea run`
//! itself, beside the recorder: a telemetry subscriber of its own and a client of the bus.

use crate::HarnessError;
use plant_emulator::scenario::Scenario;

/// Checks `--view ADDR` before anything starts (bad input: exit 2).
pub fn check_address(view: Option<&str>) -> Result<(), HarnessError> {
    match view.map(|v| (v, v.parse::<std::net::SocketAddr>())) {
        Some((v, Err(e))) => Err(HarnessError::bad_input(format!(
            "--view {v}: expected HOST:PORT such as 127.0.0.1:8080 ({e})"
        ))),
        _ => Ok(()),
    }
}

/// Starts the view on `listen` for the rig `shm` on the bus `can_url`, and prints where
/// (`aea run: live view at http://ADDR/`); None without `--view`.
pub fn start(
    listen: Option<&str>,
    scen: &Scenario,
    shm: &str,
    can_url: &str,
) -> Result<Option<aea_view::LiveView>, HarnessError> {
    let Some(listen) = listen else {
        return Ok(None);
    };
    let v = aea_view::LiveView::start(&aea_view::ViewConfig {
        listen: listen.to_string(),
        shm: Some(shm.to_string()),
        can_url: Some(can_url.to_string()),
        threshold_kw: Some(scen.ems.threshold_kw),
        title: scen.name.clone(),
    })
    .map_err(|e| {
        if e.is_bad_input() {
            HarnessError::bad_input(format!("--view: {e}"))
        } else {
            HarnessError::failed(format!("--view: {e}"))
        }
    })?;
    println!("aea run: live view at http://{}/", v.addr());
    Ok(Some(v))
}
