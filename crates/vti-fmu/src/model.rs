//! The FMU's variables (one table, read by the binary and by the model descriptions) and the
//! `modelDescription.xml` of FMI 3.0 and FMI 2.0 written from it.

use std::fmt::Write as _;
use std::sync::OnceLock;
use vti_tire::{FlexTireSpec, RigidTireSpec, TractionParams};

/// The model identifier: the binary is `binaries/<platform>/vti_wheel.so`.
pub const MODEL_IDENTIFIER: &str = "vti_wheel";
/// The model's name in tools.
pub const MODEL_NAME: &str = "vti-wheel";

/// A variable's FMI type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Type {
    Float64,
    Int32,
    /// The tire kind ([`TireKind`]); FMI 3.0 reads it with `fmi3GetInt64`, FMI 2.0 with
    /// `fmi2GetInteger`.
    Enum,
    Boolean,
    String,
}

/// A variable's causality (FMI 3.0 names).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Independent,
    Parameter,
    Input,
    Output,
}

/// A start value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    None,
    Num(f64),
    Text(&'static str),
}

/// One variable of the FMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Var {
    pub name: &'static str,
    pub vr: u32,
    pub ty: Type,
    pub causality: Causality,
    /// Unit name (one of [`UNITS`]), or "" for a dimensionless or non-real variable.
    pub unit: &'static str,
    pub start: Start,
    pub description: &'static str,
}

/// The tire a wheel FMU models.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TireKind {
    RigidLugged = 1,
    RigidSmooth = 2,
    Flexible = 3,
}

impl TireKind {
    pub const ALL: [(TireKind, &'static str, &'static str); 3] = [
        (TireKind::RigidLugged, "rigid_lugged", "rigid tire with chevron lugs (the paper's reference tire)"),
        (TireKind::RigidSmooth, "rigid_smooth", "rigid tire without lugs"),
        (TireKind::Flexible, "flexible", "radial-spring flexible tire (carcass deflection)"),
    ];

    /// The kind of an enumeration value, or `None`.
    pub fn from_value(v: i64) -> Option<TireKind> {
        TireKind::ALL.iter().find(|(k, _, _)| *k as i64 == v).map(|(k, _, _)| *k)
    }
}

/// Units: name and SI base-unit exponents (kg, m, s, rad) and factor.
pub const UNITS: &[(&str, [i32; 4], f64)] = &[
    ("m", [0, 1, 0, 0], 1.0),
    ("s", [0, 0, 1, 0], 1.0),
    ("m/s", [0, 1, -1, 0], 1.0),
    ("rad", [0, 0, 0, 1], 1.0),
    ("rad/s", [0, 0, -1, 1], 1.0),
    ("deg", [0, 0, 0, 1], std::f64::consts::PI / 180.0),
    ("N", [1, 1, -2, 0], 1.0),
    ("N.m", [1, 2, -2, 0], 1.0),
    ("J", [1, 2, -2, 0], 1.0),
    ("Pa/m", [1, -2, -2, 0], 1.0),
    ("Pa.s/m", [1, -2, -1, 0], 1.0),
    ("N/m3", [1, -2, -2, 0], 1.0),
];

