//! `aea busload [DBC]`: worst-case bus load of a DBC's periodic traffic.
//!
//! Every periodic message (`GenMsgCycleTime` > 0) is counted at its worst-case length
//! (bit stuffing per Davis et al. 2007, see `can_dbc::timing`); event-driven messages
//! are listed but carry no period, so they are not in the periodic total.

use crate::error::CliError;
use can_dbc::timing::frame_bits_worst_case;
use std::path::PathBuf;

/// Arguments of `aea busload`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The DBC file.
    #[arg(default_value = "can_dbc/aea.dbc")]
    pub dbc: PathBuf,
    /// Bus bit rate in bit/s.
    #[arg(long, default_value_t = 500_000)]
    pub bitrate: u32,
    /// Exit with status 1 when the periodic load exceeds this percentage.
    #[arg(long, value_name = "PCT")]
    pub max_load: Option<f64>,
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub id: u32,
    pub extended: bool,
    pub name: String,
    pub dlc: u8,
    pub period_ms: Option<u32>,
    pub bits: u32,
    pub load_pct: f64,
}

/// The parser's (multi-line, pest) message as one line: `:LINE:COL: not a valid DBC
/// file: expected ...`.
fn dbc_error_line(text: &str) -> String {
    let loc = text
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("--> "))
        .map(|l| format!(":{}", l.trim()));
    let what = text
        .lines()
        .find_map(|l| l.trim_start().strip_prefix("= "))
        .unwrap_or(text)
        .trim();
    format!(
        "{}: not a valid DBC file: {}",
        loc.unwrap_or_default(),
        what.replace('\n', "; ")
    )
}

/// Reads and analyses a DBC file. Errors are bad input (exit 2).
pub fn analyse(path: &std::path::Path, bitrate: u32) -> Result<Vec<Row>, CliError> {
    use dbc_parser::{AttributeValue, Dbc, MessageId};
    let text = std::fs::read(path).map_err(|e| {
        CliError::bad_input(format!("{}: cannot read the DBC file: {e}", path.display()))
    })?;
    let text = String::from_utf8_lossy(&text);
    let dbc = Dbc::try_from(text.as_ref()).map_err(|e| {
        CliError::bad_input(format!(
            "{}{}",
            path.display(),
            dbc_error_line(&e.to_string())
        ))
    })?;
    let mut rows = Vec::new();
    for m in &dbc.messages {
        let (id, extended) = match m.id {
            MessageId::Standard(v) => (u32::from(v), false),
            MessageId::Extended(v) => (v, true),
        };
        if m.size > 8 {
            return Err(CliError::bad_input(format!(
                "{}: message {} ({id:#x}): DLC {} where classic CAN allows at most 8",
                path.display(),
                m.name,
                m.size
            )));
        }
        let period_ms = match dbc.message_attribute(m.id, "GenMsgCycleTime") {
            Some(AttributeValue::Uint(v)) if *v > 0 => Some(*v as u32),
            Some(AttributeValue::Int(v)) if *v > 0 => Some(*v as u32),
            Some(AttributeValue::Double(v)) if *v > 0.0 => Some(*v as u32),
            _ => None,
        };
        let dlc = m.size as u8;
        let bits = frame_bits_worst_case(extended, dlc);
        let load_pct = match period_ms {
            Some(p) => 100.0 * f64::from(bits) * (1000.0 / f64::from(p)) / f64::from(bitrate),
            None => 0.0,
        };
        rows.push(Row {
            id,
            extended,
            name: m.name.clone(),
            dlc,
            period_ms,
            bits,
            load_pct,
        });
    }
    rows.sort_by_key(|r| r.id);
    Ok(rows)
}

/// Runs the subcommand.
pub fn run(args: &Args) -> Result<(), CliError> {
    if args.bitrate == 0 {
        return Err(CliError::bad_input(
            "--bitrate: expected a bit rate above 0 bit/s",
        ));
    }
    let rows = analyse(&args.dbc, args.bitrate)?;
    println!(
        "{:>10}  {:<22} {:>3} {:>10} {:>9} {:>8}",
        "ID", "message", "DLC", "period_ms", "bits_max", "load_%"
    );
    let mut total = 0.0;
    for r in &rows {
        let id = if r.extended {
            format!("{:08X}x", r.id)
        } else {
            format!("0x{:03X}", r.id)
        };
        let period = r
            .period_ms
            .map_or_else(|| "event".to_string(), |p| p.to_string());
        println!(
            "{id:>10}  {:<22} {:>3} {period:>10} {:>9} {:>8.2}",
            r.name, r.dlc, r.bits, r.load_pct
        );
        total += r.load_pct;
    }
    let events = rows.iter().filter(|r| r.period_ms.is_none()).count();
    println!(
        "total periodic load: {total:.2} % of {} bit/s ({} messages, {} periodic, {events} event-driven not counted)",
        args.bitrate,
        rows.len(),
        rows.len() - events
    );
    if let Some(max) = args.max_load
        && total > max
    {
        return Err(CliError::Failed(anyhow::anyhow!(
            "periodic bus load {total:.2} % exceeds --max-load {max} %"
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped() -> PathBuf {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../can_dbc/aea.dbc")
    }

    #[test]
    fn shipped_dbc_is_at_most_half_the_bus() {
        let rows = analyse(&shipped(), 500_000).unwrap();
        let total: f64 = rows.iter().map(|r| r.load_pct).sum();
        assert!(total > 10.0 && total <= 50.0, "load {total}");
        // Cross-check one row by hand: EPGS_Status, 8 bytes every 10 ms:
        // 135 bits * 100 /s = 13500 bit/s = 2.7 % of 500 kbit/s.
        let epgs = rows.iter().find(|r| r.name == "EPGS_Status").unwrap();
        assert_eq!(epgs.bits, 135);
        assert!((epgs.load_pct - 2.7).abs() < 1e-9);
        assert!(rows.iter().any(|r| r.period_ms.is_none()));
    }

    #[test]
    fn bad_files_are_bad_input() {
        let dir = std::env::temp_dir().join(format!("aea-busload-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.dbc");
        std::fs::write(&bad, "this is not a dbc").unwrap();
        assert!(matches!(analyse(&bad, 500_000), Err(CliError::BadInput(_))));
        assert!(matches!(
            analyse(&dir.join("missing.dbc"), 500_000),
            Err(CliError::BadInput(_))
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
