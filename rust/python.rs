//! The Python bindings, `egocomp._core`. This layer only converts: arrays in, the core function
//! with the GIL released and panics caught, named results or one mapped exception out. No
//! numerics.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::{Mutex, PoisonError};

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayDescrMethods, PyArrayMethods,
    PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use crate::compensation::{self, warp_perspective_into, Pixel};
use crate::config::Config;
use crate::error::Error;
use crate::estimator::{self, estimate_sequence};
use crate::features::{self, wavedec2};
use crate::levels::Depth;
use crate::motion::{self, segment_frame};
use crate::names::Named;
use crate::odometry::Intrinsics;
use crate::refinement::Image;
use crate::sweep::{self, local_maxima};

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
        | Error::TooLarge { .. }
        | Error::Undecodable { .. } => PyValueError::new_err(e.to_string()),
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

/// `value` as one of `T`'s names, for the argument or field `name`.
fn choice<T: Named>(name: &str, value: &Bound<'_, PyAny>) -> PyResult<T> {
    let text: String = value.extract().map_err(|_| {
        PyTypeError::new_err(format!("{name} must be a str, got {}", describe(value)))
    })?;
    T::from_name(&text).ok_or_else(|| {
        let names: Vec<String> = T::NAMES.iter().map(|n| format!("{n:?}")).collect();
        PyValueError::new_err(format!(
            "{name} must be one of {}, got {text:?}",
            names.join(", ")
        ))
    })
}

/// A value's type and repr, for a message.
fn describe(value: &Bound<'_, PyAny>) -> String {
    let kind = value
        .get_type()
        .name()
        .map_or_else(|_| "?".to_string(), |n| n.to_string());
    let repr = value
        .repr()
        .map_or_else(|_| "?".to_string(), |r| r.to_string());
    format!("{kind} {repr}")
}

/// How a configuration field converts from and to Python: bools, real numbers, counts and
/// named choices, with the exact type asked (a bool is not a number here).
trait Field: Sized {
    fn extract(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Self>;
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>>;
}

impl Field for bool {
    fn extract(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Self> {
        match value.cast::<PyBool>() {
            Ok(b) => Ok(b.is_true()),
            Err(_) => Err(PyTypeError::new_err(format!(
                "{name} must be a bool, got {}",
                describe(value)
            ))),
        }
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyBool::new(py, *self).to_owned().into_any())
    }
}

impl Field for f64 {
    fn extract(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Self> {
        let number = !value.is_instance_of::<PyBool>()
            && (value.is_instance_of::<PyFloat>() || value.is_instance_of::<PyInt>());
        if !number {
            return Err(PyTypeError::new_err(format!(
                "{name} must be a number, got {}",
                describe(value)
            )));
        }
        // An int too large for a float is infinite, which the range check refuses.
        Ok(value.extract::<f64>().unwrap_or(f64::INFINITY))
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyFloat::new(py, *self).into_any())
    }
}

impl Field for usize {
    fn extract(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Self> {
        if value.is_instance_of::<PyBool>() || !value.is_instance_of::<PyInt>() {
            return Err(PyTypeError::new_err(format!(
                "{name} must be an int, got {}",
                describe(value)
            )));
        }
        value.extract::<usize>().map_err(|_| {
            PyValueError::new_err(format!(
                "{name} must be an int in 0..={}, got {}",
                usize::MAX,
                describe(value)
            ))
        })
    }
    fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(self.into_pyobject(py)?.into_any())
    }
}

/// The configuration's choice fields, from one list of (public name => type): their [`Field`]s,
/// and the names each accepts ([`PyConfig::choices`]).
macro_rules! choice_fields {
    ($($field:literal => $type:ty;)*) => {
        $(
            impl Field for $type {
                fn extract(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Self> {
                    choice(name, value)
                }
                fn to_py<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                    Ok(PyString::new(py, self.name()).into_any())
                }
            }
        )*

        /// The names the choice field `field` accepts, or `None` for a field that is not a choice.
        fn choice_names(field: &str) -> Option<&'static [&'static str]> {
            match field {
                $($field => Some(<$type as Named>::NAMES),)*
                _ => None,
            }
        }
    };
}

