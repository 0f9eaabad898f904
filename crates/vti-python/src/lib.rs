//! The `vti` Python package's native part (`vti._vti`): the client of a running daemon, patches
//! as numpy arrays, the road query and the traction model on arrays of points, and the tires.
//! Every loop over nodes or points runs here, in Rust; Python sees whole arrays.

use iceoryx2::prelude::ipc;
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use std::time::Duration;
use vti_client::{Client as RustClient, ClientError, ContactPoint, Patch as RustPatch, WheelState, PROTOCOL_VERSION};
use vti_tire::{
    bulldozing_force as rust_bulldozing, point_force, ContactSample, FlexTire as RustFlexTire, FlexTireSpec, Pose,
    RigidTire as RustRigidTire, RigidTireSpec, TireForces as RustTireForces, TractionParams as RustTractionParams,
};

create_exception!(_vti, VtiError, PyException, "Something the daemon or the bus refused or did not answer.");
create_exception!(_vti, NoDaemon, VtiError, "No VTI daemon serves the instance (start `vti serve` first).");
create_exception!(_vti, VersionMismatch, VtiError, "The daemon speaks another protocol version.");
create_exception!(_vti, Timeout, VtiError, "A reply, patch or energy message did not come in time.");
create_exception!(_vti, Refused, VtiError, "The daemon refused a request; the message gives its reason.");
create_exception!(
    _vti,
    Rejected,
    VtiError,
    "The daemon rejected an input (the terrain is untouched); the message gives its reason."
);
create_exception!(_vti, Reconnected, VtiError, "The daemon restarted; the client reconnected and registered its wheels again.");

/// A client error as the Python exception of its kind, with the daemon's reason.
fn py_err(e: ClientError) -> PyErr {
    let msg = e.to_string();
    match e {
        ClientError::NoDaemon { .. } => NoDaemon::new_err(msg),
        ClientError::VersionMismatch { .. } => VersionMismatch::new_err(msg),
        ClientError::Timeout { .. } => Timeout::new_err(msg),
        ClientError::Refused { .. } => Refused::new_err(msg),
        ClientError::Rejected(_) => Rejected::new_err(msg),
        ClientError::Reconnected { .. } => Reconnected::new_err(msg),
        ClientError::Invalid(_) => PyValueError::new_err(msg),
        ClientError::Bus(_) => VtiError::new_err(msg),
    }
}

fn seconds(name: &str, t: f64) -> PyResult<Duration> {
    if t.is_finite() && (0.0..1e6).contains(&t) {
        Ok(Duration::from_secs_f64(t))
    } else {
        Err(PyValueError::new_err(format!("`{name}` = {t} s: must be finite, 0 ≤ t < 1e6")))
    }
}

