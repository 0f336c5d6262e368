"""The ``irst`` command: run the stack, inspect and analyse its output.

Errors a user can make (a bad path, a bad parameter) print one line and exit
non-zero; tracebacks are for bugs.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Sequence

from irst_ros import names
from irst_ros.errors import IrstError
import numpy as np

from irst_ros.procs import nth_domain_id, pick_domain_id
from irst_ros.core.state import AXES
from irst_ros.scenario import LAYOUTS


def _parse_set(items: Sequence[str]) -> dict[str, Any]:
    from irst_ros import yaml_io
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(':=')
        if not sep:
            key, sep, value = item.partition('=')
        if not sep or not key:
            raise IrstError(f'--set expects NAME=VALUE (e.g. gimbal.k2=6.0), got {item!r}')
        try:
            out[key] = yaml_io.load(value)
        except yaml_io.YAMLError as exc:
            problem = str(exc).splitlines()[0]
            raise IrstError(f'--set {item}: {value!r} is not a YAML value ({problem}); quote a '
                            f'string, e.g. --set "{key}=\'{value}\'"') from None
    return out


def _split_overrides(items: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{'pitch_controller.k_v': 0.3, 'gimbal.k2': 6}`` -> per-node overrides ('*': all)."""
    from irst_ros.scenario import NODE_LABELS
    out: dict[str, dict[str, Any]] = {}
    for key, value in items.items():
        label, _, rest = key.partition('.')
        if label in NODE_LABELS and rest:
            out.setdefault(label, {})[rest] = _as_declared(value, rest, [label])
        else:
            out.setdefault('*', {})[key] = _as_declared(value, key, NODE_LABELS)
    return out


def _as_float(v: Any) -> Any:
    """``v`` as a float if it is a number YAML did not read as one: an integer (``250``),
    or a string such as ``1e-5`` (YAML 1.1 wants ``1.0e-5``); anything else as it is."""
    if isinstance(v, bool):
        return v
    if isinstance(v, int):
        return float(v)
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return v
    return v


def _as_declared(value: Any, name: str, labels: Sequence[str]) -> Any:
    """``value`` as a float where the default of ``name`` is one: YAML reads ``250`` as an
    integer and ``1e-5`` as a string, and ROS refuses either for a double parameter."""
    from irst_ros.config import defaults_file, parameters_for
    if isinstance(value, bool) or not isinstance(value, (int, str, list)):
        return value
    for label in labels:
        default = parameters_for([defaults_file()], names.fqn(label)).get(name)
        if isinstance(default, float) and not isinstance(value, list):
            return _as_float(value)
        if (isinstance(default, list) and default and isinstance(default[0], float)
                and isinstance(value, list)):
            return [_as_float(v) for v in value]
    return value


def _run_all(scenario: Any, out: Path, domain: int, mode: str, leave_out: tuple[str, ...],
             overrides: dict[str, dict[str, Any]], layout: str = 'composed',
             view_port: int | None = None, namespace: str = names.NAMESPACE) -> list[Any]:
    """Run every run of ``scenario`` into ``out`` (``run<i>/`` when it has several)."""
    from irst_ros.ros.security import check_security_request
    from irst_ros.runner import run_scenario
    check_security_request()
    results = []
    for i, run in enumerate(scenario.runs):
        label = ', '.join(f'{k} = {v:g}' for k, v in run.items())
        if label:
            print(f'run {i + 1}/{len(scenario.runs)}: {label}')
        directory = out / f'run{i + 1}' if len(scenario.runs) > 1 else out
        results.append(run_scenario(scenario, directory, domain_id=nth_domain_id(domain, i),
                                    mode=mode, leave_out=leave_out, overrides=overrides, run=run,
                                    layout=layout, view_port=view_port, namespace=namespace))
        r = results[-1]
        print(f'  done: {r.steps} states, {r.sim_s:.3f} s simulated in {r.wall_s:.1f} s '
              f'(real-time factor {r.real_time_factor:.2f} with start-up and shut-down)')
        if 'cpu' in r.loop:
            cpu = ', '.join(f'{k} {100 * v:.0f}%' for k, v in r.loop['cpu'].items())
            print(f'  loop: {r.loop["steps_per_s"]:.0f} steps/s of wall time; CPU: {cpu}')
    return results


def cmd_paper(args: argparse.Namespace) -> int:
    """Run the paper's scenarios and write one report comparing each figure with the paper."""
    from irst_ros.analysis.paper import PAPER_SCENARIOS, write_paper_report
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.params import GimbalParams
    from irst_ros.core.plant_config import period_ns
    from irst_ros.scenario import Scenario
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    domain = args.domain_id if args.domain_id is not None else pick_domain_id()
    overrides: dict[str, dict[str, Any]] = {}
    if args.duration is not None:
        overrides[names.PLANT] = {'stop_after': args.duration}
    results = {}
    for j, name in enumerate(PAPER_SCENARIOS):
        scenario = Scenario.load(name)
        print(f'{name}: {scenario.description}')
        # Domains of their own (see nth_domain_id): each scenario a block of ten.
        results[name] = _run_all(scenario, out / 'runs' / name, nth_domain_id(domain, 10 * j),
                                 'lockstep', (), overrides)
    values = parameters_for([defaults_file()], names.fqn(names.PLANT))
    gimbal = GimbalParams.from_mapping({k: v for k, v in values.items()
                                        if k.startswith('gimbal.')})
    report = write_paper_report(out, results, gimbal, period_ns(values['rate_hz']) * 1e-9)
    print(f'report: {report}')
    return 0