choice_fields! {
    "depth_kind" => crate::levels::DepthKind;
    "fuzziness" => sweep::Fuzziness;
    "rejection" => crate::rejection::Method;
    "feature_input" => features::FeatureInput;
    "point_sets" => features::PointSets;
    "wavelet" => features::Wavelet;
    "wavelet_mode" => features::Mode;
}

/// The configuration's fields by their public names (those of `egocomp.EstimatorConfig`), in
/// its order, each with its place in [`Config`].
macro_rules! config_fields {
    ($($name:literal => $($field:ident).+;)*) => {
        /// Every field's public name.
        const FIELDS: &[&str] = &[$($name),*];

        /// Sets the field `name` of `config` from a Python value.
        fn set_field(config: &mut Config, name: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
            match name {
                $($name => config.$($field).+ = Field::extract(name, value)?,)*
                _ => {
                    return Err(PyTypeError::new_err(format!(
                        "unknown configuration field {name:?}; the fields are {}",
                        FIELDS.join(", ")
                    )))
                }
            }
            Ok(())
        }

        /// Every field as a Python value, by its public name.
        fn field_dict<'py>(py: Python<'py>, config: &Config) -> PyResult<Bound<'py, PyDict>> {
            let dict = PyDict::new(py);
            $(dict.set_item($name, config.$($field).+.to_py(py)?)?;)*
            Ok(dict)
        }
    };
}

config_fields! {
    "max_pixels" => resolution.max_pixels;
    "depth_kind" => levels.depth_kind;
    "denoise" => levels.denoise;
    "ground_removal" => levels.ground_removal;
    "ground_tolerance" => levels.ground_tolerance;
    "fuzziness" => sweep.sweep.fuzziness;
    "alpha" => sweep.sweep.alpha;
    "shape_left" => sweep.sweep.shape_left;
    "shape_right" => sweep.sweep.shape_right;
    "min_prominence" => sweep.min_prominence;
    "min_separation" => sweep.min_separation;
    "min_area" => segmentation.min_area;
    "wavelet" => features.wavelet;
    "wavelet_levels" => features.levels;
    "wavelet_mode" => features.mode;
    "feature_input" => features.input;
    "point_sets" => features.point_sets;
    "patch_margin" => features.margin;
    "point_threshold" => features.threshold;
    "max_axis_ratio" => estimates.max_axis_ratio;
    "centre_rotations" => estimates.centre_rotations;
    "min_baseline" => estimates.min_baseline;
    "match_level_gap" => correspondence.level_gap;
    "match_area_ratio" => correspondence.area_ratio;
    "match_distance" => correspondence.distance;
    "rejection" => rejection.method;
    "rejection_bins" => rejection.bins;
    "refine" => refinement.enabled;
    "refine_pyramid" => refinement.pyramid;
    "refine_iterations" => refinement.iterations;
    "refine_finest" => refinement.finest;
    "refine_seed" => refinement.seed;
    "refine_prior" => refinement.prior;
    "refine_never_worse" => refinement.never_worse;
    "refine_image" => refinement.image;
    "pose_max_pixels" => pose.max_pixels;
    "pose_depth" => pose.depth;
    "pose_lift" => pose.lift;
    "parallel_threshold" => parallel_threshold;
}

/// The estimator's configuration, owned by the core: its defaults, its names and its
/// validation. `Config(**fields)` starts from the defaults and raises `TypeError` or
/// `ValueError` naming a bad field; `egocomp.EstimatorConfig` builds one on construction.
#[pyclass(name = "Config", frozen, module = "egocomp._core")]
pub struct PyConfig(Config);

#[pymethods]
impl PyConfig {
    #[new]
    #[pyo3(signature = (**fields))]
    fn new(fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut config = Config::default();
        for (name, value) in fields.into_iter().flatten() {
            set_field(&mut config, &name.extract::<String>()?, &value)?;
        }
        config.validate().map_err(to_py)?;
        Ok(PyConfig(config))
    }

