"""Monte Carlo campaigns on the batch integrator, in-process or on a Dask cluster.

A campaign file (YAML)::

    campaign:
      scenario: scan          # the base: its gimbal, laws, disturbances, duration
      samples: 10000
      seed: 1
      duration: 10.0          # simulated s (default: the scenario's)
      chunk: 2000             # samples per task (default)
      metrics: [los_rms_pitch, los_rms_roll, peak_torque_pitch]   # to report (default all)
      worst: {metric: los_rms_pitch, count: 5}
    parameters:               # as irst up --set names them
      gimbal.I2B: {distribution: normal, mean: 1.0, std: 0.1, relative: true}
      gimbal.c2:  {distribution: uniform, low: 0.7, high: 1.3, relative: true}
      pitch_controller.kd: {distribution: loguniform, low: 3.0, high: 12.0}
    faults:                   # optional, as a stack scenario's plant takes them
      - {kind: dropout, axis: pitch, start: 5.0, end: 5.2}

Chunks of samples run as independent tasks (:func:`run_chunk`) and are written, each
as it finishes, to ``chunks/``; a killed campaign resumes from the chunks on disk. The
merged results (``samples.npz``, documented in :func:`merge`), ``summary.json``, the
plots and ``report.md`` follow.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence, TextIO

import numpy as np

from irst_ros.core.campaign import (
    METRICS, VECTOR_SPREADS, LoopMetrics, Spread, sample_values, wilson_interval)
from irst_ros.core.control import TUNABLE
from irst_ros.core.faults import Fault, FaultSchedule, faults_as_values
from irst_ros.core.inputs import DISTURBANCE_INPUT
from irst_ros.core.state import AXES, POSITION, VELOCITY
from irst_ros.errors import ConfigError, ParameterError
from irst_ros.names import CONTROLLER_NAMES, DISTURBANCE, PLANT, controller_name, fqn

SPEC_FILE = 'campaign.json'
"""The campaign as it ran, in its output directory: what resume and ``--sample`` read."""

STATUS = ('ok', 'invalid', 'diverged')
"""``samples.npz`` ``status`` codes: 0 ran, 1 an impossible draw (not run; see
``reasons``), 2 ran and diverged (the plant's safety stop would have tripped)."""

OK, INVALID, DIVERGED = range(3)


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign (see the module docstring for the file)."""

    scenario: str
    samples: int
    seed: int
    duration: float | None
    chunk: int
    spreads: tuple[Spread, ...]
    faults: tuple[Fault, ...] = ()
    worst_metric: str = 'los_rms_pitch'
    worst_count: int = 5
    metrics: tuple[str, ...] = tuple(METRICS)
    """The metrics the report tables and plots (samples.npz holds every one)."""

    @classmethod
    def load(cls, path: str | Path) -> CampaignSpec:
        """Read a campaign file, or one of the package's by name (``tolerances``: see
        :func:`available`); raise ConfigError naming what is wrong."""
        from irst_ros import yaml_io
        path = Path(path)
        if path.suffix not in ('.yaml', '.yml') and not path.is_file():
            named = campaigns_dir() / f'{path}.yaml'
            if not named.is_file():
                raise ConfigError(f'no campaign file {str(path)!r}; give a path, or one of '
                                  f'{", ".join(available())}')
            path = named
        if not path.is_file():
            raise ConfigError(f'campaign file {path} does not exist')
        try:
            values = yaml_io.load(path.read_text())
        except yaml_io.YAMLError as exc:
            raise ConfigError(f'{path}: not YAML ({exc})') from None
        try:
            return cls.from_mapping(values)
        except (ParameterError, ConfigError) as exc:
            raise ConfigError(f'{path}: {exc}') from None

    @classmethod
    def from_mapping(cls, values: Any) -> CampaignSpec:
        if not isinstance(values, Mapping) or not isinstance(values.get('campaign'), Mapping):
            raise ConfigError('a campaign file needs a campaign: section (scenario, samples, '
                              'seed, ...)')
        unknown = sorted(set(values) - {'campaign', 'parameters', 'faults'})
        if unknown:
            raise ConfigError(f'unknown section(s) {", ".join(unknown)}; known: campaign, '
                              f'parameters, faults')
        head = dict(values['campaign'])
        known = {'scenario', 'samples', 'seed', 'duration', 'chunk', 'worst', 'metrics'}
        extra = sorted(set(head) - known)
        if extra:
            raise ConfigError(f'campaign: unknown key(s) {", ".join(extra)}; known: '
                              f'{", ".join(sorted(known))}')
        scenario = head.get('scenario', 'scan')
        samples = _integer(head.get('samples'), 'campaign.samples', 1)
        seed = _integer(head.get('seed', 0), 'campaign.seed', 0)
        chunk = _integer(head.get('chunk', 2000), 'campaign.chunk', 1)
        duration = head.get('duration')
        if duration is not None and (isinstance(duration, bool) or not isinstance(
                duration, (int, float)) or not duration > 0):
            raise ConfigError(f'campaign.duration must be a positive number of simulated '
                              f'seconds, got {duration!r}')
        worst = head.get('worst', {}) or {}
        metric = worst.get('metric', 'los_rms_pitch')
        if metric not in METRICS:
            raise ConfigError(f'campaign.worst.metric must be one of {", ".join(METRICS)}, '
                              f'got {metric!r}')
        shown = head.get('metrics', list(METRICS))
        if not isinstance(shown, list) or not shown or any(m not in METRICS for m in shown):
            raise ConfigError(f'campaign.metrics must list some of {", ".join(METRICS)}, '
                              f'got {shown!r}')
        parameters = values.get('parameters') or {}
        if not isinstance(parameters, Mapping):
            raise ConfigError('parameters: must map parameter names to spreads')
        spreads = tuple(Spread.from_mapping(str(k), v) for k, v in parameters.items())
        faults = values.get('faults') or []
        if not isinstance(faults, list):
            raise ConfigError('faults: must be a list of {kind, axis, start, end, value}')
        return cls(scenario=str(scenario), samples=samples, seed=seed,
                   duration=None if duration is None else float(duration), chunk=chunk,
                   spreads=spreads, faults=tuple(Fault.from_mapping(f) for f in faults),
                   worst_metric=metric,
                   worst_count=_integer(worst.get('count', 5), 'campaign.worst.count', 0),
                   metrics=tuple(shown))

    def as_mapping(self) -> dict[str, Any]:
        """The campaign file's content (what :meth:`from_mapping` reads back)."""
        spreads = {}
        for s in self.spreads:
            entry: dict[str, Any] = {'distribution': s.distribution, 'relative': s.relative,
                                     'bounds': list(s.bounds)}
            entry.update({'mean': s.mean, 'std': s.std} if s.distribution == 'normal'
                         else {'low': s.low, 'high': s.high})
            spreads[s.name] = entry
        return {'campaign': {'scenario': self.scenario, 'samples': self.samples,
                             'seed': self.seed, 'duration': self.duration,
                             'chunk': self.chunk, 'metrics': list(self.metrics),
                             'worst': {'metric': self.worst_metric, 'count': self.worst_count}},
                'parameters': spreads,
                'faults': [{'kind': f.kind, 'axis': f.axis, 'start': f.start,
                            'end': f.end, 'value': f.value} for f in self.faults]}

    def chunks(self) -> list[tuple[int, int]]:
        """The samples of each task, as [lo, hi) index ranges."""
        return [(lo, min(lo + self.chunk, self.samples))
                for lo in range(0, self.samples, self.chunk)]


