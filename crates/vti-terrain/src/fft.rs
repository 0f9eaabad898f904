//! The fast CPU stress path: each layer's stress is the 2-D convolution of the surface tractions
//! with that layer's influence table, done with real FFTs (f32).
//!
//! Exactness: the kernel is the same cell-integrated table the direct path uses, truncated at
//! the same reach, and the transform size per axis (P ≥ the span from the loaded columns to the
//! far edge of the output, plus the reach R, on either side) rules out wrap-around, so the
//! result equals the direct sum up to f32 rounding (≲1e-6 of the layer's peak; tested).
//! Determinism: each layer is transformed by one thread with fixed plans, so the result does not
//! depend on the thread count.

use crate::cpu::Region;
use crate::loads::LoadedCell;
use crate::tables::{signs, InfluenceTables, ENTRY};
use rayon::prelude::*;
use realfft::num_complex::Complex;
use realfft::{RealFftPlanner, RealToComplex};
use std::sync::Arc;

type C32 = Complex<f32>;

/// Index map of the y-kernel from the x-kernel: T_y(di, dj)[c] = T_x(dj, di)[SWAP[c]].
const SWAP: [usize; 6] = [1, 0, 2, 3, 5, 4];

/// Smallest n ≥ m that rustfft transforms fast: 2^a·3^b, or 2^a·3^b·5 with a ≥ 3. Its AVX
/// kernels cover those; a 5² or a 5 beside a small power of two (25, 30, 45, 50, 90, 100, …)
/// falls to scalar butterflies at 2–4× the time per point (rustfft 6.4 and realfft 3.5 on the
/// project's 2-core AMD EPYC, f32: 90 points 2.3 ns a point where 96 take 0.93; BENCHMARKS.md),
/// so the next such size is faster even where it is longer. A fixed rule, so a region's
/// transform size, and with it every bit of the result, is the same on every machine.
pub fn good_size(m: usize) -> usize {
    let mut n = m.max(1);
    loop {
        let mut r = n;
        let mut powers = [0u32; 3];
        for (p, e) in [2, 3, 5].into_iter().zip(&mut powers) {
            while r.is_multiple_of(p) {
                r /= p;
                *e += 1;
            }
        }
        if r == 1 && (powers[2] == 0 || (powers[2] == 1 && powers[0] >= 3)) {
            return n;
        }
        n += 1;
    }
}

/// A 2-D real FFT of px × py (row-major real input; spectrum stored column-major as
/// `h = px/2+1` columns of `py` complex values).
struct Fft2 {
    px: usize,
    py: usize,
    h: usize,
    r2c: Arc<dyn RealToComplex<f32>>,
    /// The rows' inverse: a complex transform of px, two real rows at once.
    row_inv: Arc<dyn rustfft::Fft<f32>>,
    col_fwd: Arc<dyn rustfft::Fft<f32>>,
    col_inv: Arc<dyn rustfft::Fft<f32>>,
}

/// Per-thread scratch of an [`Fft2`].
struct Scratch {
    row: Vec<f32>,
    row_spec: Vec<C32>,
    /// The second row's half spectrum of an inverse's pair of rows, and the two as one
    /// complex row (px).
    row_spec2: Vec<C32>,
    pair: Vec<C32>,
    real: Vec<C32>,
    col: Vec<C32>,
    spec: Vec<C32>,
}

impl std::fmt::Debug for Fft2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Fft2({}×{})", self.px, self.py)
    }
}

impl Fft2 {
    fn new(px: usize, py: usize) -> Fft2 {
        let mut rp = RealFftPlanner::<f32>::new();
        let mut cp = rustfft::FftPlanner::<f32>::new();
        Fft2 {
            px,
            py,
            h: px / 2 + 1,
            r2c: rp.plan_fft_forward(px),
            row_inv: cp.plan_fft_inverse(px),
            col_fwd: cp.plan_fft_forward(py),
            col_inv: cp.plan_fft_inverse(py),
        }
    }

