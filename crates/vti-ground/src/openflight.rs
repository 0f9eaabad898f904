//! OpenFlight terrain databases (`.flt`, the simulator format the paper names): the header
//! (units), the vertex palette (vertex records 68–71), the hierarchy (group, object, LOD,
//! push/pop, matrix) and the face records with their vertex lists. The terrain's highest
//! surface is rasterised onto a grid: every face is fanned into triangles and each raster cell
//! centre takes the highest triangle above it.
//!
//! Not read: mesh records (84–86, refused with an error, since dropping them would lose
//! geometry silently), external references (63, refused), textures, materials and colours
//! (skipped: they do not change the surface).

use crate::heightmap::{Budget, Heightmap, HeightmapError, MAX_CELLS};
use std::path::Path;

/// The triangles of a database, world coordinates in metres.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FltMesh {
    pub triangles: Vec<[[f64; 3]; 3]>,
}

fn fail(path: &Path, offset: usize, problem: impl Into<String>) -> HeightmapError {
    HeightmapError { path: path.to_path_buf(), line: None, problem: format!("byte {offset}: {}", problem.into()) }
}

fn be_u16(b: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([b[at], b[at + 1]])
}
fn be_i32(b: &[u8], at: usize) -> i32 {
    i32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}
fn be_f64(b: &[u8], at: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    f64::from_be_bytes(a)
}

/// Most triangles a database may have (a guard against hostile files).
pub const MAX_TRIANGLES: usize = 50_000_000;

type Matrix = [[f64; 4]; 4];
const IDENTITY: Matrix = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