def campaigns_dir() -> Path:
    """The package's campaign files (``config/campaigns``)."""
    from irst_ros.config import config_dir
    return config_dir() / 'campaigns'


def available() -> list[str]:
    """The names of the package's campaign files."""
    return sorted(p.stem for p in campaigns_dir().glob('*.yaml'))


def _integer(value: Any, name: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ConfigError(f'{name} must be an integer >= {low}, got {value!r}')
    return int(value)


# --- the base scenario, and each sample of it ---------------------------------------------

ENGINE_WORDS = {'batch': 'many samples at once on the vectorized ideal plant',
                'stack': "one sample at a time on the plant's own integrator"}
"""How a campaign's samples run: ``batch``, many at once on the vectorized integrator
(:func:`irst_ros.core.batch.closed_loop_run`; ideal hardware); ``stack``, one at a time
on the plant's own integrator with friction, motor, sensors or a moving base
(:func:`irst_ros.core.stack_loop.run_stack_loop`), for a scenario that has any of them."""


@dataclass(frozen=True)
class Base:
    """What every sample of a campaign shares: the scenario's stack (SI)."""

    setup: Any                 # analysis.loops.LoopSetup: gimbal, laws, period, model
    plant_values: dict[str, Any]
    law_limit: float           # the controllers' torque limit (N m)
    steps: int
    disturbance: np.ndarray | None   # (steps, 3) N m
    nominal: dict[str, float]
    engine: str
    moving: bool               # a moving base: the LOS metrics are in inertial space

    @property
    def x0(self) -> tuple[float, ...]:
        return (*self.plant_values['initial_position'], *self.plant_values['initial_velocity'])


def base_of(spec: CampaignSpec) -> Base:
    """The campaign's base scenario and the engine its samples run on; raise
    ConfigError for a spread or a fault the scenario cannot take."""
    from irst_ros.analysis.loops import setup_from_scenario
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.plant_config import PlantConfig, period_ns
    from irst_ros.scenario import Scenario
    scenario = Scenario.load(spec.scenario)
    files = [defaults_file(), scenario.path]
    plant = parameters_for(files, fqn(PLANT))
    if spec.faults:   # the campaign's faults replace the scenario's own
        plant.update(faults_as_values(spec.faults))
    try:
        cfg = PlantConfig.from_values(plant)
    except ParameterError as exc:
        raise ConfigError(f"scenario {scenario.name} with the campaign's faults: {exc}") from None
    setup = setup_from_scenario(scenario)
    law_limit = float(parameters_for(files, fqn(controller_name('pitch')))['torque_limit'])
    duration = spec.duration if spec.duration is not None else scenario.duration
    steps = int(round(duration / cfg.dt))
    disturbance = None
    if DISTURBANCE in scenario.nodes:
        from irst_ros.core.disturbance import DisturbanceConfig
        dist = DisturbanceConfig.from_values(parameters_for(files, fqn(DISTURBANCE)))
        if dist.enabled:
            # State k's stamp is k periods (ns), evaluated as the node evaluates it.
            t = (np.arange(steps, dtype=np.int64) * period_ns(cfg.rate_hz)).astype(float) * 1e-9
            disturbance = np.ascontiguousarray(np.stack([a(t) for a in dist.axes], axis=1))
    nominal: dict[str, float] = {f'gimbal.{k}': v for k, v in setup.gimbal.as_dict().items()}
    nominal['torque_limit'] = cfg.torque_limit
    for axis, law in zip(AXES, setup.laws):
        for name in TUNABLE:
            nominal[f'{controller_name(axis)}.{name}'] = getattr(law, name)
    for name in VECTOR_SPREADS:
        for j, axis in enumerate(AXES):
            nominal[f'{name}.{axis}'] = float(plant[name][j])
    for s in spec.spreads:
        label = s.name.split('.')[0]
        if label in CONTROLLER_NAMES and label not in scenario.nodes:
            raise ConfigError(f'{s.name}: scenario {scenario.name} runs no {label}')
        if s.name.startswith('sensors.') and not cfg.sensors.enabled:
            raise ConfigError(f'{s.name}: scenario {scenario.name} has no sensor model; base '
                              f'the campaign on one with sensors.enabled (sensors)')
    hardware = (cfg.friction.enabled or cfg.sensors.enabled or cfg.base.enabled or
                cfg.motor.enabled or law_limit != cfg.torque_limit or
                any(s.name.startswith('friction.') for s in spec.spreads))
    return Base(setup=setup, plant_values=plant, law_limit=law_limit, steps=steps,
                disturbance=disturbance, nominal=nominal,
                engine='stack' if hardware else 'batch', moving=cfg.base.enabled)


@functools.lru_cache(maxsize=4)
def _cached_base(spec_json: str) -> tuple[CampaignSpec, Base]:
    spec = CampaignSpec.from_mapping(json.loads(spec_json))
    return spec, base_of(spec)


def sensor_seed(seed: int, index: int) -> int:
    """Sample ``index``'s gyro noise seed (axis i draws from it + i)."""
    state = np.random.SeedSequence(int(seed), spawn_key=(int(index), 1)).generate_state(1)
    return int(state[0] % (2 ** 31 - 4))


def sample_overrides(spec: CampaignSpec, base: Base, values: Sequence[float],
                     index: int) -> dict[str, dict[str, Any]]:
    """Sample ``index``'s parameters (``values``, in the order of the spreads), its faults
    and, with the sensors on, its own noise seed, as ``irst up --set`` overrides
    (``'*'``: every node)."""
    out: dict[str, dict[str, Any]] = {}
    for s, v in zip(spec.spreads, values):
        label, _, name = s.name.partition('.')
        if label in CONTROLLER_NAMES:
            out.setdefault(label, {})[name] = float(v)
        elif s.name.rpartition('.')[0] in VECTOR_SPREADS:
            vector, _, axis = s.name.rpartition('.')
            plant = out.setdefault(PLANT, {})
            plant.setdefault(vector, [float(x) for x in base.plant_values[vector]])
            plant[vector][AXES.index(axis)] = float(v)
        else:
            out.setdefault('*', {})[s.name] = float(v)
    if spec.faults:
        out.setdefault(PLANT, {}).update(faults_as_values(spec.faults))
    if base.plant_values.get('sensors.enabled') is True:
        out.setdefault(PLANT, {})['sensors.seed'] = sensor_seed(spec.seed, index)
    return out


@dataclass(frozen=True)
class Sample:
    """One sample as the stack would run it (SI)."""

    plant: Any                 # core.plant_config.PlantConfig
    laws: tuple[Any, Any, Any]
    law_limit: float
    op: Any                    # core.linearize.OperatingPoint of the linear verdict


def sample_of(base: Base, overrides: Mapping[str, Mapping[str, Any]]) -> Sample:
    """The sample ``overrides`` make of the base; ParameterError for an impossible one."""
    from irst_ros.core.linearize import OperatingPoint
    from irst_ros.core.plant_config import PlantConfig
    shared = dict(overrides.get('*', {}))
    plant = PlantConfig.from_values({**base.plant_values, **shared,
                                     **overrides.get(PLANT, {})})
    law_limit = float(shared.get('torque_limit', base.law_limit))
    if not (math.isfinite(law_limit) and law_limit > 0.0):
        raise ParameterError(f'torque_limit must be > 0 N*m, drew {law_limit:.6g}')
    laws = tuple(law.with_values(**overrides[controller_name(a)])
                 if controller_name(a) in overrides else law
                 for a, law in zip(AXES, base.setup.laws))
    q0, qd0 = base.x0[POSITION], base.x0[VELOCITY]
    held = [law.setpoint if law.law == 'position_pd' else q0[i] for i, law in enumerate(laws)]
    omega = laws[0].rate_setpoint if laws[0].law == 'rate_pi' else qd0[0]
    return Sample(plant=plant, laws=laws, law_limit=law_limit,  # type: ignore[arg-type]
                  op=OperatingPoint(theta=held[1], phi=held[2], omega=omega))


def _targets(laws: Sequence[Any], x0: Sequence[float]) -> tuple[dict[str, tuple[int, float]],
                                                                   tuple[float, float]]:
    from irst_ros.analysis.report import targets_of
    setpoints, steps = targets_of(laws, x0[POSITION], x0[VELOCITY])
    return steps, (setpoints.get('pitch', 0.0), setpoints.get('roll', 0.0))


def run_chunk(spec_json: str, lo: int, hi: int,
              progress: Callable[[float], None] | None = None) -> dict[str, np.ndarray]:
    """Run samples ``lo .. hi-1`` of a campaign; every array has shape (hi - lo,).

    A pure function of its arguments (each sample seeded by the campaign seed and its
    index), so any worker may run any chunk. ``progress(f)`` is told the fraction of the
    chunk done, now and then.
    """
    from irst_ros.core.batch import LawBatch, batch_from, closed_loop_run
    from irst_ros.core.loops import loop_hardware
    from irst_ros.core.stability import analyse
    spec, base = _cached_base(spec_json)
    index = np.arange(lo, hi)
    values = sample_values(spec.spreads, base.nominal, spec.seed, index)
    n = hi - lo
    status = np.zeros(n, dtype=np.int8)
    reasons: dict[str, str] = {}
    out: dict[str, np.ndarray] = {'index': index, 'values': values}
    metrics = {name: np.full(n, np.nan) for name in METRICS}
    max_real, sampled_rate = np.full(n, np.nan), np.full(n, np.nan)
    unstable = np.zeros(n, dtype=bool)
    diverged_at = np.full(n, np.nan)
    good: list[int] = []
    samples: list[Sample] = []
    for row in range(n):
        try:
            sample = sample_of(base, sample_overrides(spec, base, values[row], lo + row))
            cfg = sample.plant
            report = analyse(cfg.gimbal, sample.op, sample.laws, cfg.dt, cfg.model,
                             hardware=loop_hardware(cfg.motor, cfg.sensors))
        except (ParameterError, np.linalg.LinAlgError) as exc:
            status[row] = INVALID
            reasons[str(lo + row)] = str(exc)
            continue
        max_real[row], sampled_rate[row] = report.max_real, report.sampled_max_rate
        unstable[row] = not report.stable or report.sampled_max_modulus >= 1.0
        good.append(row)
        samples.append(sample)
    rows = np.array(good, dtype=int)
    if base.engine == 'batch' and good:
        law_batches = [LawBatch.of([s.laws[j] for s in samples]) for j in range(3)]
        observer = _Observer(_batch_metrics(base, law_batches), progress, base.steps)
        cfg = samples[0].plant
        _, gone = closed_loop_run(
            batch_from([s.plant.gimbal for s in samples]), law_batches, np.array(base.x0),
            dt=cfg.dt, steps=base.steps, substeps=cfg.substeps, model=cfg.model,
            torque_limit=np.array([s.plant.torque_limit for s in samples]),
            disturbance=base.disturbance,
            faults=FaultSchedule(cfg.faults, cfg.dt) if cfg.faults else None,
            max_rate=cfg.safety.max_rate, observer=observer)
        for name, figure in observer.metrics.result().items():
            metrics[name][rows] = figure
        diverged_at[rows] = gone
    for done, (row, sample) in enumerate(zip(rows, samples) if base.engine == 'stack' else ()):
        figures, diverged_at[row] = _stack_run(base, sample)
        for name, figure in figures.items():
            metrics[name][row] = figure
        if progress is not None:
            progress((done + 1) / len(samples))
    for name in METRICS:
        metrics[name][~np.isnan(diverged_at)] = np.nan   # the stack would have stopped it
    status[~np.isnan(diverged_at)] = DIVERGED
    out.update({'status': status, 'max_real': max_real, 'sampled_max_rate': sampled_rate,
                'unstable': unstable, 'diverged_at': diverged_at,
                'reasons': np.array(json.dumps(reasons))})
    out.update({f'metric.{k}': v for k, v in metrics.items()})
    return out


def _stack_run(base: Base, sample: Sample) -> tuple[dict[str, float], float]:
    """One sample on the core's stack loop: its figures of :data:`METRICS`, and when the
    plant's safety stop would have tripped (s; NaN: never)."""
    from irst_ros.core.batch import LawBatch
    from irst_ros.core.stack_loop import run_stack_loop
    metric = _batch_metrics(base, [LawBatch.of([law]) for law in sample.laws])
    diverged_at = run_stack_loop(
        sample.plant, sample.laws, steps=base.steps, law_limit=sample.law_limit,
        damping=sample.plant.gimbal.damping, disturbance=base.disturbance,
        observer=metric, line_of_sight=base.moving)
    return {k: float(v[0]) for k, v in metric.result().items()}, diverged_at


def _batch_metrics(base: Base, laws: Sequence[Any]) -> LoopMetrics:
    """The metrics accumulator of a batch whose per-axis laws are ``laws`` (LawBatch):
    the LOS measured from each sample's pitch and roll setpoints, the steps the base
    scenario takes with each sample's targets."""
    steps_to, _ = _targets(base.setup.laws, base.x0)
    n = laws[0].k_v.size
    setpoints = tuple(laws[j].setpoint if laws[j].law == 'position_pd' else np.zeros(n)
                      for j in (1, 2))
    targets = {axis: (col, laws[col % 3].setpoint if col < 3 else laws[col % 3].rate_setpoint)
               for axis, (col, _) in steps_to.items()}
    return LoopMetrics(steps=base.steps, dt=base.setup.period, setpoints=setpoints,
                       rate_setpoint=laws[0].rate_setpoint if laws[0].law == 'rate_pi' else None,
                       steps_to=targets, n=n)


class _Observer:
    def __init__(self, metrics: LoopMetrics, progress: Callable[[float], None] | None,
                 steps: int) -> None:
        self.metrics, self.progress, self.steps = metrics, progress, steps
        self.add_torque = metrics.add_torque

    def add_state(self, k: int, x: np.ndarray) -> None:
        self.metrics.add_state(k, x)
        if self.progress is not None and k % 1000 == 0 and k:
            self.progress(k / (self.steps + 1))


# --- running a campaign -------------------------------------------------------------------

class Progress:
    """A progress line with rate and ETA, on ``stream`` (redrawn in place on a terminal,
    a line every few seconds elsewhere)."""

    def __init__(self, total: int, stream: TextIO | None = None, unit: str = 'samples') -> None:
        self.total, self.unit, self.done = total, unit, 0.0
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty()
        self.start = time.monotonic()
        self._last = -math.inf

    def update(self, done: float) -> None:
        self.done = done
        now = time.monotonic()
        if done < self.total and now - self._last < (0.2 if self.tty else 5.0):
            return
        self._last = now
        rate = done / max(now - self.start, 1e-9)
        eta = (self.total - done) / rate if rate > 0 else math.inf
        width = 30
        filled = int(width * done / self.total) if self.total else width
        line = (f'[{"#" * filled}{"." * (width - filled)}] {done:.0f}/{self.total} '
                f'{self.unit}  {rate:.4g} {self.unit}/s  ETA {_duration(eta)}')
        self.stream.write(('\r' + line) if self.tty else line + '\n')
        if self.tty and done >= self.total:
            self.stream.write('\n')
        self.stream.flush()


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return '?'
    return f'{s:.0f} s' if s < 120 else f'{s / 60:.1f} min'


def chunk_path(out: Path, lo: int, hi: int) -> Path:
    return out / 'chunks' / f'{lo:08d}-{hi:08d}.npz'


def _write_chunk(out: Path, lo: int, hi: int, result: Mapping[str, np.ndarray]) -> None:
    path = chunk_path(out, lo, hi)
    tmp = path.with_name(path.name + '.part')
    with open(tmp, 'wb') as f:
        np.savez(f, **result)
    os.replace(tmp, path)   # a chunk on disk is always whole


def prepare(spec: CampaignSpec, out: Path) -> list[tuple[int, int]]:
    """Make ``out`` the campaign's directory and return the chunks still to run: all of
    them for a new one, those not on disk when resuming the same campaign; raise
    ConfigError for a directory that holds another campaign."""
    base_of(spec)   # refuse an unusable scenario before any work
    text = json.dumps(spec.as_mapping(), indent=1, sort_keys=True)
    spec_file = out / SPEC_FILE
    if spec_file.exists():
        if spec_file.read_text() != text:
            raise ConfigError(f'{out} holds another campaign ({spec_file} differs); choose '
                              f'another --output, or delete it to start again')
    elif out.exists() and any(out.iterdir()):
        raise ConfigError(f'output directory {out} is not empty and holds no campaign; '
                          f'choose another with --output')
    (out / 'chunks').mkdir(parents=True, exist_ok=True)
    spec_file.write_text(text)
    return [c for c in spec.chunks() if not chunk_path(out, *c).exists()]


def run_campaign(spec: CampaignSpec, out: Path, *, workers: int | None = None,
                 scheduler: str | None = None, stream: TextIO | None = None) -> Path:
    """Run (or resume) a campaign into ``out`` and write its results and report.

    ``workers`` starts a local Dask cluster of that many single-threaded worker
    processes; ``scheduler`` (``tcp://host:port``) uses an existing cluster, whose
    workers must have irst_ros installed; with neither, chunks run in this process.
    Returns the report's path.
    """
    from irst_ros.analysis.distribute import check_options, client_for, run_tasks
    check_options(workers, scheduler)
    todo = prepare(spec, out)
    spec_json = (out / SPEC_FILE).read_text()
    done_before = spec.samples - sum(hi - lo for lo, hi in todo)
    progress = Progress(spec.samples, stream)
    if done_before:
        (stream or sys.stderr).write(f'resuming: {done_before} samples on disk, '
                                     f'{spec.samples - done_before} to run\n')
    progress.update(done_before)
    with client_for(workers, scheduler) as client:
        finished = done_before
        if client is None:
            for lo, hi in todo:
                def partial(f: float, lo: int = lo, hi: int = hi) -> None:
                    progress.update(finished + (hi - lo) * f)
                _write_chunk(out, lo, hi, run_chunk(spec_json, lo, hi, partial))
                finished += hi - lo
                progress.update(finished)
        else:
            def written(i: int, result: dict[str, np.ndarray]) -> None:
                nonlocal finished
                lo, hi = todo[i]
                _write_chunk(out, lo, hi, result)
                finished += hi - lo
                progress.update(finished)
            run_tasks(run_chunk, [(spec_json, lo, hi) for lo, hi in todo], client=client,
                      on_result=written)
    return finish(out)


def merge(out: Path) -> dict[str, np.ndarray]:
    """Every chunk of a campaign directory, in sample order, written to ``samples.npz``:

    ``index`` (n,); ``values`` (n, p) the parameters in the order of ``names`` (p,);
    ``status`` (n,) codes of :data:`STATUS`; ``max_real`` (1/s, the continuous loop's
    largest eigenvalue real part) and ``sampled_max_rate`` (1/s, ln|mu|/T of the sampled
    loop) at the sample's operating point; ``unstable`` (n,) bool, either loop not
    asymptotically stable; ``diverged_at`` (n,) s, NaN if not; ``metric.<name>`` (n,) for
    each of :data:`irst_ros.core.campaign.METRICS`; ``reasons`` a JSON object
    {index: why the draw is impossible}.
    """
    spec = CampaignSpec.from_mapping(json.loads((out / SPEC_FILE).read_text()))
    parts = []
    for lo, hi in spec.chunks():
        path = chunk_path(out, lo, hi)
        if not path.exists():
            raise ConfigError(f'{path} is missing: run the campaign again to finish it')
        with np.load(path) as z:
            parts.append({k: z[k] for k in z.files})
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k != 'reasons'}
    reasons: dict[str, str] = {}
    for p in parts:
        reasons.update(json.loads(str(p['reasons'])))
    merged['reasons'] = np.array(json.dumps(reasons))
    merged['names'] = np.array([s.name for s in spec.spreads], dtype=str)
    np.savez(out / 'samples.npz', **merged)
    return merged