def cmd_up(args: argparse.Namespace) -> int:
    """Run a scenario end to end: every node its own process; a record and a report."""
    from irst_ros.analysis.report import write_report
    from irst_ros.config import parameters_for
    from irst_ros.scenario import Scenario

    scenario = Scenario.load(args.scenario)
    overrides = _split_overrides(_parse_set(args.set))
    if args.sweep_axis:
        from irst_ros.scenario import sweep_overrides
        for label, values in sweep_overrides(scenario, args.sweep_axis).items():
            overrides.setdefault(label, {}).update(values)
    sample = _sample_of(args, scenario, overrides) if args.sample else None
    if args.duration is not None:
        overrides.setdefault(names.PLANT, {})['stop_after'] = args.duration
    stamp = time.strftime('%Y%m%d-%H%M%S')
    out = Path(args.output) if args.output else Path('runs') / f'{scenario.name}-{stamp}'
    if out.exists() and any(out.iterdir()):
        raise IrstError(f'output directory {out} is not empty; choose another with --output')
    domain = args.domain_id if args.domain_id is not None else pick_domain_id()
    # Watching in Foxglove is at the pace of a person: realtime, unless asked otherwise.
    mode = args.mode or ('realtime' if args.view is not None else 'lockstep')
    print(f'irst up {scenario.name}: {scenario.description}')
    print(f'  {mode}, ROS_DOMAIN_ID={domain} (localhost only), namespace {args.namespace}, '
          f'nodes: '
          f'{", ".join(n for n in scenario.nodes if n not in args.leave_out)}; output {out}')
    if args.view is not None:
        from irst_ros.view import viewer_defaults
        print(f'  Foxglove: ws://{viewer_defaults()["host"]}:{args.view} (open a Foxglove '
              f'WebSocket connection; layout docs/foxglove/irst.json, in Lichtblick '
              f'docs/lichtblick/irst.json)')
    results = _run_all(scenario, out, domain, mode, tuple(args.leave_out), overrides,
                       args.layout, view_port=args.view, namespace=args.namespace)
    if args.no_report:
        if sample is not None:
            _compare_sample(sample, results[0], overrides)
        _print_outputs(results)
        print(f'no report (--no-report): irst analyze {results[0].bag} writes one from the bag')
        return 0
    values = {**parameters_for([scenario.path], names.fqn(names.controller_name('azimuth'))),
              **overrides.get('*', {}), **overrides.get(names.controller_name('azimuth'), {})}
    setpoint = values.get('rate_setpoint') if values.get('law') == 'rate_pi' else None
    from irst_ros.analysis.loops import margins_of, setup_from_scenario, write_loops_report
    from irst_ros.analysis.report import targets_of
    from irst_ros.config import defaults_file
    plant = {**parameters_for([defaults_file(), scenario.path], names.fqn(names.PLANT)),
             **overrides.get('*', {}), **overrides.get(names.PLANT, {})}
    setup = setup_from_scenario(scenario, overrides=overrides)
    setpoints, steps = targets_of(setup.laws, plant['initial_position'],
                                  plant['initial_velocity'])
    # The plan's loops: margins, Bode and Nyquist (irst loops draws the rest).
    write_loops_report(setup, out / 'loops', cross_check=False, figures=('bode', 'nyquist'))
    from irst_ros.core.friction import FRICTION_TOPIC, Friction
    from irst_ros.core.sensors import MEASURED_TOPIC
    friction_model = Friction.from_values(plant)
    # Topics relative to the stack: the bag tools read them in the bag's own namespace.
    friction = FRICTION_TOPIC if friction_model.enabled else None
    measured = MEASURED_TOPIC if plant.get('sensors.enabled') is True else None
    from irst_ros.core.base import BASE_TOPIC, INERTIAL_TOPIC, BaseMotion
    base_topics = ((INERTIAL_TOPIC, BASE_TOPIC)
                   if BaseMotion.from_values(plant).enabled else None)
    from irst_ros.core.motor import CURRENT_TOPIC, Motor
    motor_model = Motor.from_values(plant)
    motor = ((CURRENT_TOPIC, motor_model.current_limit)
             if motor_model.enabled else None)
    jitter = None
    if measured is not None:
        from irst_ros.core.loops import noise_jitter
        from irst_ros.core.sensors import Sensors
        jitter = noise_jitter(setup.gimbal, setup.op, setup.laws, period=setup.period,
                              noise_density=Sensors.from_values(plant).noise_density,
                              model=setup.model, hardware=setup.hardware)
    share = None
    if friction is not None and len(results) == 1 and results[0].bag is not None:
        # Friction's share of the tracking error: the run as recorded, beside the same run
        # re-simulated by the core's stack loop with the friction set to 0.
        share = _friction_share(results[0].bag, scenario, overrides, args.namespace)
    report = write_report(out, scenario, results, setpoint, loops=out / 'loops',
                          margins=margins_of(setup), setpoints=setpoints, step_targets=steps,
                          friction_topic=friction, friction_axes=friction_model.axes,
                          measured_topic=measured, base_topics=base_topics, motor=motor,
                          noise_jitter=jitter, friction_share=share)
    for r in results:
        m = r.monitor
        if m.verdict is not None:
            f = m.figures
            print(f'  stability: {m.summary()}; max real part {f["max_real"]:.4g} 1/s; pitch '
                  f'rate predicted {f["predicted_rate.pitch"]:.4g} observed '
                  f'{f["observed_rate.pitch"]:.4g} 1/s')
        rec = np.load(r.record)
        print(f'  azimuth rate at the end {float(rec["x"][-1, 3]):.4f} rad/s; '
              f'|pitch| <= {float(np.abs(rec["x"][len(rec["t"]) // 4:, 1]).max()):.4g} rad, '
              f'|roll| <= {float(np.abs(rec["x"][len(rec["t"]) // 4:, 2]).max()):.4g} rad '
              f'over the last three quarters')
        if friction is not None and (r.directory / 'friction.json').is_file():
            figures = json.loads((r.directory / 'friction.json').read_text())
            print('  friction: ' + '; '.join(
                f'{a} stuck {100 * v["stuck_share"]:.0f}% of the time, {v["slips"]:.0f} slips'
                for a, v in figures.items()))
        if (r.directory / 'friction_share.json').is_file():
            shares = json.loads((r.directory / 'friction_share.json').read_text())
            rate = shares.get('rate_error_rms_azimuth')
            if rate is not None and math.isfinite(rate['share']):
                print(f"  friction's share of the azimuth rate error: "
                      f"{100 * rate['share']:.1f} % ({rate['with_friction']:.3g} rad/s RMS; "
                      f"{rate['without']:.3g} without friction)")
        if base_topics is not None and (r.directory / 'base.json').is_file():
            figures = json.loads((r.directory / 'base.json').read_text())
            print(f'  line of sight in inertial space: elevation '
                  f'{figures["los_elevation_rms_urad"]:.4g} µrad RMS, roll '
                  f'{figures["los_roll_rms_urad"]:.4g} µrad RMS; isolation '
                  f'{figures["isolation_elevation_db"]:.1f} / '
                  f'{figures["isolation_roll_db"]:.1f} dB')
        if measured is not None and (r.directory / 'sensors.json').is_file():
            figures = json.loads((r.directory / 'sensors.json').read_text())
            print('  sensors: gyro error RMS ' + ', '.join(
                f'{a} {figures[a]["gyro_error_rms"]:.3g} rad/s' for a in AXES))
            if 'noise_jitter' in figures:
                share = figures['noise_jitter']
                print(f'  gyro noise alone (linear loop): pitch '
                      f'{share["pitch_rms_rad"] * 1e6:.4g} µrad RMS, roll '
                      f'{share["roll_rms_rad"] * 1e6:.4g} µrad RMS')
    if sample is not None:
        _compare_sample(sample, results[0], overrides)
    _print_outputs(results)
    print(f'report: {report}')
    return 0


