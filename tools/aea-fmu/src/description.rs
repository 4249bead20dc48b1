//! `modelDescription.xml` (FMI 3.0 and 2.0) and the Markdown tables of `docs/fmi.md`,
//! both from the variable tables of [`crate::vars`]. The XML is written with `format!`:
//! it is a flat list of elements whose text comes from this crate, with the five XML
//! escapes applied to every attribute.

use crate::vars::{Causality, Fmu, Kind, Var, variables};

/// FMI version of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 3.0.
    V3,
    /// FMI 2.0.
    V2,
}

impl FmiVersion {
    /// The platform folder of the binary under `binaries/`.
    pub fn platform_dir(self) -> &'static str {
        match self {
            FmiVersion::V3 => "x86_64-linux",
            FmiVersion::V2 => "linux64",
        }
    }
}

/// What a description needs beyond the variable table.
#[derive(Debug, Clone)]
pub struct DescriptionInput {
    /// Which FMU.
    pub fmu: Fmu,
    /// FMI version.
    pub fmi: FmiVersion,
    /// Start value of each parameter (the scenario's).
    pub params: Vec<f64>,
    /// `DefaultExperiment` stop time, s (the scenario's end).
    pub stop_time_s: f64,
    /// Scenario name (in the description).
    pub scenario: String,
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// Base-unit exponents and factor of each unit the FMUs use (FMI `BaseUnit`).
fn base_unit(u: &str) -> &'static str {
    match u {
        "s" => r#"s="1""#,
        "A" => r#"A="1""#,
        "V" => r#"kg="1" m="2" s="-3" A="-1""#,
        "kW" => r#"kg="1" m="2" s="-3" factor="1000""#,
        "kg/s" => r#"kg="1" s="-1""#,
        "degC" => r#"K="1" offset="273.15""#,
        "mbar" => r#"kg="1" m="-1" s="-2" factor="100""#,
        "mm" => r#"m="1" factor="0.001""#,
        "g/m3" => r#"kg="1" m="-3" factor="0.001""#,
        "um" => r#"m="1" factor="1e-06""#,
        "deg" => r#"rad="1" factor="0.017453292519943295""#,
        "m" => r#"m="1""#,
        "m/s" => r#"m="1" s="-1""#,
        "K" => r#"K="1""#,
        "rpm" => r#"rad="1" s="-1" factor="0.10471975511965977""#,
        "Hz" => r#"s="-1""#,
        _ => "",
    }
}

fn start_text(kind: Kind, x: f64) -> String {
    match kind {
        Kind::Float64 => format!("{x:?}"),
        Kind::Int32 => format!("{}", x as i32),
        Kind::Boolean => (if x != 0.0 { "true" } else { "false" }).to_string(),
    }
}

fn causality(c: Causality) -> &'static str {
    match c {
        Causality::Independent => "independent",
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability(v: &Var) -> &'static str {
    match (v.causality, v.kind) {
        (Causality::Parameter, _) => "fixed",
        (_, Kind::Float64) => "continuous",
        _ => "discrete",
    }
}

/// The variables of a description, with the parameters' start values filled in
/// (`time` only in FMI 3.0).
pub fn described_variables(input: &DescriptionInput) -> Vec<Var> {
    variables(input.fmu)
        .into_iter()
        .filter(|v| input.fmi == FmiVersion::V3 || v.causality != Causality::Independent)
        .map(|mut v| {
            if let crate::vars::Field::Param(k) = v.field {
                v.start = input.params.get(k).copied();
            }
            v
        })
        .collect()
}

fn description_text(fmu: Fmu, scenario: &str) -> String {
    match fmu {
        Fmu::Plant => format!(
            "aea-hil plant emulator (scenario {scenario}): EMS commands in, measurements out; fixed 1 ms frames"
        ),
        Fmu::Ems => format!(
            "aea-hil EMS firmware behind its CAN interfaces (scenario {scenario}): measurements in, commands out; fixed 1 ms frames"
        ),
    }
}

fn units_xml(vars: &[Var]) -> String {
    let mut units: Vec<&str> = vars
        .iter()
        .map(|v| v.unit)
        .filter(|u| !u.is_empty())
        .collect();
    units.sort_unstable();
    units.dedup();
    let mut s = String::from("  <UnitDefinitions>\n");
    for u in units {
        s += &format!(
            "    <Unit name=\"{}\"><BaseUnit {}/></Unit>\n",
            esc(u),
            base_unit(u)
        );
    }
    s + "  </UnitDefinitions>\n"
}

