//! `cageloop._core`: thin PyO3 wrappers over `cageloop-core`.
//!
//! Each function converts numpy arrays to slices, releases the GIL for the
//! parallel work and converts the results back. No logic lives here; see the
//! Python wrappers in `cageloop/` for documentation of shapes and units.

use cageloop_core::critical::Kind;
use cageloop_core::field::GridField;
use cageloop_core::geom::V3;
use cageloop_core::hand::{self, Closing, Frame, SampleDistance as CoreSampleDistance};
use cageloop_core::mesh::TriangleBvh;
use cageloop_core::rbf::{self, Rbf};
use cageloop_core::space::Space;
use cageloop_core::tighten::{tighten_many, Constraints, TightenParams};
use cageloop_core::trace::{loops_from_bases, TraceParams};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

fn points3(a: &PyReadonlyArray2<f64>, what: &str) -> PyResult<Vec<V3>> {
    let v = a.as_array();
    if v.ncols() != 3 {
        return Err(PyValueError::new_err(format!("{what} must have shape (n, 3), got {:?}", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

fn vec3(a: &PyReadonlyArray1<f64>, what: &str) -> PyResult<V3> {
    let v = a.as_array();
    if v.len() != 3 {
        return Err(PyValueError::new_err(format!("{what} must have 3 entries")));
    }
    Ok([v[0], v[1], v[2]])
}

fn to_array2(rows: &[V3]) -> Array2<f64> {
    let mut out = Array2::zeros((rows.len(), 3));
    for (i, r) in rows.iter().enumerate() {
        for a in 0..3 {
            out[[i, a]] = r[a];
        }
    }
    out
}

fn poly4(a: &PyReadonlyArray1<f64>) -> PyResult<[f64; 4]> {
    let v = a.as_array();
    if v.len() != 4 {
        return Err(PyValueError::new_err("poly must have 4 entries"));
    }
    Ok([v[0], v[1], v[2], v[3]])
}

type RbfInputs = (Vec<V3>, Vec<f64>, [f64; 4], Vec<V3>);

/// Centres, weights, polynomial and query points, checked.
fn rbf_inputs(
    centres: &PyReadonlyArray2<f64>,
    weights: &PyReadonlyArray1<f64>,
    poly: &PyReadonlyArray1<f64>,
    points: &PyReadonlyArray2<f64>,
) -> PyResult<RbfInputs> {
    let c = points3(centres, "centres")?;
    let w = weights.as_array().to_vec();
    if w.len() != c.len() {
        return Err(PyValueError::new_err("weights and centres differ in length"));
    }
    Ok((c, w, poly4(poly)?, points3(points, "points")?))
}

/// f at points (m,) for an RBF with centres (n,3), weights (n,), poly (4,).
#[pyfunction]
fn rbf_evaluate<'py>(
    py: Python<'py>,
    centres: PyReadonlyArray2<f64>,
    weights: PyReadonlyArray1<f64>,
    poly: PyReadonlyArray1<f64>,
    points: PyReadonlyArray2<f64>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let (c, w, p, x) = rbf_inputs(&centres, &weights, &poly, &points)?;
    let f = py.detach(|| rbf::evaluate(&Rbf { centres: &c, weights: &w, poly: p }, &x));
    Ok(Array1::from(f).into_pyarray(py))
}

/// (f (m,), grad (m,3), hessian (m,3,3)) at points.
#[pyfunction]
fn rbf_derivatives<'py>(
    py: Python<'py>,
    centres: PyReadonlyArray2<f64>,
    weights: PyReadonlyArray1<f64>,
    poly: PyReadonlyArray1<f64>,
    points: PyReadonlyArray2<f64>,
) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray3<f64>>)> {
    let (c, w, p, x) = rbf_inputs(&centres, &weights, &poly, &points)?;
    let (f, g, h) = py.detach(|| rbf::evaluate_derivatives(&Rbf { centres: &c, weights: &w, poly: p }, &x));
    let mut hess = Array3::zeros((h.len(), 3, 3));
    for (i, m) in h.iter().enumerate() {
        for a in 0..3 {
            for b in 0..3 {
                hess[[i, a, b]] = m[3 * a + b];
            }
        }
    }
    Ok((Array1::from(f).into_pyarray(py), to_array2(&g).into_pyarray(py), hess.into_pyarray(py)))
}

/// (f (m,), grad (m,3)) at points: the first two of rbf_derivatives.
#[pyfunction]
fn rbf_gradient<'py>(
    py: Python<'py>,
    centres: PyReadonlyArray2<f64>,
    weights: PyReadonlyArray1<f64>,
    poly: PyReadonlyArray1<f64>,
    points: PyReadonlyArray2<f64>,
) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray2<f64>>)> {
    let (c, w, p, x) = rbf_inputs(&centres, &weights, &poly, &points)?;
    let (f, g) = py.detach(|| rbf::evaluate_gradients(&Rbf { centres: &c, weights: &w, poly: p }, &x));
    Ok((Array1::from(f).into_pyarray(py), to_array2(&g).into_pyarray(py)))
}

