//! The traction model and the tires as Python classes: `vti.TractionParams`, `vti.traction`
//! on arrays of points, `vti.bulldozing_force`, `vti.TireForces`, `vti.RigidTire`,
//! `vti.FlexTire`.

use crate::patch::Patch;
use crate::{column, rows};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use vti_tire::{
    bulldozing_force as rust_bulldozing, point_force, ContactSample, FlexTire as RustFlexTire, FlexTireSpec, Pose,
    RigidTire as RustRigidTire, RigidTireSpec, TireForces as RustTireForces, TireSpecError, TractionParams as RustTractionParams,
};

/// Parameters of the tire–soil interface (the soil's own properties come with the patch).
#[pyclass(module = "vti", get_all, set_all)]
#[derive(Clone, Copy)]
pub(crate) struct TractionParams {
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
pub(crate) fn traction<'py>(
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
pub(crate) fn bulldozing_force(
    width_m: f64,
    depth_m: f64,
    unit_weight_n_m3: f64,
    cohesion_pa: f64,
    friction_angle_rad: f64,
) -> f64 {
    rust_bulldozing(width_m, depth_m, unit_weight_n_m3, cohesion_pa, friction_angle_rad)
}

/// What one contact evaluation of a tire gave: the spindle force and moment, and the contact
/// points with the force each puts on the soil (send them with `Client.send_tire_contacts`).
#[pyclass(module = "vti", frozen)]
pub(crate) struct TireForces(pub(crate) RustTireForces);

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
    TireSpecError::check_dt(dt_s).map_err(|e| PyValueError::new_err(e.to_string()))
}

/// The rigid lugged reference tire (carcass and chevron lugs as surface points, each with its
/// Janosi memory). Defaults: the paper's tire.
#[pyclass(module = "vti")]
pub(crate) struct RigidTire(RustRigidTire);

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
pub(crate) struct FlexTire(RustFlexTire);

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