/// Value references, by role. Inputs are 1..=13 in the order of [`crate::wheel::Inputs`].
pub mod vr {
    pub const TIME: u32 = 0;
    pub const INPUT_FIRST: u32 = 1;
    pub const INPUT_COUNT: u32 = 13;
    pub const FX: u32 = 20;
    pub const FY: u32 = 21;
    pub const FZ: u32 = 22;
    pub const MX: u32 = 23;
    pub const MY: u32 = 24;
    pub const MZ: u32 = 25;
    pub const SINKAGE: u32 = 26;
    pub const SLIP: u32 = 27;
    pub const PATCH_LENGTH: u32 = 28;
    pub const ENERGY: u32 = 29;
    pub const BULLDOZING: u32 = 30;
    pub const CONTACT_POINTS: u32 = 31;
    pub const WHEEL: u32 = 32;
    pub const SOIL_STEP: u32 = 33;
    pub const ENERGY_TOTAL: u32 = 34;
    pub const INSTANCE: u32 = 100;
    pub const WHEEL_ID: u32 = 101;
    pub const TIRE: u32 = 102;
    pub const REAL_TIME: u32 = 103;
    pub const CONNECT_TIMEOUT: u32 = 104;
    pub const STEP_TIMEOUT: u32 = 105;
    pub const RADIUS: u32 = 110;
    pub const WIDTH: u32 = 111;
    pub const POINT_SPACING: u32 = 112;
    pub const LUGS: u32 = 113;
    pub const LUG_HEIGHT: u32 = 114;
    pub const LUG_WIDTH: u32 = 115;
    pub const CHEVRON: u32 = 116;
    pub const RADIAL_STIFFNESS: u32 = 120;
    pub const RADIAL_DAMPING: u32 = 121;
    pub const MAX_DEFLECTION: u32 = 122;
    pub const RUBBER_FRICTION: u32 = 130;
    pub const INTERLOCK_VELOCITY: u32 = 131;
    pub const UNIT_WEIGHT: u32 = 132;
    pub const DAMPING_SCALE: u32 = 133;
}

/// Every variable, in the order of the model descriptions (FMI 2.0 indices are 1-based
/// positions in this list, the independent `time` left out).
pub fn variables() -> &'static [Var] {
    static VARS: OnceLock<Vec<Var>> = OnceLock::new();
    VARS.get_or_init(build)
}

/// The variable of a value reference.
pub fn var(vr: u32) -> Option<&'static Var> {
    variables().iter().find(|v| v.vr == vr)
}