/// Trace raw p-based loops in the grasping space `mask` (nx,ny,nz bool) from
/// every base point (b,3). Returns a dict of lists/arrays and counts.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn trace_loops<'py>(
    py: Python<'py>,
    mask: PyReadonlyArray3<bool>,
    origin: PyReadonlyArray1<f64>,
    spacing: f64,
    bases: PyReadonlyArray2<f64>,
    radius: f64,
    min_value: f64,
    min_separation: f64,
    suppress_radius: f64,
    max_per_base: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let m = mask.as_array();
    let shape = [m.shape()[0], m.shape()[1], m.shape()[2]];
    let flat: Vec<bool> = m.iter().copied().collect(); // logical C order
    let o = vec3(&origin, "origin")?;
    let b = points3(&bases, "bases")?;
    if !(spacing > 0.0) {
        return Err(PyValueError::new_err("spacing must be positive"));
    }
    let params = TraceParams { radius, min_value, min_separation, suppress_radius, max_per_base };
    let (loops, stats) = py.detach(|| {
        let space = Space::from_mask(&flat, shape, o, spacing);
        loops_from_bases(&space, &b, &params)
    });
    let out = PyDict::new(py);
    let pts = PyList::empty(py);
    for l in &loops {
        pts.append(to_array2(&l.points).into_pyarray(py))?;
    }
    out.set_item("points", pts)?;
    out.set_item("base", Array1::from_iter(loops.iter().map(|l| l.base as i64)).into_pyarray(py))?;
    out.set_item("is_maximum", Array1::from_iter(loops.iter().map(|l| l.kind == Kind::Maximum)).into_pyarray(py))?;
    out.set_item("value", Array1::from_iter(loops.iter().map(|l| l.value)).into_pyarray(py))?;
    out.set_item("separation", Array1::from_iter(loops.iter().map(|l| l.separation)).into_pyarray(py))?;
    let crit: Vec<V3> = loops.iter().map(|l| l.critical).collect();
    out.set_item("critical", to_array2(&crit).into_pyarray(py))?;
    let s = PyDict::new(py);
    s.set_item("bases_used", stats.bases_used)?;
    s.set_item("saddles", stats.saddles)?;
    s.set_item("maxima", stats.maxima)?;
    s.set_item("traced", stats.traced)?;
    s.set_item("kept", stats.kept)?;
    out.set_item("stats", s)?;
    Ok(out)
}