def _print_outputs(results: Sequence[Any]) -> None:
    """Where the runs' bags and records are."""
    bags = [str(r.bag) for r in results if r.bag is not None]
    if bags:
        print(f'bag: {", ".join(bags)}')
    print(f'record: {", ".join(str(r.record) for r in results)}')


def _sample_of(args: argparse.Namespace, scenario: Any, overrides: dict[str, dict[str, Any]]
               ) -> tuple[Any, int, dict[str, float]]:
    """Put a campaign sample's parameters and faults under ``overrides`` (``--set`` wins)
    and its duration on the plant; return the campaign, the index and its batch metrics."""
    from irst_ros.analysis.campaign import base_of, load_sample
    from irst_ros.scenario import Scenario
    spec, index, values, metrics = load_sample(args.sample)
    if Scenario.load(spec.scenario).path != scenario.path:
        raise IrstError(f'sample {args.sample} is of a campaign on {spec.scenario}, not '
                        f'{scenario.name}: run ./irst up {spec.scenario} --sample {args.sample}')
    if args.duration is not None:
        raise IrstError("--sample runs for its campaign's duration; leave out --duration")
    if names.RECORDER in args.leave_out:
        raise IrstError('--sample compares the recorded run with the batch: keep the recorder')
    for label, changes in values.items():
        overrides[label] = {**changes, **overrides.get(label, {})}
    base = base_of(spec)
    overrides.setdefault(names.PLANT, {})['stop_after'] = base.steps * base.setup.period
    print(f'  sample {index} of campaign {args.sample.rpartition(":")[0]}: ' + ', '.join(
        f'{k} = {v:.6g}' if isinstance(v, float) else f'{k} = {v}'
        for changes in values.values() for k, v in changes.items()
        if not k.startswith('faults.')) + (f'; {len(spec.faults)} faults' if spec.faults else ''))
    return spec, index, metrics


