//! The Python bindings, `egocomp._core`. This layer only converts: arrays in, the core function
//! with the GIL released and panics caught, results or one mapped exception out. No numerics.

use std::panic::{catch_unwind, AssertUnwindSafe};

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadonlyArray3,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;

use crate::compensation::{warp_affine_into, Border, Interpolation, Pixel};
use crate::config::{Config, DepthKind, FeatureInput, FuzzyKind, PointSets, Rejection};
use crate::ellipse::fit_ellipse;
use crate::error::Error;
use crate::features::{wavedec2, Mode, Wavelet};
use crate::levels::Depth;
use crate::motion::{estimate_motion, estimate_sequence, segment_frame, Motion};
use crate::sweep::{local_maxima, Sweep};

create_exception!(
    egocomp,
    EgocompError,
    PyException,
    "Base class of egocomp's own errors."
);
create_exception!(
    egocomp,
    InternalError,
    EgocompError,
    "A bug in egocomp: a panic in the Rust core, caught at the boundary. Please report it."
);

/// Every core error is a bad argument, so `ValueError`; the match keeps that a decision per variant.
fn to_py(e: Error) -> PyErr {
    match e {
        Error::InvalidArgument { .. }
        | Error::ShapeMismatch { .. }
        | Error::TooSmall { .. }
        | Error::TooLarge { .. } => PyValueError::new_err(e.to_string()),
    }
}

/// Runs `f` without the GIL, turning a panic into `InternalError` naming `what`.
fn guarded<T: Send>(py: Python<'_>, what: &str, f: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(f)))
        .map_err(|panic| {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            InternalError::new_err(format!("panic in {what}: {msg}"))
        })
}

fn parse<T>(name: &'static str, value: &str, f: impl Fn(&str) -> Option<T>) -> PyResult<T> {
    f(value).ok_or_else(|| PyValueError::new_err(format!("unknown {name} {value:?}")))
}

/// The core's configuration, built once from an `EstimatorConfig` (which validates it first).
#[pyclass(name = "Config", frozen, module = "egocomp._core")]
pub struct PyConfig(Config);

#[pymethods]
impl PyConfig {
    #[new]
    #[pyo3(signature = (*, depth_kind, denoise, ground_removal, ground_tolerance, kind, alpha, shape_left, shape_right,
        min_prominence, min_separation, min_area, wavelet, level, mode, feature_input, point_sets, margin,
        rel_threshold, max_axis_ratio, centre_rotations, min_baseline, gate_level, gate_area, gate_distance, rejection, rejection_bins, refine, refine_pyramid, refine_iterations, parallel_threshold))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        depth_kind: &str,
        denoise: bool,
        ground_removal: bool,
        ground_tolerance: f64,
        kind: &str,
        alpha: f64,
        shape_left: f64,
        shape_right: f64,
        min_prominence: f64,
        min_separation: usize,
        min_area: usize,
        wavelet: &str,
        level: usize,
        mode: &str,
        feature_input: &str,
        point_sets: &str,
        margin: usize,
        rel_threshold: f64,
        max_axis_ratio: f64,
        centre_rotations: bool,
        min_baseline: f64,
        gate_level: f64,
        gate_area: f64,
        gate_distance: f64,
        rejection: &str,
        rejection_bins: usize,
        refine: bool,
        refine_pyramid: usize,
        refine_iterations: usize,
        parallel_threshold: usize,
    ) -> PyResult<Self> {
        let config = Config {
            depth_kind: parse("depth_kind", depth_kind, |s| match s {
                "auto" => Some(DepthKind::Auto),
                "disparity" => Some(DepthKind::Disparity),
                "range" => Some(DepthKind::Range),
                _ => None,
            })?,
            denoise,
            ground_removal,
            ground_tolerance,
            kind: parse("kind", kind, fuzzy_kind)?,
            alpha,
            shape_left,
            shape_right,
            min_prominence,
            min_separation,
            min_area,
            wavelet: parse("wavelet", wavelet, Wavelet::from_name)?,
            level,
            mode: parse("mode", mode, Mode::from_name)?,
            feature_input: parse("feature_input", feature_input, |s| match s {
                "mask" => Some(FeatureInput::Mask),
                "levels" => Some(FeatureInput::Levels),
                _ => None,
            })?,
            point_sets: parse("point_sets", point_sets, |s| match s {
                "level" => Some(PointSets::Level),
                "subband" => Some(PointSets::Subband),
                _ => None,
            })?,
            margin,
            rel_threshold,
            max_axis_ratio,
            centre_rotations,
            min_baseline,
            gate_level,
            gate_area,
            gate_distance,
            rejection: parse("rejection", rejection, |s| match s {
                "type2" => Some(Rejection::Type2),
                "type1" => Some(Rejection::Type1),
                "median" => Some(Rejection::Median),
                "none" => Some(Rejection::None),
                _ => None,
            })?,
            rejection_bins,
            refine,
            refine_pyramid,
            refine_iterations,
            parallel_threshold,
        };
        config.validate().map_err(to_py)?;
        Ok(PyConfig(config))
    }
}

