//! `modelDescription.xml` for a case (FMI 2.0 Co-Simulation), and the GUID that ties the
//! description to the case it was generated from.

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use quick_xml::Writer;

use super::variables::{variables, Causality};
use crate::case::Case;

/// The binaries' name (`binaries/linux64/sph_thermal.so`, `binaries/win64/sph_thermal.dll`)
/// and the prefix-free function names they export.
pub const MODEL_IDENTIFIER: &str = "sph_thermal";

/// The platforms this FMU's binaries are built for, as the model description states them.
/// The description is the same for every platform and whatever an FMU carries.
pub const PLATFORMS: &str = "platforms linux64 (x86-64 Linux, glibc) and win64 (x86-64 Windows 10 or later): binaries/ holds those built when the FMU was packed";

/// Version of the FMI layer's variable layout and state format; part of the GUID.
pub const FMI_LAYER_VERSION: u32 = 1;

/// GUID derived from the case text and the build (crate version and FMI layer version), so
/// a changed case or an incompatible binary never passes for the same model.
pub fn guid(case_text: &str) -> String {
    let namespace = uuid::Uuid::new_v5(&uuid::Uuid::NAMESPACE_URL, b"sph-thermal");
    let key = format!(
        "{}\n{}\n{}",
        env!("CARGO_PKG_VERSION"),
        FMI_LAYER_VERSION,
        case_text
    );
    format!("{{{}}}", uuid::Uuid::new_v5(&namespace, key.as_bytes()))
}

/// Unit definitions: name and SI base-unit exponents (kg, m, s, K).
/// Units: exponents of kg, m, s, K, rad, and the factor to the SI combination.
const UNITS: [(&str, [i32; 5], f64); 12] = [
    ("K", [0, 0, 0, 1, 0], 1.0),
    ("W", [1, 2, -3, 0, 0], 1.0),
    ("J", [1, 2, -2, 0, 0], 1.0),
    ("W/m2", [1, 0, -3, 0, 0], 1.0),
    ("W/(m2.K)", [1, 0, -3, -1, 0], 1.0),
    ("J/(kg.K)", [0, 2, -2, -1, 0], 1.0),
    ("W/(m.K)", [1, 1, -3, -1, 0], 1.0),
    ("W/K", [1, 2, -3, -1, 0], 1.0),
    ("rpm", [0, 0, -1, 0, 1], std::f64::consts::TAU / 60.0),
    ("m/s2", [0, 1, -2, 0, 0], 1.0),
    ("kg/s", [1, 0, -1, 0, 0], 1.0),
    ("kg", [1, 0, 0, 0, 0], 1.0),
];

/// Log categories the FMU knows; `fmi2SetDebugLogging` switches them.
pub const LOG_CATEGORIES: [(&str, &str); 5] = [
    ("logStatusWarning", "Messages with status fmi2Warning"),
    (
        "logStatusError",
        "Messages with status fmi2Error (always logged)",
    ),
    (
        "logStatusFatal",
        "Messages with status fmi2Fatal (always logged)",
    ),
    ("logCalls", "Every FMI function call"),
    ("logSolver", "Solver set-up and substeps"),
];

fn fmt_real(v: f64) -> String {
    // Shortest representation that reads back to the same double.
    format!("{v:?}")
}

type Res = std::io::Result<()>;

fn start<'a>(name: &'a str, attrs: &[(&str, &str)]) -> BytesStart<'a> {
    let mut e = BytesStart::new(name);
    for a in attrs {
        e.push_attribute(*a);
    }
    e
}

/// The model description of `case`, whose TOML text is `case_text`.
pub fn model_description(case: &Case, case_text: &str, model_name: &str) -> String {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    write(&mut w, case, case_text, model_name).expect("writing to memory cannot fail");
    let mut s = String::from_utf8(w.into_inner()).expect("the writer emits UTF-8");
    s.push('\n');
    s
}