def _compare_sample(sample: tuple[Any, int, dict[str, float]], result: Any,
                    overrides: dict[str, dict[str, Any]]) -> None:
    """Print and write (``sample.json``) the stack's metrics beside the batch's."""
    from irst_ros.analysis.campaign import stack_metrics
    from irst_ros.core.campaign import METRICS
    spec, index, batch = sample
    stack = stack_metrics(result.bag, spec, overrides)
    rows, worst = [], 0.0
    for name in METRICS:
        b, m = batch[name], stack[name]
        if not (np.isfinite(b) and np.isfinite(m)):
            continue
        diff = abs(m - b) / max(abs(b), 1e-12)
        worst = max(worst, diff)
        rows.append(f'    {name:24s} campaign {b:.6g}  stack {m:.6g}  ({diff:.1e} relative)')
    print(f'  sample {index}: the stack against the campaign, largest relative '
          f'difference {worst:.2g}')
    print('\n'.join(rows))
    (result.directory / 'sample.json').write_text(json.dumps(
        {'index': index, 'batch': batch, 'stack': stack, 'largest_relative_difference': worst},
        indent=1, allow_nan=True))


def cmd_view(args: argparse.Namespace) -> int:
    """Serve a running stack live, or a bag, to Foxglove until Ctrl-C."""
    if args.bag:
        from irst_ros.bag.errors import BagError
        from irst_ros.bag.reader import bag_namespace
        from irst_ros.view.playback import BagServer
        try:
            server = BagServer(args.bag, host=args.host, port=args.port,
                               namespace=args.namespace or bag_namespace(args.bag))
        except BagError as exc:
            raise IrstError(str(exc)) from None
        p = server.player
        print(f'irst view: {args.bag}, {(p.end_ns - p.start_ns) * 1e-9:.3f} s of '
              f'{len(p.times)} messages on {len(p.table.channels)} topics; Foxglove: '
              f'ws://{args.host}:{server.port} (Ctrl-C to stop)', flush=True)
        try:
            server.run()
        except KeyboardInterrupt:
            pass   # Ctrl-C is how a playback ends
        finally:
            server.stop()
        return 0
    import os
    from irst_ros.procs import ros_env
    if args.domain_id is not None:
        os.environ.update(ros_env(args.domain_id))
    else:
        os.environ.update({k: v for k, v in ros_env(int(os.environ.get('ROS_DOMAIN_ID', 0))
                                                    ).items() if k not in os.environ})
    from irst_ros.ros.runtime import run
    from irst_ros.nodes.viewer import Viewer
    namespace = args.namespace or names.NAMESPACE
    ros_args = ['--ros-args', '-r', f'__ns:={namespace}', '-p', f'port:={args.port}',
                '-p', f'host:={args.host}']
    print(f'irst view: ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}, namespace '
          f'{namespace}; Foxglove: ws://{args.host}:{args.port} (Ctrl-C to stop)',
          flush=True)
    return run(Viewer, names.VIEWER, ros_args)


def cmd_atlas(args: argparse.Namespace) -> int:
    """Sweep pitch k_v against the azimuth rate: predicted and simulated growth, a PNG."""
    from irst_ros.analysis.atlas import plot_atlas, stability_atlas
    from irst_ros.config import defaults_file, parameters_for
    from irst_ros.core.params import GimbalParams
    from irst_ros.scenario import Scenario

    for name in ('k_v', 'omega'):
        lo, hi, n = getattr(args, name)
        if not (all(map(math.isfinite, (lo, hi, n))) and hi > lo and n >= 2 and n == int(n)):
            raise IrstError(f'--{name.replace("_", "-")} takes MIN MAX N, finite, with MAX > '
                            f'MIN and N >= 2 whole, got {lo:g} {hi:g} {n:g}')
    if not args.duration > 0:
        raise IrstError(f'--duration must be positive, got {args.duration:g}')
    scenario = Scenario.load(args.scenario)
    values = parameters_for([defaults_file(), scenario.path], names.fqn(names.PLANT))
    p = GimbalParams.from_mapping({k: v for k, v in values.items() if k.startswith('gimbal.')})
    k_v = np.linspace(args.k_v[0], args.k_v[1], int(args.k_v[2]))
    omega = np.linspace(args.omega[0], args.omega[1], int(args.omega[2]))
    start = time.monotonic()
    from irst_ros.analysis.distribute import check_options, client_for
    check_options(args.workers, args.scheduler)
    with client_for(args.workers, args.scheduler) as client:
        atlas = stability_atlas(p, k_v, omega, k_v_roll=args.k_v_roll,
                                azimuth_kp=args.azimuth_kp, duration=args.duration,
                                rate_hz=float(values['rate_hz']), model=str(values['model']),
                                client=client)
    elapsed = time.monotonic() - start
    out = Path(args.output) if args.output else Path('runs') / \
        f'atlas-{time.strftime("%Y%m%d-%H%M%S")}.png'
    out.parent.mkdir(parents=True, exist_ok=True)
    plot_atlas(atlas, out)
    np.savez_compressed(out.with_suffix('.npz'), k_v=atlas.k_v, omega=atlas.omega,
                        predicted=atlas.predicted, simulated=atlas.simulated)
    print(f"stability atlas of {scenario.name}'s gimbal: {k_v.size} x {omega.size} cells, "
          f'{args.duration:g} s simulated each, in {elapsed:.1f} s')
    print(f'  largest |simulated - predicted| growth rate {atlas.agreement:.3g} 1/s')
    print(f'  unstable cells: predicted {int((atlas.predicted > 0).sum())}, simulated '
          f'{int((atlas.simulated > 0).sum())}')
    print(f'plot: {out}\ndata: {out.with_suffix(".npz")}')
    return 0