    fn scratch(&self) -> Scratch {
        let real = self.r2c.get_scratch_len().max(self.row_inv.get_inplace_scratch_len());
        let col = self.col_fwd.get_inplace_scratch_len().max(self.col_inv.get_inplace_scratch_len());
        Scratch {
            row: vec![0.0; self.px],
            row_spec: vec![C32::default(); self.h],
            row_spec2: vec![C32::default(); self.h],
            pair: vec![C32::default(); self.px],
            real: vec![C32::default(); real],
            col: vec![C32::default(); col],
            spec: vec![C32::default(); self.h * self.py],
        }
    }

    /// Forward transform of `input` (px·py, row-major) into `spec` (h·py, column-major). A
    /// row of zeros (most rows of a load field: the loads cover a few rows of their region)
    /// has a spectrum of zeros, written without its transform.
    #[allow(
        clippy::expect_used,
        reason = "the buffers are made with the plan's own sizes; realfft fails only on a size mismatch"
    )]
    fn forward(&self, input: &[f32], spec: &mut [C32], s: &mut Scratch) {
        for y in 0..self.py {
            let row = &input[y * self.px..(y + 1) * self.px];
            if row.iter().all(|&v| v == 0.0) {
                for x in 0..self.h {
                    spec[x * self.py + y] = C32::default();
                }
                continue;
            }
            s.row.copy_from_slice(row);
            self.r2c.process_with_scratch(&mut s.row, &mut s.row_spec, &mut s.real).expect("sizes match the plan");
            for (x, v) in s.row_spec.iter().enumerate() {
                spec[x * self.py + y] = *v;
            }
        }
        self.col_fwd.process_with_scratch(spec, &mut s.col);
    }

    /// Inverse transform of `s.spec` (destroyed), unnormalised: the first `width` values of
    /// each of its first `rows` rows into `out`, row y at `out[y·stride..]` (`width` ≤ px ≤
    /// `stride` for the whole grid, or `width` = `stride` for a region's plane). Rows past
    /// `rows` (the zero padding) are not computed.
    ///
    /// The columns' inverse, then the rows two at a time: rows a and b are real, so one
    /// complex inverse of A + i·B (their spectra made whole by Hermitian symmetry,
    /// X[px − k] = X[k]*) has a for its real part and b for its imaginary part — one complex
    /// transform of px for two real ones (realfft's, a scalar pre-pass and a complex
    /// transform of px/2 each: rustfft's AVX kernels do the whole length faster).
    fn inverse(&self, s: &mut Scratch, rows: usize, out: &mut [f32], stride: usize, width: usize) {
        self.col_inv.process_with_scratch(&mut s.spec, &mut s.col);
        let (px, py, h) = (self.px, self.py, self.h);
        let rows = rows.min(py);
        for y in (0..rows).step_by(2) {
            // Row y's half spectrum, and row y + 1's (0 past the last row).
            let (a, b) = (&mut s.row_spec, &mut s.row_spec2);
            for (d, v) in a.iter_mut().zip(s.spec[y..].iter().step_by(py)) {
                *d = *v;
            }
            if y + 1 < rows {
                for (d, v) in b.iter_mut().zip(s.spec[y + 1..].iter().step_by(py)) {
                    *d = *v;
                }
            } else {
                b.fill(C32::default());
            }
            // A real signal's DC (and, for even px, Nyquist) bins are real; drop rounding
            // residue (it would leak from one row into the other).
            for x in [0, h - 1].into_iter().filter(|&x| x == 0 || px % 2 == 0) {
                a[x].im = 0.0;
                b[x].im = 0.0;
            }
            // Z[k] = A[k] + i·B[k]: (Ar − Bi) + i(Ai + Br) for k < h, and from the conjugates
            // A[px − k]*, B[px − k]* above: (Ar + Bi) + i(Br − Ai).
            let (lower, upper) = s.pair.split_at_mut(h);
            for ((z, a), b) in lower.iter_mut().zip(a.iter()).zip(b.iter()) {
                *z = C32::new(a.re - b.im, a.im + b.re);
            }
            for (z, (a, b)) in upper.iter_mut().rev().zip(a[1..].iter().zip(&b[1..])) {
                *z = C32::new(a.re + b.im, b.re - a.im);
            }
            self.row_inv.process_with_scratch(&mut s.pair, &mut s.real);
            let z = &s.pair[..width];
            let tail = &mut out[y * stride..];
            let (row_a, rest) = tail.split_at_mut(stride.min(tail.len()));
            if y + 1 < rows {
                for ((z, a), b) in z.iter().zip(&mut row_a[..width]).zip(&mut rest[..width]) {
                    *a = z.re;
                    *b = z.im;
                }
            } else {
                for (z, a) in z.iter().zip(&mut row_a[..width]) {
                    *a = z.re;
                }
            }
        }
    }
}