    /// The default configuration.
    #[staticmethod]
    fn default() -> Self {
        PyConfig(Config::default())
    }

    /// Every field by its public name.
    fn as_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        field_dict(py, &self.0)
    }

    /// Every field's public name, in order.
    #[staticmethod]
    fn fields() -> Vec<&'static str> {
        FIELDS.to_vec()
    }

    /// The accepted names of a choice field (`fuzziness`, `wavelet`, …), or `None` for a field
    /// that is not a choice.
    #[staticmethod]
    fn choices(field: &str) -> Option<Vec<&'static str>> {
        choice_names(field).map(<[&str]>::to_vec)
    }
}

/// The core's failures and their Python names, from one list: `PyFailure` and its two mappings.
macro_rules! failures {
    ($($variant:ident => $name:tt;)*) => {
        /// Why a pair of frames could not be estimated (the core's side of `egocomp.Failure`).
        #[pyclass(name = "Failure", eq, eq_int, frozen, hash, module = "egocomp._core")]
        #[derive(Clone, Copy, PartialEq, Eq, Hash)]
        pub enum PyFailure {
            $(#[pyo3(name = $name)] $variant,)*
        }

        impl PyFailure {
            fn of(failure: motion::Failure) -> PyFailure {
                match failure {
                    $(motion::Failure::$variant => PyFailure::$variant,)*
                }
            }

            fn failure(self) -> motion::Failure {
                match self {
                    $(PyFailure::$variant => motion::Failure::$variant,)*
                }
            }
        }
    };
}

failures! {
    NoReferenceObjects => "NO_REFERENCE_OBJECTS";
    InvalidFrame => "INVALID_FRAME";
    NoCurrentObjects => "NO_CURRENT_OBJECTS";
    NoMatch => "NO_MATCH";
    NoFit => "NO_FIT";
    TooRound => "TOO_ROUND";
    NotImproved => "NOT_IMPROVED";
    TooFewPoints => "TOO_FEW_POINTS";
}

#[pymethods]
impl PyFailure {
    /// What went wrong, in words.
    #[getter]
    fn text(&self) -> &'static str {
        self.failure().text()
    }

    /// Every failure the core reports.
    #[staticmethod]
    fn all() -> Vec<PyFailure> {
        motion::Failure::ALL
            .into_iter()
            .map(PyFailure::of)
            .collect()
    }
}

/// One estimate, by name: the motion, or the failure and the identity.
#[pyclass(name = "Motion", frozen, get_all, module = "egocomp._core")]
pub struct PyMotion {
    rotation_deg: f64,
    tx: f64,
    ty: f64,
    failure: Option<PyFailure>,
    confidence: f64,
    n_objects: usize,
    n_estimates: usize,
    n_inliers: usize,
    /// The 4 × 4 pose by rows, with intrinsics.
    pose: Option<[[f64; 4]; 4]>,
}

impl From<motion::Motion> for PyMotion {
    fn from(m: motion::Motion) -> PyMotion {
        PyMotion {
            rotation_deg: m.rotation_deg,
            tx: m.tx,
            ty: m.ty,
            failure: m.failure.map(PyFailure::of),
            confidence: m.confidence,
            n_objects: m.n_objects,
            n_estimates: m.n_estimates,
            n_inliers: m.n_inliers,
            pose: m.pose,
        }
    }
}