def cmd_montecarlo(args: argparse.Namespace) -> int:
    """Run (or resume) a Monte Carlo campaign on the batch integrator; a report."""
    from irst_ros.analysis.campaign import CampaignSpec, run_campaign
    from irst_ros.analysis.distribute import check_options
    check_options(args.workers, args.scheduler)
    spec = CampaignSpec.load(args.spec)
    out = Path(args.output) if args.output else Path('runs') / f'mc-{Path(args.spec).stem}'
    where = (f'on the Dask cluster at {args.scheduler}' if args.scheduler else
             f'on a local Dask cluster of {args.workers} workers' if args.workers else
             'in this process')
    print(f'irst montecarlo {args.spec}: {spec.samples} samples of {spec.scenario}, '
          f'{len(spec.spreads)} parameters spread, {len(spec.faults)} faults, {where}; '
          f'output {out}')
    start = time.monotonic()
    report = run_campaign(spec, out, workers=args.workers, scheduler=args.scheduler)
    summary = json.loads((out / 'summary.json').read_text())
    lo, hi = summary['p_unstable_95']
    print(f'  {summary["ran"]} samples ran, {summary["invalid"]} impossible draws, in '
          f'{time.monotonic() - start:.1f} s')
    print(f'  P(unstable) = {summary["p_unstable"]:.4g} (95 % {lo:.4g} - {hi:.4g}); '
          f'P(diverged) = {summary["p_diverged"]:.4g}')
    for w in summary['worst'][:3]:
        print(f'  worst: sample {w["index"]} ({w["status"]}): ./irst up {spec.scenario} '
              f'--sample {out}:{w["index"]}')
    print(f'results: {out / "samples.npz"}\nreport: {report}')
    return 0


def cmd_loops(args: argparse.Namespace) -> int:
    """Margins, Bode, Nyquist, gang of four and the MIMO view of a scenario's loops."""
    from irst_ros.analysis.loops import margins_of, setup_from_scenario, write_loops_report
    from irst_ros.scenario import Scenario
    scenario = Scenario.load(args.scenario)
    setup = setup_from_scenario(scenario, overrides=_split_overrides(_parse_set(args.set)),
                                omega=args.omega, delay_periods=args.delay_periods)
    out = Path(args.output) if args.output else Path('runs') / \
        f'loops-{scenario.name}-{time.strftime("%Y%m%d-%H%M%S")}'
    report = write_loops_report(setup, out)
    margins = margins_of(setup)
    op = setup.op
    print(f'loops of {scenario.name} at pitch {op.theta:.4g} rad, roll {op.phi:.4g} rad, '
          f'azimuth rate {op.omega:.4g} rad/s (sampled every {setup.period:g} s):')
    for axis, m in margins.sampled.items():
        flag = '' if m.closed_loop_stable else '  (closed loop UNSTABLE)'
        print(f'  {axis:8s} {m.summary()}, bandwidth {m.bandwidth_rad_s:.3g} rad/s{flag}')
    print(f'report: {report}')
    return 0


def cmd_scenarios(args: argparse.Namespace) -> int:
    """List the named scenarios and what each shows."""
    from irst_ros.scenario import Scenario, available
    for name in available():
        print(f'{name:10s} {Scenario.load(name).description}')
    return 0


def cmd_bag_info(args: argparse.Namespace) -> int:
    """Print a bag's summary, as ``ros2 bag info`` does."""
    from irst_ros.bag.reader import info
    b = info(args.path)
    print(f'Files:             {", ".join(b.files)}')
    print(f'Bag size:          {b.size / 1024:.1f} KiB')
    print(f'Storage id:        {b.storage} (chunk compression {b.compression or "none"})')
    print(f'Duration:          {b.duration_ns * 1e-9:.3f} s')
    print(f'Start:             {b.start_ns * 1e-9:.9f} s')
    print(f'Messages:          {b.message_count}')
    print('Topic information:')
    for name, msgtype, count in b.topics:
        print(f'  Topic: {name} | Type: {msgtype} | Count: {count} | Serialization: cdr')
    return 0


def cmd_bag_recover(args: argparse.Namespace) -> int:
    """Rebuild a bag whose recorder died, in place."""
    from irst_ros.bag.recover import recover
    kept, files = recover(args.path)
    print(f'recovered {kept} messages in {files} file(s); {args.path}/metadata.yaml rewritten')
    return 0