/// Tighten closed polylines against f ≥ level (f sampled on the grid) and the
/// hull half-spaces (p,4). Returns one dict per loop.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn tighten_loops<'py>(
    py: Python<'py>,
    field: PyReadonlyArray3<f64>,
    origin: PyReadonlyArray1<f64>,
    spacing: f64,
    level: f64,
    level_max: f64,
    hull: PyReadonlyArray2<f64>,
    loops: Vec<PyReadonlyArray2<f64>>,
    vertex_spacing: f64,
    levels: u32,
    max_iterations: usize,
    tolerance: f64,
    min_length: f64,
    check_from_resampled: bool,
) -> PyResult<Bound<'py, PyList>> {
    let f = field.as_array();
    let shape = [f.shape()[0], f.shape()[1], f.shape()[2]];
    if shape.iter().any(|&n| n < 2) {
        return Err(PyValueError::new_err("field must have at least 2 samples per axis"));
    }
    // the caller's array itself when it is C-contiguous (it always is from
    // cageloop.loops.tighten), else a copy in logical C order
    let owned: Vec<f64>;
    let values: &[f64] = match f.as_slice() {
        Some(v) => v,
        None => {
            owned = f.iter().copied().collect();
            &owned
        }
    };
    let o = vec3(&origin, "origin")?;
    let hv = hull.as_array();
    if hv.nrows() > 0 && hv.ncols() != 4 {
        return Err(PyValueError::new_err("hull must have shape (p, 4)"));
    }
    let planes: Vec<[f64; 4]> = hv.rows().into_iter().map(|r| [r[0], r[1], r[2], r[3]]).collect();
    let input: Vec<Vec<V3>> = loops.iter().map(|l| points3(l, "loop")).collect::<PyResult<_>>()?;
    let params =
        TightenParams { spacing: vertex_spacing, levels, max_iterations, tolerance, min_length, check_from_resampled };
    let result = py.detach(|| {
        let field = GridField { shape, origin: o, h: spacing, values };
        let c = Constraints { field, level, level_max, hull: &planes };
        tighten_many(&c, &input, &params)
    });
    let out = PyList::empty(py);
    for t in result {
        let d = PyDict::new(py);
        d.set_item("points", to_array2(&t.points).into_pyarray(py))?;
        d.set_item("length", t.length)?;
        d.set_item("collapsed", t.collapsed)?;
        d.set_item("converged", t.converged)?;
        d.set_item("iterations", t.iterations)?;
        d.set_item("violation", t.violation)?;
        d.set_item("diverged", t.diverged)?;
        out.append(d)?;
    }
    Ok(out)
}

/// For loops (list of (k,3)) in the given order: index of the kept loop
/// each one duplicates (its own index when kept). Loops whose lengths
/// differ by more than `max_length_ratio` of the shorter never merge
/// (default: no length test).
#[pyfunction]
#[pyo3(signature = (loops, tolerance, samples, max_length_ratio=f64::INFINITY))]
fn merge_loops<'py>(
    py: Python<'py>,
    loops: Vec<PyReadonlyArray2<f64>>,
    tolerance: f64,
    samples: usize,
    max_length_ratio: f64,
) -> PyResult<Bound<'py, numpy::PyArray1<i64>>> {
    let input: Vec<Vec<V3>> = loops.iter().map(|l| points3(l, "loop")).collect::<PyResult<_>>()?;
    if samples < 3 {
        return Err(PyValueError::new_err("samples must be at least 3"));
    }
    if max_length_ratio.is_nan() || max_length_ratio < 0.0 {
        return Err(PyValueError::new_err("max_length_ratio must be >= 0"));
    }
    let owner = py.detach(|| cageloop_core::merge::merge(&input, tolerance, samples, max_length_ratio));
    Ok(Array1::from_iter(owner.into_iter().map(|o| o as i64)).into_pyarray(py))
}

/// Farthest-point order: `count` indices into points (n,3) starting at `first`.
#[pyfunction]
fn farthest_points<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<f64>,
    count: usize,
    first: usize,
) -> PyResult<Bound<'py, numpy::PyArray1<i64>>> {
    let p = points3(&points, "points")?;
    let idx = py.detach(|| cageloop_core::geom::farthest_points(&p, count, first));
    Ok(Array1::from_iter(idx.into_iter().map(|i| i as i64)).into_pyarray(py))
}

/// Closest points (n, 3), distances (n,) and face indices (n,).
type ClosestArrays<'py> =
    (Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<i64>>);

/// Exact closest points on a triangle mesh (vertices (v, 3), faces (f, 3)).
#[pyclass(frozen, module = "cageloop._core")]
struct MeshDistance {
    bvh: TriangleBvh,
}

#[pymethods]
impl MeshDistance {
    #[new]
    fn new(vertices: PyReadonlyArray2<f64>, faces: PyReadonlyArray2<i64>) -> PyResult<Self> {
        let v = points3(&vertices, "vertices")?;
        let f = faces.as_array();
        if f.ncols() != 3 {
            return Err(PyValueError::new_err(format!("faces must have shape (f, 3), got {:?}", f.shape())));
        }
        let mut tris = Vec::with_capacity(f.nrows());
        for row in f.rows() {
            let mut t = [0usize; 3];
            for a in 0..3 {
                let i = row[a];
                if i < 0 || i as usize >= v.len() {
                    return Err(PyValueError::new_err(format!("face index {i} out of range for {} vertices", v.len())));
                }
                t[a] = i as usize;
            }
            tris.push(t);
        }
        if tris.is_empty() {
            return Err(PyValueError::new_err("a mesh distance needs at least one face"));
        }
        Ok(MeshDistance { bvh: TriangleBvh::new(&v, &tris) })
    }

