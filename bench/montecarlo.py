"""Monte Carlo campaigns: samples per second in-process and on a two-worker LocalCluster,
the cluster's overhead, and what a chunk costs and carries (for scaling to N workers)."""

from __future__ import annotations

import json
import pickle
import tempfile
import time
from pathlib import Path

from common import Row

NAME = 'montecarlo'

SPEC = """\
campaign: {{scenario: scan, samples: {samples}, seed: 1, duration: {duration}, chunk: {chunk}}}
parameters:
  gimbal.I2B: {{distribution: normal, mean: 1.0, std: 0.1, relative: true}}
  gimbal.I1C: {{distribution: normal, mean: 1.0, std: 0.1, relative: true}}
  gimbal.c2: {{distribution: uniform, low: 0.7, high: 1.3, relative: true}}
  gimbal.c3: {{distribution: uniform, low: 0.7, high: 1.3, relative: true}}
  pitch_controller.kp: {{distribution: normal, mean: 1.0, std: 0.2, relative: true}}
  roll_controller.kd: {{distribution: loguniform, low: 0.5, high: 2.0}}
"""


def run(quick: bool = False) -> list[Row]:
    from distributed import Client, LocalCluster

    from irst_ros.analysis.campaign import CampaignSpec, run_campaign, run_chunk
    samples, chunk, duration = (1000, 250, 2.0) if quick else (4000, 1000, 5.0)
    work = Path(tempfile.mkdtemp(prefix='irst-mc-'))
    spec_file = work / 'campaign.yaml'
    spec_file.write_text(SPEC.format(samples=samples, duration=duration, chunk=chunk))
    spec = CampaignSpec.load(spec_file)
    steps = samples * duration * 1000.0

    start = time.perf_counter()
    run_campaign(spec, work / 'in-process', stream=open('/dev/null', 'w'))
    local = time.perf_counter() - start

    start = time.perf_counter()
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    client = Client(cluster)
    up = time.perf_counter() - start
    # The scheduler's cost per task: a round trip of tasks that do nothing.
    start = time.perf_counter()
    client.gather([client.submit(int, i, pure=False) for i in range(200)])
    per_task = (time.perf_counter() - start) / 200
    client.close()
    cluster.close()
    start = time.perf_counter()
    run_campaign(spec, work / 'dask', workers=2, stream=open('/dev/null', 'w'))
    on_dask = time.perf_counter() - start

    # One chunk's cost and what travels: the spec out, the results back.
    spec_json = (work / 'in-process' / 'campaign.json').read_text()
    start = time.perf_counter()
    result = run_chunk(spec_json, 0, chunk)
    chunk_s = time.perf_counter() - start
    back = len(pickle.dumps(result))
    # Scaling to N workers, at the scale: 10^6 samples x 10 s in chunks of 1000,
    # from the measured chunk cost (scaled by duration), scheduler cost per task and
    # result size (moved at an assumed 1 Gbit/s to the client, which writes them).
    big_chunks, big_chunk_s = 1000, chunk_s * (10.0 / duration) * (1000 / chunk)
    transfer = big_chunks * back * (1000 / chunk) * 8 / 1e9
    estimate = {n: up + -(-big_chunks // n) * big_chunk_s + big_chunks * per_task + transfer
                for n in (2, 8, 32, 128)}
    same = (json.loads((work / 'dask' / 'summary.json').read_text())['metrics'] ==
            json.loads((work / 'in-process' / 'summary.json').read_text())['metrics'])
    speedup = local / on_dask
    return [
        Row(NAME, f'{samples} samples x {duration:g} s of scan at 1 kHz, in-process',
            samples / local, 'samples/s', note=f'{steps / local / 1e6:.2f} M gimbal-periods/s '
                                               f'(4 RK4 substeps) with laws, metrics and the '
                                               f'linear verdict'),
        Row(NAME, 'the same on a 2-worker LocalCluster (start-up included)',
            samples / on_dask, 'samples/s', reference='in-process, same run',
            reference_value=samples / local,
            note=f'efficiency {speedup / 2:.2f} of 2 workers on 2 cores; cluster start-up '
                 f'{up:.1f} s; identical summary: {same}'),
        Row(NAME, f'one chunk of {chunk} samples', chunk_s, 's',
            note=f'{len(spec_json)} B out, {back / 1e3:.0f} kB back; scheduler '
                 f'{per_task * 1e3:.2f} ms per task'),
        Row(NAME, 'estimated 10^6 samples x 10 s (1000 chunks of 1000) on 32 workers',
            estimate[32] / 60, 'min', note=', '.join(f'{n} workers {v / 60:.1f} min'
                                                   for n, v in estimate.items())
            + f'; transfer {transfer:.1f} s, scheduling {big_chunks * per_task:.1f} s'),
    ]
