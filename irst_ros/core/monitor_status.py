"""The stability monitor's results as data: what ``stability/status`` and
``stability/laws`` carry, and how a runner or an analysis reads them back.

Both topics are std_msgs/Float64MultiArray: numbers in a fixed order, named once here
(:data:`STATUS_FIELDS`, :data:`LAW_FIELDS`) and in the message's layout labels. The
monitor's ``/diagnostics`` say the same for people; nothing reads them back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from irst_ros.core.control import LAWS, Gains
from irst_ros.core.loops import LoopHardware
from irst_ros.core.params import GimbalParams, check_model
from irst_ros.core.plant_config import period_ns
from irst_ros.core.schema import (
    HARDWARE_SPECS, SHARED_SPECS, ParamSpec, check_values, named_figures)
from irst_ros.core.stability import VERDICTS
from irst_ros.core.state import AXES
from irst_ros.errors import ParameterError


CASES: tuple[str, ...] = ('I', 'II', 'III')
"""The paper's cases of an axis (section 5); ``case.<axis>`` is an index here."""

PAPER_EIGENVALUES = 5
"""Eigenvalues of eq 33's state matrix (5 states: q2, q3, q1', q2', q3')."""

RATE_AXES = ('pitch', 'roll')
"""The axes whose decay or growth rate the monitor predicts and observes."""

COUNT_FIELDS: tuple[str, ...] = ('stamp_ns', 'answered', 'recomputed', 'published',
                                  'margins_failed')
"""The status's whole numbers: the stamp of the newest state answered (ns of simulated
time, -1 before the first), the states answered, the analyses made, the
``stability/eigenvalues`` messages published (a reader has them all once it has counted
as many) and the margin computations that failed."""

STATUS_FIELDS: tuple[str, ...] = (
    *COUNT_FIELDS, 'verdict', 'max_real',
    'sampled_max_modulus', 'sampled_max_rate', *(f'case.{a}' for a in AXES),
    'operating_point.theta', 'operating_point.phi', 'operating_point.omega',
    *(f'predicted_rate.{a}' for a in RATE_AXES), *(f'observed_rate.{a}' for a in RATE_AXES),
    'lyapunov_min_eig_P', 'pitch_stiffness_eq21', 'decoupling_residual_eq23',
    'paper_eq33_gap', *(f'paper_eq33.real.{i}' for i in range(PAPER_EIGENVALUES)),
    *(f'paper_eq33.imag.{i}' for i in range(PAPER_EIGENVALUES)))
"""``stability/status``, in order. The :data:`COUNT_FIELDS` are whole numbers (the stamp
is exact in a float64 up to 104 days); ``verdict`` and ``case.<axis>`` index
:data:`~irst_ros.core.stability.VERDICTS` and :data:`CASES`; a figure not known yet
(no analysis, or eq 33 with a law other than velocity feedback) is NaN."""


