//! Heightmap patches: what a traction model needs around one wheel.

use crate::terrain::{normal_from_slopes, Footprint, Terrain};

/// Which part of the terrain a patch covers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchRequest {
    /// World (x, y) of the patch centre, m.
    pub center_m: [f64; 2],
    /// Half extents along x and y, m.
    pub half_extent_m: [f64; 2],
    /// Half-size of the footprint a contact pressure acts on, m (for the contact stiffness,
    /// PHYSICS.md §5); about half the tire's contact width.
    pub footprint_half_size_m: f64,
}

/// One node of a patch (a column centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PatchNode {
    /// Surface height relative to the patch's `height_datum_m`, m.
    pub height_m: f32,
    /// Unit surface normal (x, y, z).
    pub normal: [f32; 3],
    /// Contact stiffness, Pa/m: pressure per unit penetration.
    pub stiffness_pa_m: f32,
    /// Contact damping, Pa·s/m (stiffness × viscous time).
    pub damping_pa_s_m: f32,
    /// Mohr–Coulomb cohesion, Pa.
    pub cohesion_pa: f32,
    /// Internal friction angle, rad.
    pub friction_angle_rad: f32,
    /// Janosi–Hanamoto shear modulus K, m.
    pub shear_modulus_k_m: f32,
    /// USCS class code (vti_soil::Uscs::code).
    pub uscs: u8,
    /// Driver stress of the column's top element now, Pa (the surface's equilibrium pressure).
    pub surface_stress_pa: f32,
}

/// A rectangular patch of nodes, row-major (x fastest).
#[derive(Debug, Clone, PartialEq)]
pub struct Patch {
    /// World (x, y) of node (0, 0), m.
    pub origin_m: [f64; 2],
    /// World height that node heights are relative to, m.
    pub height_datum_m: f64,
    /// Node spacing, m.
    pub spacing_m: f64,
    /// Nodes along x and y.
    pub size: [usize; 2],
    /// Tick of the terrain state the patch was cut from.
    pub tick: u64,
    /// The nodes.
    pub nodes: Vec<PatchNode>,
}

/// Why a patch could not be cut.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PatchError {
    /// Bad request numbers.
    #[error("patch request: `{field}` = {value} must be finite{extra}")]
    Bad { field: &'static str, value: f64, extra: &'static str },
    /// The request does not overlap the terrain.
    #[error("patch around ({x:.3}, {y:.3}) m does not overlap the terrain")]
    Outside { x: f64, y: f64 },
    /// A column the patch covers cannot be read (a tile that cannot come back from disk): no
    /// patch rather than one with made-up nodes.
    #[error("column ({i}, {j}) is unavailable: {cause}")]
    Unavailable { i: usize, j: usize, cause: crate::backend::Cause },
    /// The device could not cut or read the patch back (the device's own error, kept whole).
    #[error("device: {0}")]
    Device(crate::backend::Cause),
}

impl PatchError {
    /// Which of the backend's three kinds of failure this is.
    pub fn kind(&self) -> crate::backend::BackendErrorKind {
        use crate::backend::BackendErrorKind as K;
        match self {
            PatchError::Bad { .. } | PatchError::Outside { .. } => K::Input,
            PatchError::Unavailable { .. } => K::Tile,
            PatchError::Device(_) => K::Device,
        }
    }
}

impl Patch {
    /// Node (i, j).
    pub fn node(&self, i: usize, j: usize) -> &PatchNode {
        &self.nodes[j * self.size[0] + i]
    }
}

/// Validates a request and returns the inclusive column range (i0, i1, j0, j1) whose centres
/// lie in the requested rectangle (shared by every backend).
pub fn node_range(terrain: &Terrain, req: &PatchRequest) -> Result<(usize, usize, usize, usize), PatchError> {
    node_range_on(terrain.spacing(), terrain.size(), terrain.grid().origin_m, req)
}

