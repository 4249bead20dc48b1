//! The host on the test FMU of `hil_tests/fmus/` (built here with gcc through
//! `hil_tests/fmu_build.py`): the load errors of a block, naming the file and the variable.

mod common;

use aea_fmi_host::{FmuLoadError, HOST};
use common::{block, build};
use plant_emulator::external::{ExternalHost, FmuBlock, ParamValue};

#[test]
fn load_errors_name_the_file_and_the_variable() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = build(dir.path(), 3, ", name='v3'");
    let err = |b: FmuBlock| {
        HOST.instantiate(&b, 0.0, &[0.0, 0.0])
            .err()
            .unwrap()
            .message
    };
    let mut b = block(fmu.clone(), vec![]);
    b.inputs[0].0 = "nope".into();
    assert_eq!(
        err(b),
        FmuLoadError::UnknownVariable {
            file: fmu.display().to_string(),
            variable: "nope".into(),
            section: "[fmu.inputs]"
        }
        .to_string()
    );
    let mut b = block(fmu.clone(), vec![]);
    b.outputs[0].0 = "steps".into();
    let e = err(b);
    assert!(
        e.ends_with("variable `steps` ([fmu.outputs]): expected type Float64, found Int32"),
        "{e}"
    );
    let b = block(fmu.clone(), vec![("p_nominal_w", ParamValue::Bool(true))]);
    let e = err(b);
    assert!(
        e.contains("variable `p_nominal_w` ([fmu.parameters]): expected type Boolean"),
        "{e}"
    );
    let b = block(dir.path().join("absent.fmu"), vec![]);
    assert!(err(b).contains("absent.fmu: cannot read the FMU"));
    let nocs = build(dir.path(), 2, ", name='me', cosim=False");
    assert!(err(block(nocs, vec![])).contains("expected a co-simulation FMU"));
}