def cmd_bag_export(args: argparse.Namespace) -> int:
    """Write a bag's joint_states as NumPy (.npz) or CSV."""
    from irst_ros.bag.reader import read_joint_states
    data = read_joint_states(args.path, args.topic, namespace=args.namespace)
    out = Path(args.output)
    if out.suffix == '.csv':
        header = 't,q1,q2,q3,q1_dot,q2_dot,q3_dot,effort1,effort2,effort3'
        np.savetxt(out, np.column_stack([data['t'], data['x'], data['effort']]),
                   delimiter=',', header=header, comments='')
    else:
        np.savez_compressed(out, **data)
    print(f'{len(data["t"])} states of {args.topic} written to {out}')
    return 0


def _friction_share(bag: Path, scenario: Any, overrides: dict[str, dict[str, Any]],
                    namespace: str | None) -> tuple[dict[str, float], dict[str, float]] | None:
    """analysis.campaign.friction_share, or None with a line saying why it is left out
    of the report (the run itself stands)."""
    from irst_ros.analysis.campaign import friction_share
    from irst_ros.bag.errors import BagError
    from irst_ros.errors import ConfigError, ParameterError
    try:
        return friction_share(bag, str(scenario.path), overrides, namespace)
    except (ParameterError, ConfigError, BagError) as exc:
        print(f"  friction's share not computed: {exc}")
        return None