/// [`node_range`] on a grid given by spacing, size and origin.
pub fn node_range_on(
    s: f64,
    [nx, ny]: [usize; 2],
    o: [f64; 2],
    req: &PatchRequest,
) -> Result<(usize, usize, usize, usize), PatchError> {
    for (field, value) in [("center_m[0]", req.center_m[0]), ("center_m[1]", req.center_m[1])] {
        if !value.is_finite() {
            return Err(PatchError::Bad { field, value, extra: "" });
        }
    }
    for (field, value) in [
        ("half_extent_m[0]", req.half_extent_m[0]),
        ("half_extent_m[1]", req.half_extent_m[1]),
        ("footprint_half_size_m", req.footprint_half_size_m),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(PatchError::Bad { field, value, extra: " and > 0" });
        }
    }
    let range = |c: f64, h: f64, o: f64, n: usize| -> Option<(usize, usize)> {
        let lo = ((c - h - o) / s - 0.5).ceil().max(0.0);
        let hi = ((c + h - o) / s - 0.5).floor().min(n as f64 - 1.0);
        (lo <= hi).then_some((lo as usize, hi as usize))
    };
    let outside = PatchError::Outside { x: req.center_m[0], y: req.center_m[1] };
    let (i0, i1) = range(req.center_m[0], req.half_extent_m[0], o[0], nx).ok_or(outside.clone())?;
    let (j0, j1) = range(req.center_m[1], req.half_extent_m[1], o[1], ny).ok_or(outside)?;
    Ok((i0, i1, j0, j1))
}

/// Height datum of a patch over the given columns: the undisturbed height of its centre column.
pub fn patch_datum(terrain: &Terrain, i0: usize, i1: usize, j0: usize, j1: usize) -> f64 {
    terrain.columns.undisturbed_m[terrain.column_index((i0 + i1) / 2, (j0 + j1) / 2)]
}

/// Cuts a patch from the terrain's current state.
pub fn extract(terrain: &Terrain, req: &PatchRequest) -> Result<Patch, PatchError> {
    let mut p = Patch { origin_m: [0.0; 2], height_datum_m: 0.0, spacing_m: 0.0, size: [0, 0], tick: 0, nodes: Vec::new() };
    extract_into(terrain, req, &mut p)?;
    Ok(p)
}

/// As [`extract`], reusing `out`'s node buffer.
pub fn extract_into(terrain: &Terrain, req: &PatchRequest, out: &mut Patch) -> Result<(), PatchError> {
    extract_from(&mut &*terrain, req, out)
}

/// What a patch needs of one column.
#[derive(Debug, Clone, Copy)]
pub struct ColumnView {
    pub undisturbed_m: f64,
    pub stiffness_pa_m: f64,
    pub viscous_time_s: f64,
    pub cohesion_pa: f64,
    pub friction_angle_rad: f64,
    pub janosi_k_m: f64,
    pub uscs: u8,
    pub surface_stress_pa: f32,
}

/// A grid of columns patches are cut from: one terrain, or a tiled world (whose accessors may
/// bring tiles in, hence `&mut`, and may fail: a patch is then refused, never made up).
pub trait ColumnSource {
    fn spacing(&self) -> f64;
    fn size(&self) -> [usize; 2];
    fn origin(&self) -> [f64; 2];
    fn tick(&self) -> u64;
    /// Current surface height of column (i, j).
    fn height(&mut self, i: usize, j: usize) -> Result<f64, PatchError>;
    /// The layers' contact-stiffness factors for a footprint of half-size `a_m` (computed
    /// once per patch).
    fn footprint(&self, a_m: f64) -> Footprint;
    /// The rest of what a node carries.
    fn column(&mut self, i: usize, j: usize, footprint: &Footprint) -> Result<ColumnView, PatchError>;
}

impl ColumnSource for &Terrain {
    fn spacing(&self) -> f64 {
        Terrain::spacing(self)
    }
    fn size(&self) -> [usize; 2] {
        Terrain::size(self)
    }
    fn origin(&self) -> [f64; 2] {
        self.grid().origin_m
    }
    fn tick(&self) -> u64 {
        self.tick
    }
    fn height(&mut self, i: usize, j: usize) -> Result<f64, PatchError> {
        Ok(self.columns.height_m[self.column_index(i, j)])
    }
    fn footprint(&self, a_m: f64) -> Footprint {
        Footprint::new(self.grid(), a_m)
    }
    fn column(&mut self, i: usize, j: usize, footprint: &Footprint) -> Result<ColumnView, PatchError> {
        Ok(column_view(self, i, j, footprint))
    }
}

/// What a patch node takes from column (i, j) of one terrain.
pub fn column_view(t: &Terrain, i: usize, j: usize, footprint: &Footprint) -> ColumnView {
    let top = t.soil_of(i, j, 0).params();
    let c = t.column_index(i, j);
    ColumnView {
        undisturbed_m: t.columns.undisturbed_m[c],
        stiffness_pa_m: t.contact_stiffness_for(i, j, footprint),
        viscous_time_s: top.viscous_time_s,
        cohesion_pa: top.cohesion_pa,
        friction_angle_rad: top.friction_angle_rad,
        janosi_k_m: top.janosi_k_m,
        uscs: top.uscs.code(),
        surface_stress_pa: t.elements.sigma_last_pa[c * t.layers()],
    }
}

