"""The stance model: a small convolutional front end and a bidirectional GRU, four logits per sample.

Input ``(batch, time, 6)`` standardised IMU features (:mod:`sledmj.imu.windows`); output
``(batch, time, 4)`` stance logits for ``LH, LF, RF, RH``. A :class:`StanceModel` holds one
network or several (an ensemble of the same recipe from different seeds, probabilities averaged).

Architecture (defaults of :class:`ModelConfig`)::

    Conv1d(6 -> 32, kernel 5) + GELU    local shape of each impact
    GRU(32 -> 64, 2 layers, bidirectional, dropout 0.1)
    Linear(128 -> 4)

Why this size, and the experiments that chose the recipe: ``docs/imu-experiments.md``
(sections 1-2; scores and what was tried in sections 5-6).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import torch
from torch import nn

from sledmj.imu.windows import CHANNELS
from sledmj.model.legs import LIMBS


@dataclass(frozen=True)
class ModelConfig:
    """Shape of a :class:`StanceNet`.

    Attributes:
        n_inputs: input features per sample (6: ``ax, ay, az, gx, gy, gz``).
        conv_channels: channels of the convolutional front end (0: no front end).
        conv_kernel: its kernel length, samples (odd).
        hidden: recurrent units per direction.
        layers: stacked recurrent layers.
        kind: ``"gru"`` or ``"lstm"``.
        dropout: dropout between recurrent layers and before the head.
        hind_head: ``"rnn"``: all four limbs from the recurrent layers; ``"local"``: the hind
            limbs (``LH``, ``RH``) from a separate stack of dilated convolutions on the input
            features alone (:data:`LOCAL_REACH` samples either side, ~0.12 s at 120 Hz: one hind
            contact cluster, not the stride), so their stance cannot be read off the fore limbs'
            phase over the stride (``docs/imu-experiments.md`` section 11).
        hind_order: two more outputs, the stance of the first and of the second hind foot of
            each hind pair (:mod:`sledmj.imu.hindorder`, ``docs/imu-experiments.md`` section 18);
            :meth:`StanceModel.predict_proba` decodes the six outputs into the four limbs.
        hind_identity: how the decoder tells which hind limb is the first of a pair: ``"onset"``
            (the limb outputs' soft onsets) or ``"sum"`` (their summed difference; section 18).
    """

    n_inputs: int = len(CHANNELS)
    conv_channels: int = 32
    conv_kernel: int = 5
    hidden: int = 64
    layers: int = 2
    kind: str = "gru"
    dropout: float = 0.1
    hind_head: str = "rnn"
    hind_order: bool = False
    hind_identity: str = "onset"

    def __post_init__(self) -> None:
        if self.kind not in ("gru", "lstm"):
            raise ValueError(f"kind must be 'gru' or 'lstm', got {self.kind!r}")
        if self.hind_head not in ("rnn", "local"):
            raise ValueError(f"hind_head must be 'rnn' or 'local', got {self.hind_head!r}")
        if self.hind_order and self.hind_head != "rnn":
            raise ValueError("hind_order needs hind_head='rnn'")
        from sledmj.imu.hindorder import IDENTITY_RULES

        if self.hind_identity not in IDENTITY_RULES:
            raise ValueError(f"hind_identity must be one of {IDENTITY_RULES}, got {self.hind_identity!r}")
        if self.conv_kernel % 2 == 0 or self.conv_kernel < 1:
            raise ValueError(f"conv_kernel must be a positive odd number, got {self.conv_kernel}")
        for name in ("n_inputs", "hidden", "layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.conv_channels < 0 or not 0.0 <= self.dropout < 1.0:
            raise ValueError("conv_channels must be >= 0 and dropout in [0, 1)")

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


LOCAL_DILATIONS = (1, 2, 4)
"""Dilations of the local hind head's kernel-5 convolutions."""
LOCAL_REACH = 2 * sum(LOCAL_DILATIONS)
"""Samples either side of a sample that the local hind head reads (14)."""
HIND = (LIMBS.index("LH"), LIMBS.index("RH"))


def _local_head(n_inputs: int, width: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for k, d in enumerate(LOCAL_DILATIONS):
        layers += [nn.Conv1d(n_inputs if k == 0 else width, width, 5, dilation=d, padding=2 * d), nn.GELU()]
    return nn.Sequential(*layers, nn.Conv1d(width, len(HIND), 1))


class StanceNet(nn.Module):
    """Bidirectional recurrent stance model (module docstring)."""

    def __init__(self, config: ModelConfig | None = None) -> None:
        super().__init__()
        self.config = config = config or ModelConfig()
        width = config.n_inputs
        if config.conv_channels:
            self.conv = nn.Conv1d(config.n_inputs, config.conv_channels, config.conv_kernel, padding=config.conv_kernel // 2)
            width = config.conv_channels
        else:
            self.conv = None
        rnn = nn.GRU if config.kind == "gru" else nn.LSTM
        self.rnn = rnn(
            width, config.hidden, num_layers=config.layers, batch_first=True, bidirectional=True,
            dropout=config.dropout if config.layers > 1 else 0.0,
        )
        self.drop = nn.Dropout(config.dropout)
        self.head = nn.Linear(2 * config.hidden, 4)
        self.local = _local_head(config.n_inputs, max(config.conv_channels, 32)) if config.hind_head == "local" else None
        self.order = None
        if config.hind_order:
            with torch.random.fork_rng():  # the other weights and every later draw (dropout) as without it
                self.order = nn.Linear(2 * config.hidden, 2)

    @property
    def n_outputs(self) -> int:
        """Logits per sample: 4 limbs, and the two hind-order channels with ``hind_order``."""
        return 6 if self.order is not None else 4

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``(batch, time, n_inputs)`` features -> ``(batch, time, n_outputs)`` stance logits."""
        inputs = x
        if self.conv is not None:
            x = nn.functional.gelu(self.conv(x.transpose(1, 2))).transpose(1, 2)
        h, _ = self.rnn(x)
        z = self.drop(h)
        out = self.head(z)
        if self.order is not None:
            return torch.cat([out, self.order(z)], dim=-1)
        if self.local is None:
            return out
        hind = self.local(inputs.transpose(1, 2)).transpose(1, 2)
        out = out.clone()
        out[..., list(HIND)] = hind
        return out


def n_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


# ------------------------------------------------------------------- model files

FORMAT = "sledmj-imu-stance/2"  # several members
FORMAT_V1 = "sledmj-imu-stance/1"  # one network (still read)


@dataclass(frozen=True)
class TrainedRecording:
    """What a model was trained on: one recording and the samples of it it saw.

    Attributes:
        file: the CSV file name (no folder).
        name: the recording's name.
        n_samples: its length (with ``file``, identifies the recording).
        train_block: ``[start, stop)`` samples the model was trained on.
        test_block: ``[start, stop)`` held out for evaluation, or None (all of it was training data).
    """

    file: str
    name: str
    n_samples: int
    train_block: tuple[int, int]
    test_block: tuple[int, int] | None

    def to_json(self) -> dict[str, Any]:
        return {"file": self.file, "name": self.name, "n_samples": self.n_samples,
                "train_block": list(self.train_block), "test_block": list(self.test_block) if self.test_block else None}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> TrainedRecording:
        tb = d.get("test_block")
        return cls(file=d["file"], name=d["name"], n_samples=int(d["n_samples"]), train_block=tuple(d["train_block"]),
                   test_block=tuple(tb) if tb else None)  # type: ignore[arg-type]


@dataclass(eq=False)
class StanceModel:
    """One or more trained :class:`StanceNet` members with everything needed to use and audit them.

    With several members (an ensemble of the same recipe trained from different seeds) the
    stance probability is the mean of the members' probabilities.

    Attributes:
        nets: the member networks (kept in eval mode by :meth:`load`).
        trained_on: the recordings and blocks they were trained on (the same for every member).
        settings: training and inference settings (window length, threshold, ...; JSON-ready).
    """

    nets: tuple[StanceNet, ...]
    trained_on: tuple[TrainedRecording, ...]
    settings: dict[str, Any]

    def __post_init__(self) -> None:
        self.nets = tuple(self.nets)
        if not self.nets:
            raise ValueError("a StanceModel needs at least one network")

    @property
    def n_members(self) -> int:
        return len(self.nets)

    def with_hind_identity(self, rule: str) -> StanceModel:
        """The same model decoding its hind-order outputs with ``rule`` (``"onset"`` or ``"sum"``); others unchanged."""
        import dataclasses

        for net in self.nets:
            if net.order is not None:
                net.config = dataclasses.replace(net.config, hind_identity=rule)
        return self

    def training_record(self, file: str, n_samples: int) -> TrainedRecording | None:
        """The training record of the recording ``file`` of ``n_samples``, or None if unseen."""
        return next((r for r in self.trained_on if r.file == file and r.n_samples == n_samples), None)

    def save(self, path) -> None:
        """Write the model file (a torch pickle of plain tensors, numbers and strings), atomically."""
        from pathlib import Path

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        states = [{k: v.detach().to(torch.float32).clone() for k, v in net.state_dict().items()} for net in self.nets]
        payload = {"format": FORMAT, "model_config": self.nets[0].config.to_json(),
                   "trained_on": [r.to_json() for r in self.trained_on], "settings": self.settings, "state_dicts": states}
        tmp = path.with_name(path.name + ".tmp")
        torch.save(payload, tmp)
        tmp.replace(path)

    @classmethod
    def load(cls, path) -> StanceModel:
        """Read a model file written by :meth:`save` (tensors only; no code is unpickled).

        Files of the single-network format ``sledmj-imu-stance/1`` load as one member.
        """
        from pathlib import Path

        from sledmj.errors import SledmjError

        path = Path(path)
        if not path.is_file():
            raise SledmjError(f"{path}: no such model file; train one with `python -m sledmj.imu train RECORDING.csv --out {path}`")
        try:
            payload = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises many types for a foreign file
            raise SledmjError(f"{path}: not a sledmj IMU stance model ({exc.__class__.__name__}: {exc})") from None
        fmt = payload.get("format") if isinstance(payload, dict) else None
        if fmt not in (FORMAT, FORMAT_V1):
            raise SledmjError(f"{path}: not a sledmj IMU stance model (format {fmt!r}, expected {FORMAT!r})")
        states = payload["state_dicts"] if fmt == FORMAT else [payload["state_dict"]]
        nets = []
        for state in states:
            net = StanceNet(ModelConfig(**payload["model_config"]))
            net.load_state_dict(state)
            net.eval()
            nets.append(net)
        return cls(nets=tuple(nets), trained_on=tuple(TrainedRecording.from_json(d) for d in payload["trained_on"]),
                   settings=dict(payload["settings"]))

    @torch.no_grad()
    def predict_proba(self, features, *, block=None, raw: bool = False):
        """``(len(block), 4)`` stance probabilities (``raw``: ``(len(block), n_outputs)``) for ``(n, 6)`` standardised features.

        The block (default: all samples) is cut into overlapping windows of the training window
        length x ``predict_window_factor``, run as one batch through every member, and stitched
        (:func:`sledmj.imu.windows.stitch`); the members' probabilities are averaged. No sample
        outside the block is read. A ``hind_order`` network's six outputs are decoded into the
        four limbs (:func:`sledmj.imu.hindorder.decode`), unless ``raw``.
        """
        import numpy as np

        from sledmj.imu.windows import Block, cut_windows, stitch, window_length, window_starts

        features = np.asarray(features, dtype=np.float32)
        block = Block(0, features.shape[0]) if block is None else block
        length = window_length(block, int(self.settings["predict_window"]))
        crop = min(int(self.settings["predict_crop"]), (length - 1) // 4)
        hop = max(1, length - 2 * crop)
        starts = window_starts(block, length, hop)
        x = torch.from_numpy(cut_windows(features, starts, length))
        for net in self.nets:
            net.eval()
        prob = sum(torch.sigmoid(net(x)) for net in self.nets) / len(self.nets)
        prob = stitch(prob.numpy(), starts, block, crop=crop)
        if self.nets[0].order is None or raw:
            return prob
        from sledmj.imu.hindorder import decode

        s = self.settings
        return decode(prob, threshold=s["threshold"], min_stance=s["min_stance"], min_swing=s["min_swing"],
                      identity=self.nets[0].config.hind_identity)