/// Rows of an (n, k) array as fixed arrays, or an error naming the argument and its shape.
fn rows<const K: usize, T: numpy::Element + Copy>(name: &str, a: &PyReadonlyArray2<'_, T>) -> PyResult<Vec<[T; K]>> {
    let v = a.as_array();
    if v.ncols() != K {
        return Err(PyValueError::new_err(format!("`{name}` has shape {:?}: expected (n, {K})", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| std::array::from_fn(|k| r[k])).collect())
}

fn column<'a>(name: &str, a: &'a PyReadonlyArray1<'_, f64>, n: usize) -> PyResult<numpy::ndarray::ArrayView1<'a, f64>> {
    let v = a.as_array();
    if v.len() != n {
        return Err(PyValueError::new_err(format!("`{name}` has {} entries: expected {n} (one per point)", v.len())));
    }
    Ok(v)
}

/// What the daemon answered to a registration.
#[pyclass(module = "vti", frozen, get_all)]
#[derive(Clone, Copy)]
struct Registration {
    /// The wheel's id.
    wheel_id: u32,
    /// The first tick the wheel takes part in (lock-step: the tick the daemon steps next).
    start_tick: u64,
    /// The terrain's column spacing (the patch node spacing), m.
    spacing_m: f64,
}

#[pymethods]
impl Registration {
    fn __repr__(&self) -> String {
        format!("Registration(wheel_id={}, start_tick={}, spacing_m={})", self.wheel_id, self.start_tick, self.spacing_m)
    }
}

/// The soil's answer for one tick (lock-step) or one soil step (real time).
#[pyclass(module = "vti", frozen, get_all)]
#[derive(Clone, Copy)]
struct Energy {
    wheel_id: u32,
    tick: u64,
    /// Energy the soil absorbed this tick under this wheel, J.
    energy_step_j: f64,
    /// Since the terrain was created (or reset), J.
    energy_total_j: f64,
    /// This tick's power, W.
    power_w: f64,
    /// Peak sinkage among the columns updated this tick, m.
    peak_sinkage_m: f64,
    /// Soil steps done, this one included.
    soil_step: u64,
}

#[pymethods]
impl Energy {
    fn __repr__(&self) -> String {
        format!(
            "Energy(wheel_id={}, tick={}, energy_step_j={:.6e}, energy_total_j={:.6e}, power_w={:.6e}, peak_sinkage_m={:.6e}, soil_step={})",
            self.wheel_id, self.tick, self.energy_step_j, self.energy_total_j, self.power_w, self.peak_sinkage_m, self.soil_step
        )
    }
}

/// A wheel's heightmap patch: the deformed surface and the soil's contact properties on a grid
/// of `ny` × `nx` nodes (row j, column i at `origin + (i, j) · spacing`).
#[pyclass(module = "vti", frozen)]
struct Patch(RustPatch);

impl Patch {
    fn grid<'py, T: numpy::Element>(&self, py: Python<'py>, f: impl Fn(&vti_client::PatchNode) -> T) -> Bound<'py, PyArray2<T>> {
        let h = &self.0.header;
        let v: Vec<T> = self.0.nodes.iter().map(f).collect();
        Array2::from_shape_vec((h.ny as usize, h.nx as usize), v).expect("the patch holds nx · ny nodes").into_pyarray(py)
    }
}

