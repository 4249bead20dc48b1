//! The plant emulator and the EMS firmware as FMI co-simulation units (FMI 3.0 and 2.0),
//! so that other tools can run them, and `aea fmu export` that packs them.
//!
//! One shared library (`libaea_fmu.so`) exports the C symbols of both FMI versions and
//! serves both FMUs: the instantiation token (FMI 2.0: GUID) says which ([`vars::Fmu`]).
//! The variables come from one table ([`vars`]) that the model descriptions, the C
//! interface and `docs/fmi.md` share.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use aea_fmu::{description::FmiVersion, export, vars::Fmu};
//! let fmu = export::export(&export::ExportOptions {
//!     fmu: Fmu::Ems,
//!     fmi: FmiVersion::V2,
//!     scenario: "scenarios/paper.toml".into(),
//!     out_dir: "fmus".into(),
//!     library: export::find_library()?,
//! })?;
//! println!("{}", fmu.display());
//! # Ok(()) }
//! ```

pub mod abi;
pub mod description;
pub mod export;
pub mod fmi2;
pub mod fmi3;
pub mod model;
pub mod vars;