    /// (closest points (n, 3), distances (n,), face indices (n,)) for points (n, 3).
    fn closest<'py>(&self, py: Python<'py>, points: PyReadonlyArray2<f64>) -> PyResult<ClosestArrays<'py>> {
        let p = points3(&points, "points")?;
        let found = py.detach(|| self.bvh.closest_many(&p));
        let nearest: Vec<V3> = found.iter().map(|c| c.map_or([f64::NAN; 3], |c| c.point)).collect();
        let distance = Array1::from_iter(found.iter().map(|c| c.map_or(f64::NAN, |c| c.distance)));
        let face = Array1::from_iter(found.iter().map(|c| c.map_or(-1, |c| c.face as i64)));
        Ok((to_array2(&nearest).into_pyarray(py), distance.into_pyarray(py), face.into_pyarray(py)))
    }
}

/// Rigid frames from an array (m, 4, 4) or a single (4, 4).
fn frames_of(a: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Frame>> {
    let shape_error = || PyValueError::new_err(format!("{what} must have shape (4, 4) or (m, 4, 4)"));
    if let Ok(one) = a.extract::<PyReadonlyArray2<f64>>() {
        let v = one.as_array();
        if v.shape() != [4, 4] {
            return Err(shape_error());
        }
        return Ok(vec![frame_from(v)]);
    }
    let many: PyReadonlyArray3<f64> = a.extract().map_err(|_| shape_error())?;
    let v = many.as_array();
    if v.shape()[1] != 4 || v.shape()[2] != 4 {
        return Err(shape_error());
    }
    Ok(v.outer_iter().map(frame_from).collect())
}

fn frame_from(m: numpy::ndarray::ArrayView2<f64>) -> Frame {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = m[[i, j]];
        }
    }
    Frame { r, t: [m[[0, 3]], m[[1, 3]], m[[2, 3]]] }
}

fn points2(a: &PyReadonlyArray2<f64>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let v = a.as_array();
    if v.ncols() != 2 {
        return Err(PyValueError::new_err(format!("{what} must have shape (k, 2), got {:?}", v.shape())));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1]]).collect())
}

fn angle_rows(a: &PyReadonlyArray2<f64>, hand: &hand::Hand) -> PyResult<Vec<Vec<f64>>> {
    let v = a.as_array();
    if v.nrows() != hand.fingers.len() {
        return Err(PyValueError::new_err(format!(
            "angles must have one row per finger ({}), got {}",
            hand.fingers.len(),
            v.nrows()
        )));
    }
    Ok(v.rows().into_iter().map(|r| r.to_vec()).collect())
}

/// The surface samples of the object for the hand's checks: nearest
/// sample distances, each sample grown by its uncertainty when asked.
#[pyclass(frozen, module = "cageloop._core")]
struct SampleDistance {
    inner: CoreSampleDistance,
}

#[pymethods]
impl SampleDistance {
    #[new]
    #[pyo3(signature = (samples, uncertainty=None))]
    fn new(samples: PyReadonlyArray2<f64>, uncertainty: Option<PyReadonlyArray1<f64>>) -> PyResult<Self> {
        let s = points3(&samples, "samples")?;
        let u = uncertainty.map(|u| u.as_array().to_vec()).unwrap_or_default();
        if !u.is_empty() && u.len() != s.len() {
            return Err(PyValueError::new_err("uncertainty must have one entry per sample"));
        }
        Ok(SampleDistance { inner: CoreSampleDistance::new(&s, u) })
    }