#[pymethods]
impl Patch {
    #[getter]
    fn wheel_id(&self) -> u32 {
        self.0.header.wheel_id
    }
    /// The tick this patch answers.
    #[getter]
    fn tick(&self) -> u64 {
        self.0.header.tick
    }
    /// The soil step whose surface this is.
    #[getter]
    fn soil_step(&self) -> u64 {
        self.0.header.soil_step
    }
    /// The newest vehicle tick whose contacts this surface has seen (`None`: none yet).
    #[getter]
    fn contacts_tick(&self) -> Option<u64> {
        let t = self.0.header.contacts_tick;
        (t != vti_client::NO_TICK).then_some(t)
    }
    /// World (x, y) of node (0, 0), m.
    #[getter]
    fn origin_m(&self) -> (f64, f64) {
        (self.0.header.origin_m[0], self.0.header.origin_m[1])
    }
    /// Node spacing, m.
    #[getter]
    fn spacing_m(&self) -> f64 {
        self.0.header.spacing_m
    }
    /// (ny, nx): the shape of every grid array.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.0.header.ny as usize, self.0.header.nx as usize)
    }
    /// World height of the surface, m, as float64 (ny, nx).
    #[getter]
    fn height_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let datum = self.0.header.height_datum_m;
        self.grid(py, |n| datum + n.height_m as f64)
    }
    /// Unit surface normals, (ny, nx, 3) float32.
    #[getter]
    fn normal<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f32>> {
        let h = &self.0.header;
        let v: Vec<f32> = self.0.nodes.iter().flat_map(|n| n.normal).collect();
        Array3::from_shape_vec((h.ny as usize, h.nx as usize, 3), v).expect("nx · ny nodes").into_pyarray(py)
    }
    /// Contact stiffness, Pa/m (ny, nx).
    #[getter]
    fn stiffness_pa_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.stiffness_pa_m)
    }
    /// Contact damping, Pa·s/m (ny, nx).
    #[getter]
    fn damping_pa_s_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.damping_pa_s_m)
    }
    /// Cohesion, Pa (ny, nx).
    #[getter]
    fn cohesion_pa<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.cohesion_pa)
    }
    /// Friction angle, rad (ny, nx).
    #[getter]
    fn friction_angle_rad<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.friction_angle_rad)
    }
    /// Janosi shear deformation modulus K, m (ny, nx).
    #[getter]
    fn shear_modulus_k_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.shear_modulus_k_m)
    }
    /// USCS class code of each node (ny, nx).
    #[getter]
    fn uscs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<u8>> {
        self.grid(py, |n| n.uscs)
    }
    /// The equilibrium pressure the surface carries, Pa (ny, nx).
    #[getter]
    fn surface_stress_pa<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        self.grid(py, |n| n.surface_stress_pa)
    }

    /// The road query at world points: a dict of float64 arrays `height_m`, `dzdx`, `dzdy`,
    /// `stiffness_pa_m`, `damping_pa_s_m`, `cohesion_pa`, `friction_angle_rad`,
    /// `shear_modulus_k_m`, `surface_stress_pa`, bilinear in the four surrounding nodes, NaN
    /// outside the patch; and `inside` (bool).
    fn road<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray1<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let (x, y) = (x.as_array(), y.as_array());
        if x.len() != y.len() {
            return Err(PyValueError::new_err(format!("`x` has {} entries and `y` {}: they must match", x.len(), y.len())));
        }
        let names = [
            "height_m",
            "dzdx",
            "dzdy",
            "stiffness_pa_m",
            "damping_pa_s_m",
            "cohesion_pa",
            "friction_angle_rad",
            "shear_modulus_k_m",
            "surface_stress_pa",
        ];
        let mut cols: Vec<Vec<f64>> = vec![Vec::with_capacity(x.len()); names.len()];
        let mut inside = Vec::with_capacity(x.len());
        for (&xi, &yi) in x.iter().zip(y.iter()) {
            let r = self.0.road(xi, yi);
            inside.push(r.is_some());
            let v = r.map_or([f64::NAN; 9], |r| {
                [
                    r.height_m,
                    r.dzdx,
                    r.dzdy,
                    r.stiffness_pa_m,
                    r.damping_pa_s_m,
                    r.cohesion_pa,
                    r.friction_angle_rad,
                    r.shear_modulus_k_m,
                    r.surface_stress_pa,
                ]
            });
            for (c, vk) in cols.iter_mut().zip(v) {
                c.push(vk);
            }
        }
        let d = pyo3::types::PyDict::new(py);
        for (name, c) in names.iter().zip(cols) {
            d.set_item(name, PyArray1::from_vec(py, c))?;
        }
        d.set_item("inside", PyArray1::from_vec(py, inside))?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let h = &self.0.header;
        format!(
            "Patch(wheel_id={}, tick={}, soil_step={}, shape=({}, {}), origin_m=({}, {}), spacing_m={})",
            h.wheel_id, h.tick, h.soil_step, h.ny, h.nx, h.origin_m[0], h.origin_m[1], h.spacing_m
        )
    }
}

/// Parameters of the tire–soil interface (the soil's own properties come with the patch).
#[pyclass(module = "vti", get_all, set_all)]
#[derive(Clone, Copy)]
struct TractionParams {
    /// Rubber–soil friction coefficient μ of the interlock blend.
    rubber_friction: f64,
    /// Interlock slip-velocity scale k_s, m/s.
    interlock_velocity_m_s: f64,
    /// Soil unit weight γ for bulldozing, N/m³.
    unit_weight_n_m3: f64,
    /// Factor on the patch's contact damping (1: the soil's); an explicit integrator with
    /// unsprung mass m at step dt takes 1/(1 + C·dt/m), C = `TireForces.damping_n_s_m`.
    damping_scale: f64,
}

impl TractionParams {
    fn rust(&self) -> PyResult<RustTractionParams> {
        let p = RustTractionParams {
            rubber_friction: self.rubber_friction,
            interlock_velocity_m_s: self.interlock_velocity_m_s,
            unit_weight_n_m3: self.unit_weight_n_m3,
            damping_scale: self.damping_scale,
        };
        p.validate().map_err(|e| PyValueError::new_err(format!("TractionParams: {e}")))?;
        Ok(p)
    }
}