/// Kernel spectra for one transform size and truncation, of the stress components `comps`
/// only (the CPU step's driver stress: σ_zz alone, or the three normal components): per layer,
/// 3 × `comps.len()` spectra (normal, tangential-x, tangential-y loads, each component in
/// `comps` order), pre-scaled by 1/(px·py); and, made on the first step with a traction off the
/// grid axes, 2 × `comps.len()` per heading harmonic (its cosine and sine kernels,
/// docs/PHYSICS.md §2.5). Each spectrum is the one a set of all six components holds, to the
/// bit; a set of fewer costs that many fewer transforms (σ_zz alone: a sixth).
#[derive(Debug)]
struct Kernels {
    /// (px, py, rx, ry, the components as a bit mask).
    key: (usize, usize, usize, usize, u8),
    comps: Vec<usize>,
    fft: Fft2,
    spectra: Vec<C32>,
    harmonic: std::sync::OnceLock<Vec<C32>>,
}

/// The bit mask of stress components `comps`.
fn comp_mask(comps: &[usize]) -> u8 {
    comps.iter().fold(0, |m, &c| m | 1 << c)
}

impl Kernels {
    fn new(tables: &InfluenceTables, px: usize, py: usize, rx: usize, ry: usize, comps: &[usize]) -> Kernels {
        let fft = Fft2::new(px, py);
        let nc = comps.len();
        // Load field f (normal, tangential-x, tangential-y) of component c: the normal kernel's
        // table component c, the x kernel's 6 + c, the y kernel the x kernel transposed.
        let spectra = Self::transform(tables, &fft, (rx, ry), 3 * nc, |kernel| {
            let (f, c) = (kernel / nc, comps[kernel % nc]);
            if f == 0 {
                (c, false)
            } else {
                (6 + c, f == 2)
            }
        });
        let key = (px, py, rx, ry, comp_mask(comps));
        Kernels { key, comps: comps.to_vec(), fft, spectra, harmonic: std::sync::OnceLock::new() }
    }

    /// Bytes of spectra held.
    fn bytes(&self) -> usize {
        (self.spectra.len() + self.harmonic.get().map_or(0, Vec::len)) * size_of::<C32>()
    }

    /// The harmonics' spectra (per harmonic and layer: the cosine kernel's components, then
    /// the sine kernel's), made once.
    fn harmonic(&self, tables: &InfluenceTables) -> &[C32] {
        self.harmonic.get_or_init(|| {
            let nc = self.comps.len();
            let per = 2 * nc * (tables.harmonics() - 1);
            let (rx, ry) = (self.key.2, self.key.3);
            // Field f: harmonic f / 2's cosine kernel (even f) or sine kernel (the cosine one
            // transposed).
            Self::transform(tables, &self.fft, (rx, ry), per, |kernel| {
                let (f, c) = (kernel / nc, self.comps[kernel % nc]);
                (ENTRY + 6 * (f / 2) + c, f % 2 == 1)
            })
        })
    }