@dataclass(frozen=True)
class MonitorStatus:
    """The monitor's newest analysis and how far it has followed the states.

    Rates in 1/s, angles in rad, the azimuth rate in rad/s, the eq 21 stiffness in N m/rad.
    ``verdict`` and ``cases`` are None, and the figures NaN, before the first analysis;
    ``paper_eq33_eigenvalues`` (1/s, shape (5,)) is None unless every law is velocity
    feedback.
    """

    stamp_ns: int = -1
    answered: int = 0
    recomputed: int = 0
    published: int = 0
    margins_failed: int = 0
    verdict: str | None = None
    cases: tuple[str, ...] | None = None
    figures: Mapping[str, float] = field(default_factory=dict)
    """Every other field of :data:`STATUS_FIELDS` but the eq 33 eigenvalues, by name."""
    paper_eq33_eigenvalues: NDArray[np.complex128] | None = None

    @classmethod
    def of(cls, report: Any, *, observed: Mapping[str, float], **counts: int
           ) -> MonitorStatus:
        """From a :class:`~irst_ros.core.stability.StabilityReport` and the monitor's
        ``counts`` (:data:`COUNT_FIELDS`); ``observed``: the observed rate (1/s) of pitch
        and roll."""
        figures = {'max_real': report.max_real,
                   'sampled_max_modulus': report.sampled_max_modulus,
                   'sampled_max_rate': report.sampled_max_rate,
                   'operating_point.theta': report.op.theta,
                   'operating_point.phi': report.op.phi,
                   'operating_point.omega': report.op.omega,
                   **{f'predicted_rate.{a}': report.mode_rates[a] for a in RATE_AXES},
                   **{f'observed_rate.{a}': observed[a] for a in RATE_AXES},
                   'lyapunov_min_eig_P': report.lyapunov.min_eigenvalue_P,
                   'pitch_stiffness_eq21': report.pitch_stiffness,
                   'decoupling_residual_eq23': report.decoupling_residual,
                   'paper_eq33_gap': report.paper_gap}
        return cls(**counts, verdict=report.verdict,
                   cases=tuple(report.cases),
                   figures={k: float(v) for k, v in figures.items()},
                   paper_eq33_eigenvalues=report.paper_eigenvalues)

    def values(self) -> list[float]:
        """The status in :data:`STATUS_FIELDS` order."""
        paper = (np.full(PAPER_EIGENVALUES, complex(math.nan, math.nan))
                 if self.paper_eq33_eigenvalues is None else self.paper_eq33_eigenvalues)
        if len(paper) != PAPER_EIGENVALUES:
            raise ValueError(f'eq 33 has {PAPER_EIGENVALUES} eigenvalues, got {len(paper)}')
        named: dict[str, float] = {
            **{k: float(getattr(self, k)) for k in COUNT_FIELDS},
            'verdict': math.nan if self.verdict is None else float(VERDICTS.index(self.verdict)),
            **{f'case.{a}': math.nan if self.cases is None else
               float(CASES.index(self.cases[i])) for i, a in enumerate(AXES)},
            **{f'paper_eq33.real.{i}': float(z.real) for i, z in enumerate(paper)},
            **{f'paper_eq33.imag.{i}': float(z.imag) for i, z in enumerate(paper)}}
        return [named[name] if name in named else float(self.figures.get(name, math.nan))
                for name in STATUS_FIELDS]

    @classmethod
    def from_values(cls, values: Sequence[float]) -> MonitorStatus:
        """Inverse of :meth:`values`; raises ValueError naming what does not fit."""
        named = named_figures(STATUS_FIELDS, values, 'a monitor status')
        verdict = _item(VERDICTS, named.pop('verdict'), 'verdict')
        cases = [_item(CASES, named.pop(f'case.{a}'), f'case.{a}') for a in AXES]
        real = [named.pop(f'paper_eq33.real.{i}') for i in range(PAPER_EIGENVALUES)]
        imag = [named.pop(f'paper_eq33.imag.{i}') for i in range(PAPER_EIGENVALUES)]
        paper = np.array(real) + 1j * np.array(imag)
        counts = {k: int(named.pop(k)) for k in COUNT_FIELDS}
        return cls(**counts, verdict=verdict,
                   cases=None if None in cases else tuple(cases),  # type: ignore[arg-type]
                   figures=named,
                   paper_eq33_eigenvalues=None if np.isnan(paper).all() else paper)

    def to_json(self) -> dict[str, Any]:
        """Plain numbers and strings by field name (``monitor.json``); eq 33's
        eigenvalues as ``[[real, imag], ...]`` or None."""
        paper = self.paper_eq33_eigenvalues
        return {**{k: getattr(self, k) for k in COUNT_FIELDS}, 'verdict': self.verdict,
                **{f'case.{a}': c for a, c in zip(AXES, self.cases or (None,) * 3)},
                **dict(self.figures),
                'paper_eq33_eigenvalues': None if paper is None else
                [[float(z.real), float(z.imag)] for z in paper]}

    @classmethod
    def from_json(cls, values: Mapping[str, Any]) -> MonitorStatus:
        """Inverse of :meth:`to_json`."""
        own = {*COUNT_FIELDS, 'verdict', 'paper_eq33_eigenvalues',
               *(f'case.{a}' for a in AXES)}
        cases = tuple(values.get(f'case.{a}') for a in AXES)
        paper = values.get('paper_eq33_eigenvalues')
        counts = {k: int(values[k]) for k in COUNT_FIELDS if k in values}
        return cls(**counts, verdict=values.get('verdict'),
                   cases=None if None in cases else cases,  # type: ignore[arg-type]
                   figures={k: float(v) for k, v in values.items() if k not in own},
                   paper_eq33_eigenvalues=None if paper is None else
                   np.array([complex(re, im) for re, im in paper]))

    def summary(self) -> str:
        """One line for people: the verdict and the cases."""
        if self.verdict is None:
            return 'no analysis yet'
        return f'{self.verdict}; cases {"/".join(self.cases or ())}'