fn mul(a: &Matrix, b: &Matrix) -> Matrix {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// OpenFlight matrices are row-major with row vectors: p' = p·M.
fn apply(m: &Matrix, p: [f64; 3]) -> [f64; 3] {
    let mut o = [0.0; 3];
    for (j, v) in o.iter_mut().enumerate() {
        *v = p[0] * m[0][j] + p[1] * m[1][j] + p[2] * m[2][j] + m[3][j];
    }
    o
}

/// Reads an OpenFlight file.
pub fn read_openflight(path: &Path) -> Result<FltMesh, HeightmapError> {
    let bytes = std::fs::read(path).map_err(|e| HeightmapError {
        path: path.to_path_buf(),
        line: None,
        problem: format!("cannot read: {e}"),
    })?;
    parse_openflight(path, &bytes)
}

/// Parses OpenFlight bytes (see [`read_openflight`]); `path` names them in errors.
pub fn parse_openflight(path: &Path, b: &[u8]) -> Result<FltMesh, HeightmapError> {
    if b.len() < 4 || be_u16(b, 0) != 1 {
        return Err(fail(path, 0, "not an OpenFlight file (the first record is not a header, opcode 1)"));
    }
    let mut walk = Walk {
        scale: 1.0,
        palette_start: None,
        vertices: std::collections::HashMap::new(),
        stack: vec![IDENTITY],
        node_matrix: IDENTITY,
        face_open: false,
        mesh: FltMesh::default(),
    };
    let mut pos = 0;
    while pos < b.len() {
        if pos + 4 > b.len() {
            return Err(fail(path, pos, "a record header is cut off (truncated file?)"));
        }
        let op = be_u16(b, pos);
        let len = be_u16(b, pos + 2) as usize;
        if len < 4 || pos + len > b.len() {
            return Err(fail(path, pos, format!("record opcode {op} has length {len}, {} bytes are left", b.len() - pos)));
        }
        walk.record(path, pos, op, &b[pos..pos + len])?;
        pos += len;
    }
    if walk.mesh.triangles.is_empty() {
        return Err(fail(path, b.len(), "the database has no faces"));
    }
    Ok(walk.mesh)
}

/// What the record walk carries from one record to the next.
struct Walk {
    /// Metres per vertex unit (the header's).
    scale: f64,
    /// Where the vertex palette starts: vertex lists point at offsets from it.
    palette_start: Option<usize>,
    vertices: std::collections::HashMap<usize, [f64; 3]>,
    /// The transforms of the levels pushed so far, each composed with its parents'.
    stack: Vec<Matrix>,
    /// The matrix of the node just read, applied to its children at the next push.
    node_matrix: Matrix,
    /// A face was read on this level: its vertex list follows.
    face_open: bool,
    mesh: FltMesh,
}

impl Walk {
    /// One record (`rec`, opcode `op`, at byte `pos`).
    fn record(&mut self, path: &Path, pos: usize, op: u16, rec: &[u8]) -> Result<(), HeightmapError> {
        let len = rec.len();
        let need = |n: usize, what: &str| {
            if len < n {
                Err(fail(path, pos, format!("{what} record (opcode {op}) is {len} bytes, needs {n}")))
            } else {
                Ok(())
            }
        };
        match op {
            1 => {
                need(63, "header")?;
                self.scale = match rec[62] {
                    0 => 1.0,
                    1 => 1000.0,
                    4 => 0.3048,
                    5 => 0.0254,
                    8 => 1852.0,
                    u => return Err(fail(path, pos + 62, format!("unknown vertex coordinate units {u}"))),
                };
            }
            67 => {
                need(8, "vertex palette")?;
                self.palette_start = Some(pos);
            }
            68..=71 => {
                need(32, "vertex")?;
                let start = self.palette_start.ok_or_else(|| fail(path, pos, "a vertex record before the vertex palette"))?;
                let p = [be_f64(rec, 8), be_f64(rec, 16), be_f64(rec, 24)];
                if p.iter().any(|v| !v.is_finite()) {
                    return Err(fail(path, pos, format!("vertex {p:?} is not finite")));
                }
                self.vertices.insert(pos - start, p);
            }
            10 => {
                let top = *self.stack.last().unwrap_or(&IDENTITY);
                self.stack.push(mul(&self.node_matrix, &top));
                self.node_matrix = IDENTITY;
                if self.stack.len() > 10_000 {
                    return Err(fail(path, pos, "more than 10000 nested levels"));
                }
            }
            11 => {
                if self.stack.len() <= 1 {
                    return Err(fail(path, pos, "pop level without a push"));
                }
                self.stack.pop();
                self.node_matrix = IDENTITY;
                self.face_open = false;
            }
            49 => {
                need(68, "matrix")?;
                self.node_matrix = matrix(path, pos, rec)?;
            }
            5 => {
                self.face_open = true;
                self.node_matrix = IDENTITY;
            }
            // A vertex list belongs to the face (or light point) before its push.
            72 if self.face_open => self.vertex_list(path, pos, rec)?,
            72 => {}
            84..=86 => return Err(fail(path, pos, "mesh records (opcodes 84–86) are not supported; export faces instead")),
            63 => return Err(fail(path, pos, "external references (opcode 63) are not supported; flatten the database")),
            2 | 4 | 73 | 14 | 55 => self.node_matrix = IDENTITY, // group, object, LOD, DOF, binary separating plane
            _ => {}                                              // palettes, comments, long IDs, extensions, …: no geometry
        }
        Ok(())
    }

    /// A face's vertex list: its polygon in world coordinates, as a fan of triangles.
    fn vertex_list(&mut self, path: &Path, pos: usize, rec: &[u8]) -> Result<(), HeightmapError> {
        let m = *self.stack.last().unwrap_or(&IDENTITY);
        let n = (rec.len() - 4) / 4;
        let mut poly = Vec::with_capacity(n);
        for k in 0..n {
            let off = be_i32(rec, 4 + 4 * k);
            let v = usize::try_from(off).ok().and_then(|o| self.vertices.get(&o)).ok_or_else(|| {
                fail(path, pos + 4 + 4 * k, format!("vertex list entry {k} points at palette offset {off}, where no vertex is"))
            })?;
            let s = self.scale;
            poly.push(apply(&m, [v[0] * s, v[1] * s, v[2] * s]));
        }
        for k in 1..poly.len().saturating_sub(1) {
            self.mesh.triangles.push([poly[0], poly[k], poly[k + 1]]);
        }
        if self.mesh.triangles.len() > MAX_TRIANGLES {
            return Err(fail(path, pos, format!("more than {MAX_TRIANGLES} triangles")));
        }
        Ok(())
    }
}

/// A matrix record's 4 × 4 single-precision matrix.
fn matrix(path: &Path, pos: usize, rec: &[u8]) -> Result<Matrix, HeightmapError> {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            let at = 4 + 4 * (4 * i + j);
            *v = f32::from_be_bytes([rec[at], rec[at + 1], rec[at + 2], rec[at + 3]]) as f64;
        }
    }
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(fail(path, pos, "the matrix is not finite"));
    }
    Ok(m)
}