    /// `per` spectra a layer: kernel m is table component `at(m).0` of each entry, read at the
    /// exchanged offset and transposed when `at(m).1` (the y kernel from the x kernel).
    fn transform(
        tables: &InfluenceTables,
        fft: &Fft2,
        (rx, ry): (usize, usize),
        per: usize,
        at: impl Fn(usize) -> (usize, bool) + Sync,
    ) -> Vec<C32> {
        let (px, py) = (fft.px, fft.py);
        let (nz, hs) = (tables.layers(), tables.harmonic_stride());
        let n = fft.h * py;
        let mut spectra = vec![C32::default(); nz * per * n];
        let norm = 1.0 / (px * py) as f32;
        // Component `comp` of layer k at offset (|di|, |dj|): the base entries below ENTRY, the
        // harmonics' beyond; tangential components take the x kernel's mirror signs (6..12).
        let read = |k: usize, comp: usize, di: i64, dj: i64| {
            let (a, b) = (di.unsigned_abs() as usize, dj.unsigned_abs() as usize);
            let v = if comp < ENTRY {
                tables.block(a, b)[k * ENTRY + comp]
            } else {
                tables.harmonic_block(a, b)[k * hs + comp - ENTRY]
            };
            v * signs(di, dj)[if comp < ENTRY { comp } else { 6 + comp % 6 }]
        };
        spectra.par_chunks_mut(n).enumerate().for_each_init(
            || (fft.scratch(), vec![0.0f32; px * py]),
            |(scratch, real), (idx, spec)| {
                let (k, kernel) = (idx / per, idx % per);
                let (comp, transposed) = at(kernel);
                real.fill(0.0);
                for dj in -(ry as i64)..=ry as i64 {
                    for di in -(rx as i64)..=rx as i64 {
                        let v =
                            if !transposed { read(k, comp, di, dj) } else { read(k, comp - comp % 6 + SWAP[comp % 6], dj, di) };
                        let (x, y) = (di.rem_euclid(px as i64) as usize, dj.rem_euclid(py as i64) as usize);
                        real[y * px + x] = v * norm;
                    }
                }
                fft.forward(real, spec, scratch);
            },
        );
        spectra
    }
}

/// The fast stress path with its cached kernel spectra.
///
/// A step prepares the loads' spectra once ([`FftStress::prepare`]) and asks for the stress
/// components it needs ([`FftStress::layers`]): the CPU step takes only the driver stress.
#[derive(Debug, Default)]
pub struct FftStress {
    kernels: Vec<Arc<Kernels>>,
    loads: Vec<f32>,
    load_spec: Vec<C32>,
    /// The prepared step: its kernels, region and which tangential loads are non-zero.
    ready: Option<Ready>,
    /// Kernel sets built so far (each a transform per layer and kernel: the cost the cache
    /// saves).
    kernel_sets_made: u64,
}

#[derive(Debug)]
struct Ready {
    kernels: Arc<Kernels>,
    region: Region,
    present: [bool; 3],
    /// Which heading-harmonic load fields (cosine, sine of k = 3, 5, …) are non-zero; empty
    /// when every traction is along a grid axis.
    harmonic: Vec<bool>,
}

/// Bytes of kernel spectra kept for reuse, least recently used dropped first (at least the
/// newest set is kept). Each transform size needs its own set, and a step may use a dozen
/// sizes in turn (8 wheels in real time with the two-rate step: near fields and regions of 13
/// sizes, the largest 26 MB with all six components, a sixth of it with σ_zz alone): a cache
/// of a few sets rebuilt one on nearly every step.
const CACHE_BYTES: usize = 256 << 20;