/// `modelDescription.xml` of an FMU.
pub fn model_description(input: &DescriptionInput) -> String {
    let vars = described_variables(input);
    let id = input.fmu.model_identifier();
    let desc = esc(&description_text(input.fmu, &input.scenario));
    let tool = format!("aea-hil aea fmu export {}", env!("CARGO_PKG_VERSION"));
    let mut s = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let outputs: Vec<(usize, &Var)> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .collect();
    let experiment = format!(
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{:?}\" stepSize=\"0.001\"/>\n",
        input.stop_time_s
    );
    match input.fmi {
        FmiVersion::V3 => {
            s += &format!(
                "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{id}\" description=\"{desc}\" instantiationToken=\"{}\" generationTool=\"{}\" variableNamingConvention=\"flat\">\n",
                input.fmu.token(),
                esc(&tool)
            );
            s += &format!(
                "  <CoSimulation modelIdentifier=\"{id}\" canHandleVariableCommunicationStepSize=\"true\" fixedInternalStepSize=\"0.001\" canGetAndSetFMUState=\"false\" canSerializeFMUState=\"false\" providesDirectionalDerivatives=\"false\" providesAdjointDerivatives=\"false\" hasEventMode=\"false\" providesIntermediateUpdate=\"false\" canReturnEarlyAfterIntermediateUpdate=\"false\" needsExecutionTool=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\"/>\n"
            );
            s += &units_xml(&vars);
            s += &experiment;
            s += "  <ModelVariables>\n";
            for v in &vars {
                let ty = match v.kind {
                    Kind::Float64 => "Float64",
                    Kind::Int32 => "Int32",
                    Kind::Boolean => "Boolean",
                };
                s += &format!(
                    "    <{ty} name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\"",
                    esc(&v.name),
                    v.vr,
                    esc(&v.description),
                    causality(v.causality)
                );
                s += &format!(" variability=\"{}\"", variability(v));
                if v.causality == Causality::Output {
                    s += " initial=\"calculated\"";
                }
                if !v.unit.is_empty() && v.kind == Kind::Float64 {
                    s += &format!(" unit=\"{}\"", esc(v.unit));
                }
                if let Some(x) = v.start
                    && v.causality != Causality::Output
                    && v.causality != Causality::Independent
                {
                    s += &format!(" start=\"{}\"", start_text(v.kind, x));
                }
                s += "/>\n";
            }
            s += "  </ModelVariables>\n  <ModelStructure>\n";
            for (_, v) in &outputs {
                s += &format!(
                    "    <Output valueReference=\"{}\" dependencies=\"\"/>\n",
                    v.vr
                );
            }
            for (_, v) in &outputs {
                s += &format!("    <InitialUnknown valueReference=\"{}\"/>\n", v.vr);
            }
            s += "  </ModelStructure>\n</fmiModelDescription>\n";
        }
        FmiVersion::V2 => {
            s += &format!(
                "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"{id}\" description=\"{desc}\" guid=\"{}\" generationTool=\"{}\" variableNamingConvention=\"flat\" numberOfEventIndicators=\"0\">\n",
                input.fmu.token(),
                esc(&tool)
            );
            s += &format!(
                "  <CoSimulation modelIdentifier=\"{id}\" needsExecutionTool=\"false\" canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\" canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" canGetAndSetFMUstate=\"false\" canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"false\"/>\n"
            );
            s += &units_xml(&vars);
            s += &experiment;
            s += "  <ModelVariables>\n";
            for v in &vars {
                s += &format!(
                    "    <ScalarVariable name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\" variability=\"{}\"",
                    esc(&v.name),
                    v.vr,
                    esc(&v.description),
                    causality(v.causality),
                    variability(v)
                );
                if v.causality == Causality::Output {
                    s += " initial=\"calculated\"";
                }
                s += ">";
                let ty = match v.kind {
                    Kind::Float64 => "Real",
                    Kind::Int32 => "Integer",
                    Kind::Boolean => "Boolean",
                };
                s += &format!("<{ty}");
                if !v.unit.is_empty() && v.kind == Kind::Float64 {
                    s += &format!(" unit=\"{}\"", esc(v.unit));
                }
                if let Some(x) = v.start
                    && v.causality != Causality::Output
                {
                    s += &format!(" start=\"{}\"", start_text(v.kind, x));
                }
                s += "/></ScalarVariable>\n";
            }
            s += "  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n";
            for (k, _) in &outputs {
                s += &format!("      <Unknown index=\"{}\" dependencies=\"\"/>\n", k + 1);
            }
            s += "    </Outputs>\n    <InitialUnknowns>\n";
            for (k, _) in &outputs {
                s += &format!("      <Unknown index=\"{}\"/>\n", k + 1);
            }
            s += "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n";
        }
    }
    s
}