/// A depth frame of one of the four dtypes the core reads.
enum DepthArg<'py> {
    U8(PyReadonlyArray2<'py, u8>),
    U16(PyReadonlyArray2<'py, u16>),
    F32(PyReadonlyArray2<'py, f32>),
    F64(PyReadonlyArray2<'py, f64>),
}

/// `FromPyObject` for an enum of one read-only array per dtype the core reads (`U8`, `U16`,
/// `F32`, `F64`), by the array's dtype in one check, where trying each variant in turn would build
/// (and format) an error for each one it is not.
macro_rules! by_dtype {
    ($name:ident, $what:literal) => {
        impl<'a, 'py> FromPyObject<'a, 'py> for $name<'py> {
            type Error = PyErr;

            fn extract(obj: Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
                let py = obj.py();
                let dtype = obj.cast::<PyUntypedArray>()?.dtype();
                if dtype.is_equiv_to(&numpy::dtype::<u8>(py)) {
                    obj.extract().map($name::U8)
                } else if dtype.is_equiv_to(&numpy::dtype::<u16>(py)) {
                    obj.extract().map($name::U16)
                } else if dtype.is_equiv_to(&numpy::dtype::<f32>(py)) {
                    obj.extract().map($name::F32)
                } else if dtype.is_equiv_to(&numpy::dtype::<f64>(py)) {
                    obj.extract().map($name::F64)
                } else {
                    Err(PyTypeError::new_err(format!(
                        concat!(
                            $what,
                            " must be a uint8, uint16, float32 or float64 array, got {}"
                        ),
                        dtype
                    )))
                }
            }
        }
    };
}

by_dtype!(DepthArg, "a depth frame");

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

/// A camera image: uint8 gray (H, W) or colour (H, W, C).
#[derive(FromPyObject)]
enum CameraImage<'py> {
    Gray(PyReadonlyArray2<'py, u8>),
    Colour(PyReadonlyArray3<'py, u8>),
}

impl CameraImage<'_> {
    fn view(&self) -> Image<'_> {
        match self {
            CameraImage::Gray(a) => Image::Gray(a.as_array()),
            CameraImage::Colour(a) => Image::Colour(a.as_array()),
        }
    }
}

/// A pair's optional images' views.
fn images<'a>(images: &'a Option<(CameraImage<'_>, CameraImage<'_>)>) -> Option<[Image<'a>; 2]> {
    images.as_ref().map(|(p, c)| [p.view(), c.view()])
}

/// An optional mask's view.
fn view<'a>(mask: &'a Option<PyReadonlyArray2<'_, bool>>) -> Option<ndarray::ArrayView2<'a, bool>> {
    mask.as_ref().map(|m| m.as_array())
}

