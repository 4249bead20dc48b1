//! `modelDescription.xml` of FMI 2.0 and 3.0: the version, the co-simulation
//! interface and the scalar variables the rig may connect.

use crate::error::FmuLoadError;

/// FMI version of an FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0.
    V2,
    /// FMI 3.0.
    V3,
}

/// One variable of the model description.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name.
    pub name: String,
    /// Its value reference.
    pub vr: u32,
    /// `input`, `output`, `parameter`, `local`, ... (FMI's default: `local`).
    pub causality: String,
    /// Its type: FMI 2.0 `Real`, `Integer`, `Boolean`, `String`, `Enumeration`; FMI 3.0
    /// `Float64`, `Float32`, `Int32`, ..., `Boolean`, `String`.
    pub ty: String,
}

/// What the rig reads from a model description.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// FMI version.
    pub version: FmiVersion,
    /// `guid` (2.0) or `instantiationToken` (3.0).
    pub token: String,
    /// The co-simulation interface's `modelIdentifier`, if it has one.
    pub cosim_identifier: Option<String>,
    /// The scalar variables.
    pub variables: Vec<Variable>,
}

impl ModelDescription {
    /// Parses the text of `modelDescription.xml` of the FMU `file`.
    pub fn parse(text: &str, file: &str) -> Result<Self, FmuLoadError> {
        let bad = |cause: String| FmuLoadError::ModelDescription {
            file: file.to_string(),
            cause,
        };
        let doc = roxmltree::Document::parse(text).map_err(|e| bad(e.to_string()))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(bad("expected the root element <fmiModelDescription>".into()));
        }
        let ver = root.attribute("fmiVersion").unwrap_or("");
        let version = if ver == "2.0" {
            FmiVersion::V2
        } else if ver.starts_with("3.") {
            FmiVersion::V3
        } else {
            return Err(bad(format!(
                "fmiVersion \"{ver}\": expected \"2.0\" or \"3.x\""
            )));
        };
        let token_attr = match version {
            FmiVersion::V2 => "guid",
            FmiVersion::V3 => "instantiationToken",
        };
        let token = root
            .attribute(token_attr)
            .ok_or_else(|| bad(format!("expected the attribute {token_attr}")))?
            .to_string();
        let cosim_identifier = root
            .children()
            .find(|n| n.has_tag_name("CoSimulation"))
            .and_then(|n| n.attribute("modelIdentifier"))
            .map(str::to_string);
        let mv = root
            .children()
            .find(|n| n.has_tag_name("ModelVariables"))
            .ok_or_else(|| bad("expected <ModelVariables>".into()))?;
        let mut variables = Vec::new();
        for n in mv.children().filter(|n| n.is_element()) {
            let (ty, node) = match version {
                FmiVersion::V2 => {
                    if !n.has_tag_name("ScalarVariable") {
                        continue;
                    }
                    let t = n
                        .children()
                        .find(|c| c.is_element())
                        .map(|c| c.tag_name().name().to_string())
                        .unwrap_or_default();
                    (t, n)
                }
                FmiVersion::V3 => {
                    // an array variable (FMI 3.0 <Dimension>): the rig connects scalars only
                    let t = n.tag_name().name();
                    if n.children().any(|c| c.has_tag_name("Dimension")) {
                        (format!("{t} array"), n)
                    } else {
                        (t.to_string(), n)
                    }
                }
            };
            let name = node
                .attribute("name")
                .ok_or_else(|| bad(format!("a <{ty}> variable without a name")))?;
            let vr = node
                .attribute("valueReference")
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| bad(format!("variable `{name}`: expected a valueReference")))?;
            variables.push(Variable {
                name: name.to_string(),
                vr,
                causality: node.attribute("causality").unwrap_or("local").to_string(),
                ty,
            });
        }
        Ok(ModelDescription {
            version,
            token,
            cosim_identifier,
            variables,
        })
    }

    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// Where the binary of this platform is in the archive (x86_64 Linux).
    pub fn binary_path(&self, identifier: &str) -> String {
        match self.version {
            FmiVersion::V2 => format!("binaries/linux64/{identifier}.so"),
            FmiVersion::V3 => format!("binaries/x86_64-linux/{identifier}.so"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_both_versions() {
        let v2 = r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{1}">
          <CoSimulation modelIdentifier="m2"/>
          <ModelVariables>
            <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0"/></ScalarVariable>
            <ScalarVariable name="k" valueReference="2" causality="parameter" variability="fixed"><Integer start="1"/></ScalarVariable>
          </ModelVariables></fmiModelDescription>"#;
        let md = ModelDescription::parse(v2, "a.fmu").unwrap();
        assert_eq!(md.version, FmiVersion::V2);
        assert_eq!(md.cosim_identifier.as_deref(), Some("m2"));
        assert_eq!(md.variable("k").unwrap().ty, "Integer");
        assert_eq!(md.binary_path("m2"), "binaries/linux64/m2.so");
        let v3 = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{1}">
          <ModelExchange modelIdentifier="m3"/>
          <ModelVariables><Float64 name="y" valueReference="3" causality="output"/>
            <Float64 name="a" valueReference="4" causality="input"><Dimension start="3"/></Float64>
          </ModelVariables>
          </fmiModelDescription>"#;
        let md = ModelDescription::parse(v3, "b.fmu").unwrap();
        assert_eq!(md.version, FmiVersion::V3);
        assert_eq!(md.cosim_identifier, None);
        let y = md.variable("y").unwrap();
        assert_eq!(
            (y.vr, y.causality.as_str(), y.ty.as_str()),
            (3, "output", "Float64")
        );
    }

    #[test]
    fn refuses_other_versions() {
        let e = ModelDescription::parse(
            r#"<fmiModelDescription fmiVersion="1.0" guid="x"><ModelVariables/></fmiModelDescription>"#,
            "c.fmu",
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("c.fmu: modelDescription.xml: fmiVersion \"1.0\"")
        );
    }
}