fn fuzzy_kind(s: &str) -> Option<FuzzyKind> {
    match s {
        "type1" => Some(FuzzyKind::Type1),
        "type2" => Some(FuzzyKind::Type2),
        _ => None,
    }
}

/// A depth frame of one of the four dtypes the core reads.
#[derive(FromPyObject)]
enum DepthArg<'py> {
    U8(PyReadonlyArray2<'py, u8>),
    U16(PyReadonlyArray2<'py, u16>),
    F32(PyReadonlyArray2<'py, f32>),
    F64(PyReadonlyArray2<'py, f64>),
}

impl DepthArg<'_> {
    fn view(&self) -> Depth<'_> {
        match self {
            DepthArg::U8(a) => Depth::U8(a.as_array()),
            DepthArg::U16(a) => Depth::U16(a.as_array()),
            DepthArg::F32(a) => Depth::F32(a.as_array()),
            DepthArg::F64(a) => Depth::F64(a.as_array()),
        }
    }
}

type MotionTuple = (f64, f64, f64, bool, &'static str, f64, usize, usize, usize);

fn motion_tuple(m: Motion) -> MotionTuple {
    (
        m.rotation_deg,
        m.tx,
        m.ty,
        m.ok,
        m.reason,
        m.confidence,
        m.n_objects,
        m.n_estimates,
        m.n_inliers,
    )
}

#[pyfunction(name = "estimate_motion")]
#[pyo3(signature = (prev, curr, config, prev_mask=None, curr_mask=None))]
fn py_estimate_motion(
    py: Python<'_>,
    prev: DepthArg<'_>,
    curr: DepthArg<'_>,
    config: &PyConfig,
    prev_mask: Option<PyReadonlyArray2<'_, bool>>,
    curr_mask: Option<PyReadonlyArray2<'_, bool>>,
) -> PyResult<MotionTuple> {
    let (p, c) = (prev.view(), curr.view());
    let (pm, cm) = (
        prev_mask.as_ref().map(|m| m.as_array()),
        curr_mask.as_ref().map(|m| m.as_array()),
    );
    let result = guarded(py, "estimate_motion", || {
        estimate_motion(&p, &c, pm, cm, &config.0)
    })?;
    result.map(motion_tuple).map_err(to_py)
}

#[pyfunction(name = "estimate_sequence")]
fn py_estimate_sequence(
    py: Python<'_>,
    frames: Vec<DepthArg<'_>>,
    config: &PyConfig,
) -> PyResult<Vec<MotionTuple>> {
    let views: Vec<Depth> = frames.iter().map(DepthArg::view).collect();
    let result = guarded(py, "estimate_sequence", || {
        estimate_sequence(&views, &config.0)
    })?;
    result
        .map(|ms| ms.into_iter().map(motion_tuple).collect())
        .map_err(to_py)
}

type ObjectTuple = (
    u32,
    usize,
    usize,
    (f64, f64),
    f64,
    (usize, usize, usize, usize),
    bool,
);
type SegmentTuple<'py> = (
    Bound<'py, PyArray2<u8>>,
    Bound<'py, PyArray2<bool>>,
    Bound<'py, PyArray1<f64>>,
    Vec<usize>,
    Bound<'py, PyArray2<u32>>,
    Vec<ObjectTuple>,
);

#[pyfunction(name = "segment")]
#[pyo3(signature = (depth, config, mask=None))]
fn py_segment<'py>(
    py: Python<'py>,
    depth: DepthArg<'py>,
    config: &PyConfig,
    mask: Option<PyReadonlyArray2<'py, bool>>,
) -> PyResult<SegmentTuple<'py>> {
    let d = depth.view();
    let m = mask.as_ref().map(|m| m.as_array());
    let frame = guarded(py, "segment", || segment_frame(&d, m, &config.0))?.map_err(to_py)?;
    let objects = frame
        .segmentation
        .objects
        .iter()
        .map(|o| {
            (
                o.label,
                o.band,
                o.area,
                (o.centroid[0], o.centroid[1]),
                o.mean_level,
                (o.bbox[0], o.bbox[1], o.bbox[2], o.bbox[3]),
                o.complete,
            )
        })
        .collect();
    Ok((
        frame.levels.levels.into_pyarray(py),
        frame.levels.valid.into_pyarray(py),
        frame.curve.into_pyarray(py),
        frame.thresholds,
        frame.segmentation.labels.into_pyarray(py),
        objects,
    ))
}