impl FftStress {
    /// Transforms the loads of `cells` (which must lie in `region`) and picks the kernels of
    /// stress components `comps` (0–5: xx, yy, zz, xy, xz, yz; what [`FftStress::layers`] then
    /// gives) for the layers of `region`. Returns false when there are no loads (every stress
    /// is 0).
    pub fn prepare(&mut self, tables: &InfluenceTables, cells: &[LoadedCell], region: Region, comps: &[usize]) -> bool {
        self.ready = None;
        if cells.is_empty() {
            return false;
        }
        let (nox, noy) = (region.i1 - region.i0 + 1, region.j1 - region.j0 + 1);
        let r = tables.reach();
        let (rx, ry) = (r.min(nox - 1), r.min(noy - 1));
        // The transform holds every output (P ≥ the region) and is long enough that no true
        // offset x − l (x an output, l a loaded column) aliases onto the kernel's support
        // [−r, r]: P ≥ the span from the loads to the far edge of the region plus r, on either
        // side. Loads in the middle of their reach (the usual case) need P ≥ the region, not
        // the region + r; loads at one end of a region grown by the last step's need more.
        let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
        for c in cells {
            let (x, y) = (c.i as usize - region.i0, c.j as usize - region.j0);
            lo = [lo[0].min(x), lo[1].min(y)];
            hi = [hi[0].max(x), hi[1].max(y)];
        }
        let px = good_size(((nox - lo[0]).max(hi[0] + 1) + rx).max(nox));
        let py = good_size(((noy - lo[1]).max(hi[1] + 1) + ry).max(noy));
        let key = (px, py, rx, ry, comp_mask(comps));
        let kernels = match self.kernels.iter().position(|k| k.key == key) {
            Some(p) => {
                // The most recently used last.
                let k = self.kernels.remove(p);
                self.kernels.push(k.clone());
                k
            }
            None => {
                let k = Arc::new(Kernels::new(tables, px, py, rx, ry, comps));
                self.kernel_sets_made += 1;
                self.kernels.push(k.clone());
                while self.kernels.len() > 1 && self.kernels.iter().map(|k| k.bytes()).sum::<usize>() > CACHE_BYTES {
                    self.kernels.remove(0);
                }
                k
            }
        };
        let fft = &kernels.fft;
        let n = fft.h * py;
        // Fields: normal, x, y, then the cosine and sine weights of each heading harmonic
        // (docs/PHYSICS.md §2.5), which are 0 for a traction along x or y.
        let off_axis = tables.harmonics() > 1 && cells.iter().any(|c| c.shear_x_pa != 0.0 && c.shear_y_pa != 0.0);
        let fields = if off_axis { 3 + 2 * (tables.harmonics() - 1) } else { 3 };
        self.loads.clear();
        self.loads.resize(fields * px * py, 0.0);
        let mut w = [0.0f64; 2 * (crate::tables::MAX_HARMONICS - 1)];
        for c in cells {
            let (x, y) = (c.i as usize - region.i0, c.j as usize - region.j0);
            debug_assert!(x < nox && y < noy, "loaded cell outside the region");
            let at = y * px + x;
            self.loads[at] = c.normal_pa;
            self.loads[px * py + at] = c.shear_x_pa;
            self.loads[2 * px * py + at] = c.shear_y_pa;
            if off_axis {
                let w = &mut w[..fields - 3];
                vti_soil::stress::heading_weights(c.shear_x_pa as f64, c.shear_y_pa as f64, w);
                for (f, v) in w.iter().enumerate() {
                    self.loads[(3 + f) * px * py + at] = *v as f32;
                }
            }
        }
        self.load_spec.clear();
        self.load_spec.resize(fields * n, C32::default());
        // Tangential components that are zero everywhere (common: no side force) are skipped in
        // the transforms and the products.
        let present = [true, cells.iter().any(|c| c.shear_x_pa != 0.0), cells.iter().any(|c| c.shear_y_pa != 0.0)];
        let harmonic: Vec<bool> =
            (3..fields).map(|f| self.loads[f * px * py..(f + 1) * px * py].iter().any(|v| *v != 0.0)).collect();
        if off_axis {
            kernels.harmonic(tables);
        }
        let mut scratch = fft.scratch();
        for f in (0..fields).filter(|&f| if f < 3 { present[f] } else { harmonic[f - 3] }) {
            fft.forward(&self.loads[f * px * py..(f + 1) * px * py], &mut self.load_spec[f * n..(f + 1) * n], &mut scratch);
        }
        self.ready = Some(Ready { kernels, region, present, harmonic });
        true
    }