#[pymethods]
impl TractionParams {
    #[new]
    #[pyo3(signature = (rubber_friction = None, interlock_velocity_m_s = None, unit_weight_n_m3 = None, damping_scale = None))]
    fn new(
        rubber_friction: Option<f64>,
        interlock_velocity_m_s: Option<f64>,
        unit_weight_n_m3: Option<f64>,
        damping_scale: Option<f64>,
    ) -> Self {
        let d = RustTractionParams::default();
        TractionParams {
            rubber_friction: rubber_friction.unwrap_or(d.rubber_friction),
            interlock_velocity_m_s: interlock_velocity_m_s.unwrap_or(d.interlock_velocity_m_s),
            unit_weight_n_m3: unit_weight_n_m3.unwrap_or(d.unit_weight_n_m3),
            damping_scale: damping_scale.unwrap_or(d.damping_scale),
        }
    }
    fn __repr__(&self) -> String {
        format!(
            "TractionParams(rubber_friction={}, interlock_velocity_m_s={}, unit_weight_n_m3={}, damping_scale={})",
            self.rubber_friction, self.interlock_velocity_m_s, self.unit_weight_n_m3, self.damping_scale
        )
    }
}

/// The traction model on arrays of tire-surface points against a patch: `position_m` (n, 3),
/// `velocity_m_s` (n, 3) of the tire surface, `area_m2` (n,), and `shear_displacement_m` (n,),
/// each point's Janosi memory, updated in place (zero it where a point leaves the soil: done
/// here for points out of contact). Returns a dict of arrays: `force_on_soil_n` (n, 3),
/// `penetration_m`, `pressure_pa`, `shear_pa` (n,), `slip_velocity_m_s` (n, 2); points outside
/// the patch get zero force.
#[pyfunction]
fn traction<'py>(
    py: Python<'py>,
    params: &TractionParams,
    patch: &Patch,
    position_m: PyReadonlyArray2<'_, f64>,
    velocity_m_s: PyReadonlyArray2<'_, f64>,
    area_m2: PyReadonlyArray1<'_, f64>,
    mut shear_displacement_m: PyReadwriteArray1<'_, f64>,
    dt_s: f64,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let p = params.rust()?;
    let dt_s = check_dt(dt_s)?;
    let pos = rows::<3, f64>("position_m", &position_m)?;
    let vel = rows::<3, f64>("velocity_m_s", &velocity_m_s)?;
    let n = pos.len();
    if vel.len() != n {
        return Err(PyValueError::new_err(format!("`velocity_m_s` has {} rows: expected {n} (one per point)", vel.len())));
    }
    let area = column("area_m2", &area_m2, n)?;
    let mut memory = shear_displacement_m.as_array_mut();
    if memory.len() != n {
        return Err(PyValueError::new_err(format!("`shear_displacement_m` has {} entries: expected {n}", memory.len())));
    }
    let (mut force, mut pen, mut pressure, mut shear, mut slip) = (
        Vec::with_capacity(3 * n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(2 * n),
    );
    for i in 0..n {
        let f = match patch.0.road(pos[i][0], pos[i][1]) {
            Some(road) => point_force(
                &p,
                &road,
                &ContactSample { position_m: pos[i], velocity_m_s: vel[i], area_m2: area[i] },
                &mut memory[i],
                dt_s,
            ),
            None => {
                memory[i] = 0.0;
                Default::default()
            }
        };
        force.extend(f.force_on_soil_n);
        pen.push(f.penetration_m);
        pressure.push(f.pressure_pa);
        shear.push(f.shear_pa);
        slip.extend(f.slip_velocity_m_s);
    }
    let d = pyo3::types::PyDict::new(py);
    d.set_item("force_on_soil_n", Array2::from_shape_vec((n, 3), force).expect("3 per point").into_pyarray(py))?;
    d.set_item("penetration_m", PyArray1::from_vec(py, pen))?;
    d.set_item("pressure_pa", PyArray1::from_vec(py, pressure))?;
    d.set_item("shear_pa", PyArray1::from_vec(py, shear))?;
    d.set_item("slip_velocity_m_s", Array2::from_shape_vec((n, 2), slip).expect("2 per point").into_pyarray(py))?;
    Ok(d)
}

/// Rankine passive bulldozing force on a face of width `width_m` reaching `depth_m`, N.
#[pyfunction]
fn bulldozing_force(width_m: f64, depth_m: f64, unit_weight_n_m3: f64, cohesion_pa: f64, friction_angle_rad: f64) -> f64 {
    rust_bulldozing(width_m, depth_m, unit_weight_n_m3, cohesion_pa, friction_angle_rad)
}

/// What one contact evaluation of a tire gave: the spindle force and moment, and the contact
/// points with the force each puts on the soil (send them with `Client.send_tire_contacts`).
#[pyclass(module = "vti", frozen)]
struct TireForces(RustTireForces);