/// The depth camera's intrinsics from an object with float attributes `fx`, `fy`, `cx`, `cy`
/// (an `egocomp.Intrinsics`), if given.
fn intrinsics(value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Intrinsics>> {
    let Some(value) = value else {
        return Ok(None);
    };
    let get = |name: &str| -> PyResult<f64> { value.getattr(name)?.extract() };
    let camera = Intrinsics {
        fx: get("fx")?,
        fy: get("fy")?,
        cx: get("cx")?,
        cy: get("cy")?,
    };
    camera.validate().map_err(to_py)?;
    Ok(Some(camera))
}

/// The estimator of a stream (`egocomp.Estimator`'s core): a configuration, the stages'
/// buffers and, with `reuse`, the last pair's frames. Calls from several threads take turns.
#[pyclass(name = "Estimator", frozen, module = "egocomp._core")]
pub struct PyEstimator(Mutex<estimator::Estimator>);

impl PyEstimator {
    fn with<T>(&self, f: impl FnOnce(&mut estimator::Estimator) -> T) -> T {
        f(&mut self.0.lock().unwrap_or_else(PoisonError::into_inner))
    }
}

#[pymethods]
impl PyEstimator {
    #[new]
    #[pyo3(signature = (config, reuse = true, intrinsics = None))]
    fn new(
        config: &PyConfig,
        reuse: bool,
        intrinsics: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut estimator = estimator::Estimator::new(config.0.clone(), reuse).map_err(to_py)?;
        estimator
            .set_intrinsics(self::intrinsics(intrinsics)?)
            .map_err(to_py)?;
        Ok(PyEstimator(Mutex::new(estimator)))
    }

    /// How the scene moved from `prev` to `curr` (frames of one shape and dtype; masks mark
    /// further invalid pixels with False), with the pair's camera images if given.
    #[pyo3(signature = (prev, curr, prev_mask = None, curr_mask = None, images = None))]
    fn estimate(
        &self,
        py: Python<'_>,
        prev: DepthArg<'_>,
        curr: DepthArg<'_>,
        prev_mask: Option<PyReadonlyArray2<'_, bool>>,
        curr_mask: Option<PyReadonlyArray2<'_, bool>>,
        images: Option<(CameraImage<'_>, CameraImage<'_>)>,
    ) -> PyResult<PyMotion> {
        let (p, c) = (prev.view(), curr.view());
        let (pm, cm) = (view(&prev_mask), view(&curr_mask));
        let i = self::images(&images);
        let result = guarded(py, "Estimator.estimate", || {
            let i = i.as_ref().map(|[a, b]| [a, b]);
            self.with(|e| e.estimate(&p, &c, pm, cm, i))
        })?;
        result.map(PyMotion::from).map_err(to_py)
    }

    /// Whether it keeps the last pair's frames to take their analysis again.
    #[getter]
    fn reuse(&self) -> bool {
        self.with(|e| e.reuse())
    }

    /// Whether the last estimate took its previous frame's analysis from the call before.
    #[getter]
    fn reused(&self) -> bool {
        self.with(|e| e.reused())
    }

    /// Forgets the frames and frees every buffer.
    fn reset(&self) {
        self.with(estimator::Estimator::reset)
    }
}

/// How the scene moved from `prev` to `curr`: one pair, with the thread's buffers and no frames
/// kept (see `egocomp.estimate_motion`).
#[pyfunction]
#[pyo3(signature = (prev, curr, config, prev_mask = None, curr_mask = None, images = None, intrinsics = None))]
#[allow(clippy::too_many_arguments)] // the Python signature's
fn estimate_motion(
    py: Python<'_>,
    prev: DepthArg<'_>,
    curr: DepthArg<'_>,
    config: &PyConfig,
    prev_mask: Option<PyReadonlyArray2<'_, bool>>,
    curr_mask: Option<PyReadonlyArray2<'_, bool>>,
    images: Option<(CameraImage<'_>, CameraImage<'_>)>,
    intrinsics: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyMotion> {
    let camera = self::intrinsics(intrinsics)?;
    let (p, c) = (prev.view(), curr.view());
    let (pm, cm) = (view(&prev_mask), view(&curr_mask));
    let i = self::images(&images);
    let result = guarded(py, "estimate_motion", || {
        let i = i.as_ref().map(|[a, b]| [a, b]);
        estimator::estimate_motion_in(&p, &c, pm, cm, i, &config.0, camera)
    })?;
    result.map(PyMotion::from).map_err(to_py)
}

/// The N − 1 inter-frame motions of a sequence, in parallel over the pairs.
#[pyfunction(name = "estimate_sequence")]
fn py_estimate_sequence(
    py: Python<'_>,
    frames: Vec<DepthArg<'_>>,
    config: &PyConfig,
) -> PyResult<Vec<PyMotion>> {
    let views: Vec<Depth> = frames.iter().map(DepthArg::view).collect();
    let result = guarded(py, "estimate_sequence", || {
        estimate_sequence(&views, &config.0)
    })?;
    result
        .map(|ms| ms.into_iter().map(PyMotion::from).collect())
        .map_err(to_py)
}

/// One object of a segmentation.
#[pyclass(name = "Object", frozen, get_all, module = "egocomp._core")]
pub struct PyObject {
    label: u32,
    band: usize,
    area: usize,
    centroid: (f64, f64),
    mean_level: f64,
    bbox: (usize, usize, usize, usize),
    complete: bool,
}

/// One frame through stages 1–3.
#[pyclass(name = "Segmentation", frozen, get_all, module = "egocomp._core")]
pub struct PySegmentation {
    levels: Py<PyArray2<u8>>,
    valid: Py<PyArray2<bool>>,
    curve: Py<PyArray1<f64>>,
    thresholds: Vec<usize>,
    labels: Py<PyArray2<u32>>,
    objects: Vec<Py<PyObject>>,
}

/// Stages 1–3 on one frame, over its own valid range.
#[pyfunction]
#[pyo3(signature = (depth, config, mask = None))]
fn segment(
    py: Python<'_>,
    depth: DepthArg<'_>,
    config: &PyConfig,
    mask: Option<PyReadonlyArray2<'_, bool>>,
) -> PyResult<PySegmentation> {
    let d = depth.view();
    let m = view(&mask);
    let frame = guarded(py, "segment", || segment_frame(&d, m, &config.0))?.map_err(to_py)?;
    let objects = frame
        .segmentation
        .objects
        .iter()
        .map(|o| {
            let object = PyObject {
                label: o.label,
                band: o.band,
                area: o.area,
                centroid: (o.centroid[0], o.centroid[1]),
                mean_level: o.mean_level,
                bbox: (o.bbox[0], o.bbox[1], o.bbox[2], o.bbox[3]),
                complete: o.complete,
            };
            Py::new(py, object)
        })
        .collect::<PyResult<_>>()?;
    Ok(PySegmentation {
        levels: frame.levels.levels.into_pyarray(py).unbind(),
        valid: frame.levels.valid.into_pyarray(py).unbind(),
        curve: frame.curve.into_pyarray(py).unbind(),
        thresholds: frame.thresholds,
        labels: frame.segmentation.labels.into_pyarray(py).unbind(),
        objects,
    })
}

/// The fuzziness (type 1, eq. (7)) or ultrafuzziness (type 2, eq. (8)) curve of a histogram,
/// swept with the LR membership function of eq. (9).
#[pyfunction]
fn fuzziness_curve<'py>(
    py: Python<'py>,
    hist: PyReadonlyArray1<'py, u64>,
    fuzziness: &Bound<'py, PyAny>,
    alpha: f64,
    shape_left: f64,
    shape_right: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let sweep = sweep::Sweep {
        fuzziness: choice("fuzziness", fuzziness)?,
        alpha,
        shape_left,
        shape_right,
    };
    let h = hist.as_array();
    let curve = guarded(py, "fuzziness_curve", || sweep.curve(&h.to_vec()))?;
    Ok(curve.into_pyarray(py))
}

/// The interior local maxima of a curve: the thresholds of the sweep.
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

/// The detail subbands of one level: horizontal, vertical and diagonal.
type Details<'py> = (
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
);