    /// Distances (n,) from points (n, 3) to the nearest sample, or with
    /// `grown` to the nearest of the 8 nearest samples' uncertainty balls.
    #[pyo3(signature = (points, grown=false))]
    fn distance<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<f64>,
        grown: bool,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let p = points3(&points, "points")?;
        let d: Vec<f64> = py.detach(|| p.iter().map(|&x| self.inner.distance(x, grown)).collect());
        Ok(Array1::from(d).into_pyarray(py))
    }

    /// Per point (k, 3) with its unit axis (k, 3): the largest cosine of
    /// the angle between the axis and the direction to a sample within
    /// `reach` metres (−1 when none).
    fn largest_cosines<'py>(
        &self,
        py: Python<'py>,
        points: PyReadonlyArray2<f64>,
        axes: PyReadonlyArray2<f64>,
        reach: f64,
    ) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let p = points3(&points, "points")?;
        let a = points3(&axes, "axes")?;
        if a.len() != p.len() {
            return Err(PyValueError::new_err("points and axes differ in length"));
        }
        let c: Vec<f64> =
            py.detach(|| p.iter().zip(&a).map(|(&x, &axis)| self.inner.largest_cosine(x, axis, reach)).collect());
        Ok(Array1::from(c).into_pyarray(py))
    }
}

/// A hand's kinematics (`cageloop.gripper.HandModel`) for the grasp stage.
#[pyclass(frozen, module = "cageloop._core")]
struct Hand {
    inner: hand::Hand,
}

#[pymethods]
impl Hand {
    #[new]
    #[pyo3(signature = (*, links, finger_radius, bases, spreads, proximal_limits, distal_limits))]
    fn new(
        links: Vec<f64>,
        finger_radius: f64,
        bases: PyReadonlyArray2<f64>,
        spreads: Vec<bool>,
        proximal_limits: (f64, f64),
        distal_limits: (f64, f64),
    ) -> PyResult<Self> {
        let b = points2(&bases, "bases")?;
        if b.len() != spreads.len() {
            return Err(PyValueError::new_err("bases and spreads differ in length"));
        }
        if links.is_empty() || links.iter().any(|&l| !(l > 0.0)) {
            return Err(PyValueError::new_err("links must be positive lengths, at least one"));
        }
        let fingers = b.into_iter().zip(spreads).map(|(base, spreads)| hand::Finger { base, spreads }).collect();
        Ok(Hand {
            inner: hand::Hand {
                links,
                finger_radius,
                fingers,
                proximal_limits: [proximal_limits.0, proximal_limits.1],
                distal_limits: [distal_limits.0, distal_limits.1],
            },
        })
    }

    /// Joint positions (links + 1, 3) of one finger in the hand frame.
    fn finger_points<'py>(
        &self,
        py: Python<'py>,
        finger: usize,
        spread: f64,
        angles: Vec<f64>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        self.check_finger(finger)?;
        Ok(to_array2(&self.inner.finger_points(finger, spread, &angles)).into_pyarray(py))
    }

    /// (points (N, 3), counts (m,)): the finger axes of the posture placed
    /// by each frame, frame after frame.
    #[pyo3(signature = (*, spread, angles, frames, spacing))]
    fn axis_samples<'py>(
        &self,
        py: Python<'py>,
        spread: f64,
        angles: PyReadonlyArray2<f64>,
        frames: &Bound<'py, PyAny>,
        spacing: f64,
    ) -> PyResult<(Bound<'py, numpy::PyArray2<f64>>, Bound<'py, numpy::PyArray1<i64>>)> {
        let a = angle_rows(&angles, &self.inner)?;
        let f = frames_of(frames, "frames")?;
        check_spacing(spacing)?;
        let mut all = Vec::new();
        let mut counts = Vec::with_capacity(f.len());
        for frame in &f {
            let pts = self.inner.axis_samples(spread, &a, frame, spacing);
            counts.push(pts.len() as i64);
            all.extend(pts);
        }
        Ok((to_array2(&all).into_pyarray(py), Array1::from(counts).into_pyarray(py)))
    }

    /// Deepest reach (metres) of one finger's first len(angles) links,
    /// placed by `pose`, into `object`'s grown samples.
    #[pyo3(signature = (finger, angles, pose, object, spacing=0.005))]
    fn finger_penetration(
        &self,
        finger: usize,
        angles: Vec<f64>,
        pose: &Bound<'_, PyAny>,
        object: &SampleDistance,
        spacing: f64,
    ) -> PyResult<f64> {
        self.check_finger(finger)?;
        check_spacing(spacing)?;
        if angles.is_empty() || angles.len() > self.inner.links.len() {
            return Err(PyValueError::new_err("angles must give 1 to links angles"));
        }
        let frame = one_frame(pose)?;
        Ok(self.inner.finger_penetration(finger, &angles, &frame, &object.inner, spacing))
    }

    /// The wrapped hand's relative angles (fingers, links), degrees: each
    /// finger closed along its branch of the loop (`plus` for the fingers
    /// at y ≥ 0, `minus` for the others; (k, 2) hand-frame x, y from o)
    /// until it reaches `threshold` metres into `object`.
    #[pyo3(signature = (*, plus, minus, pose, object, threshold, spacing=0.005, step=5.0, refine=3))]
    #[allow(clippy::too_many_arguments)]
    fn wrap<'py>(
        &self,
        py: Python<'py>,
        plus: PyReadonlyArray2<f64>,
        minus: PyReadonlyArray2<f64>,
        pose: &Bound<'py, PyAny>,
        object: &SampleDistance,
        threshold: f64,
        spacing: f64,
        step: f64,
        refine: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let branches = [points2(&plus, "plus")?, points2(&minus, "minus")?];
        let frame = one_frame(pose)?;
        check_spacing(spacing)?;
        if !(step > 0.0) {
            return Err(PyValueError::new_err("step must be positive"));
        }
        let closing = Closing { threshold, spacing, step, refine };
        let angles = py.detach(|| self.inner.wrap(&branches, &frame, &object.inner, &closing));
        let mut out = Array2::zeros((angles.len(), self.inner.links.len()));
        for (i, row) in angles.iter().enumerate() {
            for (j, &a) in row.iter().enumerate() {
                out[[i, j]] = a;
            }
        }
        Ok(out.into_pyarray(py))
    }
}