/// The Markdown table of an FMU's variables (FMI 3.0 types), as `docs/fmi.md` holds it.
pub fn markdown_table(fmu: Fmu) -> String {
    let mut s = String::from(
        "| name | vr | causality | type | unit | description |\n|---|---|---|---|---|---|\n",
    );
    for v in variables(fmu) {
        let ty = match v.kind {
            Kind::Float64 => "Float64",
            Kind::Int32 => "Int32",
            Kind::Boolean => "Boolean",
        };
        s += &format!(
            "| `{}` | {} | {} | {ty} | {} | {} |\n",
            v.name,
            v.vr,
            causality(v.causality),
            v.unit,
            v.description.replace('|', "\\|")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(fmu: Fmu, fmi: FmiVersion) -> DescriptionInput {
        DescriptionInput {
            fmu,
            fmi,
            params: vec![1.0; 8],
            stop_time_s: 900.0,
            scenario: "paper".into(),
        }
    }

    #[test]
    fn every_unit_has_a_base_unit() {
        for fmu in [Fmu::Plant, Fmu::Ems] {
            for v in variables(fmu) {
                assert!(
                    v.unit.is_empty() || !base_unit(v.unit).is_empty(),
                    "{}",
                    v.unit
                );
            }
        }
    }

    #[test]
    fn names_and_value_references_are_unique_and_sorted() {
        for fmu in [Fmu::Plant, Fmu::Ems] {
            let vars = variables(fmu);
            let mut names: Vec<&str> = vars.iter().map(|v| v.name.as_str()).collect();
            names.sort_unstable();
            names.dedup();
            assert_eq!(names.len(), vars.len());
            assert!(vars.windows(2).all(|w| w[0].vr < w[1].vr));
        }
    }

    #[test]
    fn plant_outputs_feed_ems_inputs_by_name() {
        let plant = variables(Fmu::Plant);
        let ems = variables(Fmu::Ems);
        for v in ems.iter().filter(|v| v.causality == Causality::Input) {
            let p = plant.iter().find(|p| p.name == v.name).expect(&v.name);
            assert_eq!(
                (p.causality, p.kind, p.unit),
                (Causality::Output, v.kind, v.unit)
            );
        }
        for v in ems.iter().filter(|v| v.causality == Causality::Output) {
            let p = plant.iter().find(|p| p.name == v.name).expect(&v.name);
            assert_eq!((p.causality, p.kind), (Causality::Input, v.kind));
        }
    }

    #[test]
    fn the_descriptions_name_every_variable_once() {
        for fmu in [Fmu::Plant, Fmu::Ems] {
            for fmi in [FmiVersion::V3, FmiVersion::V2] {
                let x = model_description(&input(fmu, fmi));
                for v in described_variables(&input(fmu, fmi)) {
                    assert_eq!(
                        x.matches(&format!("name=\"{}\"", v.name)).count(),
                        1,
                        "{}",
                        v.name
                    );
                }
                assert_eq!(x.contains("name=\"time\""), fmi == FmiVersion::V3);
            }
        }
    }

    /// `docs/fmi.md` holds the tables this code generates (regenerate with
    /// `aea fmu vars plant|ems` when a variable changes).
    #[test]
    fn docs_hold_the_generated_tables() {
        let doc =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/fmi.md"))
                .expect("docs/fmi.md");
        for fmu in [Fmu::Plant, Fmu::Ems] {
            assert!(
                doc.contains(&markdown_table(fmu)),
                "docs/fmi.md does not hold the current table of {fmu:?}: regenerate it with `aea fmu vars {}`",
                if fmu == Fmu::Plant { "plant" } else { "ems" }
            );
        }
    }
}