def summarise(spec: CampaignSpec, results: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The campaign's figures: counts, the probability of instability (linear verdict)
    and of divergence with 95 % Wilson intervals, quantiles of each metric, the worst."""
    status = results['status']
    ran = status != INVALID
    n_ran = int(ran.sum())
    k_unstable = int(results['unstable'][ran].sum())
    k_diverged = int((status == DIVERGED).sum())
    ok = status == OK
    quantiles = {}
    for name in METRICS:
        v = results[f'metric.{name}'][ok]
        v = v[np.isfinite(v)]
        if v.size:
            quantiles[name] = {q: float(np.quantile(v, p)) for q, p in (
                ('min', 0.0), ('p05', 0.05), ('p50', 0.5), ('p95', 0.95), ('p99', 0.99),
                ('max', 1.0))} | {'mean': float(v.mean())}
    metric = results[f'metric.{spec.worst_metric}']
    # Worst first: diverged, then unstable, then by the metric.
    key = np.where(status == DIVERGED, np.inf, np.where(np.isfinite(metric), metric, -np.inf))
    order = np.lexsort((-key, ~(results['unstable'] & ran)))
    order = [int(i) for i in order if status[i] != INVALID][:spec.worst_count]
    worst = [{'index': int(results['index'][i]), 'status': STATUS[int(status[i])],
              'unstable': bool(results['unstable'][i]),
              spec.worst_metric: float(metric[i]),
              'parameters': {s.name: float(results['values'][i, j])
                             for j, s in enumerate(spec.spreads)}} for i in order]
    return {'samples': int(status.size), 'ran': n_ran, 'invalid': int((~ran).sum()),
            'unstable': k_unstable, 'p_unstable': k_unstable / n_ran if n_ran else math.nan,
            'p_unstable_95': list(wilson_interval(k_unstable, n_ran)),
            'diverged': k_diverged, 'p_diverged': k_diverged / n_ran if n_ran else math.nan,
            'p_diverged_95': list(wilson_interval(k_diverged, n_ran)),
            'metrics': quantiles, 'worst_metric': spec.worst_metric, 'worst': worst,
            'invalid_reasons': _reason_counts(json.loads(str(results['reasons'])))}


def _reason_counts(reasons: Mapping[str, str]) -> dict[str, int]:
    """How many draws each reason refused, the reasons cut before their values."""
    counts: dict[str, int] = {}
    for why in reasons.values():
        key = why.split(', got')[0].split(',')[0][:120]
        counts[key] = counts.get(key, 0) + 1
    return counts


def finish(out: Path) -> Path:
    """Merge the chunks and write ``summary.json``, the plots and ``report.md``."""
    spec = CampaignSpec.from_mapping(json.loads((out / SPEC_FILE).read_text()))
    results = merge(out)
    summary = summarise(spec, results)
    summary['engine'] = base_of(spec).engine
    (out / 'summary.json').write_text(json.dumps(summary, indent=1, allow_nan=True))
    figures = _plots(spec, results, out)
    return _report(spec, summary, figures, out)


_SCALE = {'los_rms_pitch': (1e6, 'µrad'), 'los_rms_roll': (1e6, 'µrad'),
          'los_peak_pitch': (1e6, 'µrad'), 'los_peak_roll': (1e6, 'µrad'),
          'rate_error_rms_azimuth': (1e3, 'mrad/s'), 'saturation_share': (100.0, '%')}


def _scale(name: str) -> tuple[float, str]:
    if name in _SCALE:
        return _SCALE[name]
    return (1.0, 's') if name.startswith('settling') else (1.0, 'N m')


def _plots(spec: CampaignSpec, results: Mapping[str, np.ndarray], out: Path) -> list[str]:
    from irst_ros.analysis.figures import save, use_agg
    plt = use_agg()
    ok = results['status'] == OK
    shown = [m for m in spec.metrics if np.isfinite(results[f'metric.{m}'][ok]).any()]
    written = []
    for kind in ('histograms', 'cdf'):
        cols = 3
        rows = max(1, math.ceil(len(shown) / cols))
        fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 2.8 * rows), squeeze=False)
        for ax, name in zip(axes.flat, shown):
            scale, unit = _scale(name)
            v = results[f'metric.{name}'][ok]
            v = np.sort(v[np.isfinite(v)]) * scale
            if kind == 'histograms':
                ax.hist(v, bins=min(50, max(5, v.size // 20)), color='tab:blue')
                ax.set_ylabel('samples')
            else:
                ax.step(v, np.arange(1, v.size + 1) / v.size, where='post')
                ax.set_ylabel('P(≤ x)')
                ax.grid(True, alpha=0.3)
            ax.set_xlabel(f'{name} ({unit})', fontsize=8)
        for ax in list(axes.flat)[len(shown):]:
            ax.set_visible(False)
        save(fig, out / f'{kind}.png', title=f'{spec.scenario}: {int(ok.sum())} samples',
             title_size=12, dpi=90)
        written.append(f'{kind}.png')
    return written


def _report(spec: CampaignSpec, summary: Mapping[str, Any], figures: Sequence[str],
            out: Path) -> Path:
    lo, hi = summary['p_unstable_95']
    dlo, dhi = summary['p_diverged_95']
    lines = [f'# Monte Carlo campaign on {spec.scenario}', '',
             f'{summary["samples"]} samples (seed {spec.seed}), {summary["ran"]} run, '
             f'{summary["invalid"]} impossible draws not run; the {summary["engine"]} '
             f'engine ({ENGINE_WORDS[summary["engine"]]}).', '',
             f'- P(unstable) = {summary["p_unstable"]:.4g} (95 % Wilson interval '
             f'{lo:.4g} – {hi:.4g}): {summary["unstable"]} samples whose linearized loop '
             f'(continuous or sampled at the control period) is not asymptotically stable '
             f'at their operating point.',
             f'- P(diverged) = {summary["p_diverged"]:.4g} ({dlo:.4g} – {dhi:.4g}): '
             f'{summary["diverged"]} nonlinear runs whose rate passed the plant\'s '
             f'safety.max_rate.', '']
    if spec.faults:
        lines += ['Faults in every sample:', '']
        lines += [f'- {f.kind} on {f.axis}, {f.start:g} s to {f.end:g} s'
                  + (f', value {f.value:g}' if f.kind != 'dropout' else '') for f in spec.faults]
        lines.append('')
    lines += ['## Spread', '', '| parameter | distribution | relative | bounds |',
              '|---|---|---|---|']
    for s in spec.spreads:
        what = (f'normal({s.mean:g}, {s.std:g})' if s.distribution == 'normal'
                else f'{s.distribution}({s.low:g}, {s.high:g})')
        lines.append(f'| {s.name} | {what} | {"yes" if s.relative else "no"} | '
                     f'{s.bounds[0]:g} – {s.bounds[1]:g} |')
    lines += ['', '## Metrics (samples that ran to the end)', '',
              '| metric | unit | p05 | median | p95 | p99 | max |',
              '|---|---|---|---|---|---|---|']
    for name, q in summary['metrics'].items():
        if name not in spec.metrics:
            continue
        scale, unit = _scale(name)
        lines.append(f'| {name} | {unit} | ' + ' | '.join(
            f'{q[k] * scale:.4g}' for k in ('p05', 'p50', 'p95', 'p99', 'max')) + ' |')
    lines += ['', 'Definitions: ' + '; '.join(f'`{k}`: {METRICS[k]}' for k in spec.metrics),
              '']
    lines += [f'## The {spec.worst_count} worst (by {spec.worst_metric}; diverged and '
              f'unstable first)', '']
    for w in summary['worst']:
        scale, unit = _scale(spec.worst_metric)
        params = ', '.join(f'{k} = {v:.5g}' for k, v in w['parameters'].items())
        lines.append(f'- sample {w["index"]}: {w["status"]}'
                     f'{", unstable" if w["unstable"] else ""}, {spec.worst_metric} '
                     f'{w[spec.worst_metric] * scale:.4g} {unit}; {params}. Re-run in the '
                     f'stack: `./irst up {spec.scenario} --sample {out}:{w["index"]}`')
    if summary['invalid_reasons']:
        lines += ['', '## Impossible draws', '']
        lines += [f'- {n}: {why}' for why, n in summary['invalid_reasons'].items()]
    lines += ['', *[f'![{f}]({f})' for f in figures], '']
    path = out / 'report.md'
    path.write_text('\n'.join(lines))
    return path


# --- one sample in the stack ----------------------------------------------------------------

def load_sample(reference: str) -> tuple[CampaignSpec, int, dict[str, dict[str, Any]],
                                         dict[str, float]]:
    """``DIR:ID`` -> the campaign, the sample's index, its ``--set`` overrides (faults
    and noise seed included) and its campaign metrics; raise ConfigError naming what is
    wrong."""
    directory, sep, ident = reference.rpartition(':')
    if not sep or not ident.isdigit():
        raise ConfigError(f'--sample expects CAMPAIGN_DIR:ID (e.g. runs/mc:17), got '
                          f'{reference!r}')
    out, index = Path(directory), int(ident)
    if not (out / SPEC_FILE).is_file() or not (out / 'samples.npz').is_file():
        raise ConfigError(f'{out} is not a finished campaign (no {SPEC_FILE} and samples.npz)')
    spec = CampaignSpec.from_mapping(json.loads((out / SPEC_FILE).read_text()))
    with np.load(out / 'samples.npz') as z:
        if not 0 <= index < z['index'].size:
            raise ConfigError(f'sample {index} is not in {out} (0 .. {z["index"].size - 1})')
        if int(z['status'][index]) == INVALID:
            why = json.loads(str(z['reasons'])).get(str(index), '')
            raise ConfigError(f'sample {index} of {out} is an impossible draw ({why})')
        values = z['values'][index]
        metrics = {name: float(z[f'metric.{name}'][index]) for name in METRICS}
    return spec, index, sample_overrides(spec, base_of(spec), values, index), metrics


def core_metrics(scenario: str, overrides: Mapping[str, Mapping[str, Any]],
                 duration: float | None = None) -> dict[str, float]:
    """The figures of :data:`METRICS` of ``scenario`` (a name or a parameter file) with
    ``overrides`` (as ``irst up --set`` gives them) for ``duration`` simulated seconds
    (default the scenario's), run by the core's stack loop: the plant's own integrator
    (friction, motor, sensors, base, faults) and the laws as the controllers apply them,
    with the scenario's disturbances. A friction run equals the stack's to the bit
    (test_montecarlo); this is the stack's run without its processes."""
    spec = CampaignSpec(scenario=scenario, samples=1, seed=0, duration=duration, chunk=1,
                        spreads=())
    base = base_of(spec)
    return _stack_run(base, sample_of(base, overrides))[0]


def friction_share(bag: Path, scenario: str, overrides: Mapping[str, Mapping[str, Any]],
                   namespace: str | None = None
                   ) -> tuple[dict[str, float], dict[str, float]]:
    """Friction's share of a run's tracking error: the figures of :data:`METRICS` of the
    run in ``bag`` (of ``scenario`` with ``overrides``), and those of the same run
    re-simulated by the core's stack loop with the friction set to 0 (and without the
    faults that scale a friction, which then has none). ``namespace``: the stack's in
    the bag (default: the one it recorded).

    Raises
    ------
    ParameterError, ConfigError
        As :func:`core_metrics` does for values the plant would refuse.
    """
    from irst_ros.bag.reader import read_joint_states
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.faults import faults_from_values
    from irst_ros.scenario import Scenario
    t = read_joint_states(bag, namespace=namespace)['t']
    duration = float(t[-1] - t[0])
    spec = CampaignSpec(scenario=scenario, samples=1, seed=0, duration=duration, chunk=1,
                        spreads=())
    plant = {**parameters_for([defaults_file(), Scenario.load(scenario).path], fqn(PLANT)),
             **overrides.get('*', {}), **overrides.get(PLANT, {})}
    kept = [f for f in faults_from_values(plant) if f.kind != 'friction_increase']
    frictionless = {**overrides, PLANT: {**overrides.get(PLANT, {}),
                                           'friction.static': [0.0] * 3,
                                           'friction.coulomb': [0.0] * 3,
                                           **faults_as_values(kept)}}
    return (stack_metrics(bag, spec, overrides, namespace=namespace),
            core_metrics(scenario, frictionless, duration))


def stack_metrics(bag: Path, spec: CampaignSpec, overrides: Mapping[str, Mapping[str, Any]],
                  *, namespace: str | None = None) -> dict[str, float]:
    """The figures of :data:`METRICS` from a stack run's bag, as the campaign computes
    them: states from ``joint_states`` (``inertial/joint_states`` on a moving base), motor
    torques as the effort less the disturbance; of the stack in ``namespace`` (default:
    the one the bag recorded)."""
    from dataclasses import replace

    from irst_ros.bag.reader import read_joint_states
    from irst_ros.core.base import INERTIAL_TOPIC
    from irst_ros.core.batch import LawBatch
    base = base_of(spec)
    sample = sample_of(base, overrides)
    states = read_joint_states(bag, namespace=namespace)
    t, effort = states['t'], states['effort']
    x = (read_joint_states(bag, INERTIAL_TOPIC, namespace=namespace)['x'] if base.moving
         else states['x'])
    if base.disturbance is not None:
        d = read_joint_states(bag, DISTURBANCE_INPUT, namespace=namespace)
        by_stamp = dict(zip(np.round(d['t'] * 1e9).astype(np.int64).tolist(), d['effort']))
        dist = np.array([by_stamp.get(int(round(s * 1e9)), np.zeros(3)) for s in t[:-1]])
    else:
        dist = np.zeros((t.size - 1, 3))
    metrics = _batch_metrics(replace(base, steps=t.size - 1),
                             [LawBatch.of([law]) for law in sample.laws])
    schedule = FaultSchedule(sample.plant.faults, sample.plant.dt)
    limit = sample.plant.torque_limit
    for k in range(t.size):
        metrics.add_state(k, x[k][:, None])
        if k + 1 < t.size:
            fault_limit = schedule.at(k).limit
            limits = np.array([[min(limit, fault_limit[j])] for j in range(3)])
            metrics.add_torque((effort[k + 1] - dist[k])[:, None], limits)
    return {k: float(v[0]) for k, v in metrics.result().items()}
