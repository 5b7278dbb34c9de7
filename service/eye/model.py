"""EyeModel: everything a search needs -- fitted tables, policy kernel, fovea geometry,
detector parameters -- with its provenance, saved as a folder::

    models/<name>/model.json   geometry, detector, priors, provenance
    models/<name>/tables.npz   the multinomial tables (eqs. 21-22)
    models/<name>/kernel.npz   the policy kernel (eq. 19, tied)
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Union

import numpy as np

from .belief import DEFAULT_NO_FACE_PRIOR
from .calibration import FACE_DECISION, Calibration, calibration_from_dict
from .backends import BACKENDS, backend_named, spec_from_dict
from .detectors import DetectorSpec
from .haar import HaarSpec
from .fovea import FoveaOptions, FoveaPlan, plan_fovea
from .grid import GRID_SIZE
from .kernel import RadialKernel
from .observation import MultinomialObservationModel
from .patch_observation import PatchObservationModel

ObservationModel = Union[MultinomialObservationModel, PatchObservationModel]
"""Either observation model: both have ``n``, ``n_symbols``, ``kind`` and ``evidence``."""



FORMAT_VERSION = 2
"""Version of ``model.json``: 2 stores each detector parameter as a field and names its
``observation`` model. :meth:`EyeModel.load` reads only this format; older folders are
converted once by ``digital-eye upgrade-model`` (:mod:`service.fit.upgrade`)."""


def default_model_dir(detector: str = "haar") -> Path:
    """The shipped model for a detector backend: ``models/<name>`` of the source tree (an
    editable install), else the copy a wheel installs under
    ``<prefix>/share/digital-eye/models/<name>`` (the backend's
    :attr:`~service.eye.detectors.DetectorSpec.default_model`). Another
    model is chosen through :class:`~service.settings.Settings` (``DIGITAL_EYE_MODEL_DIR``),
    never read here.
    """
    name = backend_named(detector).default_model
    if name is None:
        raise ValueError(f"no shipped model for the {detector!r} detector")
    source = Path(__file__).resolve().parents[2] / "models" / name
    if (source / "model.json").is_file():
        return source
    return Path(sys.prefix) / "share" / "digital-eye" / "models" / name


@dataclass(frozen=True)
class EyeModel:
    """A fitted digital eye.

    Attributes
    ----------
    name, version : str
        ``version`` is a hash of the fitted tables (what recorded looks are checked
        against); :attr:`answers_version` also covers everything else that decides answers.
    grid_size : int
    fovea : FoveaOptions
    detector : DetectorSpec
    observation : MultinomialObservationModel or PatchObservationModel
        The paper's per-fixation tables (eqs. 21-22) or the per-patch ones
        (:mod:`service.eye.patch_observation`).
    kernel : RadialKernel
    no_face_prior : float
    provenance : dict
    calibration : Calibration, optional
        Maps the raw probability of the first face a search finds to the probability it is
        a real face there (:mod:`service.eye.calibration`); ``None`` reports the raw
        probability itself.
    later_calibration : Calibration, optional
        The same for the later faces of ``max_faces`` > 1 (found after the earlier faces'
        cells were ruled out, so their raw probabilities mean something else); ``None``:
        they use ``calibration``.
    face_decision : float
        With a calibration, a face is reported when its calibrated probability reaches
        this (every face of a search). 0.5 unless chosen on face-free crops of training
        images (:mod:`service.fit.decision`, ``digital-eye calibrate-decision``).
    """

    name: str
    version: str
    grid_size: int
    fovea: FoveaOptions
    detector: DetectorSpec
    observation: ObservationModel
    kernel: RadialKernel
    no_face_prior: float = DEFAULT_NO_FACE_PRIOR
    provenance: dict = field(default_factory=dict, compare=False)
    calibration: Calibration | None = None
    later_calibration: Calibration | None = None
    face_decision: float = FACE_DECISION

    def __post_init__(self) -> None:
        if not 0.0 <= self.face_decision <= 1.0:
            raise ValueError(f"face_decision must be in [0, 1], got {self.face_decision}")
        if self.observation.n != self.grid_size or self.kernel.n != self.grid_size:
            raise ValueError("tables, kernel and grid disagree on the grid size")
        if self.observation.n_symbols != self.fovea.n_symbols:
            raise ValueError(
                f"tables have {self.observation.n_symbols} symbols but the fovea's alphabet has {self.fovea.n_symbols}"
            )

    def plan(self, width: int, height: int, window: tuple[int, int]) -> FoveaPlan:
        """The fovea over an image of this size (see :func:`plan_fovea`)."""
        return plan_fovea(width, height, self.fovea, self.grid_size, window)

    def require_per_fixation(self, purpose: str) -> None:
        """Raise ``ValueError`` unless this model has the paper's per-fixation observation
        model, which ``purpose`` (tracking looks, hints, the trackers) needs: the per-patch
        model's tables are indexed by the model's own scales, which a windowed look's are not."""
        if self.observation.kind != "fixation":
            raise ValueError(f"{purpose} need the per-fixation observation model; {self.name} has "
                             f"{self.observation.kind!r} (fit it without --observation patch)")

    @functools.cached_property
    def answers_version(self) -> str:
        """A short hash of everything that decides this model's answers: the tables'
        ``version``, the kernel's weights, the probability calibrations, the fovea, the
        detector and the "no face" prior. The service reports it as the model's version,
        so that a new kernel or calibration on the same tables is a new version.

        Computed once per model (about 1 ms: the detector's description hashes its
        cascade file), not on every answer; ``dataclasses.replace`` makes a new model
        and so a new hash."""
        parts = {
            "tables": self.version,
            "kernel": np.asarray(self.kernel.weights, float).round(12).tolist(),
            "calibration": None if self.calibration is None else self.calibration.to_dict(),
            "later_calibration": None if self.later_calibration is None else self.later_calibration.to_dict(),
            "fovea": self.fovea.to_dict(),
            "detector": self.detector.describe(),
            "no_face_prior": self.no_face_prior,
            "observation": self.observation.kind,
        }
        if self.face_decision != FACE_DECISION:  # models at the default keep their version
            parts["face_decision"] = self.face_decision
        return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:12]

    def with_kernel(self, kernel: RadialKernel) -> "EyeModel":
        return dataclasses.replace(self, kernel=kernel)

    def save(self, folder: str | Path) -> None:
        """Write ``model.json``, ``tables.npz``, ``kernel.npz`` into ``folder``."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        extra = {"scales": np.asarray(self.observation.scales)} if self.observation.kind == "patch" else {}
        np.savez_compressed(folder / "tables.npz", tables=self.observation.tables, **extra)
        self.kernel.save(folder / "kernel.npz")
        meta = {
            "name": self.name,
            "version": self.version,
            "grid_size": self.grid_size,
            "fovea": self.fovea.to_dict(),
            "detector": self.detector.describe(),
            "no_face_prior": self.no_face_prior,
            "format": FORMAT_VERSION,
            "observation": self.observation.kind,
            "files": {"tables": "tables.npz", "kernel": "kernel.npz"},
            "kernel_provenance": self.kernel.provenance,
            "provenance": self.provenance,
        }
        if self.calibration is not None:
            meta["probability_calibration"] = self.calibration.to_dict()
        if self.later_calibration is not None:
            meta["later_probability_calibration"] = self.later_calibration.to_dict()
        if self.face_decision != FACE_DECISION:
            meta["face_decision"] = self.face_decision
        (folder / "model.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")

    @classmethod
    def load(cls, folder: str | Path, backends: Mapping[str, type[DetectorSpec]] = BACKENDS) -> "EyeModel":
        """Read a model folder written by :meth:`save`.

        Parameters
        ----------
        folder : path
        backends : dict
            The detector backends a model may name (:data:`~service.eye.backends.BACKENDS`).
        """
        folder = Path(folder)
        meta_path = folder / "model.json"
        if not meta_path.is_file():
            raise FileNotFoundError(f"no model at {folder} (missing model.json)")
        meta = json.loads(meta_path.read_text())
        if int(meta.get("format", 1)) > FORMAT_VERSION:
            raise ValueError(
                f"the model at {folder} has format {meta['format']}, newer than this digital-eye reads "
                f"({FORMAT_VERSION}): upgrade digital-eye"
            )
        if int(meta.get("format", 1)) < FORMAT_VERSION:
            raise ValueError(
                f"the model at {folder} has format {meta.get('format', 1)}, older than this digital-eye reads "
                f"({FORMAT_VERSION}): convert it once with `digital-eye upgrade-model {folder}`"
            )
        with np.load(folder / meta["files"]["tables"], allow_pickle=False) as z:
            observation = _observation(meta.get("observation", MultinomialObservationModel.kind), z)
        kernel = RadialKernel.load(folder / meta["files"]["kernel"])
        spec = spec_from_dict(meta["detector"], backends)
        return cls(
            name=meta["name"],
            version=meta["version"],
            grid_size=int(meta["grid_size"]),
            fovea=FoveaOptions.from_dict(meta["fovea"]),
            detector=spec,
            observation=observation,
            kernel=kernel,
            no_face_prior=float(meta["no_face_prior"]),
            provenance=meta.get("provenance", {}),
            calibration=(
                calibration_from_dict(meta["probability_calibration"])
                if "probability_calibration" in meta else None
            ),
            later_calibration=(
                calibration_from_dict(meta["later_probability_calibration"])
                if "later_probability_calibration" in meta else None
            ),
            face_decision=float(meta.get("face_decision", FACE_DECISION)),
        )


def _observation(kind: str, z: Mapping[str, np.ndarray]) -> ObservationModel:
    """The observation model a ``tables.npz`` holds, by ``model.json``'s ``observation``."""
    if kind == MultinomialObservationModel.kind:
        return MultinomialObservationModel(z["tables"])
    if kind == PatchObservationModel.kind:
        return PatchObservationModel(z["tables"], tuple(int(s) for s in z["scales"]))
    raise ValueError(f"unknown observation model {kind!r}")


def tables_version(tables: np.ndarray) -> str:
    """A short content hash of fitted tables, used as the model version."""
    return hashlib.sha256(np.ascontiguousarray(tables, float).tobytes()).hexdigest()[:12]


def untrained_model(
    tables: np.ndarray | None = None,
    fovea: FoveaOptions = FoveaOptions(),
    detector: DetectorSpec = HaarSpec(),
    name: str = "untrained",
    n: int = GRID_SIZE,
) -> EyeModel:
    """A model with given (or flat) tables and the toolbox heuristic kernel -- for tests
    and as the starting point of fitting."""
    if tables is None:
        tables = np.ones((2, n, n, fovea.n_symbols))
    return EyeModel(
        name=name,
        version=tables_version(tables),
        grid_size=n,
        fovea=fovea,
        detector=detector,
        observation=MultinomialObservationModel(tables),
        kernel=RadialKernel.toolbox_heuristic(n),
    )