#[pymethods]
impl TireForces {
    /// Force of the soil on the spindle, N (world frame).
    #[getter]
    fn spindle_force_n(&self) -> (f64, f64, f64) {
        let f = self.0.spindle_force_n;
        (f[0], f[1], f[2])
    }
    /// Its moment about the spindle centre, N·m.
    #[getter]
    fn spindle_moment_nm(&self) -> (f64, f64, f64) {
        let m = self.0.spindle_moment_nm;
        (m[0], m[1], m[2])
    }
    /// Largest penetration into the current surface, m.
    #[getter]
    fn max_penetration_m(&self) -> f64 {
        self.0.max_penetration_m
    }
    /// Bulldozing force at the rut front, N.
    #[getter]
    fn bulldozing_n(&self) -> f64 {
        self.0.bulldozing_n
    }
    /// The contact's normal damping, N·s/m (before `TractionParams.damping_scale`).
    #[getter]
    fn damping_n_s_m(&self) -> f64 {
        self.0.damping_n_s_m
    }
    /// Number of contact points.
    fn __len__(&self) -> usize {
        self.0.contacts.len()
    }
    /// Contact positions, (n, 3) float64.
    #[getter]
    fn position_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let v: Vec<f64> = self.0.contacts.iter().flat_map(|c| c.position_m).collect();
        Array2::from_shape_vec((self.0.contacts.len(), 3), v).expect("3 per point").into_pyarray(py)
    }
    /// Force each point puts on the soil, (n, 3) float32 (as sent).
    #[getter]
    fn force_n<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let v: Vec<f32> = self.0.contacts.iter().flat_map(|c| c.force_n).collect();
        Array2::from_shape_vec((self.0.contacts.len(), 3), v).expect("3 per point").into_pyarray(py)
    }
    /// Area each point stands for, (n,) float32.
    #[getter]
    fn area_m2<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_vec(py, self.0.contacts.iter().map(|c| c.area_m2).collect())
    }
    fn __repr__(&self) -> String {
        let f = self.0.spindle_force_n;
        format!(
            "TireForces(points={}, spindle_force_n=({:.1}, {:.1}, {:.1}), max_penetration_m={:.4})",
            self.0.contacts.len(),
            f[0],
            f[1],
            f[2],
            self.0.max_penetration_m
        )
    }
}

fn pose(
    centre_m: [f64; 3],
    velocity_m_s: [f64; 3],
    spin_angle_rad: f64,
    spin_rate_rad_s: f64,
    heading_rad: f64,
) -> PyResult<Pose> {
    let pose = Pose { centre_m, velocity_m_s, spin_angle_rad, spin_rate_rad_s, heading_rad };
    pose.validate().map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(pose)
}

fn check_dt(dt_s: f64) -> PyResult<f64> {
    if dt_s.is_finite() && dt_s > 0.0 && dt_s <= 1.0 {
        Ok(dt_s)
    } else {
        Err(PyValueError::new_err(format!("`dt_s` = {dt_s}: must be 0 < dt_s ≤ 1")))
    }
}

/// The rigid lugged reference tire (carcass and chevron lugs as surface points, each with its
/// Janosi memory). Defaults: the paper's tire.
#[pyclass(module = "vti")]
struct RigidTire(RustRigidTire);