fn build() -> Vec<Var> {
    use Causality::*;
    use Type::*;
    let (rigid, flex, traction) = (RigidTireSpec::default(), FlexTireSpec::default(), TractionParams::default());
    let v = |name, vr, ty, causality, unit, start, description| Var { name, vr, ty, causality, unit, start, description };
    let input = |name, vr, unit, start: f64, description| v(name, vr, Float64, Input, unit, Start::Num(start), description);
    let output = |name, vr, unit, description| v(name, vr, Float64, Output, unit, Start::Num(0.0), description);
    let real = |name, vr, unit, start: f64, description| v(name, vr, Float64, Parameter, unit, Start::Num(start), description);
    vec![
        v("time", vr::TIME, Float64, Independent, "s", Start::None, "simulation time"),
        input("pos_x", 1, "m", 0.0, "wheel centre x, world frame (ISO 8855: x forward, y left, z up)"),
        input("pos_y", 2, "m", 0.0, "wheel centre y, world frame"),
        input("pos_z", 3, "m", 1.0, "wheel centre z, world frame"),
        input("q_w", 4, "", 1.0, "wheel orientation, unit quaternion w (identity: spin axis along world y)"),
        input("q_x", 5, "", 0.0, "wheel orientation, quaternion x"),
        input("q_y", 6, "", 0.0, "wheel orientation, quaternion y"),
        input("q_z", 7, "", 0.0, "wheel orientation, quaternion z"),
        input("v_x", 8, "m/s", 0.0, "wheel centre velocity x, world frame"),
        input("v_y", 9, "m/s", 0.0, "wheel centre velocity y, world frame"),
        input("v_z", 10, "m/s", 0.0, "wheel centre velocity z, world frame"),
        input("omega_x", 11, "rad/s", 0.0, "wheel angular velocity x, world frame"),
        input("omega_y", 12, "rad/s", 0.0, "wheel angular velocity y, world frame (the spin, for a wheel heading along x)"),
        input("omega_z", 13, "rad/s", 0.0, "wheel angular velocity z, world frame"),
        output("F_x", vr::FX, "N", "spindle force on the wheel from the soil, world x"),
        output("F_y", vr::FY, "N", "spindle force, world y"),
        output("F_z", vr::FZ, "N", "spindle force, world z (the load the soil carries)"),
        output("M_x", vr::MX, "N.m", "spindle moment about the wheel centre, world x"),
        output("M_y", vr::MY, "N.m", "spindle moment, world y"),
        output("M_z", vr::MZ, "N.m", "spindle moment, world z"),
        output("sinkage", vr::SINKAGE, "m", "depth of the tire's lowest point below the highest surface within one outer radius ahead of the centre (the undisturbed soil, on a first pass)"),
        output("slip", vr::SLIP, "", "longitudinal slip (omega r - v) / max(|omega r|, |v|), r the carcass radius"),
        output("patch_length", vr::PATCH_LENGTH, "m", "extent of the loaded contact points along the heading"),
        output("energy", vr::ENERGY, "J", "energy the soil absorbed from this wheel, reported during this step (lock-step: the previous step's soil step)"),
        output("energy_total", vr::ENERGY_TOTAL, "J", "energy the soil absorbed since the daemon's terrain was created, all wheels, as of the soil step `energy` came from"),
        output("bulldozing", vr::BULLDOZING, "N", "bulldozing resistance of the soil ahead of the tire"),
        v("contact_points", vr::CONTACT_POINTS, Int32, Output, "", Start::Num(0.0), "loaded contact points sent this step"),
        v("wheel", vr::WHEEL, Int32, Output, "", Start::Num(-1.0), "the wheel id the daemon gave (-1 before initialization)"),
        v("soil_step", vr::SOIL_STEP, Int32, Output, "", Start::Num(0.0), "the soil step the last patch came from"),
        v("instance", vr::INSTANCE, String, Parameter, "", Start::Text("default"), "the VTI daemon instance to connect to (the daemon config's instance; vti serve's default is `default`)"),
        v("wheel_id", vr::WHEEL_ID, Int32, Parameter, "", Start::Num(-1.0), "the wheel id to register (-1: any free one)"),
        v("tire", vr::TIRE, Enum, Parameter, "", Start::Num(1.0), "the tire model"),
        v("real_time", vr::REAL_TIME, Boolean, Parameter, "", Start::Num(0.0), "false: each doStep is one lock-step tick; true: the daemon runs in real time and doStep does not wait for the soil"),
        real("connect_timeout", vr::CONNECT_TIMEOUT, "s", 10.0, "how long initialization waits for the daemon"),
        real("step_timeout", vr::STEP_TIMEOUT, "s", 10.0, "how long a doStep waits for its patch and energy"),
        real("radius", vr::RADIUS, "m", rigid.radius_m, "carcass radius"),
        real("width", vr::WIDTH, "m", rigid.width_m, "tire width"),
        real("point_spacing", vr::POINT_SPACING, "m", rigid.point_spacing_m, "spacing of the tire's surface points (about the terrain's grid spacing)"),
        v("lugs", vr::LUGS, Int32, Parameter, "", Start::Num(rigid.lugs as f64), "number of lugs (rigid_lugged)"),
        real("lug_height", vr::LUG_HEIGHT, "m", rigid.lug_height_m, "lug height above the carcass (rigid_lugged)"),
        real("lug_width", vr::LUG_WIDTH, "m", rigid.lug_width_m, "lug width along the circumference (rigid_lugged)"),
        real("chevron", vr::CHEVRON, "deg", rigid.chevron_deg, "chevron angle of the lugs (rigid_lugged)"),
        real("radial_stiffness", vr::RADIAL_STIFFNESS, "Pa/m", flex.radial_stiffness_pa_m, "carcass radial stiffness per unit area (flexible)"),
        real("radial_damping", vr::RADIAL_DAMPING, "Pa.s/m", flex.radial_damping_pa_s_m, "carcass radial damping per unit area (flexible)"),
        real("max_deflection", vr::MAX_DEFLECTION, "m", flex.max_deflection_m, "largest carcass deflection (flexible)"),
        real("rubber_friction", vr::RUBBER_FRICTION, "", traction.rubber_friction, "rubber-on-soil friction coefficient"),
        real("interlock_velocity", vr::INTERLOCK_VELOCITY, "m/s", traction.interlock_velocity_m_s, "slip velocity of full soil interlock"),
        real("unit_weight", vr::UNIT_WEIGHT, "N/m3", traction.unit_weight_n_m3, "soil unit weight for bulldozing"),
        real("damping_scale", vr::DAMPING_SCALE, "", traction.damping_scale, "scale on the soil's contact damping (1: as the patch gives it)"),
    ]
}