def _item(names: tuple[str, ...], code: float, what: str) -> str | None:
    if math.isnan(code):
        return None
    if code != int(code) or not 0 <= code < len(names):
        raise ValueError(f'{what} = {code:g} is not an index of ({", ".join(names)})')
    return names[int(code)]


LAW_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(Gains))
"""One axis' row of ``stability/laws``: the :class:`~irst_ros.core.control.Gains` fields
in their order, ``law`` as an index into :data:`~irst_ros.core.control.LAWS`."""


def laws_values(laws: Sequence[Gains]) -> list[float]:
    """The three laws (azimuth, pitch, roll) flattened for ``stability/laws``: [axis][field]
    in the orders of :data:`AXES` and :data:`LAW_FIELDS`. An axis without a controller
    has :data:`~irst_ros.core.control.OPEN_LOOP`."""
    if len(laws) != len(AXES):
        raise ValueError(f'need one law per axis ({", ".join(AXES)}), got {len(laws)}')
    return [float(LAWS.index(g.law)) if name == 'law' else float(getattr(g, name))
            for g in laws for name in LAW_FIELDS]


def laws_from_values(values: Sequence[float]) -> dict[str, Gains]:
    """Inverse of :func:`laws_values`: ``{axis: Gains}``; raises ValueError naming what
    does not fit."""
    n = len(LAW_FIELDS)
    if len(values) != len(AXES) * n:
        raise ValueError(f'the laws of {len(AXES)} axes have {len(AXES) * n} figures '
                         f'({", ".join(LAW_FIELDS)} per axis), got {len(values)}')
    out = {}
    for i, axis in enumerate(AXES):
        row = dict(zip(LAW_FIELDS, values[i * n:(i + 1) * n]))
        law = _item(LAWS, float(row.pop('law')), f'{axis} law')
        if law is None:
            raise ValueError(f'the {axis} law is NaN')
        out[axis] = Gains(law=law, **{k: float(v) for k, v in row.items()})
    return out


MONITOR_SPECS = [
    *SHARED_SPECS,
    ParamSpec('operating_point.time_constant', 'lag (s) of the operating point estimate',
              1e-3, 1e3),
    ParamSpec('observe.window', 'simulated seconds of history for the observed rates',
              0.5, 600.0),
    ParamSpec('controlled_axes', 'axes with a running <axis>_controller; the rest are open loop',
              read_only=True, kind='string_array'),
    ParamSpec('recompute.every', 'states between recomputations at a steady point', 1, 1e6,
              kind='integer'),
    ParamSpec('margins.period', 'simulated s between margin recomputations while only the '
              'operating point moves (a gain change recomputes them at once; 0: with every '
              'eigenvalue recomputation)', 0.0, 3600.0),
    *HARDWARE_SPECS,
    ParamSpec('answer_every_state', 'publish for every state (the plant waits for it in '
              'lockstep); otherwise only when the eigenvalues are recomputed', read_only=True,
              kind='bool'),
]
"""The monitor's parameters: the one statement of their types and ranges."""


@dataclass(frozen=True)
class MonitorConfig:
    """The monitor's validated parameters (SI: s, and the gimbal's units)."""

    gimbal: GimbalParams
    model: str
    period: float
    """The control period (s), for the sampled-data analysis."""
    tau: float
    """Lag (s) of the operating point estimate."""
    window: float
    """Simulated seconds of history for the observed rates."""
    every: int
    margins_period: float
    answer_every_state: bool
    hardware: LoopHardware
    controlled_axes: tuple[str, ...]
    """The axes with a running controller; the others are open loop."""

    @classmethod
    def from_values(cls, values: Mapping[str, Any]) -> MonitorConfig:
        """Build from the monitor's ``{parameter: value}``; raise ParameterError."""
        check_values(values, MONITOR_SPECS)
        axes = tuple(a for a in values['controlled_axes'] if a)
        unknown = [a for a in axes if a not in AXES]
        if unknown:
            raise ParameterError(f'controlled_axes names unknown axes {unknown}; choose among '
                                 f'{", ".join(AXES)}')
        return cls(gimbal=GimbalParams.from_mapping(
                       {k: v for k, v in values.items() if k.startswith('gimbal.')}),
                   model=check_model(values['model']),
                   period=period_ns(float(values['rate_hz'])) * 1e-9,
                   tau=float(values['operating_point.time_constant']),
                   window=float(values['observe.window']), every=int(values['recompute.every']),
                   margins_period=float(values['margins.period']),
                   answer_every_state=bool(values['answer_every_state']),
                   hardware=LoopHardware.from_values(values), controlled_axes=axes)