#[pymethods]
impl RigidTire {
    #[new]
    #[pyo3(signature = (radius_m = None, width_m = None, lugs = None, lug_height_m = None, lug_width_m = None, chevron_deg = None, point_spacing_m = None))]
    fn new(
        radius_m: Option<f64>,
        width_m: Option<f64>,
        lugs: Option<u32>,
        lug_height_m: Option<f64>,
        lug_width_m: Option<f64>,
        chevron_deg: Option<f64>,
        point_spacing_m: Option<f64>,
    ) -> PyResult<Self> {
        let d = RigidTireSpec::default();
        let spec = RigidTireSpec {
            radius_m: radius_m.unwrap_or(d.radius_m),
            width_m: width_m.unwrap_or(d.width_m),
            lugs: lugs.unwrap_or(d.lugs),
            lug_height_m: lug_height_m.unwrap_or(d.lug_height_m),
            lug_width_m: lug_width_m.unwrap_or(d.lug_width_m),
            chevron_deg: chevron_deg.unwrap_or(d.chevron_deg),
            point_spacing_m: point_spacing_m.unwrap_or(d.point_spacing_m),
        };
        RustRigidTire::new(spec).map(RigidTire).map_err(|e| PyValueError::new_err(e.to_string()))
    }
    /// Outer radius (carcass + lugs), m.
    #[getter]
    fn outer_radius_m(&self) -> f64 {
        self.0.outer_radius_m()
    }
    /// Width, m.
    #[getter]
    fn width_m(&self) -> f64 {
        self.0.spec().width_m
    }
    /// Number of surface points.
    #[getter]
    fn points(&self) -> usize {
        self.0.points()
    }
    /// Contact with the patch at this pose over a tick of `dt_s`.
    #[pyo3(signature = (params, patch, centre_m, velocity_m_s, spin_angle_rad, spin_rate_rad_s, dt_s, heading_rad = 0.0))]
    fn contact(
        &mut self,
        params: &TractionParams,
        patch: &Patch,
        centre_m: [f64; 3],
        velocity_m_s: [f64; 3],
        spin_angle_rad: f64,
        spin_rate_rad_s: f64,
        dt_s: f64,
        heading_rad: f64,
    ) -> PyResult<TireForces> {
        let pose = pose(centre_m, velocity_m_s, spin_angle_rad, spin_rate_rad_s, heading_rad)?;
        Ok(TireForces(self.0.contact(&params.rust()?, &patch.0, &pose, check_dt(dt_s)?)))
    }
}

/// The flexible tire: a rigid rim inside a tread ring on a radial spring–damper bed; where the
/// soil pushes back harder than the bed, the tread deflects and the footprint flattens.
#[pyclass(module = "vti")]
struct FlexTire(RustFlexTire);

#[pymethods]
impl FlexTire {
    #[new]
    #[pyo3(signature = (radius_m = None, width_m = None, radial_stiffness_pa_m = None, radial_damping_pa_s_m = None, max_deflection_m = None, point_spacing_m = None))]
    fn new(
        radius_m: Option<f64>,
        width_m: Option<f64>,
        radial_stiffness_pa_m: Option<f64>,
        radial_damping_pa_s_m: Option<f64>,
        max_deflection_m: Option<f64>,
        point_spacing_m: Option<f64>,
    ) -> PyResult<Self> {
        let d = FlexTireSpec::default();
        let spec = FlexTireSpec {
            radius_m: radius_m.unwrap_or(d.radius_m),
            width_m: width_m.unwrap_or(d.width_m),
            radial_stiffness_pa_m: radial_stiffness_pa_m.unwrap_or(d.radial_stiffness_pa_m),
            radial_damping_pa_s_m: radial_damping_pa_s_m.unwrap_or(d.radial_damping_pa_s_m),
            max_deflection_m: max_deflection_m.unwrap_or(d.max_deflection_m),
            point_spacing_m: point_spacing_m.unwrap_or(d.point_spacing_m),
        };
        RustFlexTire::new(spec).map(FlexTire).map_err(|e| PyValueError::new_err(e.to_string()))
    }
    /// Undeflected outer radius, m.
    #[getter]
    fn outer_radius_m(&self) -> f64 {
        self.0.spec().radius_m
    }
    /// Width, m.
    #[getter]
    fn width_m(&self) -> f64 {
        self.0.spec().width_m
    }
    /// Number of surface points.
    #[getter]
    fn points(&self) -> usize {
        self.0.points()
    }
    /// Largest tread deflection after the last contact, m.
    #[getter]
    fn max_deflection_m(&self) -> f64 {
        self.0.max_deflection_m()
    }
    /// Length along the heading of the points in contact after the last contact, m.
    #[getter]
    fn contact_length_m(&self) -> f64 {
        self.0.contact_length_m()
    }
    /// Contact with the patch at this pose over a tick of `dt_s`.
    #[pyo3(signature = (params, patch, centre_m, velocity_m_s, spin_angle_rad, spin_rate_rad_s, dt_s, heading_rad = 0.0))]
    fn contact(
        &mut self,
        params: &TractionParams,
        patch: &Patch,
        centre_m: [f64; 3],
        velocity_m_s: [f64; 3],
        spin_angle_rad: f64,
        spin_rate_rad_s: f64,
        dt_s: f64,
        heading_rad: f64,
    ) -> PyResult<TireForces> {
        let pose = pose(centre_m, velocity_m_s, spin_angle_rad, spin_rate_rad_s, heading_rad)?;
        Ok(TireForces(self.0.contact(&params.rust()?, &patch.0, &pose, check_dt(dt_s)?)))
    }
}