/// The instantiation token (FMI 3.0) and GUID (FMI 2.0): the crate version and a hash of the
/// variable table, so an FMU whose description and binary disagree is refused.
pub fn token() -> String {
    let mut h = crc32fast::Hasher::new();
    for v in variables() {
        h.update(format!("{}:{}:{:?}:{:?}:{}|", v.name, v.vr, v.ty, v.causality, v.unit).as_bytes());
    }
    format!("{{b6a3c0de-7e11-4f00-8000-{:04x}{:08x}}}", env!("CARGO_PKG_VERSION").len(), h.finalize())
}

/// Escapes text for an XML attribute.
fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn num(x: f64) -> String {
    format!("{x:?}")
}

fn boolean(x: f64) -> &'static str {
    if x != 0.0 {
        "true"
    } else {
        "false"
    }
}

fn causality(v: &Var) -> &'static str {
    match v.causality {
        Causality::Independent => "independent",
        Causality::Parameter => "parameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability(v: &Var) -> &'static str {
    match (v.causality, v.ty) {
        (Causality::Parameter, _) => "fixed",
        (_, Type::Float64) => "continuous",
        _ => "discrete",
    }
}

/// `initial` where it is not the default for the causality (outputs are exactly 0 before the
/// first step).
fn initial(v: &Var) -> &'static str {
    if v.causality == Causality::Output {
        " initial=\"exact\""
    } else {
        ""
    }
}

fn description_header(out: &mut String, fmi: &str, id_attr: &str) {
    let _ = writeln!(out, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
    let _ = writeln!(
        out,
        "<fmiModelDescription fmiVersion=\"{fmi}\" modelName=\"{MODEL_NAME}\" {id_attr}=\"{}\" description=\"A wheel on VTI's deformable terrain: its tire's contact with the soil of a running VTI daemon (iceoryx2 shared memory), one daemon tick per step\" generationTool=\"vti {}\" variableNamingConvention=\"flat\"{}>",
        token(),
        env!("CARGO_PKG_VERSION"),
        if fmi == "2.0" { " numberOfEventIndicators=\"0\"" } else { "" }
    );
}

fn unit_definitions(out: &mut String) {
    out.push_str("  <UnitDefinitions>\n");
    for (name, [kg, m, s, rad], factor) in UNITS {
        let mut attrs = String::new();
        for (k, e) in [("kg", kg), ("m", m), ("s", s), ("rad", rad)] {
            if *e != 0 {
                let _ = write!(attrs, " {k}=\"{e}\"");
            }
        }
        if *factor != 1.0 {
            let _ = write!(attrs, " factor=\"{}\"", num(*factor));
        }
        let _ = writeln!(out, "    <Unit name=\"{name}\"><BaseUnit{attrs}/></Unit>");
    }
    out.push_str("  </UnitDefinitions>\n");
}

const LOG_CATEGORIES: &[(&str, &str)] = &[
    ("logStatusError", "errors: no daemon, a protocol mismatch, a rejected input, a timeout"),
    ("logStatusWarning", "warnings: a changed step size, a reconnection"),
    ("logEvents", "connection and registration"),
];

fn log_categories(out: &mut String) {
    out.push_str("  <LogCategories>\n");
    for (name, d) in LOG_CATEGORIES {
        let _ = writeln!(out, "    <Category name=\"{name}\" description=\"{}\"/>", xml(d));
    }
    out.push_str("  </LogCategories>\n");
}

/// The items of the tire-kind enumeration, indented by `indent`.
fn enum_items(out: &mut String, indent: &str) {
    for (k, name, d) in TireKind::ALL {
        let _ = writeln!(out, "{indent}<Item name=\"{name}\" value=\"{}\" description=\"{}\"/>", k as i64, xml(d));
    }
}

/// The default experiment: the default daemon's 50 ms tick.
const DEFAULT_EXPERIMENT: &str = "  <DefaultExperiment startTime=\"0\" stopTime=\"2\" stepSize=\"0.05\"/>\n";

/// `modelDescription.xml` of the FMI 3.0 co-simulation FMU.
pub fn model_description_fmi3() -> String {
    let mut out = String::new();
    description_header(&mut out, "3.0", "instantiationToken");
    let _ = writeln!(
        out,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"false\" canGetAndSetFMUState=\"false\" canSerializeFMUState=\"false\" canReturnEarlyAfterIntermediateUpdate=\"false\" hasEventMode=\"false\" providesIntermediateUpdate=\"false\"/>"
    );
    unit_definitions(&mut out);
    out.push_str("  <TypeDefinitions>\n    <EnumerationType name=\"TireKind\">\n");
    enum_items(&mut out, "      ");
    out.push_str("    </EnumerationType>\n  </TypeDefinitions>\n");
    log_categories(&mut out);
    out.push_str(DEFAULT_EXPERIMENT);
    out.push_str("  <ModelVariables>\n");
    for v in variables() {
        let common = format!(
            "name=\"{}\" valueReference=\"{}\" causality=\"{}\" variability=\"{}\"{} description=\"{}\"",
            v.name,
            v.vr,
            causality(v),
            variability(v),
            initial(v),
            xml(v.description)
        );
        let unit = if v.unit.is_empty() { String::new() } else { format!(" unit=\"{}\"", v.unit) };
        let line = match (v.ty, v.start) {
            (Type::Float64, Start::None) => format!("<Float64 {common}{unit}/>"),
            (Type::Float64, Start::Num(x)) => format!("<Float64 {common}{unit} start=\"{}\"/>", num(x)),
            (Type::Int32, Start::Num(x)) => format!("<Int32 {common} start=\"{}\"/>", x as i32),
            (Type::Enum, Start::Num(x)) => format!("<Enumeration {common} declaredType=\"TireKind\" start=\"{}\"/>", x as i64),
            (Type::Boolean, Start::Num(x)) => format!("<Boolean {common} start=\"{}\"/>", boolean(x)),
            (Type::String, Start::Text(s)) => format!("<String {common}><Start value=\"{}\"/></String>", xml(s)),
            _ => unreachable!("variable {} has a start of another type", v.name),
        };
        let _ = writeln!(out, "    {line}");
    }
    out.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    for v in variables().iter().filter(|v| v.causality == Causality::Output) {
        let _ = writeln!(out, "    <Output valueReference=\"{}\"/>", v.vr);
    }
    out.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    out
}

/// The variables of the FMI 2.0 description, in order (no independent variable: FMI 2.0
/// tools keep the time themselves).
pub fn variables_fmi2() -> impl Iterator<Item = &'static Var> {
    variables().iter().filter(|v| v.causality != Causality::Independent)
}

