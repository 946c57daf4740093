"""Training the stance model on contiguous time blocks, and using it on a recording.

Split (no leakage): each recording is cut into a training block and a held-out test block
(:func:`sledmj.imu.windows.split_blocks`; by default the last 45 % is held out, with a 0.5 s
guard gap). Training windows are drawn only from inside training blocks; nothing of the test
block -- labels or IMU windows -- is read while training, and the model file records both blocks,
so ``evaluate`` can refuse to score a model on samples it was trained on. Features are
standardised with each recording's own IMU mean and SD over the whole recording (label-free,
and exactly what prediction on a new recording does; :mod:`sledmj.imu.windows`).

Loss, for stance/swing imbalance (feet are on the ground only ~23 % of the time): per-limb
binary cross-entropy with ``pos_weight = swing / stance`` samples of that limb in the training
data, so both classes weigh the same, plus a soft Dice term (``1 - 2 sum(p y) / (sum p + sum y)``
per limb and window), which scores the overlap of predicted and true stance directly -- the
quantity the IoU target measures -- and is insensitive to how much swing surrounds it. A
``ModelConfig(hind_order=True)`` network's two hind-order outputs get the same loss on their own
targets, masked where a hind footfall's order is undefined (:mod:`sledmj.imu.hindorder`).

Optimisation: AdamW with a one-cycle learning rate, random windows of ``window_s`` seconds
(batches of ``batch``), random per-channel gain and noise as augmentation, a fixed seed
(``torch.manual_seed`` and one numpy Generator; the same torch build and thread count give the
same weights) and a fixed number of steps -- no early stopping, so training needs no
validation data and never looks at the test block. ``members = m`` trains an ensemble of ``m``
such networks (seeds ``seed`` .. ``seed + m - 1``) at once in worker processes, their
probabilities averaged; ``threshold="calibrated"`` cuts labels at ``w / (1 + w)`` per limb,
which undoes the class weight's shift of the decision boundary (:class:`TrainConfig`). How the
defaults (three members on 1 s windows, threshold 0.5) were chosen: ``docs/imu-experiments.md``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from sledmj.imu.model import HIND, ModelConfig, StanceModel, StanceNet, TrainedRecording, n_parameters
from sledmj.imu.frame import (Alignment, canonical_imu, mirror_features, mirror_stance,
                              recording_alignment, to_canonical_clock)
from sledmj.imu.hindedges import edge_weighted_ce, hind_edge_mask
from sledmj.imu.hindonset import check_config as check_hind_gap, hind_gap_loss
from sledmj.imu.hindorder import order_loss, order_targets
from sledmj.imu.sampling import gait_start_weights, stretched_window
from sledmj.imu.windows import Block, Standardiser, features, imu_matrix, samples_for, split_blocks

if TYPE_CHECKING:
    from sledmj.data.recording import Recording


@dataclass(frozen=True)
class TrainConfig:
    """Training settings (all stored in the model file).

    Attributes:
        test_fraction: share of each recording held out as its test block (0: train on all).
        test_at: ``"end"`` or ``"start"``: where the test block lies.
        guard_s: gap between the blocks, s (belongs to neither).
        window_s: training window length, s.
        batch: windows per step.
        steps: optimiser steps.
        lr: peak learning rate (one-cycle schedule).
        weight_decay: AdamW weight decay.
        balance_power: cross-entropy ``pos_weight = (swing / stance) ** balance_power`` per limb
            (1: stance and swing samples weigh the same; 0: plain cross-entropy).
        dice_weight: weight of the soft Dice term next to the weighted cross-entropy.
        gain_sd: SD of the random per-channel gain (augmentation; 0 to switch off).
        noise_sd: SD of added Gaussian noise, in standardised units.
        stretch: random time stretch of each window by up to this fraction (0: none; see
            :func:`sledmj.imu.sampling.stretched_window`).
        gait_balance: draw window starts with probability ``1 / max(n_g, gait_floor)``, ``g`` the
            gait of the labelled stride at the window's centre and ``n_g`` that gait's strides in
            the source (a mirrored copy counts its own, mirrored gaits), so rare gaits are seen
            as often as common ones (:func:`sledmj.imu.sampling.gait_start_weights`).
        gait_floor: the smallest stride count a gait's weight uses (caps a rare gait's share).
        ema_decay: if > 0, the final weights are an exponential moving average of the
            iterates with this decay per step.
        seed: seed of every random choice (weights, windows, augmentation, dropout); ensemble
            member ``k`` uses ``seed + k``.
        members: networks in the ensemble (each trained from its own seed, probabilities
            averaged; trained in parallel processes when > 1).
        threads: torch CPU threads (per member).
        mirror: mirror augmentation: a mirrored copy of every training recording (lateral IMU
            channels negated, left and right limbs swapped; :mod:`sledmj.imu.frame`), drawn as
            often as the original, so the model sees both leads of every gallop.
        pair_mirror: also a copy of each source (original and mirrored) with only the fore pair's
            part of every clean stride mirrored (:mod:`sledmj.imu.pairs`): the other gait family
            (transverse <-> rotary) with the hind half of each stride unchanged.
        hind_edge_weight: if > 0, the cross-entropy of the hind limbs' samples within
            ``hind_edge_radius`` samples of a labelled hind touchdown or liftoff counts ``1 + w``
            times (:mod:`sledmj.imu.hindedges`; 0, the recipe: off).
        hind_edge_radius: samples on each side of a hind label edge that ``hind_edge_weight`` marks.
        hind_gap_weight, hind_gap_radius: if the weight is > 0, it times a soft-onset loss on each labelled hind
            touchdown pair's gap, onsets sought within the radius, samples (:mod:`sledmj.imu.hindonset`; 0: off).
        canonical: put every recording into the canonical harness frame and label clock
            (:func:`sledmj.imu.frame.recording_alignment`) before training and prediction.
        threshold: stance when the probability is at least this (:func:`binarise`), or
            ``"calibrated"``: per limb ``w / (1 + w)`` with ``w`` that limb's ``pos_weight``.
            Weighted cross-entropy is minimised by ``p / (1 - p) = w q / (1 - q)`` (``q`` the
            true stance probability), so ``p = 0.5`` is the boundary ``q = 1 / (1 + w)`` (~0.23:
            stance too long), and ``p = w / (1 + w)`` is ``q = 0.5``.
        min_stance, min_swing: shortest stance and swing runs kept (:func:`binarise`).
        predict_window_factor: prediction windows are this many training windows long.
        predict_crop_s: window ends dropped when stitching predictions, s.
        max_minutes: stop early (and say so) if training runs longer than this.
    """

    test_fraction: float = 0.45
    test_at: str = "end"
    guard_s: float = 0.5
    window_s: float = 1.0
    batch: int = 32
    steps: int = 1200
    lr: float = 3e-3
    weight_decay: float = 1e-4
    balance_power: float = 1.0
    dice_weight: float = 1.0
    gain_sd: float = 0.1
    noise_sd: float = 0.05
    stretch: float = 0.0
    gait_balance: bool = False
    gait_floor: int = 20
    ema_decay: float = 0.0
    seed: int = 0
    members: int = 3
    threads: int = 1
    mirror: bool = True
    pair_mirror: bool = False
    hind_edge_weight: float = 0.0
    hind_edge_radius: int = 2
    hind_gap_weight: float = 0.0
    hind_gap_radius: int = 6
    canonical: bool = True
    threshold: float | str = 0.5
    min_stance: int = 3
    min_swing: int = 3
    predict_window_factor: float = 2.0
    predict_crop_s: float = 0.25
    max_minutes: float = 10.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.test_fraction < 1.0:
            raise ValueError(f"test_fraction must be in [0, 1), got {self.test_fraction!r}")
        if self.test_at not in ("end", "start"):
            raise ValueError(f"test_at must be 'end' or 'start', got {self.test_at!r}")
        for name in ("window_s", "lr", "max_minutes", "predict_window_factor"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not (0.0 <= self.stretch < 1.0 and 0.0 <= self.ema_decay < 1.0):
            raise ValueError(f"stretch and ema_decay must be in [0, 1), got {self.stretch!r}, {self.ema_decay!r}")
        ok = self.threshold == "calibrated" if isinstance(self.threshold, str) else 0.0 < self.threshold < 1.0
        if not ok:
            raise ValueError(f"threshold must be a number in (0, 1) or 'calibrated', got {self.threshold!r}")
        if self.gait_balance and self.stretch:
            raise ValueError("gait_balance and stretch cannot be combined")
        if self.hind_edge_weight < 0 or self.hind_edge_radius < 1 or (self.hind_edge_weight and self.stretch):
            raise ValueError(f"hind_edge_weight must be >= 0 (not with stretch) and hind_edge_radius >= 1, got "
                             f"{self.hind_edge_weight!r}, {self.hind_edge_radius!r}")
        check_hind_gap(self.hind_gap_weight, self.hind_gap_radius)
        for name in ("batch", "steps", "threads", "members", "gait_floor"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class TrainResult:
    """A trained model and how training went.

    Attributes:
        model: the trained model (eval mode).
        seconds: wall-clock training time, s.
        steps_done: optimiser steps taken (< ``steps`` only if ``max_minutes`` stopped it).
        loss_history: per member, the mean loss of each block of 50 steps.
        n_parameters: trainable parameters (all members).
        message: one line on how it ended.
    """

    model: StanceModel
    seconds: float
    steps_done: int
    loss_history: tuple[tuple[float, ...], ...]
    n_parameters: int
    message: str


@dataclass(frozen=True, eq=False)
class _Source:
    x: np.ndarray  # (n, 6) features
    y: np.ndarray  # (n, 4) float32 stance
    block: Block
    record: TrainedRecording
    start_p: np.ndarray | None = None  # probabilities of window starts block.start ... (gait_balance)
    edge: np.ndarray | None = None  # (n, 4) hind-edge mask (hind_edge_weight)
    order: np.ndarray | None = None  # (n, 4): hind-order targets (2) and their mask (2) (ModelConfig.hind_order)


def decision_threshold(rule: float | str, pos_weight: torch.Tensor) -> float | list[float]:
    """The stance threshold a model uses: ``rule`` itself, or per limb ``w / (1 + w)`` for ``"calibrated"``."""
    if rule == "calibrated":
        w = pos_weight.double()
        return [float(v) for v in w / (1.0 + w)]
    return float(rule)


def plan_split(recording: Recording, config: TrainConfig) -> tuple[Block, Block | None]:
    """``(train, test)`` blocks of a recording under ``config`` (test None when ``test_fraction`` is 0)."""
    n = recording.n_samples
    if config.test_fraction == 0:
        return Block(0, n), None
    guard = samples_for(config.guard_s, recording.measured_rate_hz) if config.guard_s > 0 else 0
    return split_blocks(n, config.test_fraction, test_at=config.test_at, guard=guard)


def canonical_features(recording: Recording, alignment: Alignment | None) -> np.ndarray:
    """``(n, 6)`` float32 features in the canonical frame (``alignment`` None: the raw frame, :func:`features`)."""
    if alignment is None:
        return features(recording)
    raw = canonical_imu(imu_matrix(recording), alignment)
    return Standardiser.fit(raw, source=str(recording.path)).apply(raw)


def _sources(recordings: Sequence[Recording], config: TrainConfig, window: Callable[[Recording], int],
             alignments: Sequence[Alignment | None] | None = None, *, hind_order: bool = False) -> list[_Source]:
    out = []
    alignments = alignments or [None] * len(recordings)
    for rec, al in zip(recordings, alignments):
        train_block, test_block = plan_split(rec, config)
        if len(train_block) < window(rec) * (1 + config.stretch) + 2:
            raise ValueError(
                f"{rec.path}: training block of {len(train_block)} samples is shorter than one "
                f"{config.window_s} s window; lower --window-s or --test-fraction"
            )
        record = TrainedRecording(file=Path(rec.path).name, name=rec.name, n_samples=rec.n_samples,
                                  train_block=(train_block.start, train_block.stop),
                                  test_block=(test_block.start, test_block.stop) if test_block else None)
        x = canonical_features(rec, al)
        y = rec.stance.astype(np.float32)
        if al is not None:
            shift = al.label_shift(rec.measured_rate_hz)
            guard = samples_for(config.guard_s, rec.measured_rate_hz) if config.guard_s > 0 else 0
            if test_block is not None and abs(shift) > guard:
                raise ValueError(f"{rec.path}: the label clock shift of {shift} samples is larger than the guard gap "
                                 f"({guard} samples); raise --guard-s")
            y = to_canonical_clock(y, al, rec.measured_rate_hz)
        copies = [(x, y)] + ([(mirror_features(x), np.ascontiguousarray(mirror_stance(y)))] if config.mirror else [])
        if config.pair_mirror:
            from sledmj.imu.pairs import pair_mirrored

            copies += [pair_mirrored(cx, cy, rec.rate_hz)[:2] for cx, cy in copies]
        for cx, cy in copies:
            p = (gait_start_weights(cy, train_block, window(rec), rec.rate_hz, config.gait_floor)
                 if config.gait_balance else None)
            edge = hind_edge_mask(cy, config.hind_edge_radius) if config.hind_edge_weight else None
            order = np.concatenate(order_targets(cy), axis=1) if hind_order else None
            out.append(_Source(x=cx, y=cy, block=train_block, record=record, start_p=p, edge=edge, order=order))
    return out


def _loss(logits: torch.Tensor, y: torch.Tensor, pos_weight: torch.Tensor, dice_weight: float,
          ce: torch.Tensor | None = None) -> torch.Tensor:
    """Weighted cross-entropy (``ce`` in its place where given: :func:`~sledmj.imu.hindedges.edge_weighted_ce`)
    plus ``dice_weight`` times the soft Dice loss."""
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, y, pos_weight=pos_weight) if ce is None else ce
    if not dice_weight:
        return bce
    p = torch.sigmoid(logits)
    inter = (p * y).sum(dim=1)
    dice = 1.0 - (2.0 * inter + 1.0) / (p.sum(dim=1) + y.sum(dim=1) + 1.0)
    return bce + dice_weight * dice.mean()


@dataclass(frozen=True, eq=False)
class _Member:
    """What one member's training returns (picklable: it crosses process boundaries)."""

    state: dict[str, torch.Tensor]
    seconds: float
    steps_done: int
    loss_history: tuple[float, ...]
    message: str


