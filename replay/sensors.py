"""What the controller sees: sensor noise, estimator errors and lag, and delay (seeded).

The controllers of ``flightlog.replay`` read a *measurement* (``controllers.base.M_*``). Without
a sensor model it is the plant's true state; with a :class:`SensorModel` the compiled loop
(``flightlog.replay.simulate``) turns the true state into an estimate, every step, in this order:

1. **delay** -- the whole measurement is ``delay_s`` old (a ring buffer of past states);
2. **estimator lag** -- position and velocity pass a first-order lag of ``estimator_lag_s``
   (an estimator fusing delayed vision / lidar fixes), then get the estimator's error: slow
   first-order processes of standard deviation ``position_error_m`` / ``velocity_error_mps``
   and correlation times ``position_error_time_s`` / ``velocity_error_time_s``;
3. **attitude error** -- roll and pitch get a first-order error of ``attitude_error_deg``
   (``attitude_error_time_s``), yaw one of ``yaw_error_deg`` (``yaw_error_time_s``: no
   magnetometer in a steel pipe, the heading drifts);
4. **gyro and accelerometer** -- the angular rates and the acceleration get white noise
   (vibration; ``gyro_noise_deg_s`` / ``accel_noise_mps2`` per sample at the disturbance rate,
   held between samples) and pass a second-order low-pass at ``gyro_filter_hz`` /
   ``accel_filter_hz`` (two first-order stages, like ArduPilot's INS_GYRO_FILTER /
   INS_ACCEL_FILTER 2-pole filters).

The random parts are drawn by :meth:`SensorModel.sample_errors` from the run's
``numpy.random.Generator`` after the disturbances (so adding a sensor model never changes the
disturbance draws). Logs of simulated flights show the estimate, as a real log does (ATT, RATE,
PSC*, CTUN carry what the autopilot believed); the truth file keeps the true flight's statistics.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from flightlog.errors import UsageError
from flightlog.jit import njit
from flightlog.replay.controllers.base import M_ACC, M_SIZE
from flightlog.replay.disturbances import ou_process
from flightlog.replay.plant import S_PN, S_ROLL, S_ROLL_RATE, S_VN

# packed parameter layout (SN_*)
SN_ON, SN_DELAY_STEPS, SN_EST_ALPHA, SN_GYRO_ALPHA, SN_ACC_ALPHA = range(5)
SN_SIZE = 5

# error-row layout (SE_*): one row per disturbance sample
SE_GYRO, SE_ACC, SE_ATT, SE_POS, SE_VEL = 0, 3, 6, 9, 12
SE_SIZE = 15

# loop memory layout (SM_*)
SM_INIT, SM_POS, SM_VEL, SM_GYRO1, SM_GYRO2, SM_ACC1, SM_ACC2 = 0, 1, 4, 7, 10, 13, 16
SM_SIZE = 19

#: largest measurement delay, s
MAX_DELAY_S = 0.5


@dataclass(frozen=True)
class SensorModel:
    """Sensor noise, estimator error and lag, and delay (module docstring; all >= 0).

    Attributes
    ----------
    name : str
        Label in results.
    delay_s : float
        Age of the whole measurement, s (rounded to whole steps).
    estimator_lag_s : float
        First-order lag of the position and velocity estimates, s.
    position_error_m, position_error_time_s : float
        Standard deviation (m) and correlation time (s) of the position estimate's error.
    velocity_error_mps, velocity_error_time_s : float
        The same for the velocity estimate (m/s, s).
    attitude_error_deg, attitude_error_time_s : float
        The same for roll and pitch (deg, s).
    yaw_error_deg, yaw_error_time_s : float
        The same for yaw (deg, s).
    gyro_noise_deg_s, gyro_filter_hz : float
        Gyro noise per sample (deg/s) and the gyro low-pass cut-off (Hz; 0 = no filter).
    accel_noise_mps2, accel_filter_hz : float
        Accelerometer noise per sample (m/s^2) and its low-pass cut-off (Hz; 0 = no filter).
    """

    name: str = "ideal"
    delay_s: float = 0.0
    estimator_lag_s: float = 0.0
    position_error_m: float = 0.0
    position_error_time_s: float = 2.0
    velocity_error_mps: float = 0.0
    velocity_error_time_s: float = 0.3
    attitude_error_deg: float = 0.0
    attitude_error_time_s: float = 5.0
    yaw_error_deg: float = 0.0
    yaw_error_time_s: float = 20.0
    gyro_noise_deg_s: float = 0.0
    gyro_filter_hz: float = 0.0
    accel_noise_mps2: float = 0.0
    accel_filter_hz: float = 0.0

    kind: ClassVar[str] = "sensors"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name == "name":
                continue
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise UsageError(f"sensor model {self.name!r}: {f.name} must be >= 0 and finite, got {value!r}")
        if self.delay_s > MAX_DELAY_S:
            raise UsageError(f"sensor model {self.name!r}: delay_s {self.delay_s} exceeds {MAX_DELAY_S} s")

    @property
    def ideal(self) -> bool:
        """True when the measurement is the true state."""
        return all(getattr(self, f.name) == 0 for f in dataclasses.fields(self)
                   if f.name not in ("name",) and not f.name.endswith("_time_s"))

    def delay_steps(self, dt_s: float) -> int:
        return int(round(self.delay_s / dt_s))

    def packed(self, dt_s: float) -> np.ndarray:
        """Parameters for the compiled loop (layout ``SN_*``)."""
        p = np.zeros(SN_SIZE)
        if self.ideal:
            return p
        p[SN_ON] = 1.0
        p[SN_DELAY_STEPS] = self.delay_steps(dt_s)
        p[SN_EST_ALPHA] = _alpha(self.estimator_lag_s, dt_s)
        p[SN_GYRO_ALPHA] = _alpha(_filter_time_constant(self.gyro_filter_hz), dt_s)
        p[SN_ACC_ALPHA] = _alpha(_filter_time_constant(self.accel_filter_hz), dt_s)
        return p

    def ring_depth(self, dt_s: float) -> int:
        """Rows of the loop's delay buffer."""
        return self.delay_steps(dt_s) + 1

    def sample_errors(self, time_s: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """(n, SE_SIZE) error rows on the disturbance grid ``time_s`` (one row of zeros when ideal)."""
        if self.ideal:
            return np.zeros((1, SE_SIZE))
        if rng is None:
            raise ValueError("a sensor model needs a seeded numpy.random.Generator (rng=...)")
        n = len(time_s)
        dt = float(time_s[1] - time_s[0]) if n > 1 else 1.0
        rows = np.zeros((n, SE_SIZE))
        rows[:, SE_GYRO:SE_GYRO + 3] = rng.standard_normal((n, 3)) * math.radians(self.gyro_noise_deg_s)
        rows[:, SE_ACC:SE_ACC + 3] = rng.standard_normal((n, 3)) * self.accel_noise_mps2
        att = ou_process(n, dt, self.attitude_error_time_s, rng, 2) * math.radians(self.attitude_error_deg)
        yaw = ou_process(n, dt, self.yaw_error_time_s, rng, 1) * math.radians(self.yaw_error_deg)
        rows[:, SE_ATT:SE_ATT + 2] = att
        rows[:, SE_ATT + 2] = yaw[:, 0]
        rows[:, SE_POS:SE_POS + 3] = ou_process(n, dt, self.position_error_time_s, rng, 3) * self.position_error_m
        rows[:, SE_VEL:SE_VEL + 3] = ou_process(n, dt, self.velocity_error_time_s, rng, 3) * self.velocity_error_mps
        return rows

    def with_delay(self, extra_s: float) -> "SensorModel":
        """The same model with ``extra_s`` more delay (robustness variants, delay margins)."""
        return dataclasses.replace(self, delay_s=self.delay_s + extra_s)

    def describe(self) -> dict:
        return {"kind": self.kind, **dataclasses.asdict(self)}


def _filter_time_constant(cutoff_hz: float) -> float:
    """Time constant of each of the two first-order stages of a 2-pole low-pass at ``cutoff_hz``
    (-3 dB there: each stage at cutoff / sqrt(sqrt(2) - 1)); 0 = no filter."""
    if cutoff_hz <= 0:
        return 0.0
    return math.sqrt(math.sqrt(2.0) - 1.0) / (2.0 * math.pi * cutoff_hz)


def _alpha(time_constant_s: float, dt_s: float) -> float:
    """Discrete first-order coefficient ``exp(-dt / tau)`` (0 = pass-through)."""
    return math.exp(-dt_s / time_constant_s) if time_constant_s > 0 else 0.0


IDEAL = SensorModel()

#: the penstock vehicle: GPS-denied (lidar/visual odometry position), no usable magnetometer,
#: vibration on a 5.5 kg frame; the calibration (docs/disturbance_calibration.md) explains the values
PENSTOCK = SensorModel(
    name="penstock", delay_s=0.01, estimator_lag_s=0.05,
    position_error_m=0.05, position_error_time_s=2.0, velocity_error_mps=0.05, velocity_error_time_s=0.3,
    attitude_error_deg=0.2, attitude_error_time_s=5.0, yaw_error_deg=1.0, yaw_error_time_s=20.0,
    gyro_noise_deg_s=1.5, gyro_filter_hz=20.0, accel_noise_mps2=0.5, accel_filter_hz=20.0)

#: outdoors with GPS (the paper's force-5 test): metre-level slowly wandering position error
OUTDOOR = SensorModel(
    name="outdoor-gps", delay_s=0.01, estimator_lag_s=0.1,
    position_error_m=0.3, position_error_time_s=10.0, velocity_error_mps=0.1, velocity_error_time_s=1.0,
    attitude_error_deg=0.2, attitude_error_time_s=5.0, yaw_error_deg=0.5, yaw_error_time_s=30.0,
    gyro_noise_deg_s=1.5, gyro_filter_hz=20.0, accel_noise_mps2=0.5, accel_filter_hz=20.0)

SENSOR_MODELS = {"ideal": IDEAL, "penstock": PENSTOCK, "outdoor-gps": OUTDOOR}


def sensor_model(name: str) -> SensorModel:
    """A named sensor model (``ideal``, ``penstock``, ``outdoor-gps``)."""
    try:
        return SENSOR_MODELS[name]
    except KeyError:
        raise UsageError(f"unknown sensor model {name!r}; known: {', '.join(SENSOR_MODELS)}") from None


@njit(cache=True)
def sense(k, meas, sensor, err, smem, ring):
    """Turn the true measurement ``meas`` of step ``k`` into the estimate, in place (module
    docstring). ``err`` is the step's error row (``SE_*``), ``smem`` the loop memory (``SM_*``),
    ``ring`` the delay buffer (depth x M_SIZE)."""
    depth = ring.shape[0]
    if smem[SM_INIT] == 0.0:
        for r in range(depth):
            for i in range(M_SIZE):
                ring[r, i] = meas[i]
        for i in range(3):
            smem[SM_POS + i] = meas[S_PN + i]
            smem[SM_VEL + i] = meas[S_VN + i]
            smem[SM_GYRO1 + i] = meas[S_ROLL_RATE + i]
            smem[SM_GYRO2 + i] = meas[S_ROLL_RATE + i]
            smem[SM_ACC1 + i] = meas[M_ACC + i]
            smem[SM_ACC2 + i] = meas[M_ACC + i]
        smem[SM_INIT] = 1.0
    row = k % depth
    for i in range(M_SIZE):
        ring[row, i] = meas[i]
    src = (k - int(sensor[SN_DELAY_STEPS])) % depth
    for i in range(M_SIZE):
        meas[i] = ring[src, i]
    a_est = sensor[SN_EST_ALPHA]
    a_gyro = sensor[SN_GYRO_ALPHA]
    a_acc = sensor[SN_ACC_ALPHA]
    for i in range(3):
        smem[SM_POS + i] = a_est * smem[SM_POS + i] + (1.0 - a_est) * meas[S_PN + i]
        smem[SM_VEL + i] = a_est * smem[SM_VEL + i] + (1.0 - a_est) * meas[S_VN + i]
        meas[S_PN + i] = smem[SM_POS + i] + err[SE_POS + i]
        meas[S_VN + i] = smem[SM_VEL + i] + err[SE_VEL + i]
        meas[S_ROLL + i] += err[SE_ATT + i]
        raw = meas[S_ROLL_RATE + i] + err[SE_GYRO + i]
        smem[SM_GYRO1 + i] = a_gyro * smem[SM_GYRO1 + i] + (1.0 - a_gyro) * raw
        smem[SM_GYRO2 + i] = a_gyro * smem[SM_GYRO2 + i] + (1.0 - a_gyro) * smem[SM_GYRO1 + i]
        meas[S_ROLL_RATE + i] = smem[SM_GYRO2 + i]
        raw = meas[M_ACC + i] + err[SE_ACC + i]
        smem[SM_ACC1 + i] = a_acc * smem[SM_ACC1 + i] + (1.0 - a_acc) * raw
        smem[SM_ACC2 + i] = a_acc * smem[SM_ACC2 + i] + (1.0 - a_acc) * smem[SM_ACC1 + i]
        meas[M_ACC + i] = smem[SM_ACC2 + i]