/// A multi-level 2-D discrete wavelet transform, equal to `pywt.wavedec2`: the coarsest
/// approximation and the details from the coarsest level to the finest.
#[pyfunction(name = "wavedec2")]
fn py_wavedec2<'py>(
    py: Python<'py>,
    image: PyReadonlyArray2<'py, f64>,
    wavelet: &Bound<'py, PyAny>,
    level: usize,
    mode: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Vec<Details<'py>>)> {
    let (w, m) = (choice("wavelet", wavelet)?, choice("mode", mode)?);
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

/// An ellipse fit.
#[pyclass(name = "Ellipse", frozen, get_all, module = "egocomp._core")]
pub struct PyEllipse {
    centre: (f64, f64),
    semi_major: f64,
    semi_minor: f64,
    angle_deg: f64,
}

impl From<crate::ellipse::Ellipse> for PyEllipse {
    fn from(e: crate::ellipse::Ellipse) -> PyEllipse {
        PyEllipse {
            centre: (e.centre[0], e.centre[1]),
            semi_major: e.semi_major,
            semi_minor: e.semi_minor,
            angle_deg: e.angle_deg,
        }
    }
}

/// The Halíř–Flusser ellipse fit of `(N, 2)` points `(x, y)`, or `None` when there is none.
#[pyfunction(name = "fit_ellipse")]
fn py_fit_ellipse(
    py: Python<'_>,
    points: PyReadonlyArray2<'_, f64>,
) -> PyResult<Option<PyEllipse>> {
    let view = points.as_array();
    if view.ncols() != 2 {
        return Err(PyValueError::new_err(format!(
            "points must have shape (N, 2), got {:?}",
            view.shape()
        )));
    }
    let fit = guarded(py, "fit_ellipse", || {
        let pts: Vec<[f64; 2]> = view.rows().into_iter().map(|r| [r[0], r[1]]).collect();
        crate::ellipse::fit_ellipse(&pts)
    })?;
    Ok(fit.map(PyEllipse::from))
}

