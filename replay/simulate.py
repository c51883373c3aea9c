"""The closed loop: reference -> controller -> mixer -> plant, one compiled time loop.

:func:`simulate` runs the whole loop inside one numba function (:func:`run_loop`) calling
the controller's kernel, the mixer and the RK4 plant on packed float64 arrays. One loop body
serves both paths: each step is ``_sense`` (measurement and reference), the controller, then
``_advance`` (mixer, record, RK4 step, ground, events). :func:`simulate_python` calls the same
two compiled halves from Python around ``controller.step`` -- the path for a controller
written in Python (``kernel_id = None``; :func:`simulate` takes it automatically). For a
compiled controller both paths give the same numbers (tested).

The result is a :class:`SimulationResult`: samples every ``record_every`` steps of the
time, state, controller output, rotor commands, ground contact and arming, plus liftoff and
touchdown times. ``flightlog.replay.frames`` turns it into ArduPilot-shaped log frames.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from flightlog.jit import njit

from flightlog.replay.controllers.base import (
    KERNEL_AS_FLOWN, KERNEL_CASCADE_PID, KERNEL_HYBRID_ABS, M_ACC, M_SIZE, MEM_SIZE, MODE_IDLE, O_SIZE, O_TAU_X,
    O_TAU_Y, O_TAU_Z, O_THRUST, R_MODE, R_SIZE, R_YAW, Controller,
)
from flightlog.replay.controllers.as_flown import as_flown_step
from flightlog.replay.controllers.cascade_pid import cascade_step
from flightlog.replay.controllers.hybrid_abs import hybrid_step
from flightlog.replay.disturbances import Clearance, DisturbanceContext, DisturbanceSet, DisturbanceSeries
from flightlog.replay.mixer import mix
from flightlog.replay.plant import (
    P_GROUND_D, S_PD, S_PN, S_ROLL, S_SIZE, S_VN, PlantOptions, ground_contact, pack_plant, rk4_step,
)
from flightlog.replay.sensors import IDEAL, SM_SIZE, SN_ON, SensorModel, sense
from flightlog.replay.vehicle import MAX_MOTORS, VehicleParams

DEFAULT_DT_S = 1.0 / 400.0
#: the vehicle counts as airborne (liftoff) once this far above the ground, m
LIFTOFF_HEIGHT_M = 0.05
#: disturbances are sampled at this rate and held between samples, Hz
DISTURBANCE_RATE_HZ = 100.0

# record layout
REC_T = 0
REC_X = 1
REC_OUT = REC_X + S_SIZE
REC_W = REC_OUT + O_SIZE
REC_CONTACT = REC_W + MAX_MOTORS
REC_ACC = REC_CONTACT + 1
REC_FLAG = REC_ACC + 3
REC_ARMED = REC_FLAG + 1
#: the measurement the controller used (position, velocity, Euler angles and rates: the
#: estimate when there is a sensor model, else the true state)
REC_SENSED = REC_ARMED + 1
SENSED_SIZE = 12
REC_SIZE = REC_SENSED + SENSED_SIZE


@dataclass(frozen=True)
class Reference:
    """What the vehicle is asked to do, on the simulation grid.

    Attributes
    ----------
    time_s : (n,) array
        Sample times, seconds since boot, evenly spaced by the step.
    values : (n, R_SIZE) array
        Reference per step in the ``flightlog.replay.controllers.base.R_*`` layout.
    armed : (n,) bool array
        Motors armed at each step.
    path_tangent_ned : (n, 3) array or None
        Unit vector along the pipe (chimney flow direction), when there is a pipe.
    clearance : Clearance or None
        Distances to the pipe's ceiling and walls (``flightlog.replay.disturbances.Clearance``).
    """

    time_s: np.ndarray
    values: np.ndarray
    armed: np.ndarray
    path_tangent_ned: np.ndarray | None = None
    clearance: Clearance | None = None

    def __post_init__(self) -> None:
        n = len(self.time_s)
        if self.values.shape != (n, R_SIZE):
            raise ValueError(f"reference values must be ({n}, {R_SIZE}), got {self.values.shape}")
        if self.armed.shape != (n,):
            raise ValueError(f"armed must be ({n},), got {self.armed.shape}")

    @property
    def dt_s(self) -> float:
        return float(self.time_s[1] - self.time_s[0]) if len(self.time_s) > 1 else DEFAULT_DT_S


class ReferenceSource(Protocol):
    """Anything that can produce a :class:`Reference` on a grid of step ``dt_s``."""

    def reference(self, dt_s: float) -> Reference: ...


@dataclass(frozen=True)
class SimulationResult:
    """Samples of one closed-loop run (every ``record_every`` steps).

    Attributes
    ----------
    records : (m, REC_SIZE) array
        Time, state (``S_*``), controller output (``O_*``), rotor commands (rad/s), ground
        contact (0/1), measured acceleration NED (m/s^2), mixer limit flag, armed (0/1).
    dt_s : float
        Integration step, s.
    record_every : int
        Steps per record.
    liftoff_s, touchdown_s : float or None
        First time the vehicle left the ground after arming / first touchdown after that.
    controller : str
        The controller's name.
    vehicle : VehicleParams
    """

    records: np.ndarray
    dt_s: float
    record_every: int
    liftoff_s: float | None
    touchdown_s: float | None
    controller: str
    vehicle: VehicleParams
    info: dict = field(default_factory=dict)

    @property
    def time_s(self) -> np.ndarray:
        return self.records[:, REC_T]

    @property
    def state(self) -> np.ndarray:
        return self.records[:, REC_X:REC_X + S_SIZE]

    @property
    def output(self) -> np.ndarray:
        return self.records[:, REC_OUT:REC_OUT + O_SIZE]

    @property
    def rotor_cmd_rad_s(self) -> np.ndarray:
        return self.records[:, REC_W:REC_W + self.vehicle.n_motors]

    @property
    def contact(self) -> np.ndarray:
        return self.records[:, REC_CONTACT] > 0.5

    @property
    def armed(self) -> np.ndarray:
        return self.records[:, REC_ARMED] > 0.5

    @property
    def accel_ned_mps2(self) -> np.ndarray:
        return self.records[:, REC_ACC:REC_ACC + 3]

    @property
    def sensed_state(self) -> np.ndarray:
        """(m, 12) what the controller measured: position, velocity, Euler angles and rates
        (``S_PN..S_YAW_RATE``; equal to the state's without a sensor model)."""
        return self.records[:, REC_SENSED:REC_SENSED + SENSED_SIZE]


@njit(cache=True)
def _controller_step(kind, gains, mem, meas, ref, dt, out):
    if kind == KERNEL_HYBRID_ABS:
        hybrid_step(gains, mem, meas, ref, dt, out)
    elif kind == KERNEL_CASCADE_PID:
        cascade_step(gains, mem, meas, ref, dt, out)
    elif kind == KERNEL_AS_FLOWN:
        as_flown_step(gains, mem, meas, ref, dt, out)


# loop status layout (float64): resting on the ground, airborne since liftoff, next record row
_ST_CONTACT, _ST_AIRBORNE, _ST_ROW = 0, 1, 2
_ST_SIZE = 3


@njit(cache=True, inline="always")
def _sense(k, x, acc, refs, armed, att_offset, meas, ref, sensor, sens_err, ext_every, smem, ring):
    """Step ``k``'s controller inputs: the measurement (state + acceleration, the attitude plus
    ``att_offset``'s row ``k`` -- or its only row -- in rad, and with six columns the position
    plus its columns 3-5 in m, then through the sensor model when there is one) and the
    reference (idle while disarmed). Returns whether the motors are armed."""
    for i in range(S_SIZE):
        meas[i] = x[i]
    row = k if att_offset.shape[0] > 1 else 0
    for i in range(3):
        meas[S_ROLL + i] += att_offset[row, i]
    if att_offset.shape[1] > 3:
        for i in range(3):
            meas[S_PN + i] += att_offset[row, 3 + i]
    for i in range(3):
        meas[M_ACC + i] = acc[i]
    if sensor[SN_ON] != 0.0:
        sense(k, meas, sensor, sens_err[k // ext_every], smem, ring)
    for i in range(R_SIZE):
        ref[i] = refs[k, i]
    is_armed = armed[k]
    if not is_armed:
        ref[R_MODE] = MODE_IDLE
    return is_armed


@njit(cache=True, inline="always")
def _advance(k, is_armed, out, x, acc, time_s, exts, ext_every, plant, dt, record_every, rec, status, events,
             wcmd, mix_work, scratch, v_prev, meas):
    """The rest of step ``k`` after the controller produced ``out``: mix, record, integrate the
    plant over one step, apply the ground, update the measured acceleration and the events."""
    flag = 0
    if is_armed:
        flag = mix(out[O_THRUST], out[O_TAU_X], out[O_TAU_Y], out[O_TAU_Z], plant, wcmd, mix_work)
    else:
        for i in range(MAX_MOTORS):
            wcmd[i] = 0.0
    if k % record_every == 0:
        j = int(status[_ST_ROW])
        rec[j, REC_T] = time_s[k]
        for i in range(S_SIZE):
            rec[j, REC_X + i] = x[i]
        for i in range(O_SIZE):
            rec[j, REC_OUT + i] = out[i]
        for i in range(MAX_MOTORS):
            rec[j, REC_W + i] = wcmd[i]
        rec[j, REC_CONTACT] = status[_ST_CONTACT]
        for i in range(3):
            rec[j, REC_ACC + i] = acc[i]
        rec[j, REC_FLAG] = flag
        rec[j, REC_ARMED] = 1.0 if is_armed else 0.0
        for i in range(SENSED_SIZE):
            rec[j, REC_SENSED + i] = meas[i]
        status[_ST_ROW] = j + 1
    for i in range(3):
        v_prev[i] = x[S_VN + i]
    ext = exts[k // ext_every]
    rk4_step(x, wcmd, ext, plant, dt, scratch)
    contact = ground_contact(x, ext, plant, scratch[5])
    status[_ST_CONTACT] = contact
    for i in range(3):
        acc[i] = (x[S_VN + i] - v_prev[i]) / dt
    airborne = status[_ST_AIRBORNE] != 0.0
    if is_armed and contact == 0.0 and not airborne and x[S_PD] < plant[P_GROUND_D] - LIFTOFF_HEIGHT_M:
        status[_ST_AIRBORNE] = 1.0
        if events[0] < 0:
            events[0] = k + 1
    elif airborne and contact == 1.0:
        status[_ST_AIRBORNE] = 0.0
        if events[1] < 0:
            events[1] = k + 1


@njit(cache=True)
def _start(x, exts, plant, status, events, scratch):
    """Loop status before the first step (the ground applied to the initial state)."""
    status[_ST_CONTACT] = ground_contact(x, exts[0], plant, scratch[5])
    status[_ST_AIRBORNE] = 0.0
    status[_ST_ROW] = 0.0
    events[0] = -1
    events[1] = -1


class _Buffers:
    """Per-run work arrays of the loop body (allocated once, reused every step)."""

    def __init__(self, x0: np.ndarray, ring_depth: int):
        self.x = np.array(x0, dtype=np.float64, copy=True)
        self.meas = np.zeros(M_SIZE)
        self.ref = np.zeros(R_SIZE)
        self.acc = np.zeros(3)
        self.status = np.zeros(_ST_SIZE)
        self.wcmd = np.zeros(MAX_MOTORS)
        self.mix_work = np.zeros(2 * MAX_MOTORS)
        self.scratch = np.zeros((6, S_SIZE))
        self.v_prev = np.zeros(3)
        self.smem = np.zeros(SM_SIZE)
        self.ring = np.zeros((ring_depth, M_SIZE))


@njit(cache=True)
def run_loop(kind, gains, mem, plant, x0, time_s, refs, exts, ext_every, armed, dt, record_every, rec, events,
             sensor, sens_err, ring_depth, att_offset):
    """The whole closed loop over ``len(time_s)`` steps (see module docstring).

    ``exts`` holds one exogenous row per ``ext_every`` steps (held in between), ``sens_err``
    the sensor model's error rows on the same grid (``flightlog.replay.sensors``; one unused row
    when ``sensor[SN_ON]`` is 0). ``events`` (length 2) receives the step index of liftoff and
    of touchdown (-1 if none). ``att_offset`` ((n, 3) or (1, 3), rad) is added to the attitude
    the controller measures (the estimator correction, :func:`simulate`); with six columns
    ((n, 6)) its columns 3-5 (m, NED) are added to the position it measures.
    """
    x = x0.copy()
    meas = np.zeros(M_SIZE)
    ref = np.zeros(R_SIZE)
    out = np.zeros(O_SIZE)
    acc = np.zeros(3)
    status = np.zeros(_ST_SIZE)
    wcmd = np.zeros(MAX_MOTORS)
    mix_work = np.zeros(2 * MAX_MOTORS)
    scratch = np.zeros((6, S_SIZE))
    v_prev = np.zeros(3)
    smem = np.zeros(SM_SIZE)
    ring = np.zeros((ring_depth, M_SIZE))
    _start(x, exts, plant, status, events, scratch)
    for k in range(time_s.shape[0]):
        is_armed = _sense(k, x, acc, refs, armed, att_offset, meas, ref, sensor, sens_err, ext_every, smem, ring)
        _controller_step(kind, gains, mem, meas, ref, dt, out)
        _advance(k, is_armed, out, x, acc, time_s, exts, ext_every, plant, dt, record_every, rec, status, events,
                 wcmd, mix_work, scratch, v_prev, meas)
    return x


def disturbance_step(reference: Reference, disturbance_rate_hz: float) -> int:
    """Simulation steps per disturbance sample (disturbances are held between samples)."""
    return max(1, int(round(1.0 / (disturbance_rate_hz * reference.dt_s))))


def prepare_inputs(vehicle: VehicleParams, reference: Reference, disturbances: DisturbanceSet | None,
                   rng: np.random.Generator | None, plant_options: PlantOptions | None,
                   ext_every: int = 1) -> tuple[np.ndarray, np.ndarray, PlantOptions]:
    """(packed plant parameters, exogenous input rows every ``ext_every`` steps, plant options).

    A GroundEffect disturbance switches the plant's ground-effect term on. The disturbances see
    the vehicle, the reference height, yaw, pipe tangent and clearances
    (``flightlog.replay.disturbances.DisturbanceContext``).
    """
    disturbances = disturbances or DisturbanceSet(())
    flags = disturbances.plant_flags
    options = plant_options or PlantOptions()
    if "ground_effect" in flags and not options.ground_effect:
        options = PlantOptions(ground=options.ground, ground_down_m=options.ground_down_m, ground_effect=True)
    rows = slice(None, None, ext_every)
    heights = -reference.values[rows, 2]
    tangent = None if reference.path_tangent_ned is None else reference.path_tangent_ned[rows]
    clearance = None
    if reference.clearance is not None:
        c = reference.clearance
        clearance = Clearance(c.ceiling_m[rows], c.wall_m[rows], c.lateral_ned[rows])
    context = DisturbanceContext(path_tangent_ned=tangent, height_m=heights, vehicle=vehicle,
                                 yaw_rad=reference.values[rows, R_YAW], clearance=clearance)
    times = reference.time_s[rows]
    if disturbances.members:
        if rng is None:
            raise ValueError("disturbances need a seeded numpy.random.Generator (rng=...)")
        series = disturbances.sample(times, rng, context)
    else:
        series = DisturbanceSeries.zeros(len(times))
    return pack_plant(vehicle, options), np.ascontiguousarray(series.packed()), options


@dataclass(frozen=True)
class PreparedRun:
    """Everything the compiled loop needs besides the controller: built once by
    :func:`prepare_run` (disturbances and sensor errors drawn), flown by :func:`run_prepared`
    any number of times (tuning evaluates many controllers on the same draw).

    Attributes
    ----------
    vehicle : VehicleParams
    reference : Reference
    plant : array
        Packed plant parameters (``flightlog.replay.plant.P_*``).
    ext : (m, E_SIZE) array
        Exogenous rows, one every ``ext_every`` steps.
    ext_every : int
    sensor : array
        Packed sensor model (``flightlog.replay.sensors.SN_*``).
    sens_err : (m, SE_SIZE) array
        Sensor error rows on the same grid (one row of zeros without a sensor model).
    ring_depth : int
        Rows of the loop's delay buffer.
    options : PlantOptions
    disturbances : DisturbanceSet
    sensors : SensorModel
    att_offset : (n, 3), (n, 6) or (1, 3) array
        Added to the attitude (rad) and, with six columns, the position (m, NED) the controller
        measures (:func:`simulate`).
    """

    vehicle: VehicleParams
    reference: Reference
    plant: np.ndarray
    ext: np.ndarray
    ext_every: int
    sensor: np.ndarray
    sens_err: np.ndarray
    ring_depth: int
    options: PlantOptions
    disturbances: DisturbanceSet
    sensors: SensorModel
    att_offset: np.ndarray


def prepare_run(vehicle: VehicleParams, reference: Reference, *, disturbances: DisturbanceSet | None = None,
                sensors: SensorModel | None = None, rng: np.random.Generator | None = None,
                plant_options: PlantOptions | None = None,
                disturbance_rate_hz: float = DISTURBANCE_RATE_HZ,
                attitude_offset_rad: np.ndarray | None = None,
                position_offset_m: np.ndarray | None = None) -> PreparedRun:
    """Draw the disturbances, then the sensor errors, from ``rng`` and pack the plant (see
    :func:`simulate` for the parameters)."""
    disturbances = disturbances or DisturbanceSet(())
    sensors = sensors or IDEAL
    ext_every = disturbance_step(reference, disturbance_rate_hz)
    plant, ext, options = prepare_inputs(vehicle, reference, disturbances, rng, plant_options, ext_every)
    times = reference.time_s[::ext_every]
    sens_err = np.ascontiguousarray(sensors.sample_errors(times, rng))
    return PreparedRun(vehicle, reference, plant, ext, ext_every, sensors.packed(reference.dt_s), sens_err,
                       sensors.ring_depth(reference.dt_s), options, disturbances, sensors,
                       _attitude_offset(attitude_offset_rad, len(reference.time_s), position_offset_m))


def run_prepared(controller: Controller, prepared: PreparedRun, *, x0: np.ndarray, record_every: int = 1,
                 memory0: np.ndarray | None = None) -> SimulationResult:
    """Fly ``controller`` through a :func:`prepare_run` result in the compiled loop (a controller
    without a kernel is reset and stepped from Python, as in :func:`simulate_python`)."""
    p = prepared
    if getattr(controller, "kernel_id", None) is None:
        return _run_python(controller, p, x0, record_every)
    reference = p.reference
    n = len(reference.time_s)
    m = (n + record_every - 1) // record_every
    rec = np.zeros((m, REC_SIZE))
    events = np.zeros(2, dtype=np.int64)
    mem = np.zeros(MEM_SIZE) if memory0 is None else np.array(memory0, dtype=np.float64, copy=True)
    run_loop(int(controller.kernel_id), np.ascontiguousarray(controller.packed_gains()), mem, p.plant,
             np.asarray(x0, dtype=np.float64), np.ascontiguousarray(reference.time_s, dtype=np.float64),
             np.ascontiguousarray(reference.values), p.ext, p.ext_every,
             np.ascontiguousarray(reference.armed, dtype=np.bool_),
             reference.dt_s, int(record_every), rec, events, p.sensor, p.sens_err, p.ring_depth, p.att_offset)
    return _result(rec, events, p, controller, record_every)


def simulate(controller: Controller, vehicle: VehicleParams, reference: Reference, *,
             x0: np.ndarray, disturbances: DisturbanceSet | None = None,
             rng: np.random.Generator | None = None, plant_options: PlantOptions | None = None,
             record_every: int = 1, disturbance_rate_hz: float = DISTURBANCE_RATE_HZ,
             memory0: np.ndarray | None = None, sensors: SensorModel | None = None,
             attitude_offset_rad: np.ndarray | None = None,
             position_offset_m: np.ndarray | None = None) -> SimulationResult:
    """Run the closed loop in the compiled kernel.

    Parameters
    ----------
    controller : Controller
        Provides ``kernel_id`` and ``packed_gains()``; its Python state is not touched. A
        controller without a kernel (``kernel_id`` None) runs through :func:`simulate_python`.
    vehicle : VehicleParams
        The simulated vehicle (the controller may carry a different model of it).
    reference : Reference
        Targets and arming on the simulation grid; its spacing is the step ``dt``.
    x0 : array
        Initial plant state (``flightlog.replay.plant.S_*``).
    disturbances : DisturbanceSet, optional
        Sampled once on the grid with ``rng`` before the loop.
    rng : numpy.random.Generator, optional
        Required when there are disturbances or a sensor model.
    plant_options : PlantOptions, optional
        Ground and ground effect (ground effect is switched on by a GroundEffect disturbance).
    record_every : int
        Keep one sample every this many steps.
    disturbance_rate_hz : float
        Disturbances are sampled at this rate and held between samples (Hz).
    memory0 : array, optional
        The controller's memory at the start (its kernel's layout; e.g.
        ``controller.steady_memory(...)``); zeros by default. Compiled controllers only.
    sensors : SensorModel, optional
        What the controller measures (``flightlog.replay.sensors``); the true state by default.
    attitude_offset_rad : (n, 3) array, optional
        Added to the roll, pitch and yaw the controller measures at each step of ``reference``
        (rad): the estimator correction of a log replay (``flightlog.replay.estimator``); the
        plant and the records keep the vehicle's own attitude. None: the controller measures
        the state.
    position_offset_m : (n, 3) array, optional
        Added to the position (NED, m) the controller measures at each step: the navigation
        estimate's correction of a log replay (``flightlog.replay.position_estimate``). The plant
        and the records' state keep the vehicle's own position (the records' measurement has it).
    """
    prepared = prepare_run(vehicle, reference, disturbances=disturbances, sensors=sensors, rng=rng,
                           plant_options=plant_options, disturbance_rate_hz=disturbance_rate_hz,
                           attitude_offset_rad=attitude_offset_rad, position_offset_m=position_offset_m)
    return run_prepared(controller, prepared, x0=x0, record_every=record_every, memory0=memory0)


def _attitude_offset(offset: np.ndarray | None, n: int, position: np.ndarray | None = None) -> np.ndarray:
    """The loop's ``att_offset`` array: ``offset`` checked to (n, 3), or one zero row; with a
    ``position`` offset ((n, 3), m) the two side by side, (n, 6) (zero attitude offset if none)."""
    for name, value in (("attitude_offset_rad", offset), ("position_offset_m", position)):
        if value is not None and np.shape(value) != (n, 3):
            raise ValueError(f"{name} must have shape ({n}, 3), got {np.shape(value)}")
    if position is not None:
        attitude = np.zeros((n, 3)) if offset is None else np.asarray(offset, dtype=np.float64)
        return np.ascontiguousarray(np.column_stack([attitude, np.asarray(position, dtype=np.float64)]))
    if offset is None:
        return np.zeros((1, 3))
    return np.ascontiguousarray(offset, dtype=np.float64)


def _result(rec, events, prepared: PreparedRun, controller, record_every):
    reference, options = prepared.reference, prepared.options
    dt = reference.dt_s
    t0 = float(reference.time_s[0])
    liftoff = float(t0 + events[0] * dt) if events[0] >= 0 else None
    touchdown = float(t0 + events[1] * dt) if events[1] >= 0 else None
    info = {"plant_options": {"ground": options.ground, "ground_down_m": options.ground_down_m,
                              "ground_effect": options.ground_effect},
            "disturbances": prepared.disturbances.describe()}
    if not prepared.sensors.ideal:
        info["sensors"] = prepared.sensors.describe()
    return SimulationResult(rec, dt, int(record_every), liftoff, touchdown, controller.name, prepared.vehicle, info)


def simulate_python(controller: Controller, vehicle: VehicleParams, reference: Reference, *,
                    x0: np.ndarray, disturbances: DisturbanceSet | None = None,
                    rng: np.random.Generator | None = None, plant_options: PlantOptions | None = None,
                    record_every: int = 1, disturbance_rate_hz: float = DISTURBANCE_RATE_HZ,
                    sensors: SensorModel | None = None,
                    attitude_offset_rad: np.ndarray | None = None,
                    position_offset_m: np.ndarray | None = None) -> SimulationResult:
    """The loop of :func:`simulate` with the controller stepped from Python (``controller.step``).

    For controllers written in Python (no compiled kernel); the loop body around the controller
    is the compiled one :func:`run_loop` uses, so only the controller differs. The
    ``measurement`` and ``reference`` arrays a controller receives are reused between steps.
    Parameters as for :func:`simulate`; the controller is reset first.
    """
    prepared = prepare_run(vehicle, reference, disturbances=disturbances, sensors=sensors, rng=rng,
                           plant_options=plant_options, disturbance_rate_hz=disturbance_rate_hz,
                           attitude_offset_rad=attitude_offset_rad, position_offset_m=position_offset_m)
    return _run_python(controller, prepared, x0, record_every)


def _run_python(controller: Controller, p: PreparedRun, x0: np.ndarray, record_every: int) -> SimulationResult:
    """The loop with ``controller.step`` from Python; the controller is reset first."""
    controller.reset()
    reference = p.reference
    n = len(reference.time_s)
    dt = reference.dt_s
    rec = np.zeros(((n + record_every - 1) // record_every, REC_SIZE))
    events = np.zeros(2, dtype=np.int64)
    refs = np.ascontiguousarray(reference.values, dtype=np.float64)
    armed = np.ascontiguousarray(reference.armed, dtype=np.bool_)
    time_s = np.ascontiguousarray(reference.time_s, dtype=np.float64)
    b = _Buffers(x0, p.ring_depth)
    _start(b.x, p.ext, p.plant, b.status, events, b.scratch)
    for k in range(n):
        is_armed = _sense(k, b.x, b.acc, refs, armed, p.att_offset, b.meas, b.ref, p.sensor, p.sens_err,
                          p.ext_every, b.smem, b.ring)
        out = np.ascontiguousarray(controller.step(dt, b.meas, b.ref).values, dtype=np.float64)
        _advance(k, is_armed, out, b.x, b.acc, time_s, p.ext, p.ext_every, p.plant, dt, int(record_every), rec,
                 b.status, events, b.wcmd, b.mix_work, b.scratch, b.v_prev, b.meas)
    return _result(rec, events, p, controller, record_every)


def constant_reference(duration_s: float, values: np.ndarray, *, dt_s: float = DEFAULT_DT_S,
                       start_s: float = 0.0, armed: bool = True) -> Reference:
    """A reference holding ``values`` (``R_*`` layout) for ``duration_s`` seconds."""
    n = int(round(duration_s / dt_s))
    time_s = start_s + np.arange(n) * dt_s
    return Reference(time_s, np.tile(np.asarray(values, dtype=np.float64), (n, 1)), np.full(n, armed))