impl Hand {
    fn check_finger(&self, finger: usize) -> PyResult<()> {
        if finger >= self.inner.fingers.len() {
            return Err(PyValueError::new_err(format!("finger {finger} of {}", self.inner.fingers.len())));
        }
        Ok(())
    }
}

fn check_spacing(spacing: f64) -> PyResult<()> {
    if !(spacing > 0.0) {
        return Err(PyValueError::new_err("spacing must be positive"));
    }
    Ok(())
}

fn one_frame(pose: &Bound<'_, PyAny>) -> PyResult<Frame> {
    let f = frames_of(pose, "pose")?;
    if f.len() != 1 {
        return Err(PyValueError::new_err("pose must have shape (4, 4)"));
    }
    Ok(f[0])
}

/// Points (m, p·layers, 3) filling the palm cylinder of each frame (m, 4, 4):
/// the disc `disc` ((radius, cos t, sin t) per point) in the plane normal to
/// Dir1 through the frame's origin, in `layers` layers to `thickness`
/// metres along Dir1.
#[pyfunction]
#[pyo3(signature = (*, frames, disc, thickness, layers))]
fn palm_points<'py>(
    py: Python<'py>,
    frames: &Bound<'py, PyAny>,
    disc: PyReadonlyArray2<f64>,
    thickness: f64,
    layers: usize,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let f = frames_of(frames, "frames")?;
    let d = points3(&disc, "disc")?;
    if layers < 2 {
        return Err(PyValueError::new_err("layers must be at least 2"));
    }
    let per = d.len() * layers;
    let mut out = Array3::zeros((f.len(), per, 3));
    for (k, frame) in f.iter().enumerate() {
        for (i, p) in hand::palm_points(frame, &d, thickness, layers).into_iter().enumerate() {
            for a in 0..3 {
                out[[k, i, a]] = p[a];
            }
        }
    }
    Ok(out.into_pyarray(py))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<MeshDistance>()?;
    m.add_class::<SampleDistance>()?;
    m.add_class::<Hand>()?;
    m.add_function(wrap_pyfunction!(palm_points, m)?)?;
    m.add_function(wrap_pyfunction!(rbf_evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(rbf_derivatives, m)?)?;
    m.add_function(wrap_pyfunction!(rbf_gradient, m)?)?;
    m.add_function(wrap_pyfunction!(trace_loops, m)?)?;
    m.add_function(wrap_pyfunction!(tighten_loops, m)?)?;
    m.add_function(wrap_pyfunction!(merge_loops, m)?)?;
    m.add_function(wrap_pyfunction!(farthest_points, m)?)?;
    Ok(())
}
