//! Why an FMU could not be loaded: one line naming the file and, where one is at
//! fault, the variable.

/// Why loading (checking, instantiating) an FMU failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmuLoadError {
    /// The `.fmu` file does not exist or cannot be read.
    #[error("{file}: cannot read the FMU: {cause}")]
    Missing {
        /// The FMU file.
        file: String,
        /// The OS's reason.
        cause: String,
    },
    /// Not a zip archive, or an entry could not be unpacked.
    #[error("{file}: not an FMU archive: {cause}")]
    Archive {
        /// The FMU file.
        file: String,
        /// The unpacker's reason.
        cause: String,
    },
    /// `modelDescription.xml` is missing or not what FMI 2.0 / 3.0 says.
    #[error("{file}: modelDescription.xml: {cause}")]
    ModelDescription {
        /// The FMU file.
        file: String,
        /// What is wrong.
        cause: String,
    },
    /// The FMU has no co-simulation interface.
    #[error("{file}: no <CoSimulation> in modelDescription.xml: expected a co-simulation FMU")]
    NoCoSimulation {
        /// The FMU file.
        file: String,
    },
    /// No binary for this platform.
    #[error("{file}: no binary for this platform: expected {expected} in the archive")]
    Platform {
        /// The FMU file.
        file: String,
        /// The path the binary should have.
        expected: String,
    },
    /// A variable of the scenario block is not in the model description.
    #[error("{file}: variable `{variable}` ({section}): not in modelDescription.xml")]
    UnknownVariable {
        /// The FMU file.
        file: String,
        /// The variable name.
        variable: String,
        /// The scenario section naming it (`[fmu.inputs]`, ...).
        section: &'static str,
    },
    /// A variable has the wrong causality for its section.
    #[error(
        "{file}: variable `{variable}` ({section}): expected causality {expected}, found {found}"
    )]
    Causality {
        /// The FMU file.
        file: String,
        /// The variable name.
        variable: String,
        /// The scenario section naming it.
        section: &'static str,
        /// The causality the section needs.
        expected: &'static str,
        /// The model description's.
        found: String,
    },
    /// A variable has the wrong type for its section (or its scenario value).
    #[error("{file}: variable `{variable}` ({section}): expected type {expected}, found {found}")]
    Type {
        /// The FMU file.
        file: String,
        /// The variable name.
        variable: String,
        /// The scenario section naming it.
        section: &'static str,
        /// The type(s) accepted.
        expected: String,
        /// The model description's.
        found: String,
    },
    /// The shared library could not be loaded or lacks an FMI function.
    #[error("{file}: {binary}: {cause}")]
    Library {
        /// The FMU file.
        file: String,
        /// The binary inside the archive.
        binary: String,
        /// The loader's reason.
        cause: String,
    },
    /// The FMU refused to instantiate, take a parameter or initialise.
    #[error("{file}: {call} failed{variable}: {message}")]
    Init {
        /// The FMU file.
        file: String,
        /// The FMI function.
        call: &'static str,
        /// ` for variable `x`` when a variable was at fault, else empty.
        variable: String,
        /// The FMU's logged message (or its status).
        message: String,
    },
}