    /// Kernel sets built so far (one per transform size and set of components, again where
    /// the cache dropped it).
    pub fn kernel_sets_made(&self) -> u64 {
        self.kernel_sets_made
    }

    /// The stress components `comps` [`FftStress::prepare`] was given, of the prepared step,
    /// into `out`: layer-major planes of the region's elements, `comps.len()` floats each:
    /// component `comps[m]` of element (x, y) of layer k at
    /// `out[((k·noy + y)·nox + x)·comps.len() + m]` (f32, as the transforms give it). Does
    /// nothing unless `prepare` returned true.
    pub fn layers(&self, out: &mut [f32]) {
        let Some(ready) = &self.ready else { return };
        // Floats per element: one per component.
        let nc = ready.kernels.comps.len();
        let region = ready.region;
        let (nox, noy) = (region.i1 - region.i0 + 1, region.j1 - region.j0 + 1);
        let plane = nox * noy;
        let fft = &ready.kernels.fft;
        let (px, n) = (fft.px, fft.h * fft.py);
        let grid = px * fft.py;
        let present = ready.present;
        let load_spec = &self.load_spec;
        let spectra = &ready.kernels.spectra;
        let harmonic_present = &ready.harmonic;
        let harmonic_spectra: &[C32] = ready.kernels.harmonic.get().map_or(&[], |v| v.as_slice());
        out.par_chunks_mut(plane * nc).enumerate().for_each_init(
            // (The whole grid only to interleave several components: σ_zz alone goes straight
            // into its plane.)
            || (fft.scratch(), vec![0.0f32; if nc == 1 { 0 } else { grid }]),
            |(s, real), (k, layer)| {
                for slot in 0..nc {
                    let kn = &spectra[(k * 3 * nc + slot) * n..][..n];
                    let kx = &spectra[(k * 3 * nc + nc + slot) * n..][..n];
                    let ky = &spectra[(k * 3 * nc + 2 * nc + slot) * n..][..n];
                    let (ln, lx, ly) = (&load_spec[..n], &load_spec[n..2 * n], &load_spec[2 * n..3 * n]);
                    // The heading harmonics' fields f = 3 + 2h (cosine) and 4 + 2h (sine).
                    let harmonics = harmonic_present.iter().enumerate().filter(|(_, p)| **p).map(|(f, _)| {
                        let kh = &harmonic_spectra[((k * harmonic_present.len() + f) * nc + slot) * n..][..n];
                        (kh, &load_spec[(3 + f) * n..(4 + f) * n])
                    });
                    spectral_product(
                        &mut s.spec[..n],
                        (kn, ln),
                        present[1].then_some((kx, lx)),
                        present[2].then_some((ky, ly)),
                        harmonics,
                    );
                    if nc == 1 {
                        // σ_zz alone (the usual driver): the rows straight into the plane.
                        fft.inverse(s, noy, layer, nox, nox);
                    } else {
                        fft.inverse(s, noy, real, px, nox);
                        for y in 0..noy {
                            let src = &real[y * px..y * px + nox];
                            let dst = &mut layer[y * nox * nc..(y + 1) * nox * nc];
                            for (d, v) in dst.chunks_exact_mut(nc).zip(src) {
                                d[slot] = *v;
                            }
                        }
                    }
                }
            },
        );
    }
}

/// A kernel spectrum and a load spectrum, to be multiplied element by element.
type Pair<'a> = (&'a [C32], &'a [C32]);