#[pyfunction(name = "fuzziness_curve")]
#[pyo3(signature = (hist, kind, alpha, shape_left, shape_right))]
fn py_fuzziness_curve<'py>(
    py: Python<'py>,
    hist: PyReadonlyArray1<'py, u64>,
    kind: &str,
    alpha: f64,
    shape_left: f64,
    shape_right: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let sweep = Sweep {
        kind: parse("kind", kind, fuzzy_kind)?,
        alpha,
        shape_left,
        shape_right,
    };
    let h = hist.as_array();
    let curve = guarded(py, "fuzziness_curve", || sweep.curve(&h.to_vec()))?;
    Ok(curve.into_pyarray(py))
}

#[pyfunction(name = "local_maxima")]
fn py_local_maxima(
    py: Python<'_>,
    curve: PyReadonlyArray1<'_, f64>,
    min_prominence: f64,
    min_separation: usize,
) -> PyResult<Vec<usize>> {
    let c = curve.as_array();
    guarded(py, "local_maxima", || {
        local_maxima(&c.to_vec(), min_prominence, min_separation)
    })
}

type Details<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

#[pyfunction(name = "wavedec2")]
fn py_wavedec2<'py>(
    py: Python<'py>,
    image: PyReadonlyArray2<'py, f64>,
    wavelet: &str,
    level: usize,
    mode: &str,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<Details<'py>>)> {
    let (w, m) = (
        parse("wavelet", wavelet, Wavelet::from_name)?,
        parse("mode", mode, Mode::from_name)?,
    );
    let view = image.as_array();
    let dec = guarded(py, "wavedec2", || wavedec2(view, w, level, m))?.map_err(to_py)?;
    let details = dec
        .details
        .into_iter()
        .map(|s| {
            (
                s.horizontal.into_pyarray(py),
                s.vertical.into_pyarray(py),
                s.diagonal.into_pyarray(py),
            )
        })
        .collect();
    Ok((dec.approximation.into_pyarray(py), details))
}

/// (centre (x, y), semi-major, semi-minor, angle in degrees).
type EllipseTuple = ((f64, f64), f64, f64, f64);

#[pyfunction(name = "fit_ellipse")]
fn py_fit_ellipse(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
) -> PyResult<Option<EllipseTuple>> {
    let view = points.as_array();
    if view.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "points must have shape (N, 2), got {:?}",
            view.shape()
        )));
    }
    let fit = guarded(py, "fit_ellipse", || {
        let pts: Vec<[f64; 2]> = view.rows().into_iter().map(|r| [r[0], r[1]]).collect();
        fit_ellipse(&pts)
    })?;
    Ok(fit.map(|e| {
        (
            (e.centre[0], e.centre[1]),
            e.semi_major,
            e.semi_minor,
            e.angle_deg,
        )
    }))
}