def _fit_member(sources: list[_Source], length: int, pos_weight: torch.Tensor, weights: np.ndarray, config: TrainConfig,
                model_config: ModelConfig, seed: int, progress: Callable[[str], None] | None,
                orphaned: Callable[[], bool] | None = None) -> _Member:
    """Train one network from ``seed`` (its weights, windows, augmentation and dropout).

    ``orphaned`` (worker processes): checked every step; when it turns true the process that
    asked for this member is gone and training stops at once.
    """
    torch.set_num_threads(config.threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = StanceNet(model_config)
    opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=config.lr, total_steps=config.steps, pct_start=0.15)
    t0 = time.perf_counter()
    history, running, message = [], [], f"finished {config.steps} steps"
    step = 0
    ema = [p.detach().clone() for p in net.parameters()] if config.ema_decay else None
    net.train()
    for step in range(1, config.steps + 1):
        if orphaned is not None and orphaned():
            raise SystemExit("sledmj.imu: the training process that started this worker has exited")
        which = rng.choice(len(sources), size=config.batch, p=weights)
        xb = np.empty((config.batch, length, model_config.n_inputs), dtype=np.float32)
        yb = np.empty((config.batch, length, 4), dtype=np.float32)
        eb = np.empty((config.batch, length, 4), dtype=np.float32) if config.hind_edge_weight else None
        ob = np.empty((config.batch, length, 4), dtype=np.float32) if model_config.hind_order else None
        for k, i in enumerate(which):
            s = sources[i]
            if config.stretch:
                xb[k], yb[k] = stretched_window(s, length, config.stretch, rng)
            elif s.start_p is not None:
                a = s.block.start + int(rng.choice(len(s.start_p), p=s.start_p))
                xb[k], yb[k] = s.x[a : a + length], s.y[a : a + length]
            else:
                a = int(rng.integers(s.block.start, s.block.stop - length + 1))
                xb[k], yb[k] = s.x[a : a + length], s.y[a : a + length]
            if eb is not None:
                eb[k] = s.edge[a : a + length]
            if ob is not None:
                ob[k] = s.order[a : a + length]
        if config.gain_sd:
            xb *= rng.normal(1.0, config.gain_sd, size=(config.batch, 1, model_config.n_inputs)).astype(np.float32)
        if config.noise_sd:
            xb += rng.normal(0.0, config.noise_sd, size=xb.shape).astype(np.float32)
        logits, y_t = net(torch.from_numpy(xb)), torch.from_numpy(yb)
        order_logits, logits = logits[..., 4:], logits[..., :4]
        ce = None if eb is None else edge_weighted_ce(logits, y_t, pos_weight, torch.from_numpy(eb), config.hind_edge_weight)
        loss = _loss(logits, y_t, pos_weight, config.dice_weight, ce=ce)
        if config.hind_gap_weight:
            loss = loss + config.hind_gap_weight * hind_gap_loss(logits, yb, config.hind_gap_radius)
        if ob is not None:
            o = torch.from_numpy(ob)
            loss = loss + order_loss(order_logits, o[..., :2], o[..., 2:], pos_weight[list(HIND)], config.dice_weight)
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        sched.step()
        running.append(float(loss.detach()))
        if step % 50 == 0 or step == config.steps:
            history.append(float(np.mean(running)))
            running = []
            if progress:
                progress(f"step {step}/{config.steps}  loss {history[-1]:.4f}  {time.perf_counter() - t0:.0f} s")
        if ema is not None:
            with torch.no_grad():
                for e, p in zip(ema, net.parameters()):
                    e.mul_(config.ema_decay).add_(p.detach(), alpha=1.0 - config.ema_decay)
        if time.perf_counter() - t0 > 60 * config.max_minutes:
            message = f"stopped after {step} of {config.steps} steps: max_minutes={config.max_minutes} reached"
            break
    if ema is not None:
        with torch.no_grad():
            for e, p in zip(ema, net.parameters()):
                p.copy_(e)
    state = {k: v.detach().clone() for k, v in net.state_dict().items()}
    return _Member(state=state, seconds=time.perf_counter() - t0, steps_done=step, loss_history=tuple(history), message=message)