/// A connection to one daemon instance (`vti serve`). Dropping it releases its wheels.
#[pyclass(module = "vti", unsendable)]
struct Client {
    inner: Option<RustClient<ipc::Service>>,
    timeout: Duration,
}

impl Client {
    fn get(&mut self) -> PyResult<&mut RustClient<ipc::Service>> {
        self.inner.as_mut().ok_or_else(|| VtiError::new_err("the client is closed"))
    }
}

#[pymethods]
impl Client {
    /// Connects to the daemon serving `instance`, waiting up to `timeout_s` for it to come up.
    /// `name` (≤ 31 bytes) is how the daemon's logs and `admin_clients` know this client.
    #[new]
    #[pyo3(signature = (instance = "default", name = "python", timeout_s = 10.0))]
    fn new(instance: &str, name: &str, timeout_s: f64) -> PyResult<Self> {
        let timeout = seconds("timeout_s", timeout_s)?;
        let inner = RustClient::<ipc::Service>::connect(instance, name, timeout).map_err(py_err)?;
        Ok(Client { inner: Some(inner), timeout })
    }

    /// The protocol version this package speaks.
    #[classattr]
    fn protocol_version() -> u32 {
        PROTOCOL_VERSION
    }

    /// Registers a wheel: `wheel_id` or any free one.
    #[pyo3(signature = (wheel_id = None))]
    fn register(&mut self, wheel_id: Option<u32>) -> PyResult<Registration> {
        let t = self.timeout;
        let r = self.get()?.register(wheel_id, t).map_err(py_err)?;
        Ok(Registration { wheel_id: r.wheel_id, start_tick: r.start_tick, spacing_m: r.spacing_m })
    }

    /// Releases a wheel this client registered.
    fn release(&mut self, wheel_id: u32) -> PyResult<()> {
        let t = self.timeout;
        self.get()?.release_wheel(wheel_id, t).map_err(py_err)
    }

    /// Sends a wheel's state for `tick` (the daemon answers with its patch). World frame, SI.
    #[pyo3(signature = (wheel_id, tick, position_m, radius_m, width_m, orientation_wxyz = [1.0, 0.0, 0.0, 0.0], linear_velocity_m_s = [0.0; 3], angular_velocity_rad_s = [0.0; 3], sim_time_s = 0.0))]
    fn send_state(
        &mut self,
        wheel_id: u32,
        tick: u64,
        position_m: [f64; 3],
        radius_m: f64,
        width_m: f64,
        orientation_wxyz: [f64; 4],
        linear_velocity_m_s: [f64; 3],
        angular_velocity_rad_s: [f64; 3],
        sim_time_s: f64,
    ) -> PyResult<()> {
        let state = WheelState {
            version: PROTOCOL_VERSION,
            wheel_id,
            tick,
            sim_time_s,
            position_m,
            orientation_wxyz,
            linear_velocity_m_s,
            angular_velocity_rad_s,
            radius_m,
            width_m,
        };
        self.get()?.send_wheel_state(&state).map_err(py_err)
    }

    /// Waits for the wheel's patch of `tick` (or a newer one).
    #[pyo3(signature = (wheel_id, tick, timeout_s = None))]
    fn wait_patch(&mut self, wheel_id: u32, tick: u64, timeout_s: Option<f64>) -> PyResult<Patch> {
        let t = match timeout_s {
            Some(s) => seconds("timeout_s", s)?,
            None => self.timeout,
        };
        let p = self.get()?.wait_patch(wheel_id, tick, t).map_err(py_err)?;
        Ok(Patch(p.clone()))
    }