/// Cuts a patch from any [`ColumnSource`] into `out` (reusing its node buffer).
pub fn extract_from(src: &mut impl ColumnSource, req: &PatchRequest, out: &mut Patch) -> Result<(), PatchError> {
    let (s, [nx, ny], o) = (src.spacing(), src.size(), src.origin());
    let (i0, i1, j0, j1) = node_range_on(s, [nx, ny], o, req)?;
    let footprint = src.footprint(req.footprint_half_size_m);
    let datum = src.column((i0 + i1) / 2, (j0 + j1) / 2, &footprint)?.undisturbed_m;
    let nodes = &mut out.nodes;
    nodes.clear();
    for j in j0..=j1 {
        for i in i0..=i1 {
            // Central differences inside, one-sided at the terrain's edge.
            let (ia, ib) = (i.saturating_sub(1), (i + 1).min(nx - 1));
            let (ja, jb) = (j.saturating_sub(1), (j + 1).min(ny - 1));
            let dzdx = (src.height(ib, j)? - src.height(ia, j)?) / ((ib - ia) as f64 * s);
            let dzdy = (src.height(i, jb)? - src.height(i, ja)?) / ((jb - ja) as f64 * s);
            let n = normal_from_slopes(dzdx, dzdy);
            let c = src.column(i, j, &footprint)?;
            let k = c.stiffness_pa_m;
            nodes.push(PatchNode {
                height_m: (src.height(i, j)? - datum) as f32,
                normal: n.map(|v| v as f32),
                stiffness_pa_m: k as f32,
                damping_pa_s_m: (k * c.viscous_time_s) as f32,
                cohesion_pa: c.cohesion_pa as f32,
                friction_angle_rad: c.friction_angle_rad as f32,
                shear_modulus_k_m: c.janosi_k_m as f32,
                uscs: c.uscs,
                surface_stress_pa: c.surface_stress_pa,
            });
        }
    }
    out.origin_m = [o[0] + (i0 as f64 + 0.5) * s, o[1] + (j0 as f64 + 0.5) * s];
    out.height_datum_m = datum;
    out.spacing_m = s;
    out.size = [i1 - i0 + 1, j1 - j0 + 1];
    out.tick = src.tick();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::TerrainGrid;
    use approx::assert_relative_eq;

    #[test]
    fn patch_covers_the_requested_rectangle_and_carries_soil_properties() {
        let t = crate::plain(TerrainGrid { columns: [20, 20], layers: 5, ..Default::default() }, |x, _| 0.5 + 0.2 * x).unwrap();
        let req = PatchRequest { center_m: [0.25, 0.25], half_extent_m: [0.1, 0.05], footprint_half_size_m: 0.1 };
        let p = extract(&t, &req).unwrap();
        assert_eq!(p.size, [8, 4]);
        assert!(p.origin_m[0] >= 0.15 && p.origin_m[0] < 0.15 + 0.0254, "first node centre inside the rectangle");
        let n = p.node(3, 2);
        assert_eq!(n.uscs, vti_soil::Uscs::CL.code());
        assert_relative_eq!(n.cohesion_pa, 12.9e3);
        assert_relative_eq!(n.shear_modulus_k_m, 0.006);
        assert_relative_eq!(n.normal[0], -0.2 / (1.04f32).sqrt(), max_relative = 1e-5);
        // Heights relative to the datum reproduce the plane.
        let (x, _) = (p.origin_m[0] + 3.0 * p.spacing_m, 0.0);
        assert_relative_eq!(p.height_datum_m + n.height_m as f64, 0.5 + 0.2 * x, max_relative = 1e-6);
        assert_relative_eq!(n.damping_pa_s_m / n.stiffness_pa_m, 0.05, max_relative = 1e-5);
    }

    #[test]
    fn requests_off_the_terrain_or_malformed_are_refused() {
        let t = crate::plain(TerrainGrid { columns: [4, 4], layers: 2, ..Default::default() }, |_, _| 0.0).unwrap();
        let ok = PatchRequest { center_m: [0.05, 0.05], half_extent_m: [0.05, 0.05], footprint_half_size_m: 0.05 };
        assert!(matches!(extract(&t, &PatchRequest { center_m: [9.0, 0.05], ..ok }), Err(PatchError::Outside { .. })));
        let err = extract(&t, &PatchRequest { half_extent_m: [f64::NAN, 0.1], ..ok }).unwrap_err();
        assert!(err.to_string().contains("half_extent_m[0]"), "{err}");
    }
}