#[derive(FromPyObject)]
enum ImageArg<'py> {
    U8(PyReadonlyArray3<'py, u8>),
    U16(PyReadonlyArray3<'py, u16>),
    F32(PyReadonlyArray3<'py, f32>),
    F64(PyReadonlyArray3<'py, f64>),
}

fn warp_one<'py, T: Pixel + numpy::Element>(
    py: Python<'py>,
    image: &PyReadonlyArray3<'py, T>,
    matrix: [[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
) -> PyResult<Bound<'py, PyAny>> {
    let view = image.as_array();
    // NumPy allocates the output; the warp writes every value of it.
    // SAFETY: the array is new, and no one else sees it before every element has been written, so
    // the slice is its only reference.
    let out = unsafe { PyArray3::<T>::new(py, view.dim(), false) };
    let data = unsafe { out.as_slice_mut() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    guarded(py, "compensate", || {
        warp_affine_into(view, &matrix, border, interpolation, data)
    })?;
    Ok(out.into_any())
}

/// Warps `image` by `matrix` (its two rows, from output to input coordinates). The border comes as
/// its index in `egocomp.compensation._BORDERS` (constant, replicate, reflect) and the
/// interpolation as a flag, and the matrix as numbers, so that a call converts no string and
/// borrows no array but the image.
#[pyfunction(name = "warp")]
fn py_warp<'py>(
    py: Python<'py>,
    image: ImageArg<'py>,
    matrix: [[f64; 3]; 2],
    border: usize,
    fill: f64,
    nearest: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let border = match border {
        0 => Border::Constant(fill),
        1 => Border::Replicate,
        2 => Border::Reflect,
        _ => {
            return Err(PyValueError::new_err(format!(
                "border must be 0 (constant), 1 (replicate) or 2 (reflect), got {border}"
            )))
        }
    };
    let interpolation = if nearest {
        Interpolation::Nearest
    } else {
        Interpolation::Bilinear
    };
    match &image {
        ImageArg::U8(a) => warp_one(py, a, matrix, border, interpolation),
        ImageArg::U16(a) => warp_one(py, a, matrix, border, interpolation),
        ImageArg::F32(a) => warp_one(py, a, matrix, border, interpolation),
        ImageArg::F64(a) => warp_one(py, a, matrix, border, interpolation),
    }
}

/// A test hook: panics inside the boundary guard, so the tests can check that a panic in the core
/// becomes `InternalError` and the interpreter lives on.
#[pyfunction(name = "_panic_for_tests")]
fn py_panic_for_tests(py: Python<'_>, message: &str) -> PyResult<()> {
    let message = message.to_string();
    guarded(py, "_panic_for_tests", move || -> () {
        panic!("{message}")
    })
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("EgocompError", m.py().get_type::<EgocompError>())?;
    m.add("InternalError", m.py().get_type::<InternalError>())?;
    m.add_class::<PyConfig>()?;
    m.add_function(wrap_pyfunction!(py_estimate_motion, m)?)?;
    m.add_function(wrap_pyfunction!(py_estimate_sequence, m)?)?;
    m.add_function(wrap_pyfunction!(py_segment, m)?)?;
    m.add_function(wrap_pyfunction!(py_fuzziness_curve, m)?)?;
    m.add_function(wrap_pyfunction!(py_local_maxima, m)?)?;
    m.add_function(wrap_pyfunction!(py_wavedec2, m)?)?;
    m.add_function(wrap_pyfunction!(py_fit_ellipse, m)?)?;
    m.add_function(wrap_pyfunction!(py_warp, m)?)?;
    m.add_function(wrap_pyfunction!(py_panic_for_tests, m)?)?;
    Ok(())
}
