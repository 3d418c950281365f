r"""The noise model of the measurements: one description, one table of defaults, row noise and weights.

One set k of the calibration (Eq. 20) has m residual rows, grouped by *kind*: the swivel
encoders (rad), the winch encoders (m), the equilibrium condition F3 of Eq. (13) (N or
N m: model equations, no noise), and the optional accelerometer (m/s^2) and load cells
(N). :class:`MeasurementModel` is cdprlib's one description of the noise on them (and of
the simulated actuation errors); :mod:`cdprlib.acquisition` draws it, the calibration
weights and standardizes by it, the designs predict with it.

The defaults (:data:`DEFAULTS`)
-------------------------------
The one table of default values, used wherever a noise is needed and none is declared:

========================  ============  =====================================================
``dsigma_std``            1e-3 rad      a swivel increment: a practical resolution of a swivel
                                        encoder on its pulley (1 mrad)
``dl_std``                1e-4 m        a cable-length increment: a winch with its drum
                                        winding (0.1 mm)
``acc_std``               1e-2 m/s^2    an accelerometer component at rest (about 1 mrad of
                                        tilt)
``tension_std``           0.5 N         a load cell (the ``tension`` rows: the T columns)
``incl_std``              2e-3 rad      an inclinometer / AHRS angle (about 0.1 degree)
``load_cell_std``         0.5 N         a load cell (the ``load-cell`` rows: the tau columns)
``equilibrium_weight``    1e3           the weight of the exact F3 rows (1/(N m) for the paper's
                                        robot, whose F3 rows are moments): see below
``swivel_bits``           16            counts per turn of a swivel encoder are 2^16 (Sec. 5.2)
``motor_bits``            20            counts per turn of a motor encoder are 2^20 (Sec. 5.2)
========================  ============  =====================================================

:data:`DEFAULT_NOISE` is the :class:`MeasurementModel` of the six standard deviations.
They are assumptions, stated: a user declares the robot's own noise (``calibrate(noise=)``,
``--sigma-length`` / ``--sigma-swivel``), and a study that needs other values passes them.

Row noise and weights
---------------------
:func:`row_std` gives the noise standard deviation of each row of a set from the rows'
kinds (a mapping kind -> slice, as :class:`cdprlib.calibration.layout.Layout` holds it):
the declared value of each kind, a default where the declared one is zero (``fill``), and
for the encoders, with ``model.quantize``, the average quantization variance q^2/6 of an
encoder of resolution q with a random phase (an approximation: the quantization errors of
one encoder share its phase, so they are correlated across k). The F3 rows have none.
:func:`row_weights` turns them into the row weights of the calibration: 1/std on every
measured row, so that each has unit variance, and ``equilibrium_weight`` on the F3 rows.

The F3 weight: F3 is read as known to 1 mN m while the measured rows are weighted to unit
noise. On the Sec. 5.1 case at lam = 60 the predicted covariance of p0 is then within
1e-8 (relative) of the constrained limit w3 -> infinity, and the Schur solver converges in
a few iterations. Much larger weights buy nothing and hurt the solver: measured there,
w3 = 1e6 took about 16 000 residual evaluations and w3 = 1e8 did not converge (the
normal equations become too ill-conditioned for its damping).

References: [IMC19]_, Secs. 4 and 5.2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Integral

import numpy as np

__all__ = [
    "DEFAULTS",
    "DEFAULT_NOISE",
    "F3_WEIGHT",
    "KIND_NOISE",
    "MeasurementModel",
    "row_std",
    "row_weights",
    "paper_rows",
    "residual_noise_std",
    "measurement_weights",
    "DECLARED_RANGE",
    "check_declared",
]

#: The one table of default values (module docstring).
DEFAULTS = {
    "dsigma_std": 1e-3,
    "dl_std": 1e-4,
    "acc_std": 1e-2,
    "tension_std": 0.5,
    "incl_std": 2e-3,
    "load_cell_std": 0.5,
    "equilibrium_weight": 1e3,
    "swivel_bits": 16,
    "motor_bits": 20,
}

#: The range (SI units, rad) of a declared standard deviation that is not zero: a noise of
#: 1e-12 or below (or of 1e3 and above) is no sensor's, and its weight 1/std would be
#: 1e12 or more (or make the residuals vanish against the exact F3 rows).
DECLARED_RANGE = (1e-12, 1e3)

#: The weight of the exact F3 rows (Eq. 13), ``DEFAULTS["equilibrium_weight"]``.
F3_WEIGHT = DEFAULTS["equilibrium_weight"]

#: The attribute of :class:`MeasurementModel` that holds the noise of each kind of measured row.
KIND_NOISE = {"swivel": "dsigma_std", "length": "dl_std", "accelerometer": "acc_std", "tension": "tension_std",
              "inclinometer": "incl_std", "yaw": "incl_std", "load-cell": "load_cell_std"}

#: The encoders' kinds: their noise has a quantization term, and a zero noise of theirs is kept
#: (:func:`row_std`); every other kind's is filled in by its default.
_ENCODERS = ("swivel", "length")


@dataclass(frozen=True)
class MeasurementModel:
    """Sensor and actuation errors: what a simulated acquisition draws and a calibration assumes.

    All off by default (an ideal acquisition). SI units, rad.

    Attributes
    ----------
    quantize : bool
        Quantize the increments by the encoder resolutions below.
    swivel_bits : int
        Counts per turn of each swivel encoder are 2**swivel_bits (Sec. 5.2: 16).
    motor_bits : int
        Counts per turn of each motor encoder are 2**motor_bits (Sec. 5.2: 20).
    drum_radius : float or None
        Winch drum radius in m (cable per motor turn = 2 pi drum_radius); required with
        ``quantize`` (the paper does not give it). Fold a gear ratio into it if needed.
    dl_std : float
        Standard deviation of the Gaussian error on each Delta l*, m.
    dsigma_std : float
        Standard deviation of the Gaussian error on each Delta sigma*, rad.
    tension_std : float
        Standard deviation of the error on each tension set-point (all rows, k = 0
        included), N. For the calibration's ``"tension"`` sensor it is the noise of the T
        columns against the true tensions (a load cell's, or the set-point's error).
    acc_std : float
        Standard deviation of the error on each accelerometer component, m/s^2 (the
        calibration's ``"accelerometer"`` sensor).
    incl_std : float
        Standard deviation of the error on each inclinometer angle, rad (the
        ``"inclinometer"`` sensor).
    load_cell_std : float
        Standard deviation of the error on each load-cell reading, N (the ``"load-cell"``
        sensor).
    """

    quantize: bool = False
    swivel_bits: int = DEFAULTS["swivel_bits"]
    motor_bits: int = DEFAULTS["motor_bits"]
    drum_radius: float | None = None
    dl_std: float = 0.0
    dsigma_std: float = 0.0
    tension_std: float = 0.0
    acc_std: float = 0.0
    incl_std: float = 0.0
    load_cell_std: float = 0.0

    def __post_init__(self) -> None:
        for name in ("swivel_bits", "motor_bits"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, Integral) or not 1 <= int(v) <= 62:
                raise ValueError(f"{name} must be an integer in 1..62, got {v!r}")
        for name in ("dl_std", "dsigma_std", "tension_std", "acc_std", "incl_std", "load_cell_std"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        if self.drum_radius is not None:
            r = self.drum_radius
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not math.isfinite(r) or r <= 0:
                raise ValueError(f"drum_radius must be a finite number > 0 m, got {r!r}")
        if self.quantize and self.drum_radius is None:
            raise ValueError("quantization needs the winch drum radius (drum_radius, m): the paper does not give it")

    @property
    def ideal(self) -> bool:
        """True when no effect is on (perfect measurements, exact set-points)."""
        return (not self.quantize and self.dl_std == 0 and self.dsigma_std == 0 and self.tension_std == 0
                and self.acc_std == 0 and self.incl_std == 0 and self.load_cell_std == 0)

    @property
    def swivel_resolution(self) -> float:
        """q_sigma = 2 pi / 2**swivel_bits, rad."""
        return 2.0 * math.pi / 2.0 ** self.swivel_bits

    @property
    def length_resolution(self) -> float:
        """q_l = 2 pi drum_radius / 2**motor_bits, m (NaN without a drum radius)."""
        if self.drum_radius is None:
            return float("nan")
        return 2.0 * math.pi * self.drum_radius / 2.0 ** self.motor_bits

    def to_json(self) -> dict:
        return {
            "quantize": self.quantize, "swivel_bits": int(self.swivel_bits), "motor_bits": int(self.motor_bits),
            "drum_radius": self.drum_radius, "dl_std": self.dl_std, "dsigma_std": self.dsigma_std,
            "tension_std": self.tension_std, "acc_std": self.acc_std,
        } | {name: getattr(self, name) for name in ("incl_std", "load_cell_std") if getattr(self, name)}


#: The noise assumed when none is declared: the six standard deviations of :data:`DEFAULTS`.
DEFAULT_NOISE = MeasurementModel(dl_std=DEFAULTS["dl_std"], dsigma_std=DEFAULTS["dsigma_std"],
                                 acc_std=DEFAULTS["acc_std"], tension_std=DEFAULTS["tension_std"],
                                 incl_std=DEFAULTS["incl_std"], load_cell_std=DEFAULTS["load_cell_std"])


def check_declared(model: MeasurementModel) -> MeasurementModel:
    """``model`` as a declared noise of a calibration, or ValueError: each of its standard
    deviations is 0 (not declared) or within :data:`DECLARED_RANGE`."""
    lo, hi = DECLARED_RANGE
    for name in KIND_NOISE.values():
        v = float(getattr(model, name))
        if v != 0 and not lo <= v <= hi:
            raise ValueError(f"the declared {name} = {v:g} is outside {lo:g} .. {hi:g} (SI units, rad): no "
                             "sensor has that noise; declare it in SI units")
    return model


def paper_rows(n: int) -> dict[str, slice]:
    """The row kinds of one set of the paper's residual (Eq. 20): swivel (n), length (n), F3 (6 - n)."""
    return {"swivel": slice(0, n), "length": slice(n, 2 * n), "equilibrium": slice(2 * n, 6 + n)}


def _kind_std(model: MeasurementModel, kind: str, fill: bool, quantization: bool) -> float:
    """The noise standard deviation of one kind of measured row (module docstring)."""
    attr = KIND_NOISE[kind]
    if quantization and model.quantize and kind in _ENCODERS:
        q = model.swivel_resolution if kind == "swivel" else model.length_resolution
        return math.sqrt(getattr(model, attr) ** 2 + q ** 2 / 6.0)
    v = float(getattr(model, attr))
    return DEFAULTS[attr] if (v == 0 and fill) else v


def row_std(rows: dict, m: int, model: MeasurementModel | None = None, *, fill: bool = True,
            quantization: bool = True) -> np.ndarray:
    """(m,) the noise standard deviation of each residual row of one set (0 on the F3 rows).

    Parameters
    ----------
    rows : kind -> slice of the m rows of a set (``"swivel"``, ``"length"``,
        ``"equilibrium"``, ``"accelerometer"``, ``"tension"``; e.g. ``Layout.row_slices``,
        or :func:`paper_rows`).
    m : the number of rows of a set.
    model : the noise; None: :data:`DEFAULT_NOISE`.
    fill : replace a zero standard deviation of a kind other than the encoders' (swivel,
        length) by its default (:data:`DEFAULTS`); always when ``model`` is None. The
        encoders' are kept.
    quantization : with ``model.quantize``, add the encoders' average quantization
        variance q^2/6 to the swivel and length rows (module docstring); without it they
        are ``dsigma_std`` and ``dl_std`` alone.
    """
    fill = fill or model is None
    model = DEFAULT_NOISE if model is None else model
    sd = np.zeros(m)
    for kind, sl in rows.items():
        if kind != "equilibrium":
            sd[sl] = _kind_std(model, kind, fill and kind not in _ENCODERS, quantization)
    return sd


def row_weights(rows: dict, m: int, model: MeasurementModel, f3_weight: float = F3_WEIGHT) -> np.ndarray:
    """(m,) the row weights of one set for a declared noise: 1/std on the measured rows
    (:func:`row_std`, the accelerometer and load cells' defaults filled in, quantization
    included), ``f3_weight`` on the F3 rows.

    Raises ValueError when a measured kind of row has no noise (a zero standard deviation
    has no finite weight), naming it, or for a bad ``f3_weight``.
    """
    if not (isinstance(f3_weight, (int, float)) and math.isfinite(f3_weight) and f3_weight > 0):
        raise ValueError(f"f3_weight must be a finite number > 0, got {f3_weight!r}")
    sd = row_std(rows, m, model, fill=False)
    for kind, sl in rows.items():
        if kind != "equilibrium" and not (sd[sl] > 0).all():
            raise ValueError(f"measurement weights need a nonzero noise on every measured row: the {kind!r} rows "
                             f"have none ({KIND_NOISE[kind]} = {getattr(model, KIND_NOISE[kind])}, quantize = "
                             f"{model.quantize}); declare it")
    w = np.empty(m)
    for kind, sl in rows.items():
        w[sl] = f3_weight if kind == "equilibrium" else 1.0 / sd[sl]
    return w


def residual_noise_std(model: MeasurementModel, n: int) -> np.ndarray:
    """(6 + n,) :func:`row_std` of the paper's rows [sigma_1..sigma_n, l_1..l_n, F3_1..F3_{6-n}]
    (quantization included, no defaults filled in)."""
    return row_std(paper_rows(n), 6 + n, model, fill=False)


def measurement_weights(model: MeasurementModel, n: int, f3_weight: float = F3_WEIGHT) -> np.ndarray:
    """(6 + n,) :func:`row_weights` of the paper's rows, for ``calibrate(weights=...)``."""
    return row_weights(paper_rows(n), 6 + n, model, f3_weight)
