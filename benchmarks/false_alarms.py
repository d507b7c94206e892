"""Empirical false-alarm average run lengths (ARL0) of dpfdi's tests on simulated plant residuals.

Method
------
The thresholds come from :mod:`dpfdi.detect.calibration`, which measures each test's ARL0 on
white N(0, 1) noise. This benchmark checks that they hold on the residuals the product actually
tests: fault-free recordings of the simulated thruster, with transients.

1. Models are identified on a fault-free 600 s :class:`~dpfdi.plant.StepTest`, each from its
   own instrument-noise seed (``IDENTIFICATION_SEEDS``): a user's identification is one draw
   of the estimation error the thresholds allow for on average, so realisation ``k`` of every
   plant run is tested with model ``k mod len(IDENTIFICATION_SEEDS)``.
2. A handful of distinct 1-hour plant runs with transients are simulated (station keeping with
   large demand variations, one of them crossing zero thrust; the default ramps; a slow step
   test). Simulating is the slow part, so each plant run is read by many independent
   instrument-noise realisations (``measure(run, seed=k)``): the noise dominates the residual,
   the plant trajectory supplies the transients.
3. For each of the 6 pairs of groups the residual is normalised exactly as
   ``dpfdi.diagnosis._gather`` does, ``residual / (scale·sqrt(noise_variance))``, and whitened
   by the pair's whitener. Each test (mean CUSUM, variance CUSUM, drift GLR) runs over the whole
   innovation series of the recording, restarting from zero after each alarm (as
   :func:`dpfdi.detect.calibration.measure_run_length` does on white noise), at the threshold
   for the target ARL0 expressed in the whitened series' own samples, ``target / block``, as
   :func:`dpfdi.rules.sequential.test_residual` does. ``ARL0 = raw samples / alarms``, summed
   over the pairs and realisations of each test type. The relative statistical uncertainty of a
   figure is about ``1/sqrt(alarms)``.
4. The union of the 18 pair tests of one recording alarms when any of them does (once); every
   test then restarts at the alarm (its statistic is zeroed; it next sees the innovation of the
   block in progress). Its expected ARL0 is ``target / 18`` if the tests were independent;
   they are not (the three tests of one residual respond to the same excursions, and pairs that
   share a group share its noise), so the white-noise reference also runs the union on 6
   independent white streams with the pairs' blocks.
5. The whole diagnosis: :func:`dpfdi.diagnosis.diagnose` with ``DetectionSettings(run_length=
   target)`` on every 10-minute segment of 20 of the realisations (the recording length of
   ``benchmarks/diagnose_speed.py``; a 1-hour recording at 1e5 would alarm almost surely). It
   also runs the twin comparisons (3 distinct pairs × 3 tests: a device and its twin give the
   same verdict both ways) and the freeze tests (never triggered by noisy readings): 27 tests.
   Reported: the share of non-healthy verdicts (expected ``1 - exp(-L·27/target)`` for a segment
   of ``L`` samples, ``≈ L·27/target`` when small), the share of wrong "isolated" verdicts, and
   the diagnosis' ARL0 from its first alarms, ``sum(exposure) / alarms`` with exposure the
   samples up to the first alarm, or the segment length when healthy (the censored exponential
   estimate), against ``target / 27``.

The innovation series do not depend on the target, so they are computed once per realisation
and kept. Diagnostics printed after the tables help explain a miss:

* the white-noise reference: each test on white N(0, 1) at the threshold for a block of 10
  (isolates the calibration table from the residuals);
* per residual, the moments of its innovations pooled over all recordings (standard deviation,
  lag-1 and lag-2 autocorrelation, kurtosis): they should be 1, 0, 0, 3;
* a counterfactual: the same tests after dividing each pair's innovations by their pooled
  standard deviation, i.e. with the whitener's innovation level known exactly. What it leaves is
  due to correlation the whitener did not remove, non-Gaussianity and transients;
* per plant run: the ARL0s, the innovations' standard deviation, the RMS of the
  realisation-averaged normalised residual (the noise averages out; what stays is model error
  common to every realisation, i.e. transients and operating point), and the dispersion index of
  the number of realisations whose pair tests alarm in each 60 s bin, relative to the binomial
  (1 when alarms do not cluster at particular moments of the plant run).
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from itertools import combinations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from dpfdi.configuration import THRUSTER
from dpfdi.detect import DetectionSettings, first_alarm
from dpfdi.detect.base import SequentialTest
from dpfdi.detect.block_noise import NoiseWeights
from dpfdi.detect.calibration import TESTS, measure_run_length, threshold_for
from dpfdi.detect.decorrelate import Whitener
from dpfdi.diagnosis import diagnose
from dpfdi.identify import IdentifiedModel, identify
from dpfdi.plant import Profile, Ramp, StationKeeping, StepTest, simulate
from dpfdi.redundancy.groups import evaluate_groups
from dpfdi.rules.devices import twin_difference
from dpfdi.rules.residuals import normalised_pair
from dpfdi.rules.sequential import RESIDUAL_TESTS, residual_tests
from dpfdi.sensors import measure

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Key = tuple[str, ...]

#: Per-test ARL0 targets, in samples of the 10 Hz recording.
TARGETS: tuple[float, ...] = (1e5, 1e6)
#: Accepted relative deviation of an empirical ARL0 from its target.
TOLERANCE = 0.30
SAMPLE_RATE = 10.0
IDENTIFICATION_SECONDS = 600.0
IDENTIFICATION_SEEDS = (1, 2, 3, 4, 5, 6, 7, 8)
RUN_SECONDS = 3600.0
REALISATIONS = 56
#: Realisations of each plant run also diagnosed whole (diagnose() is the costly step).
DIAGNOSED_REALISATIONS = 20
SEGMENT_SECONDS = 600.0
#: Distinct tests of one diagnosis: 6 pairs × 3 and 3 twin pairs × 3 (freeze tests cannot fire).
DIAGNOSIS_TESTS = 27
#: White-noise reference: samples per test, and the block the threshold is set for.
REFERENCE_SAMPLES = 3_000_000
REFERENCE_BLOCK = 10
#: White-noise reference of the union: 1-hour pseudo-recordings of independent white streams.
REFERENCE_RECORDINGS = 100
#: Bin width [s] of the alarm-time histogram (clustering of alarms at moments of the run).
CLUSTER_BIN_SECONDS = 60.0

#: The plant runs: name → torque set-point profile. All start at rest.
RUNS: dict[str, Profile] = {
    "station 0.5±0.2": StationKeeping(demand=0.5, variation=0.2, correlation=20.0, seed=11),
    "station 0.2±0.3": StationKeeping(demand=0.2, variation=0.3, correlation=10.0, seed=12),
    "station 0.7±0.15": StationKeeping(demand=0.7, variation=0.15, correlation=40.0, seed=13),
    "ramp": Ramp(),
    "steps dwell 60 s": StepTest(dwell=60.0),
}

@dataclass(frozen=True)
class Stream:
    """Whitened innovations of one residual of one recording.

    ``ends`` are the raw sample indices of the blocks' last samples; only finite innovations
    are kept (the invalid ones sit at the recording's ends).
    """

    name: str
    block: int
    ends: IntArray
    innovations: FloatArray
    whitener: Whitener | None = None

    @property
    def samples(self) -> int:
        """Raw samples the innovations cover."""
        return len(self.innovations) * self.block

    def scaled(self, factor: float) -> Stream:
        """The same stream with innovations divided by ``factor``."""
        return Stream(self.name, self.block, self.ends, self.innovations / factor, self.whitener)


@dataclass(frozen=True)
class Recording:
    """The streams of one noise realisation of one plant run."""

    run: str
    pairs: list[Stream]
    twins: list[Stream]
    valid_samples: int


@dataclass
class Tally:
    """Alarm counts and the raw samples they were observed over, by key."""

    samples: dict[Key, int] = field(default_factory=lambda: defaultdict(int))
    alarms: dict[Key, int] = field(default_factory=lambda: defaultdict(int))

    def add(self, key: Key, samples: int, alarms: int) -> None:
        self.samples[key] += samples
        self.alarms[key] += alarms

    def run_length(self, key: Key) -> float:
        """Empirical ARL0: samples per alarm (infinite without alarms)."""
        alarms = self.alarms[key]
        return self.samples[key] / alarms if alarms else math.inf

    def cell(self, key: Key, expected: float) -> str:
        """``ratio (alarms)`` for a detail table."""
        return f"{self.run_length(key) / expected:.2f} ({self.alarms[key]})"


@dataclass
class DiagnosisTally:
    """Verdicts of :func:`diagnose` on fault-free segments, and the exposure to a first alarm."""

    segments: int = 0
    exposure: int = 0
    verdicts: dict[str, int] = field(default_factory=lambda: defaultdict(int))


@dataclass
class Moments:
    """Running sums for the innovations' moments."""

    count: int = 0
    square: float = 0.0
    lag1: float = 0.0
    lag2: float = 0.0
    fourth: float = 0.0

    def add(self, x: FloatArray) -> None:
        self.count += len(x)
        self.square += float(x @ x)
        self.lag1 += float(x[1:] @ x[:-1])
        self.lag2 += float(x[2:] @ x[:-2])
        self.fourth += float(np.sum(x**4))

    @property
    def std(self) -> float:
        return math.sqrt(self.square / self.count)


def whitened(
    name: str, normalised: FloatArray, valid: NDArray[np.bool_] | None, whitener: Whitener,
    weights: NoiseWeights | None = None,
) -> Stream:
    """Block-average and prewhiten a normalised residual, keeping the finite innovations."""
    ends, innovations = whitener.transform(normalised, valid, weights)
    finite = np.isfinite(innovations)
    return Stream(name, whitener.block, ends[finite], innovations[finite], whitener)


def recording_streams(
    run: str, table: pd.DataFrame, model: IdentifiedModel
) -> tuple[Recording, FloatArray]:
    """The 6 pair streams and 3 twin streams of a recording, and the normalised pair residuals.

    Pair residuals are normalised as ``dpfdi.diagnosis._gather`` does (zero where invalid).
    """
    outputs = evaluate_groups(table, model, THRUSTER)
    pairs: list[Stream] = []
    normalised_all = []
    for i, j in combinations(range(len(THRUSTER.groups)), 2):
        calibration = model.pair(outputs.names[i], outputs.names[j])
        normalised, weights = normalised_pair(outputs, model, i, j, calibration.scale)
        normalised_all.append(np.where(outputs.valid, normalised, 0.0))
        name = f"{outputs.names[i]}|{outputs.names[j]}"
        pairs.append(whitened(name, normalised, outputs.valid, calibration.whitener, weights))
    twins: list[Stream] = []
    seen: set[frozenset[str]] = set()
    for device in THRUSTER.instruments:
        twin = THRUSTER.twins.get(device)
        if twin is None or frozenset((device, twin)) in seen:
            continue
        seen.add(frozenset((device, twin)))
        difference = twin_difference(table, model, device, twin)
        whitener = model.pair(device, twin).whitener
        twins.append(whitened(f"{device}|{twin}", difference, None, whitener))
    recording = Recording(run, pairs, twins, int(outputs.valid.sum()))
    return recording, np.vstack(normalised_all)


def alarms_with_restart(test: SequentialTest, values: FloatArray) -> IntArray:
    """Indices of every alarm of ``test`` over ``values``, restarting it after each alarm."""
    alarms: list[int] = []
    position = 0
    chunk = 4096
    test.reset()
    while position < len(values):
        piece = values[position : position + chunk]
        index = first_alarm(test.run(piece), test.threshold)
        if index is None:
            position += len(piece)
            chunk = min(2 * chunk, 1 << 20)
            continue
        alarms.append(position + index)
        position += index + 1
        test.reset()
    return np.asarray(alarms, dtype=np.int64)


def union_alarms(streams: Sequence[Stream], tests: Sequence[dict[str, SequentialTest]]) -> IntArray:
    """Raw sample indices of the alarms of the union of every test of every stream.

    After an alarm at raw sample ``T`` every test restarts from zero and next sees the
    innovation of the first block ending after ``T``. The streams advance together through
    windows of raw samples (doubling while no test alarms), each test continuing its state.
    """
    alarms: list[int] = []
    last_end = max(int(stream.ends[-1]) for stream in streams if len(stream.ends))
    position = -1
    window = 2048
    for stream_tests in tests:
        for test in stream_tests.values():
            test.reset()
    while position < last_end:
        window_end = position + window
        earliest: int | None = None
        for stream, stream_tests in zip(streams, tests, strict=True):
            start = int(np.searchsorted(stream.ends, position, side="right"))
            stop = int(np.searchsorted(stream.ends, window_end, side="right"))
            if start >= stop:
                continue
            values = stream.innovations[start:stop]
            for test in stream_tests.values():
                index = first_alarm(test.run(values), test.threshold)
                if index is not None:
                    at = int(stream.ends[start + index])
                    earliest = at if earliest is None else min(earliest, at)
        if earliest is None:
            position = window_end
            window = min(2 * window, 1 << 20)
            continue
        alarms.append(earliest)
        position = earliest
        window = 2048
        for stream_tests in tests:
            for test in stream_tests.values():
                test.reset()
    return np.asarray(alarms, dtype=np.int64)


def build_tests(stream: Stream, target: float) -> dict[str, SequentialTest]:
    """The three tests at the thresholds for ``target`` raw samples, as ``test_residual`` sets
    (through the stream's whitener, which allows for its estimation error)."""
    return residual_tests(stream.whitener or Whitener(stream.block, (), 1.0), target)


def count_alarms(
    recording: Recording, pairs: Sequence[Stream], target: float, tally: Tally, label: str,
    histogram: FloatArray | None = None,
) -> None:
    """Tally each pair test and the union of the pair tests of one recording at ``target``.

    Keys: ``(label, target, test)``, ``(label, target, pair, test)``,
    ``(label, target, run, test)``, with ``test = "union"`` for the union. When ``histogram`` is
    given, each bin holding at least one union alarm of this recording is incremented.
    """
    key = f"{target:g}"
    for stream in pairs:
        for name, test in build_tests(stream, target).items():
            found = len(alarms_with_restart(test, stream.innovations))
            tally.add((label, key, name), stream.samples, found)
            tally.add((label, key, stream.name, name), stream.samples, found)
            tally.add((label, key, recording.run, name), stream.samples, found)
    union = union_alarms(pairs, [build_tests(stream, target) for stream in pairs])
    tally.add((label, key, "union"), recording.valid_samples, len(union))
    tally.add((label, key, recording.run, "union"), recording.valid_samples, len(union))
    if histogram is not None and len(union):
        bins = np.unique(union // int(CLUSTER_BIN_SECONDS * SAMPLE_RATE))
        histogram[bins[bins < len(histogram)]] += 1.0


def white_union(blocks: Sequence[int], target: float, seed: int) -> tuple[float, int]:
    """ARL0 and alarms of the union of the pair tests on independent white innovations.

    Each of :data:`REFERENCE_RECORDINGS` 1-hour pseudo-recordings has one white N(0, 1)
    stream per pair, with that pair's block: the union's ARL0 when every test is exactly
    calibrated, with the dependence between the three tests of one stream but none between
    the pairs.
    """
    rng = np.random.default_rng(seed)
    samples = int(RUN_SECONDS * SAMPLE_RATE)
    alarms = 0
    for _ in range(REFERENCE_RECORDINGS):
        streams = []
        for block in blocks:
            count = samples // block
            ends = np.arange(1, count + 1, dtype=np.int64) * block - 1
            streams.append(Stream("white", block, ends, rng.standard_normal(count)))
        found = union_alarms(streams, [build_tests(stream, target) for stream in streams])
        alarms += len(found)
    total = REFERENCE_RECORDINGS * samples
    return (total / alarms if alarms else math.inf), alarms


def diagnose_segments(
    table: pd.DataFrame, model: IdentifiedModel, tallies: dict[float, DiagnosisTally]
) -> None:
    """Run :func:`diagnose` on every whole segment of the recording, at every target."""
    segment = int(SEGMENT_SECONDS * SAMPLE_RATE)
    for start in range(0, len(table) - segment + 1, segment):
        piece = table.iloc[start : start + segment].reset_index(drop=True)
        first_time = float(piece["time"].iloc[0])
        for target, tally in tallies.items():
            verdict = diagnose(piece, model, THRUSTER,
                               settings=DetectionSettings(run_length=target))
            tally.segments += 1
            tally.verdicts[verdict.status] += 1
            if verdict.detected_at is None:
                tally.exposure += segment
            else:
                tally.exposure += int(round((verdict.detected_at - first_time) * SAMPLE_RATE)) + 1


def status(ratio: float) -> str:
    """PASS when ``ratio`` is within the tolerance of 1."""
    return "PASS" if abs(ratio - 1.0) <= TOLERANCE else "FAIL"


def format_arl(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.3g}"


def print_main_table(target: float, tally: Tally, label: str, title: str) -> None:
    key = f"{target:g}"
    print(f"\n{title}: ARL0 target {target:.0e} samples per test (10 Hz), "
          f"tolerance ±{TOLERANCE:.0%}")
    header = f"{'test':<24}{'target':>10}{'empirical':>12}{'alarms':>8}{'ratio':>8}  verdict"
    print(header)
    print("-" * len(header))
    pair_tests = 6 * len(RESIDUAL_TESTS)
    rows = [(name, name, target) for name in RESIDUAL_TESTS]
    rows.append((f"union of {pair_tests} pair tests", "union", target / pair_tests))
    for title_name, name, expected in rows:
        empirical = tally.run_length((label, key, name))
        ratio = empirical / expected
        print(f"{title_name:<24}{expected:>10.3g}{format_arl(empirical):>12}"
              f"{tally.alarms[(label, key, name)]:>8}{ratio:>8.2f}  {status(ratio)}")


def main() -> None:
    started = time.perf_counter()
    identification = simulate(StepTest(), IDENTIFICATION_SECONDS, sample_rate=SAMPLE_RATE)
    models = [identify(measure(identification, seed=seed), THRUSTER)
              for seed in IDENTIFICATION_SEEDS]
    model = models[0]
    recordings: list[Recording] = []
    moments: dict[str, Moments] = defaultdict(Moments)
    run_moments: dict[str, Moments] = defaultdict(Moments)
    common: dict[str, float] = {}
    diagnoses = {target: DiagnosisTally() for target in TARGETS}
    simulation_seconds = 0.0
    for run_index, (run_name, profile) in enumerate(RUNS.items()):
        tick = time.perf_counter()
        run = simulate(profile, RUN_SECONDS, sample_rate=SAMPLE_RATE)
        simulation_seconds += time.perf_counter() - tick
        residual_sum = np.zeros((6, len(run.time)))
        for realisation in range(REALISATIONS):
            table = measure(run, seed=10_000 * (run_index + 1) + realisation)
            model = models[realisation % len(models)]
            recording, normalised = recording_streams(run_name, table, model)
            recordings.append(recording)
            residual_sum += normalised
            for stream in recording.pairs + recording.twins:
                moments[stream.name].add(stream.innovations)
            for stream in recording.pairs:
                run_moments[run_name].add(stream.innovations)
            if realisation < DIAGNOSED_REALISATIONS:
                diagnose_segments(table, model, diagnoses)
        # The noise averages out over the realisations; what stays is common to them: model error.
        mean = residual_sum[:, 50:-50] / REALISATIONS
        excess = np.mean(mean**2, axis=1) - 1.0 / REALISATIONS
        common[run_name] = float(np.sqrt(np.maximum(excess, 0.0)).max())
    data_done = time.perf_counter()

    pair_names = [stream.name for stream in recordings[0].pairs]
    twin_names = [stream.name for stream in recordings[0].twins]
    tally = Tally()
    bins = int(math.ceil(RUN_SECONDS / CLUSTER_BIN_SECONDS))
    histograms = {name: np.zeros(bins) for name in RUNS}
    for recording in recordings:
        rescaled = [stream.scaled(moments[stream.name].std) for stream in recording.pairs]
        for target in TARGETS:
            histogram = histograms[recording.run] if target == TARGETS[0] else None
            count_alarms(recording, recording.pairs, target, tally, "as is", histogram)
            count_alarms(recording, rescaled, target, tally, "rescaled")
            for stream in recording.twins:
                for name, test in build_tests(stream, target).items():
                    found = len(alarms_with_restart(test, stream.innovations))
                    tally.add(("as is", f"{target:g}", stream.name, name), stream.samples, found)
    tests_done = time.perf_counter()

    samples = REALISATIONS * len(RUNS) * int(RUN_SECONDS * SAMPLE_RATE)
    print("False-alarm ARL0 of dpfdi's tests on fault-free simulated recordings with transients")
    print(f"models: {len(models)} identifications on a fault-free {IDENTIFICATION_SECONDS:.0f} s "
          f"StepTest() (noise seeds {', '.join(map(str, IDENTIFICATION_SEEDS))}); realisation k "
          f"uses model k mod {len(models)}; whitener block of each pair (first model): "
          + ", ".join(f"{name} {stream.block}" for name, stream in
                      zip(pair_names, recordings[0].pairs, strict=True)))
    print(f"data: {len(RUNS)} plant runs × {REALISATIONS} noise realisations × "
          f"{int(RUN_SECONDS * SAMPLE_RATE)} samples ({RUN_SECONDS / 3600:.0f} h at "
          f"{SAMPLE_RATE:g} Hz) = {samples:.4g} samples per pair, "
          f"{6 * samples:.4g} pair-samples per test type")
    for name, profile in RUNS.items():
        print(f"  {name:<18}{profile!r}")
    for target in TARGETS:
        print_main_table(target, tally, "as is", "Pair tests")
    print("(the union's target / 18 treats the 18 tests as independent; the three tests of one "
          "residual tend to alarm together and pairs share groups, so exactly calibrated tests "
          "give a longer union ARL0: see the white-noise reference below)")

    print(f"\nWhole diagnosis: diagnose() on every {SEGMENT_SECONDS:.0f} s segment of "
          f"{DIAGNOSED_REALISATIONS} realisations per run, DetectionSettings(run_length=target), "
          f"{DIAGNOSIS_TESTS} distinct tests; expected non-healthy share 1 - exp(-L·27/target)")
    print(f"{'target':>8}{'segments':>10}{'non-healthy':>13}{'expected':>10}{'isolated':>10}"
          f"{'ambiguous':>11}{'ARL0':>9}{'expected':>10}{'alarms':>8}{'ratio':>7}  verdict")
    segment = SEGMENT_SECONDS * SAMPLE_RATE
    for target, diagnosis in diagnoses.items():
        alarms = diagnosis.segments - diagnosis.verdicts["healthy"]
        arl = diagnosis.exposure / alarms if alarms else math.inf
        ratio = arl / (target / DIAGNOSIS_TESTS)
        print(f"{target:>8.0e}{diagnosis.segments:>10}{alarms / diagnosis.segments:>13.3f}"
              f"{1.0 - math.exp(-segment * DIAGNOSIS_TESTS / target):>10.3f}"
              f"{diagnosis.verdicts['isolated'] / diagnosis.segments:>10.4f}"
              f"{diagnosis.verdicts['ambiguous'] / diagnosis.segments:>11.3f}{format_arl(arl):>9}"
              f"{target / DIAGNOSIS_TESTS:>10.3g}{alarms:>8}{ratio:>7.2f}  {status(ratio)}")

    for target in TARGETS:
        print_main_table(target, tally, "rescaled",
                         "Counterfactual, each pair's innovations divided by their pooled std")

    print(f"\nWhite-noise reference: each test on {REFERENCE_SAMPLES:.0e} white N(0, 1) values, "
          f"restart after alarm, threshold for target / {REFERENCE_BLOCK} blocks")
    print(f"{'test':<10}{'target':>8}{'threshold':>11}{'ARL0 [blocks]':>15}{'alarms':>8}"
          f"{'ratio':>8}")
    for offset, target in enumerate(TARGETS):
        for k, name in enumerate(RESIDUAL_TESTS):
            # The calibrated parameter of the test (the mean's is a log component ARL0).
            threshold = threshold_for(name, target / REFERENCE_BLOCK)
            factory = TESTS[name][0]
            arl, alarms = measure_run_length(
                factory, threshold, REFERENCE_SAMPLES, seed=77 + 10 * offset + k
            )
            arl = arl if alarms else math.inf
            print(f"{name:<10}{target:>8.0e}{threshold:>11.3f}{format_arl(arl):>15}{alarms:>8}"
                  f"{arl * REFERENCE_BLOCK / target:>8.2f}")
    blocks = [stream.block for stream in recordings[0].pairs]
    pair_tests = 6 * len(RESIDUAL_TESTS)
    print(f"union of the {pair_tests} pair tests on 6 independent white streams with the pairs' "
          f"blocks, {REFERENCE_RECORDINGS} 1-hour recordings, against target / {pair_tests}:")
    for offset, target in enumerate(TARGETS):
        arl, alarms = white_union(blocks, target, seed=500 + offset)
        print(f"{'union':<10}{target:>8.0e}{'':>11}{format_arl(arl):>15}{alarms:>8}"
              f"{arl * pair_tests / target:>8.2f}  (ARL0 in raw samples)")

    print("\nPer residual: innovation moments over all recordings, and empirical ARL0 / target "
          "(alarms); the twins are the diagnosis' device comparisons, not in the tables above")
    columns = [(t, name) for t in TARGETS for name in RESIDUAL_TESTS]
    print(f"{'residual':<11}{'block':>6}{'std':>7}{'rho1':>7}{'rho2':>7}{'kurt':>6}"
          + "".join(f"{f'{name} {t:.0e}':>16}" for t, name in columns))
    for name in pair_names + twin_names:
        m = moments[name]
        block = models[0].pair(*name.split("|")).whitener.block
        cells = "".join(f"{tally.cell(('as is', f'{t:g}', name, test), t):>16}"
                        for t, test in columns)
        print(f"{name:<11}{block:>6}{m.std:>7.3f}{m.lag1 / m.square:>7.3f}"
              f"{m.lag2 / m.square:>7.3f}{m.fourth * m.count / m.square**2:>6.2f}{cells}")

    print("\nPer plant run: empirical ARL0 / target (alarms), pair tests as is; std = pooled "
          "std of the pairs' innovations; common = largest RMS over the pairs of the "
          "realisation-averaged normalised residual; dispersion of the number of realisations "
          f"alarming per {CLUSTER_BIN_SECONDS:.0f} s bin at {TARGETS[0]:.0e} (binomial: 1)")
    names = [*RESIDUAL_TESTS, "union"]
    print(f"{'run':<18}{'std':>7}{'common':>8}{'disp.':>7}"
          + "".join(f"{f'{name} {t:.0e}':>15}" for t in TARGETS for name in names))
    for run_name in RUNS:
        counts = histograms[run_name]
        share = counts.mean() / REALISATIONS
        dispersion = counts.var(ddof=1) / max(counts.mean() * (1.0 - share), 1e-12)
        cells = ""
        for t in TARGETS:
            for name in names:
                expected = t / (6 * len(RESIDUAL_TESTS)) if name == "union" else t
                cells += f"{tally.cell(('as is', f'{t:g}', run_name, name), expected):>15}"
        print(f"{run_name:<18}{run_moments[run_name].std:>7.3f}{common[run_name]:>8.3f}"
              f"{dispersion:>7.2f}{cells}")
    finished = time.perf_counter()
    print(f"\nrun time {finished - started:.0f} s: plant simulation {simulation_seconds:.0f} s, "
          f"residuals and diagnose() {data_done - started - simulation_seconds:.0f} s, "
          f"sequential tests {tests_done - data_done:.0f} s, "
          f"white-noise reference {finished - tests_done:.0f} s")


if __name__ == "__main__":
    main()