/// `modelDescription.xml` of the FMI 2.0 co-simulation FMU.
pub fn model_description_fmi2() -> String {
    let mut out = String::new();
    description_header(&mut out, "2.0", "guid");
    let _ = writeln!(
        out,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" canHandleVariableCommunicationStepSize=\"false\" canGetAndSetFMUstate=\"false\" canSerializeFMUstate=\"false\" canNotUseMemoryManagementFunctions=\"true\" canInterpolateInputs=\"false\" canRunAsynchronuously=\"false\" canBeInstantiatedOnlyOncePerProcess=\"false\" providesDirectionalDerivative=\"false\"/>"
    );
    unit_definitions(&mut out);
    out.push_str("  <TypeDefinitions>\n    <SimpleType name=\"TireKind\">\n      <Enumeration>\n");
    enum_items(&mut out, "        ");
    out.push_str("      </Enumeration>\n    </SimpleType>\n  </TypeDefinitions>\n");
    log_categories(&mut out);
    out.push_str(DEFAULT_EXPERIMENT);
    out.push_str("  <ModelVariables>\n");
    let mut outputs = Vec::new();
    for (i, v) in variables_fmi2().enumerate() {
        if v.causality == Causality::Output {
            outputs.push(i + 1);
        }
        let unit = if v.unit.is_empty() { String::new() } else { format!(" unit=\"{}\"", v.unit) };
        let element = match (v.ty, v.start) {
            (Type::Float64, Start::Num(x)) => format!("<Real{unit} start=\"{}\"/>", num(x)),
            (Type::Int32, Start::Num(x)) => format!("<Integer start=\"{}\"/>", x as i32),
            (Type::Enum, Start::Num(x)) => format!("<Enumeration declaredType=\"TireKind\" start=\"{}\"/>", x as i64),
            (Type::Boolean, Start::Num(x)) => format!("<Boolean start=\"{}\"/>", boolean(x)),
            (Type::String, Start::Text(s)) => format!("<String start=\"{}\"/>", xml(s)),
            _ => unreachable!("variable {} has a start of another type", v.name),
        };
        let _ = writeln!(
            out,
            "    <!-- index {} -->\n    <ScalarVariable name=\"{}\" valueReference=\"{}\" causality=\"{}\" variability=\"{}\"{} description=\"{}\">{element}</ScalarVariable>",
            i + 1,
            v.name,
            v.vr,
            causality(v),
            variability(v),
            initial(v),
            xml(v.description)
        );
    }
    out.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for i in outputs {
        let _ = writeln!(out, "      <Unknown index=\"{i}\"/>");
    }
    out.push_str("    </Outputs>\n  </ModelStructure>\n</fmiModelDescription>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn value_references_and_names_are_unique_and_units_are_defined() {
        let vars = variables();
        let vrs: HashSet<u32> = vars.iter().map(|v| v.vr).collect();
        let names: HashSet<&str> = vars.iter().map(|v| v.name).collect();
        assert_eq!(vrs.len(), vars.len());
        assert_eq!(names.len(), vars.len());
        for v in vars {
            assert!(v.unit.is_empty() || UNITS.iter().any(|u| u.0 == v.unit), "{}: unit {}", v.name, v.unit);
            assert!(v.unit.is_empty() || v.ty == Type::Float64, "{}", v.name);
        }
        let inputs: Vec<u32> = vars.iter().filter(|v| v.causality == Causality::Input).map(|v| v.vr).collect();
        assert_eq!(inputs, (vr::INPUT_FIRST..vr::INPUT_FIRST + vr::INPUT_COUNT).collect::<Vec<_>>());
    }

    #[test]
    fn the_descriptions_list_every_output_once_and_carry_the_token() {
        let outputs = variables().iter().filter(|v| v.causality == Causality::Output).count();
        let d3 = model_description_fmi3();
        assert_eq!(d3.matches("<Output valueReference=").count(), outputs);
        assert!(d3.contains(&format!("instantiationToken=\"{}\"", token())));
        let d2 = model_description_fmi2();
        assert_eq!(d2.matches("<Unknown index=").count(), outputs);
        assert_eq!(d2.matches("<ScalarVariable ").count(), variables().len() - 1);
        assert!(d2.contains(&format!("guid=\"{}\"", token())));
        // The FMI 2.0 output indices point at the outputs.
        let listed: Vec<&Var> = variables_fmi2().collect();
        for line in d2.lines().filter(|l| l.contains("<Unknown index=")) {
            let i: usize = line.split('"').nth(1).unwrap().parse().unwrap();
            assert_eq!(listed[i - 1].causality, Causality::Output, "index {i}");
        }
    }

    #[test]
    fn docs_fmu_md_lists_every_variable_with_its_value_reference() {
        let doc = include_str!("../../../docs/FMU.md");
        for v in variables().iter().filter(|v| v.causality != Causality::Independent) {
            assert!(doc.contains(&format!("| `{}` | {} |", v.name, v.vr)), "docs/FMU.md lacks `{}` ({})", v.name, v.vr);
        }
        let rows = doc
            .lines()
            .filter(|l| l.starts_with("| `") && l.split('|').nth(2).is_some_and(|c| c.trim().parse::<u32>().is_ok()))
            .count();
        assert_eq!(rows, variables().len() - 1, "docs/FMU.md lists a variable the FMU does not have");
    }

    #[test]
    fn start_values_are_the_tires_defaults() {
        assert_eq!(var(vr::RADIUS).unwrap().start, Start::Num(RigidTireSpec::default().radius_m));
        assert_eq!(var(vr::RADIAL_STIFFNESS).unwrap().start, Start::Num(FlexTireSpec::default().radial_stiffness_pa_m));
        assert_eq!(var(vr::RUBBER_FRICTION).unwrap().start, Start::Num(TractionParams::default().rubber_friction));
        assert_eq!(TireKind::from_value(3), Some(TireKind::Flexible));
        assert_eq!(TireKind::from_value(0), None);
    }
}