/// One object's point set (stage 4) with its ellipse fit (stage 5).
#[pyclass(name = "PointSet", frozen, get_all, module = "egocomp._core")]
pub struct PyPointSet {
    label: u32,
    level: usize,
    subband: &'static str,
    points: Py<PyArray2<f64>>,
    ellipse: Option<Py<PyEllipse>>,
}

/// Every object's point sets and their ellipse fits, on one frame segmented as `segment` does.
#[pyfunction]
#[pyo3(signature = (depth, config, mask = None))]
fn point_sets(
    py: Python<'_>,
    depth: DepthArg<'_>,
    config: &PyConfig,
    mask: Option<PyReadonlyArray2<'_, bool>>,
) -> PyResult<Vec<PyPointSet>> {
    use features::Subband;
    let d = depth.view();
    let m = view(&mask);
    let sets = guarded(py, "point_sets", || {
        motion::frame_point_sets(&d, m, &config.0)
    })?
    .map_err(to_py)?;
    sets.into_iter()
        .map(|s| {
            let points = ndarray::Array2::from(s.points).into_pyarray(py).unbind();
            Ok(PyPointSet {
                label: s.label,
                level: s.level,
                subband: match s.subband {
                    Some(Subband::Horizontal) => "H",
                    Some(Subband::Vertical) => "V",
                    Some(Subband::Diagonal) => "D",
                    None => "HVD",
                },
                points,
                ellipse: s
                    .ellipse
                    .map(|e| Py::new(py, PyEllipse::from(e)))
                    .transpose()?,
            })
        })
        .collect()
}

/// Samples outside the image (the core's side of `compensate`'s `border`).
#[pyclass(name = "Border", eq, eq_int, frozen, module = "egocomp._core")]
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum PyBorder {
    #[pyo3(name = "CONSTANT")]
    Constant,
    #[pyo3(name = "REPLICATE")]
    Replicate,
    #[pyo3(name = "REFLECT")]
    Reflect,
}

/// How samples between pixels are read (the core's side of `compensate`'s `interpolation`).
#[pyclass(name = "Interpolation", eq, eq_int, frozen, module = "egocomp._core")]
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum PyInterpolation {
    #[pyo3(name = "BILINEAR")]
    Bilinear,
    #[pyo3(name = "NEAREST")]
    Nearest,
}

/// An `(H, W, C)` image of one of the four dtypes the core warps.
enum ImageArg<'py> {
    U8(PyReadonlyArray3<'py, u8>),
    U16(PyReadonlyArray3<'py, u16>),
    F32(PyReadonlyArray3<'py, f32>),
    F64(PyReadonlyArray3<'py, f64>),
}

by_dtype!(ImageArg, "an image");

fn warp_one<'py, T: Pixel + numpy::Element>(
    py: Python<'py>,
    image: &PyReadonlyArray3<'py, T>,
    matrix: [[f64; 3]; 3],
    border: compensation::Border,
    interpolation: compensation::Interpolation,
) -> PyResult<Bound<'py, PyAny>> {
    let view = image.as_array();
    // NumPy allocates the output; the warp writes every value of it.
    // SAFETY: the array is new, and no one else sees it before every element has been written, so
    // the slice is its only reference.
    let out = unsafe { PyArray3::<T>::new(py, view.dim(), false) };
    let data = unsafe { out.as_slice_mut() }.map_err(|e| PyValueError::new_err(e.to_string()))?;
    guarded(py, "compensate", || {
        warp_perspective_into(view, &matrix, border, interpolation, data)
    })?;
    Ok(out.into_any())
}

/// Warps an `(H, W, C)` image by the homography `matrix` (from output to input coordinates; an
/// affine map when its third row is `(0, 0, 1)`) into a new array.
#[pyfunction]
fn warp<'py>(
    py: Python<'py>,
    image: ImageArg<'py>,
    matrix: [[f64; 3]; 3],
    border: PyRef<'py, PyBorder>,
    fill: f64,
    interpolation: PyRef<'py, PyInterpolation>,
) -> PyResult<Bound<'py, PyAny>> {
    use compensation::{Border, Interpolation};
    let border = match *border {
        PyBorder::Constant => Border::Constant(fill),
        PyBorder::Replicate => Border::Replicate,
        PyBorder::Reflect => Border::Reflect,
    };
    let interpolation = match *interpolation {
        PyInterpolation::Bilinear => Interpolation::Bilinear,
        PyInterpolation::Nearest => Interpolation::Nearest,
    };
    match &image {
        ImageArg::U8(a) => warp_one(py, a, matrix, border, interpolation),
        ImageArg::U16(a) => warp_one(py, a, matrix, border, interpolation),
        ImageArg::F32(a) => warp_one(py, a, matrix, border, interpolation),
        ImageArg::F64(a) => warp_one(py, a, matrix, border, interpolation),
    }
}