fn write(w: &mut Writer<Vec<u8>>, case: &Case, case_text: &str, model_name: &str) -> Res {
    let vars = variables(case);
    let sim = &case.simulation;
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    let guid = guid(case_text);
    let description = format!(
        "SPH heat transfer ({}D, {} phases) from the case {}; {PLATFORMS}",
        sim.dimension,
        case.phases.len(),
        model_name
    );
    let tool = format!("sph-thermal {}", env!("CARGO_PKG_VERSION"));
    w.write_event(Event::Start(start(
        "fmiModelDescription",
        &[
            ("fmiVersion", "2.0"),
            ("modelName", model_name),
            ("guid", &guid),
            ("description", &description),
            ("generationTool", &tool),
            ("variableNamingConvention", "structured"),
            ("numberOfEventIndicators", "0"),
        ],
    )))?;
    w.write_event(Event::Empty(start(
        "CoSimulation",
        &[
            ("modelIdentifier", MODEL_IDENTIFIER),
            ("needsExecutionTool", "false"),
            ("canHandleVariableCommunicationStepSize", "true"),
            ("canInterpolateInputs", "false"),
            ("maxOutputDerivativeOrder", "0"),
            ("canRunAsynchronuously", "false"),
            ("canBeInstantiatedOnlyOncePerProcess", "false"),
            ("canNotUseMemoryManagementFunctions", "true"),
            ("canGetAndSetFMUstate", "true"),
            ("canSerializeFMUstate", "true"),
            ("providesDirectionalDerivative", "false"),
        ],
    )))?;

    w.write_event(Event::Start(BytesStart::new("UnitDefinitions")))?;
    for (name, exps, factor) in UNITS {
        w.write_event(Event::Start(start("Unit", &[("name", name)])))?;
        let labels = ["kg", "m", "s", "K", "rad"];
        let values: Vec<String> = exps.iter().map(|e| e.to_string()).collect();
        let mut attrs: Vec<(&str, &str)> = labels
            .iter()
            .zip(&values)
            .filter(|(_, v)| v.as_str() != "0")
            .map(|(l, v)| (*l, v.as_str()))
            .collect();
        let factor = fmt_real(factor);
        if factor != fmt_real(1.0) {
            attrs.push(("factor", &factor));
        }
        w.write_event(Event::Empty(start("BaseUnit", &attrs)))?;
        w.write_event(Event::End(BytesEnd::new("Unit")))?;
    }
    w.write_event(Event::End(BytesEnd::new("UnitDefinitions")))?;

    w.write_event(Event::Start(BytesStart::new("LogCategories")))?;
    for (name, desc) in LOG_CATEGORIES {
        w.write_event(Event::Empty(start(
            "Category",
            &[("name", name), ("description", desc)],
        )))?;
    }
    w.write_event(Event::End(BytesEnd::new("LogCategories")))?;

    let (t0, t1) = (fmt_real(sim.start_time), fmt_real(sim.end_time));
    let step = fmt_real(case.output.monitor_interval);
    w.write_event(Event::Empty(start(
        "DefaultExperiment",
        &[("startTime", &t0), ("stopTime", &t1), ("stepSize", &step)],
    )))?;

    w.write_event(Event::Start(BytesStart::new("ModelVariables")))?;
    for v in &vars {
        let vr = v.vr.to_string();
        let mut attrs: Vec<(&str, &str)> = vec![
            ("name", &v.name),
            ("valueReference", &vr),
            ("description", &v.description),
            ("causality", v.causality.as_str()),
            ("variability", v.variability()),
        ];
        if let Some(i) = v.initial() {
            attrs.push(("initial", i));
        }
        w.write_event(Event::Start(start("ScalarVariable", &attrs)))?;
        let start_value = v.start.map(fmt_real);
        // A dimensionless variable has no unit attribute.
        let mut real: Vec<(&str, &str)> = if v.unit.is_empty() {
            Vec::new()
        } else {
            vec![("unit", v.unit)]
        };
        // Settable variables declare the range the FMU accepts; temperatures are absolute.
        let (min, max) = if v.causality == Causality::Output {
            (None, None)
        } else {
            let r = v.role.accepted();
            (Some(fmt_real(r.lo)), Some(fmt_real(r.hi)))
        };
        match &min {
            Some(m) => real.push(("min", m)),
            None if v.unit == "K" => real.push(("min", "0.0")),
            None => {}
        }
        if let Some(m) = &max {
            real.push(("max", m));
        }
        if let Some(s) = &start_value {
            real.push(("start", s));
        }
        w.write_event(Event::Empty(start("Real", &real)))?;
        w.write_event(Event::End(BytesEnd::new("ScalarVariable")))?;
    }
    // After every Real variable, so their indices (ModelStructure) stay as they were.
    if !case.surface_outputs.is_empty() {
        let vr = vars.len().to_string();
        w.write_event(Event::Start(start(
            "ScalarVariable",
            &[
                ("name", super::surface_maps::PARAMETER),
                ("valueReference", &vr),
                (
                    "description",
                    "Folder the surface heat maps ([[surface_output]]) are written to every \
                     interval, as .vtp and .csv; empty: none are written",
                ),
                ("causality", "parameter"),
                ("variability", "fixed"),
                ("initial", "exact"),
            ],
        )))?;
        w.write_event(Event::Empty(start("String", &[("start", "")])))?;
        w.write_event(Event::End(BytesEnd::new("ScalarVariable")))?;
    }
    w.write_event(Event::End(BytesEnd::new("ModelVariables")))?;

    // Outputs are functions of the particle temperatures only: a changed input acts through
    // the next doStep, never directly, so no output depends directly on a known.
    w.write_event(Event::Start(BytesStart::new("ModelStructure")))?;
    w.write_event(Event::Start(BytesStart::new("Outputs")))?;
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let index = (v.vr + 1).to_string();
        w.write_event(Event::Empty(start(
            "Unknown",
            &[("index", &index), ("dependencies", "")],
        )))?;
    }
    w.write_event(Event::End(BytesEnd::new("Outputs")))?;
    // At initialisation every output is computed from all parameters (materials, initial
    // temperatures) and inputs (prescribed wall temperatures, heat sources). FMI 2.0 says an
    // Unknown without a `dependencies` attribute depends on all knowns, which is exactly
    // that, and keeps the description linear in the phase count (listing the knowns under
    // every output grew it with the square: 3 GB of XML at 5000 phases).
    w.write_event(Event::Start(BytesStart::new("InitialUnknowns")))?;
    for v in vars.iter().filter(|v| v.causality == Causality::Output) {
        let index = (v.vr + 1).to_string();
        w.write_event(Event::Empty(start("Unknown", &[("index", &index)])))?;
    }
    w.write_event(Event::End(BytesEnd::new("InitialUnknowns")))?;
    w.write_event(Event::End(BytesEnd::new("ModelStructure")))?;
    w.write_event(Event::End(BytesEnd::new("fmiModelDescription")))?;
    Ok(())
}