def _stderr_progress(prefix: str) -> Callable[[str], None]:
    import sys

    return lambda line: print(f"{prefix}{line}", file=sys.stderr, flush=True)


def _fit_member_in_worker(args: tuple) -> _Member:
    """Process-pool entry point: ``_fit_member`` with progress lines on the worker's stderr.

    A worker whose parent has died (killed, not interrupted) stops instead of training on as an orphan.
    """
    *head, verbose, k, parent = args
    return _fit_member(*head, _stderr_progress(f"member {k}: ") if verbose else None, lambda: os.getppid() != parent)


def train(
    recordings: Sequence[Recording],
    config: TrainConfig | None = None,
    model_config: ModelConfig | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> TrainResult:
    """Train a stance model on the training blocks of ``recordings`` (module docstring).

    Windows are ``window_s`` long in each recording's own measured rate, so recordings at 120 and
    125 Hz mix; each step draws windows from the recordings in proportion to their training blocks.

    With ``config.members = m > 1`` the model is an ensemble: member ``k`` is the same recipe
    trained from seed ``config.seed + k`` (identical to a one-member run with that seed), the
    members train at once in worker processes (one each, ``config.threads`` threads each),
    and their probabilities are averaged. Worker progress lines go to stderr when ``progress``
    is given. The workers are started with ``spawn`` (safe with torch's thread pools), so a
    script that trains an ensemble must call this under ``if __name__ == "__main__":``.
    """
    config = config or TrainConfig()
    model_config = model_config or ModelConfig()
    if not recordings:
        raise ValueError("train needs at least one recording")
    if model_config.hind_order and config.stretch:
        raise ValueError("ModelConfig.hind_order cannot be combined with TrainConfig.stretch")

    def window(rec: Recording) -> int:
        return samples_for(config.window_s, rec.measured_rate_hz)

    alignments = [recording_alignment(rec) for rec in recordings] if config.canonical else None
    sources = _sources(recordings, config, window, alignments, hind_order=model_config.hind_order)
    lengths = [window(rec) for rec in recordings]
    length = min(lengths)  # one batch shape; the rates differ by a few per cent at most
    stance = np.concatenate([s.y[s.block.slice] for s in sources])
    frac = stance.mean(axis=0).clip(1e-3, 1 - 1e-3)
    pos_weight = torch.tensor(((1 - frac) / frac) ** config.balance_power, dtype=torch.float32)
    weights = np.array([len(s.block) - length + 1 for s in sources], dtype=float)
    weights /= weights.sum()

    t0 = time.perf_counter()
    common = (sources, length, pos_weight, weights, config, model_config)
    seeds = [config.seed + k for k in range(config.members)]
    if config.members == 1:
        members = [_fit_member(*common, seeds[0], progress)]
    else:
        import multiprocessing

        # all members at once: on c cores, m members take ~m/c member-times, not ceil(m/c) rounds
        workers = config.members
        if progress:
            progress(f"training {config.members} members in {workers} worker processes on {os.cpu_count()} CPUs")
        jobs = [(*common, seed, progress is not None, k, os.getpid()) for k, seed in enumerate(seeds)]
        # Pool's context exit terminates the workers, so an interrupt or a failed member leaves none running
        with multiprocessing.get_context("spawn").Pool(workers) as pool:
            members = pool.map(_fit_member_in_worker, jobs, chunksize=1)
    seconds = time.perf_counter() - t0
    torch.set_num_threads(config.threads)
    nets = []
    for m in members:
        net = StanceNet(model_config)
        net.load_state_dict(m.state)
        net.eval()
        nets.append(net)
    steps_done = min(m.steps_done for m in members)
    stopped = [f"member {k}: {m.message}" for k, m in enumerate(members) if m.steps_done < config.steps]
    message = "; ".join(stopped) if stopped else (
        f"finished {config.steps} steps" + (f" x {config.members} members" if config.members > 1 else ""))
    settings = {
        "train": asdict(config), "window_samples": length,
        "predict_window": int(round(config.predict_window_factor * length)),
        "predict_crop": samples_for(config.predict_crop_s, min(r.measured_rate_hz for r in recordings)),
        "threshold": decision_threshold(config.threshold, pos_weight), "min_stance": config.min_stance,
        "min_swing": config.min_swing,
        "pos_weight": [float(v) for v in pos_weight], "seconds": seconds, "steps_done": steps_done, "message": message,
        "member_seeds": seeds, "member_seconds": [m.seconds for m in members], "torch": str(torch.__version__),
    }
    if alignments is not None:
        settings["frame"] = "canonical"
        settings["alignment"] = {Path(r.path).name: a.to_json() | {"how": None} for r, a in zip(recordings, alignments)}
    records = tuple(dict.fromkeys(s.record for s in sources))  # a mirrored copy is the same recording
    model = StanceModel(nets=tuple(nets), trained_on=records, settings=settings)
    return TrainResult(model=model, seconds=seconds, steps_done=steps_done,
                       loss_history=tuple(m.loss_history for m in members),
                       n_parameters=sum(n_parameters(n) for n in nets), message=message)


def iter_info(result: TrainResult) -> dict[str, Any]:
    """A JSON-ready summary of a training run."""
    return {"seconds": result.seconds, "steps_done": result.steps_done, "n_parameters": result.n_parameters,
            "message": result.message, "loss_history": [list(h) for h in result.loss_history]}


__all__ = ["TrainConfig", "TrainResult", "iter_info", "plan_split", "train"]