/// Decodes a PNG file's bytes into a new array as OpenCV's `imread(..., IMREAD_UNCHANGED)` does:
/// `(H, W)` gray, `(H, W, 3)` BGR or `(H, W, 4)` BGRA, uint8 or uint16.
#[pyfunction]
fn decode_png<'py>(py: Python<'py>, data: &[u8]) -> PyResult<Bound<'py, PyAny>> {
    use crate::decoding::{decode_png, Samples};
    let frame = guarded(py, "decode_png", || decode_png(data))?.map_err(to_py)?;
    let shape = (frame.rows, frame.cols, frame.channels);
    fn array<'py, T: numpy::Element>(
        py: Python<'py>,
        (rows, cols, channels): (usize, usize, usize),
        values: Vec<T>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let flat = values.into_pyarray(py);
        let array = if channels == 1 {
            flat.reshape([rows, cols])?.into_any()
        } else {
            flat.reshape([rows, cols, channels])?.into_any()
        };
        Ok(array)
    }
    match frame.samples {
        Samples::U8(values) => array(py, shape, values),
        Samples::U16(values) => array(py, shape, values),
    }
}

/// Which build of the kernels this process runs, `"avx2"` or `"portable"`: the AVX2 one where the
/// CPU has AVX2, unless `EGOCOMP_SIMD=portable` was set when the first kernel ran.
#[pyfunction]
fn kernels() -> &'static str {
    crate::avx2::kernels()
}

/// A test hook, built only with the `test-hooks` feature: panics inside the boundary guard, so
/// the tests can check that a panic in the core becomes `InternalError` and the interpreter
/// lives on.
#[cfg(feature = "test-hooks")]
#[pyfunction]
fn panic_for_tests(py: Python<'_>, message: &str) -> PyResult<()> {
    let message = message.to_string();
    guarded(py, "panic_for_tests", move || -> () { panic!("{message}") })
}

/// egocomp's compiled core (private: use the `egocomp` package).
#[pymodule(name = "_core")]
mod core_module {
    #[pymodule_export]
    use super::{
        decode_png, estimate_motion, fuzziness_curve, kernels, point_sets, py_estimate_sequence,
        py_fit_ellipse, py_local_maxima, py_wavedec2, segment, warp, PyBorder, PyConfig, PyEllipse,
        PyEstimator, PyFailure, PyInterpolation, PyMotion, PyObject, PyPointSet, PySegmentation,
    };

    #[cfg(feature = "test-hooks")]
    #[pymodule_export]
    use super::panic_for_tests;

    use pyo3::prelude::*;

    #[pymodule_init]
    fn init(m: &Bound<'_, PyModule>) -> PyResult<()> {
        m.add("EgocompError", m.py().get_type::<super::EgocompError>())?;
        m.add("InternalError", m.py().get_type::<super::InternalError>())?;
        m.add("MAX_PIXELS", crate::motion::MAX_PIXELS)?;
        Ok(())
    }
}