def cmd_analyze(args: argparse.Namespace) -> int:
    """Metrics and plots of a bag, beside the monitor's predictions recorded in it."""
    from irst_ros.analysis.bag_report import analyze
    jitter = share = None
    if args.scenario:   # the gyro noise's share of the jitter needs the scenario's loops
        from irst_ros.analysis.loops import setup_from_bag
        from irst_ros.config import defaults_file, parameters_for
        from irst_ros.core.loops import noise_jitter
        from irst_ros.core.sensors import Sensors
        from irst_ros.scenario import Scenario
        scenario = Scenario.load(args.scenario)
        overrides = _split_overrides(_parse_set(args.set))
        plant = {**parameters_for([defaults_file(), scenario.path], names.fqn(names.PLANT)),
                 **overrides.get('*', {}), **overrides.get(names.PLANT, {})}
        sensors = Sensors.from_values(plant)
        from irst_ros.core.friction import Friction
        if Friction.from_values(plant).enabled:   # and friction's share, its laws
            share = _friction_share(Path(args.path), scenario, overrides, args.namespace)
        if sensors.enabled:
            setup = setup_from_bag(Path(args.path), scenario, overrides=overrides,
                                   namespace=args.namespace)
            jitter = noise_jitter(setup.gimbal, setup.op, setup.laws, period=setup.period,
                                  noise_density=sensors.noise_density, model=setup.model,
                                  hardware=setup.hardware)
    report = analyze(args.path, args.output, args.torque_limit, noise_jitter=jitter,
                     friction_share=share, namespace=args.namespace)
    if args.loops:
        from irst_ros.analysis.loops import setup_from_bag, write_loops_report
        from irst_ros.scenario import Scenario
        setup = setup_from_bag(Path(args.path), Scenario.load(args.scenario or 'scan'),
                               overrides=_split_overrides(_parse_set(args.set)),
                               namespace=args.namespace)
        loops = write_loops_report(setup, report.parent / 'loops')
        op = setup.op
        print(f'loops at the recorded operating point (pitch {op.theta:.3g} rad, roll '
              f'{op.phi:.3g} rad, azimuth rate {op.omega:.4g} rad/s): {loops}')
    if args.frf:
        from irst_ros.analysis.frf import write_frf_report
        from irst_ros.analysis.loops import setup_from_scenario
        from irst_ros.config import defaults_file, parameters_for
        from irst_ros.scenario import Scenario, sweep_of
        scenario = Scenario.load(args.scenario or 'frf')
        overrides = _split_overrides(_parse_set(args.set))
        setup = setup_from_scenario(scenario, overrides=overrides)
        sweep = sweep_of(scenario, overrides)
        plant = parameters_for([defaults_file(), scenario.path], names.fqn(names.PLANT))
        limit = (args.torque_limit if args.torque_limit is not None
                 else float(plant['torque_limit']))
        band = tuple(args.band) if args.band else (sweep.band_hz if sweep else None)
        figures = write_frf_report(
            Path(args.path), report.parent, setup, limit, axis=args.axis, band_hz=band,
            stepped=sweep.values if sweep is not None and sweep.kind == 'stepped' else None,
            namespace=args.namespace)
        print(f'frequency response of {figures["axis"]}: {figures["coherent_points"]} of '
              f'{figures["points"]} frequencies coherent; PS within '
              f'{figures["ps_max_error_db"]:.3g} dB and {figures["ps_max_error_deg"]:.3g} deg '
              f'of the prediction; saturation {100 * figures["saturation_share"]:.2f} %')
        print(f'frf: {report.parent / "frf.md"}')
    print(f'report: {report}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    from irst_ros.view import viewer_defaults
    viewer = viewer_defaults()
    parser = argparse.ArgumentParser(prog='irst', description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest='command', required=True)
    up = sub.add_parser('up', help='run a scenario end to end (default: scan)')
    up.add_argument('scenario', nargs='?', default='scan',
                    help='scenario name (config/scenarios) or parameter file; default scan')
    up.add_argument('--duration', type=float, default=None,
                    help="simulated seconds (default: the scenario's)")
    up.add_argument('--mode', choices=['lockstep', 'realtime'], default=None,
                    help='time mode (default lockstep; realtime with --view)')
    up.add_argument('--view', nargs='?', type=int, const=viewer['port'], default=None,
                    metavar='PORT', help='serve the stack live to Foxglove on this port '
                    f'(default {viewer["port"]}); the run is then realtime unless --mode says')
    up.add_argument('--set', action='append', default=[], metavar='[NODE.]NAME=VALUE',
                    help='override a parameter of one node (pitch_controller.k_v=0.3) or of '
                         'all (gimbal.k2=6.0); repeatable')
    up.add_argument('--layout', choices=LAYOUTS, default='composed',
                    help='nodes to processes: composed (the loop in one process, monitor and '
                         'recorder in another; default), separate (one each), single (one)')
    up.add_argument('--sweep-axis', choices=AXES, default=None,
                    help="inject the scenario's frequency sweep on this axis (frf)")
    up.add_argument('--sample', default=None, metavar='CAMPAIGN_DIR:ID',
                    help="run one sample of a Monte Carlo campaign (its parameters and "
                         "faults) and compare the stack's metrics with the batch's")
    up.add_argument('--no-report', action='store_true',
                    help='record only (bag, run.npz, loop.json, diagnostics.json): no plots '
                         'or report.md, which take a few seconds; irst analyze writes one '
                         'later from the bag')
    up.add_argument('--leave-out', action='append', default=[], metavar='NODE',
                    help='do not start this node (e.g. disturbance); repeatable')
    up.add_argument('--output', default=None,
                    help='run directory (default runs/<scenario>-<time>)')
    up.add_argument('--domain-id', type=int, default=None,
                    help="ROS_DOMAIN_ID (default: the environment's ROS_DOMAIN_ID if set, "
                         'else a random one)')
    up.add_argument('--namespace', default=names.NAMESPACE,
                    help=f"the stack's namespace (default {names.NAMESPACE}), as a second "
                         'gimbal beside the first would have it')
    up.set_defaults(func=cmd_up)
    vw = sub.add_parser('view', help='serve a running stack (or a bag, --bag) to Foxglove')
    vw.add_argument('--bag', default=None, metavar='DIR',
                    help='play this bag instead, with play/pause/seek/rate from Foxglove')
    vw.add_argument('--port', type=int, default=viewer['port'],
                    help=f'WebSocket port (default {viewer["port"]}; 0: any free port)')
    vw.add_argument('--host', default=viewer['host'],
                    help=f'listen address (default {viewer["host"]})')
    vw.add_argument('--namespace', default=None,
                    help=f"the stack's namespace (default {names.NAMESPACE}, or the one the "
                         'bag recorded)')
    vw.add_argument('--domain-id', type=int, default=None,
                    help='ROS_DOMAIN_ID of the running stack (irst up prints it)')
    vw.set_defaults(func=cmd_view)
    bag = sub.add_parser('bag', help='bag tools: info, recover, export')
    bag_sub = bag.add_subparsers(dest='bag_command', required=True)
    b_info = bag_sub.add_parser('info', help='summary of a bag')
    b_info.add_argument('path')
    b_info.set_defaults(func=cmd_bag_info)
    b_rec = bag_sub.add_parser('recover', help='rebuild a bag whose recorder was killed')
    b_rec.add_argument('path')
    b_rec.set_defaults(func=cmd_bag_recover)
    b_exp = bag_sub.add_parser('export', help='joint_states to .npz or .csv')
    b_exp.add_argument('path')
    b_exp.add_argument('output', help='a .npz or .csv file')
    b_exp.add_argument('--topic', default=names.STATE_TOPIC,
                       help='absolute, or relative to the namespace (default joint_states)')
    b_exp.add_argument('--namespace', default=None,
                       help="the stack's namespace (default: the one the bag recorded)")
    b_exp.set_defaults(func=cmd_bag_export)
    pp = sub.add_parser('paper', help="reproduce the paper's figures 2-7 and eigenvalues")
    pp.add_argument('--output', default='runs/paper', help='report directory (default runs/paper)')
    pp.add_argument('--duration', type=float, default=None,
                    help="simulated seconds of every run (default: each scenario's)")
    pp.add_argument('--domain-id', type=int, default=None)
    pp.set_defaults(func=cmd_paper)
    an = sub.add_parser('analyze', help='metrics, plots and a report from a bag')
    an.add_argument('path', help='bag directory')
    an.add_argument('--output', default=None, help='report directory (default <bag>_analysis)')
    an.add_argument('--namespace', default=None,
                    help="the stack's namespace (default: the one the bag recorded)")
    an.add_argument('--torque-limit', type=float, default=None,
                    help='motor limit (N*m) for the saturation share (default: config)')
    an.add_argument('--frf', action='store_true',
                    help='the measured frequency response of a recorded sweep, overlaid on '
                         'the prediction (frf.md, frf.png, frf.json)')
    an.add_argument('--loops', action='store_true',
                    help='margins, Bode, Nyquist and the MIMO view of the loops at the '
                         "bag's operating point, with the gain changes it recorded")
    an.add_argument('--scenario', default=None,
                    help='the scenario that made the bag: for --frf and --loops (default frf '
                         "for --frf, scan for --loops), and for the gyro noise's share of "
                         'the jitter when its sensors are on')
    an.add_argument('--set', action='append', default=[], metavar='[NODE.]NAME=VALUE',
                    help='--frf, --loops: the overrides the run had (as irst up --set)')
    an.add_argument('--axis', choices=AXES, default=None,
                    help='--frf: the swept axis (default: the one with the injection)')
    an.add_argument('--band', type=float, nargs=2, metavar=('LOW', 'HIGH'), default=None,
                    help="--frf: frequencies to compare (Hz; default: the sweep's band)")
    an.set_defaults(func=cmd_analyze)
    at = sub.add_parser('atlas', help='stability atlas: pitch k_v against the azimuth rate')
    at.add_argument('--scenario', default='case2', help="whose gimbal (default case2's)")
    at.add_argument('--k-v', type=float, nargs=3, default=[-1.0, 1.5, 26],
                    metavar=('MIN', 'MAX', 'N'), help='pitch gains (N*m*s/rad)')
    at.add_argument('--omega', type=float, nargs=3, default=[0.0, 12.0, 25],
                    metavar=('MIN', 'MAX', 'N'), help='azimuth rates (rad/s)')
    at.add_argument('--k-v-roll', type=float, default=0.0, help='roll gain (N*m*s/rad)')
    at.add_argument('--azimuth-kp', type=float, default=10.0,
                    help='azimuth rate-loop gain holding the rate (N*m*s/rad)')
    at.add_argument('--duration', type=float, default=10.0, help='simulated s per cell')
    at.add_argument('--output', default=None, help='PNG path (default runs/atlas-<time>.png)')
    at.add_argument('--workers', type=int, default=None,
                    help='simulate the rows on a local Dask cluster of N worker processes')
    at.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='simulate the rows on an existing Dask cluster')
    at.set_defaults(func=cmd_atlas)
    mc = sub.add_parser('montecarlo', help='a Monte Carlo campaign on the batch integrator '
                                           '(in-process or on a Dask cluster)')
    mc.add_argument('spec', help='campaign file (YAML; see irst_ros.analysis.campaign), or '
                                 'the name of one in config/campaigns (tolerances)')
    mc.add_argument('--output', default=None,
                    help='campaign directory (default runs/mc-<spec name>); an unfinished '
                         'campaign there resumes')
    mc.add_argument('--workers', type=int, default=None,
                    help='start a local Dask cluster of N worker processes')
    mc.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                    help='send the chunks to an existing Dask cluster')
    mc.set_defaults(func=cmd_montecarlo)
    lp = sub.add_parser('loops', help="margins, Bode, Nyquist and the MIMO view of a "
                                      "scenario's loops (no stack is started)")
    lp.add_argument('scenario', nargs='?', default='scan', help='scenario (default scan)')
    lp.add_argument('--omega', type=float, default=None,
                    help="azimuth rate of the operating point (rad/s; default: the "
                         "scenario's azimuth rate setpoint)")
    lp.add_argument('--delay-periods', type=int, default=0,
                    help='computation delay in controller periods (0 in lockstep)')
    lp.add_argument('--set', action='append', default=[], metavar='[NODE.]NAME=VALUE',
                    help='override a parameter, as irst up --set does; repeatable')
    lp.add_argument('--output', default=None,
                    help='report directory (default runs/loops-<scenario>-<time>)')
    lp.set_defaults(func=cmd_loops)
    ls = sub.add_parser('scenarios', help='list the scenarios')
    ls.set_defaults(func=cmd_scenarios)
    return parser


class Terminated(Exception):
    """SIGTERM, turned into an exception so that a run stops its nodes on the way out."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise Terminated


def main(argv: Sequence[str] | None = None) -> None:
    """Entry point of the ``irst`` command."""
    import signal

    from irst_ros.config import use_dds_defaults
    use_dds_defaults()   # before rclpy loads the middleware: the runner takes part too
    args = build_parser().parse_args(argv)
    # By default SIGTERM (timeout, systemd, a CI runner) ends Python at once and
    # orphans the node processes; as an exception it unwinds like Ctrl-C.
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        sys.exit(args.func(args))
    except KeyboardInterrupt:
        print('irst: interrupted; every node was stopped', file=sys.stderr)
        sys.exit(130)
    except Terminated:
        print('irst: terminated; every node was stopped', file=sys.stderr)
        sys.exit(143)
    except IrstError as exc:
        print(f'irst: {exc}', file=sys.stderr)
        sys.exit(2 if not type(exc).__name__ == 'NodeDied' else 3)


if __name__ == '__main__':
    main()