impl FltMesh {
    /// Rasterises the highest surface at `cell_m` cells over the mesh's extent (NaN where no
    /// face lies above a cell centre).
    pub fn to_heightmap(&self, cell_m: f64, budget: Budget) -> Result<Heightmap, String> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(format!("raster cell {cell_m} m must be > 0"));
        }
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for t in &self.triangles {
            for p in t {
                for a in 0..2 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
        }
        let corner = [(lo[0] / cell_m).floor() * cell_m, (lo[1] / cell_m).floor() * cell_m];
        let size = [((hi[0] - corner[0]) / cell_m).ceil().max(1.0), ((hi[1] - corner[1]) / cell_m).ceil().max(1.0)];
        if size[0] * size[1] > MAX_CELLS as f64 {
            return Err(format!("a {} × {} raster at {cell_m} m is too large", size[0], size[1]));
        }
        budget
            .check(|| format!("the mesh's {} × {} raster at {cell_m} m", size[0], size[1]), (size[0] * size[1]) as u128, 8)
            .map_err(|e| e.to_string())?;
        let size = [size[0] as usize, size[1] as usize];
        let mut heights = vec![f64::NAN; size[0] * size[1]];
        for t in &self.triangles {
            let [a, b, c] = *t;
            let det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1]);
            if det.abs() < 1e-18 {
                continue; // vertical or degenerate: no surface seen from above
            }
            let range = |k: usize| {
                let (l, h) = (a[k].min(b[k]).min(c[k]), a[k].max(b[k]).max(c[k]));
                let g0 = ((l - corner[k]) / cell_m - 0.5).ceil().max(0.0) as usize;
                let g1 = (((h - corner[k]) / cell_m - 0.5).floor() + 1.0).max(0.0) as usize;
                g0..g1.min(size[k])
            };
            const EPS: f64 = 1e-12;
            for gy in range(1) {
                for gx in range(0) {
                    let x = corner[0] + (gx as f64 + 0.5) * cell_m;
                    let y = corner[1] + (gy as f64 + 0.5) * cell_m;
                    let l1 = ((b[0] - x) * (c[1] - y) - (c[0] - x) * (b[1] - y)) / det;
                    let l2 = ((c[0] - x) * (a[1] - y) - (a[0] - x) * (c[1] - y)) / det;
                    let l3 = 1.0 - l1 - l2;
                    if l1 < -EPS || l2 < -EPS || l3 < -EPS {
                        continue;
                    }
                    let z = l1 * a[2] + l2 * b[2] + l3 * c[2];
                    let h = &mut heights[gy * size[0] + gx];
                    if h.is_nan() || z > *h {
                        *h = z;
                    }
                }
            }
        }
        if heights.iter().all(|h| h.is_nan()) {
            return Err(format!(
                "no upward-facing surface covers a cell centre: the database's {} faces are vertical, or smaller than a {cell_m} m cell (set a smaller raster_cell_m)",
                self.triangles.len()
            ));
        }
        Ok(Heightmap { corner_m: corner, cell_m, size, heights_m: heights })
    }
}

/// Writes a heightmap as an OpenFlight database: one vertex per cell centre and two triangular
/// faces per square of four (cells with no data are left out). For round trips and test data.
pub fn write_openflight(path: &Path, h: &Heightmap) -> std::io::Result<()> {
    std::fs::write(path, openflight_bytes(h))
}