/// `out` = kn·ln (plus kx·lx where the x traction is present, plus ky·ly where the y one is),
/// then plus each heading harmonic's kh·lh: a layer's spectrum, element by element in that
/// order.
/// Built a second time for AVX2 where the CPU has it (eight f32 lanes where the baseline
/// build has four; no FMA, and Rust never fuses a multiply and an add: the same bits).
fn spectral_product<'a>(
    out: &mut [C32],
    n: Pair<'_>,
    x: Option<Pair<'_>>,
    y: Option<Pair<'_>>,
    harmonics: impl Iterator<Item = Pair<'a>>,
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: this CPU has AVX2 (just detected; std caches the answer).
        #[allow(unsafe_code, reason = "a function built for AVX2 is called where the CPU has it")]
        return unsafe { spectral_product_avx2(out, n, x, y, harmonics) };
    }
    spectral_product_any(out, n, x, y, harmonics)
}

/// [`spectral_product`] built for AVX2.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code, reason = "a function built for AVX2 is unsafe to call where the CPU may lack it")]
#[target_feature(enable = "avx2")]
unsafe fn spectral_product_avx2<'a>(
    out: &mut [C32],
    n: Pair<'_>,
    x: Option<Pair<'_>>,
    y: Option<Pair<'_>>,
    harmonics: impl Iterator<Item = Pair<'a>>,
) {
    spectral_product_any(out, n, x, y, harmonics)
}