    /// Sends a wheel's contacts for `tick`: `position_m` (n, 3), `force_n` (n, 3) the force on
    /// the soil, `area_m2` (n,), `slip_velocity_m_s` (n, 2) or None (zero).
    #[pyo3(signature = (wheel_id, tick, position_m, force_n, area_m2, slip_velocity_m_s = None))]
    fn send_contacts(
        &mut self,
        wheel_id: u32,
        tick: u64,
        position_m: PyReadonlyArray2<'_, f64>,
        force_n: PyReadonlyArray2<'_, f64>,
        area_m2: PyReadonlyArray1<'_, f64>,
        slip_velocity_m_s: Option<PyReadonlyArray2<'_, f64>>,
    ) -> PyResult<()> {
        let pos = rows::<3, f64>("position_m", &position_m)?;
        let force = rows::<3, f64>("force_n", &force_n)?;
        let n = pos.len();
        if force.len() != n {
            return Err(PyValueError::new_err(format!("`force_n` has {} rows: expected {n} (one per point)", force.len())));
        }
        let area = column("area_m2", &area_m2, n)?;
        let slip = match &slip_velocity_m_s {
            Some(s) => {
                let s = rows::<2, f64>("slip_velocity_m_s", s)?;
                if s.len() != n {
                    return Err(PyValueError::new_err(format!("`slip_velocity_m_s` has {} rows: expected {n}", s.len())));
                }
                s
            }
            None => vec![[0.0; 2]; n],
        };
        self.get()?
            .send_contacts_with(wheel_id, tick, n, |i| ContactPoint {
                position_m: pos[i],
                force_n: force[i].map(|v| v as f32),
                area_m2: area[i] as f32,
                slip_velocity_m_s: slip[i].map(|v| v as f32),
            })
            .map_err(py_err)
    }

    /// Sends the contacts a tire's `contact` gave, written straight into shared memory.
    fn send_tire_contacts(&mut self, wheel_id: u32, tick: u64, forces: &TireForces) -> PyResult<()> {
        let c = &forces.0.contacts;
        self.get()?.send_contacts_with(wheel_id, tick, c.len(), |i| c[i]).map_err(py_err)
    }

    /// Waits for the wheel's energy message of `tick`.
    #[pyo3(signature = (wheel_id, tick, timeout_s = None))]
    fn wait_energy(&mut self, wheel_id: u32, tick: u64, timeout_s: Option<f64>) -> PyResult<Energy> {
        let t = match timeout_s {
            Some(s) => seconds("timeout_s", s)?,
            None => self.timeout,
        };
        let e = self.get()?.wait_energy(wheel_id, tick, t).map_err(py_err)?;
        Ok(Energy {
            wheel_id: e.wheel_id,
            tick: e.tick,
            energy_step_j: e.energy_step_j,
            energy_total_j: e.energy_total_j,
            power_w: e.power_w,
            peak_sinkage_m: e.peak_sinkage_m,
            soil_step: e.soil_step,
        })
    }

    /// Patches and energy messages received for this client's wheels so far.
    fn received(&mut self) -> PyResult<(u64, u64)> {
        let r = self.get()?.received();
        Ok((r.patches, r.energy))
    }

    /// Closes the connection, releasing every wheel it holds.
    fn close(&mut self) {
        self.inner = None;
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(&mut self, _a: Py<PyAny>, _b: Py<PyAny>, _c: Py<PyAny>) {
        self.close();
    }
}

#[pymodule]
fn _vti(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Client>()?;
    m.add_class::<Registration>()?;
    m.add_class::<Energy>()?;
    m.add_class::<Patch>()?;
    m.add_class::<TractionParams>()?;
    m.add_class::<TireForces>()?;
    m.add_class::<RigidTire>()?;
    m.add_class::<FlexTire>()?;
    m.add_function(wrap_pyfunction!(traction, m)?)?;
    m.add_function(wrap_pyfunction!(bulldozing_force, m)?)?;
    for (name, e) in [
        ("VtiError", py.get_type::<VtiError>()),
        ("NoDaemon", py.get_type::<NoDaemon>()),
        ("VersionMismatch", py.get_type::<VersionMismatch>()),
        ("Timeout", py.get_type::<Timeout>()),
        ("Refused", py.get_type::<Refused>()),
        ("Rejected", py.get_type::<Rejected>()),
        ("Reconnected", py.get_type::<Reconnected>()),
    ] {
        m.add(name, e)?;
    }
    m.add("PROTOCOL_VERSION", PROTOCOL_VERSION)?;
    Ok(())
}