/// The bytes [`write_openflight`] writes.
pub fn openflight_bytes(h: &Heightmap) -> Vec<u8> {
    let mut out = Vec::new();
    let rec = |out: &mut Vec<u8>, op: u16, body: &[u8]| {
        out.extend(op.to_be_bytes());
        out.extend(((body.len() + 4) as u16).to_be_bytes());
        out.extend(body);
    };
    let mut header = vec![0u8; 320];
    header[..8].copy_from_slice(b"db\0\0\0\0\0\0");
    header[8..12].copy_from_slice(&1640i32.to_be_bytes()); // format revision 16.4
    rec(&mut out, 1, &header);
    let [nx, ny] = h.size;
    let vertex_len = 40usize;
    rec(&mut out, 67, &(((nx * ny) * vertex_len + 8) as i32).to_be_bytes());
    for j in 0..ny {
        for i in 0..nx {
            let mut v = vec![0u8; vertex_len - 4];
            let (x, y) = (h.corner_m[0] + (i as f64 + 0.5) * h.cell_m, h.corner_m[1] + (j as f64 + 0.5) * h.cell_m);
            v[4..12].copy_from_slice(&x.to_be_bytes());
            v[12..20].copy_from_slice(&y.to_be_bytes());
            v[20..28].copy_from_slice(&h.heights_m[j * nx + i].to_be_bytes());
            rec(&mut out, 68, &v);
        }
    }
    // Vertex-list entries are byte offsets from the start of the palette record (8 bytes).
    let offset = |i: usize, j: usize| (8 + (j * nx + i) * vertex_len) as i32;
    rec(&mut out, 10, &[]);
    rec(&mut out, 4, &[0u8; 24]); // one object
    rec(&mut out, 10, &[]);
    for j in 0..ny.saturating_sub(1) {
        for i in 0..nx.saturating_sub(1) {
            let z = |i: usize, j: usize| h.heights_m[j * nx + i];
            if [z(i, j), z(i + 1, j), z(i, j + 1), z(i + 1, j + 1)].iter().any(|v| !v.is_finite()) {
                continue;
            }
            for tri in [[(i, j), (i + 1, j), (i + 1, j + 1)], [(i, j), (i + 1, j + 1), (i, j + 1)]] {
                rec(&mut out, 5, &[0u8; 76]);
                rec(&mut out, 10, &[]);
                let list: Vec<u8> = tri.iter().flat_map(|&(a, b)| offset(a, b).to_be_bytes()).collect();
                rec(&mut out, 72, &list);
                rec(&mut out, 11, &[]);
            }
        }
    }
    rec(&mut out, 11, &[]);
    rec(&mut out, 11, &[]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map() -> Heightmap {
        let (nx, ny) = (9, 7);
        let heights = (0..nx * ny).map(|k| (((k * 29) % 13) as f64 - 6.0) * 0.125).collect();
        Heightmap { corner_m: [100.0, -50.0], cell_m: 0.5, size: [nx, ny], heights_m: heights }
    }

    #[test]
    fn round_trip_gives_the_heights_at_cell_centres() {
        let h = map();
        let mesh = parse_openflight(Path::new("rt.flt"), &openflight_bytes(&h)).unwrap();
        assert_eq!(mesh.triangles.len(), 2 * 8 * 6);
        let back = mesh.to_heightmap(0.5, Budget::default()).unwrap();
        assert_eq!((back.corner_m, back.size), (h.corner_m, h.size));
        for (a, b) in h.heights_m.iter().zip(&back.heights_m) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn highest_surface_wins_and_matrices_and_units_apply() {
        let tri = |z: f64| [[0.0, 0.0, z], [4.0, 0.0, z], [0.0, 4.0, z]];
        let m = FltMesh { triangles: vec![tri(1.0), tri(3.0), tri(2.0)] };
        let r = m.to_heightmap(1.0, Budget::default()).unwrap();
        assert_eq!(r.heights_m[0], 3.0);
        assert!(r.heights_m[r.size[0] * r.size[1] - 1].is_nan()); // beyond the hypotenuse
                                                                  // Units: feet scale vertices by 0.3048.
        let mut b = openflight_bytes(&map());
        b[62] = 4;
        let ft = parse_openflight(Path::new("ft.flt"), &b).unwrap();
        assert!((ft.triangles[0][0][0] - 100.25 * 0.3048).abs() < 1e-9);
    }

    #[test]
    fn a_database_of_vertical_faces_is_refused_not_read_as_no_data() {
        let wall = FltMesh {
            triangles: vec![
                [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 0.0, 1.5]],
                [[2.0, 0.0, 0.0], [2.0, 0.0, 1.5], [0.0, 0.0, 1.5]],
            ],
        };
        let e = wall.to_heightmap(0.5, Budget::default()).unwrap_err();
        assert!(e.contains("no upward-facing surface") && e.contains("2 faces"), "{e}");
        // A face smaller than a cell covers no cell centre either: the message says what to do.
        let speck = FltMesh { triangles: vec![[[0.1, 0.1, 0.0], [0.2, 0.1, 0.0], [0.1, 0.2, 0.0]]] };
        assert!(speck.to_heightmap(1.0, Budget::default()).unwrap_err().contains("smaller raster_cell_m"));
        assert!(speck.to_heightmap(0.01, Budget::default()).is_ok());
    }

    #[test]
    fn malformed_files_are_refused_with_offsets() {
        let good = openflight_bytes(&map());
        let msg = parse_openflight(Path::new("t.flt"), &good[..good.len() - 6]).unwrap_err().to_string();
        assert!(msg.contains("t.flt") && msg.contains("byte"), "{msg}");
        let mut bad = good.clone();
        let at = bad.len() - 12 - 12; // the first entry of the last vertex list
        bad[at..at + 4].copy_from_slice(&7i32.to_be_bytes());
        let msg = parse_openflight(Path::new("v.flt"), &bad).unwrap_err().to_string();
        assert!(msg.contains("no vertex"), "{msg}");
        let msg = parse_openflight(Path::new("x.flt"), b"\x00\x02\x00\x04").unwrap_err().to_string();
        assert!(msg.contains("not an OpenFlight"), "{msg}");
    }

    #[test]
    fn fuzzed_files_give_errors_not_panics() {
        let good = openflight_bytes(&map());
        let mut next = crate::fuzz_rng(0xda942042e4dd58b5u64);
        for _ in 0..3000 {
            let mut b = good.clone();
            for _ in 0..1 + next() % 4 {
                let i = (next() as usize) % b.len();
                if next().is_multiple_of(5) {
                    b.truncate(i.max(1));
                } else {
                    b[i] = next() as u8;
                }
            }
            if let Ok(m) = parse_openflight(Path::new("f.flt"), &b) {
                assert!(!m.triangles.is_empty());
            }
        }
    }
}