/// [`spectral_product`]'s loops (zipped slices: no bounds checks, so they vectorise).
#[inline(always)]
fn spectral_product_any<'a>(
    out: &mut [C32],
    (kn, ln): Pair<'_>,
    x: Option<Pair<'_>>,
    y: Option<Pair<'_>>,
    harmonics: impl Iterator<Item = Pair<'a>>,
) {
    let pairs = out.iter_mut().zip(kn.iter().zip(ln));
    match (x, y) {
        (Some((kx, lx)), Some((ky, ly))) => {
            for ((o, (a, b)), ((c, d), (e, f))) in pairs.zip(kx.iter().zip(lx).zip(ky.iter().zip(ly))) {
                *o = a * b + c * d + e * f;
            }
        }
        (Some((kc, lc)), None) | (None, Some((kc, lc))) => {
            for ((o, (a, b)), (c, d)) in pairs.zip(kc.iter().zip(lc)) {
                *o = a * b + c * d;
            }
        }
        (None, None) => {
            for (o, (a, b)) in pairs {
                *o = a * b;
            }
        }
    }
    for (kh, lh) in harmonics {
        for (o, (a, b)) in out.iter_mut().zip(kh.iter().zip(lh)) {
            *o += a * b;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Thirteen regions (ten transform sizes) used in turn, three times over: each kernel set
    /// is built in the first round only.
    #[test]
    fn the_kernel_cache_keeps_a_dozen_sizes_in_turn() {
        let tables = InfluenceTables::new(4.0, 0.05, 0.05, 4, 6);
        let mut fft = FftStress::default();
        let cell = |i, j| LoadedCell { i, j, normal_pa: 1e4, shear_x_pa: 0.0, shear_y_pa: 0.0 };
        let mut made = Vec::new();
        for _ in 0..3 {
            for n in 0..13 {
                let region = Region { i0: 0, i1: 12 + 7 * n, j0: 0, j1: 12 + (n % 3) };
                assert!(fft.prepare(&tables, &[cell(6, 6)], region, &[2]));
            }
            made.push(fft.kernel_sets_made());
        }
        assert!(made[0] >= 10, "the regions need ten sizes: {made:?}");
        assert_eq!(made, vec![made[0]; 3], "built again after the first round");
    }

    /// A kernel set of some components gives those components of the full set's planes to the
    /// bit, with and without tractions off the grid axes (the heading harmonics), and a set of
    /// other components is a set of its own.
    #[test]
    fn fewer_components_are_the_same_planes_to_the_bit() {
        let nus = [3.0, 4.0, 5.0, 4.0];
        let tables = InfluenceTables::with_layer_nus(&nus, 0.05, 0.05, 6, 4);
        let region = Region { i0: 0, i1: 19, j0: 0, j1: 15 };
        let plane = 20 * 16 * nus.len();
        for (sx, sy) in [(0.0, 0.0), (3e3, 0.0), (2e3, -1.5e3)] {
            let cells: Vec<LoadedCell> = [(8, 7), (9, 7), (9, 8), (12, 10)]
                .iter()
                .map(|&(i, j)| LoadedCell { i, j, normal_pa: 1e4 + 1e3 * i as f32, shear_x_pa: sx, shear_y_pa: sy })
                .collect();
            let mut fft = FftStress::default();
            assert!(fft.prepare(&tables, &cells, region, &[0, 1, 2, 3, 4, 5]));
            let mut all = vec![0.0f32; plane * 6];
            fft.layers(&mut all);
            for comps in [&[2][..], &[0, 1, 2], &[1, 3, 5]] {
                let made = fft.kernel_sets_made();
                assert!(fft.prepare(&tables, &cells, region, comps));
                assert_eq!(fft.kernel_sets_made(), made + 1, "{comps:?}: a set of its own");
                let mut some = vec![0.0f32; plane * comps.len()];
                fft.layers(&mut some);
                for e in 0..plane {
                    for (m, &c) in comps.iter().enumerate() {
                        let (a, b) = (some[e * comps.len() + m], all[e * 6 + c]);
                        assert_eq!(a.to_bits(), b.to_bits(), "traction ({sx}, {sy}), {comps:?}: element {e} component {c}");
                    }
                }
            }
            assert!(all.iter().any(|v| *v != 0.0));
        }
    }

    /// The inverse (its rows two at a time as one complex transform) undoes the forward one:
    /// px·py times the input, for even and odd row lengths and an odd number of rows asked for
    /// (the last row alone), to f32 rounding.
    #[test]
    fn the_inverse_undoes_the_forward_transform() {
        for (px, py, rows) in [(48, 96, 84), (27, 16, 15), (16, 27, 27), (9, 8, 1)] {
            let fft = Fft2::new(px, py);
            let mut s = fft.scratch();
            let mut seed = 0x2545_f491_4f6c_dd1du64;
            // Every third row zero (as most rows of a load field are: their spectra are
            // written without a transform), the rest random.
            let input: Vec<f32> = (0..px * py)
                .map(|at| {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    if (at / px) % 3 == 1 {
                        0.0
                    } else {
                        (seed % 2001) as f32 / 1000.0 - 1.0
                    }
                })
                .collect();
            // (NaN where the forward transform would leave a value unwritten.)
            let mut spec = vec![C32::new(f32::NAN, f32::NAN); fft.h * py];
            fft.forward(&input, &mut spec, &mut s);
            s.spec.copy_from_slice(&spec);
            let mut out = vec![f32::NAN; px * py];
            fft.inverse(&mut s, rows, &mut out, px, px);
            let n = (px * py) as f32;
            for y in 0..rows {
                for x in 0..px {
                    let (got, want) = (out[y * px + x] / n, input[y * px + x]);
                    assert!((got - want).abs() < 2e-5, "{px}×{py}: ({x}, {y}) {got} vs {want}");
                }
            }
            // Rows past those asked for are not written.
            assert!(out[rows * px..].iter().all(|v| v.is_nan()));
        }
    }

    #[test]
    fn good_sizes() {
        assert_eq!(good_size(79), 80);
        assert_eq!(good_size(97), 108);
        assert_eq!(good_size(84), 96);
        assert_eq!(good_size(41), 48);
        assert_eq!(good_size(115), 120);
        assert_eq!(good_size(1), 1);
        assert_eq!(good_size(7), 8);
        // A size is its own good size, and never much longer than asked for (the fast forms
        // are dense: at most 3/2·… apart below 100, under a fifth above).
        for m in 1..5000 {
            let n = good_size(m);
            assert!(n >= m && good_size(n) == n && (m < 100 || 5 * n <= 6 * m), "good_size({m}) = {n}");
        }
    }
}
