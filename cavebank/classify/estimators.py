"""phi(E): classifiers of events behind one estimator interface.

Every model has ``fit(inputs, y)``, ``predict(inputs)``, ``predict_proba(inputs)``,
``classes_`` and ``calibrate(inputs, y)`` (temperature scaling of its probabilities on a
validation split), and ``predict_or_unclassified`` gives ``UNCLASSIFIED`` below a
confidence threshold (the paper's scenarios iii and iv). Inputs are
:class:`cavebank.classify.dataset.EventInputs`: the baselines read the engineered features, the
Transformer the token sequences.

- :class:`MajorityClassifier`: the paper's "Random" row, always the most frequent class.
- :class:`ForestClassifier`: scikit-learn's random forest, balanced class weights.
- :class:`BoostClassifier`: XGBoost (xgboost-cpu) with balanced sample weights.
- :class:`TransformerClassifier`: a torch Transformer encoder over the event's activated
  samples (irregular time steps, relative time, the along-track position in the
  aircraft's frame from the estimated velocity, Fourier features of the sensor's
  position); its mean-pooled output and the event's engineered features feed the class
  head; class-weighted cross entropy.
- :class:`MixtureClassifier`: phi(E) as CavePerception uses it, a weighted mean of the
  calibrated probabilities of fitted models (one weight 1: a single model), the weights
  chosen on the validation split by :func:`choose_mixture`.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from scipy.optimize import minimize_scalar
from torch import nn

from cavebank.classify.dataset import EventInputs

UNCLASSIFIED = "unclassified"


def _balanced_weights(codes: np.ndarray, n_classes: int) -> np.ndarray:
    counts = np.bincount(codes, minlength=n_classes).astype(float)
    w = np.where(counts > 0, len(codes) / (n_classes * np.maximum(counts, 1)), 0.0)
    return w[codes]


class _Base:
    """Label coding, temperature calibration and the unclassified outcome."""

    temperature: float = 1.0
    classes_: np.ndarray

    def _encode(self, y: np.ndarray) -> np.ndarray:
        self.classes_ = np.unique(np.asarray(y).astype(str))
        return np.searchsorted(self.classes_, np.asarray(y).astype(str))

    def _raw_log_proba(self, inputs: EventInputs) -> np.ndarray:
        raise NotImplementedError

    def predict_proba(self, inputs: EventInputs) -> np.ndarray:
        """Calibrated class probabilities, (n, n_classes) in the order of ``classes_``."""
        z = self._raw_log_proba(inputs) / self.temperature
        z -= z.max(axis=1, keepdims=True)
        p = np.exp(z)
        return p / p.sum(axis=1, keepdims=True)

    def predict(self, inputs: EventInputs) -> np.ndarray:
        """The most probable class of each event."""
        return self.classes_[np.argmax(self.predict_proba(inputs), axis=1)]

    def predict_or_unclassified(self, inputs: EventInputs, threshold: float) -> np.ndarray:
        """The most probable class, or ``UNCLASSIFIED`` where its probability < threshold."""
        p = self.predict_proba(inputs)
        out = self.classes_[np.argmax(p, axis=1)].astype(object)
        out[p.max(axis=1) < threshold] = UNCLASSIFIED
        return out

    def calibrate(self, inputs: EventInputs, y: np.ndarray) -> float:
        """Fit the temperature on held-out events (minimum negative log-likelihood)."""
        y = np.asarray(y).astype(str)
        known = np.isin(y, self.classes_)
        if not known.any():
            return self.temperature
        z = self._raw_log_proba(inputs.subset(np.flatnonzero(known)))
        codes = np.searchsorted(self.classes_, y[known])

        def nll(log_t: float) -> float:
            s = z / math.exp(log_t)
            s = s - s.max(axis=1, keepdims=True)
            return float(-(s[np.arange(len(codes)), codes] - np.log(np.exp(s).sum(axis=1))).mean())

        self.temperature = math.exp(minimize_scalar(nll, bounds=(-3, 3), method="bounded").x)
        return self.temperature


class MajorityClassifier(_Base):
    """Always the most frequent training class (the paper's "Random" baseline)."""

    def fit(self, inputs: EventInputs, y: np.ndarray) -> MajorityClassifier:
        codes = self._encode(y)
        self.prior_ = np.bincount(codes, minlength=len(self.classes_)) / len(codes)
        return self

    def _raw_log_proba(self, inputs: EventInputs) -> np.ndarray:
        return np.log(np.tile(np.maximum(self.prior_, 1e-12), (len(inputs), 1)))


class ForestClassifier(_Base):
    """Random forest on the engineered features (balanced class weights)."""

    def __init__(self, n_estimators: int = 300, max_depth: int | None = None, seed: int = 0):
        self.params = {"n_estimators": n_estimators, "max_depth": max_depth}
        self.seed = seed

    def fit(self, inputs: EventInputs, y: np.ndarray) -> ForestClassifier:
        from sklearn.ensemble import RandomForestClassifier

        codes = self._encode(y)
        self.model_ = RandomForestClassifier(**self.params, class_weight="balanced",
                                             random_state=self.seed, n_jobs=-1)
        self.model_.fit(inputs.features, codes)
        return self

    def _raw_log_proba(self, inputs: EventInputs) -> np.ndarray:
        p = np.full((len(inputs), len(self.classes_)), 1e-6)
        p[:, self.model_.classes_] += self.model_.predict_proba(inputs.features)
        return np.log(p)


class BoostClassifier(_Base):
    """Gradient-boosted trees (XGBoost) on the engineered features."""

    def __init__(self, max_depth: int = 6, learning_rate: float = 0.1,
                 n_estimators: int = 300, seed: int = 0):
        self.params = {"max_depth": max_depth, "learning_rate": learning_rate,
                       "n_estimators": n_estimators}
        self.seed = seed

    def fit(self, inputs: EventInputs, y: np.ndarray) -> BoostClassifier:
        from xgboost import XGBClassifier

        codes = self._encode(y)
        self.model_ = XGBClassifier(**self.params, random_state=self.seed, n_jobs=2,
                                    tree_method="hist", objective="multi:softprob",
                                    num_class=max(len(self.classes_), 2))
        x, w = inputs.features, _balanced_weights(codes, len(self.classes_))
        if len(self.classes_) == 1:     # XGBoost needs two classes: a weightless second
            x, codes = np.vstack([x, x[:1]]), np.append(codes, 1)
            w = np.append(w, 1e-9)
        self.model_.fit(x, codes, sample_weight=w)
        return self

    def _raw_log_proba(self, inputs: EventInputs) -> np.ndarray:
        p = self.model_.predict_proba(inputs.features)[:, :len(self.classes_)]
        return np.log(np.maximum(p, 1e-9))


# --- the Transformer -------------------------------------------------------------------

# scales of the 9 token columns (cavebank.inverse.events.TOKEN_FEATURES); the time step is log1p'd
_SCALE = np.array([1.0, 1 / 60, 1 / 34, 1 / 26, 1.0, 1 / 4, 1.0, 1.0, 1.0], np.float32)
_FREQS = np.pi * np.array([1, 2, 4, 8], np.float32)    # Fourier features of the position
_FRAME_M = 30.0     # the along-track position in the aircraft's frame, in this unit


def _n_token_inputs(n_in: int) -> int:
    """The width of :func:`_prepare`'s tokens for ``n_in`` stored token columns."""
    return n_in + 3 + 4 * len(_FREQS)


def _prepare(seq: np.ndarray, velocity: float = 0.0) -> np.ndarray:
    """An event's stored tokens as the encoder's inputs: the 9 columns scaled
    (:data:`_SCALE`, log1p of the time step), the time as a share of the event's span
    (-1 to 1), the along-track position in the aircraft's frame and whether it is known,
    and sin/cos of the sensor's x and y at 4 frequencies (:data:`_FREQS`).

    The aircraft-frame position is direction * (x - v t) of the token's sensor, with the
    event's estimated velocity v along the line (m/s, signed; 0: unknown), less its
    maximum (the front at 0), over :data:`_FRAME_M` and clipped to [-5, 1]: the same
    for every sensor that one gear (or wing) passes, so the gear geometry of the type
    reads directly from the tokens.
    """
    n = len(seq)
    x = seq * _SCALE
    x[:, 0] = np.log1p(np.clip(seq[:, 0], 0, None) * 10)      # irregular time steps
    t = seq[:, 1]
    rel = 2 * t / max(float(t[-1]), 1e-3) - 1 if n else t
    known = velocity != 0 and n > 0
    u = np.zeros(n, np.float32)
    if known:
        u = np.sign(velocity) * (seq[:, 2] - velocity * t)
        u = np.clip((u - u.max()) / _FRAME_M, -5, 1)
    xy = np.stack([seq[:, 2] * _SCALE[2], seq[:, 3] * _SCALE[3]], 1)[:, :, None] * _FREQS
    return np.concatenate([x, rel[:, None], u[:, None], np.full((n, 1), float(known)),
                           np.sin(xy).reshape(n, -1), np.cos(xy).reshape(n, -1)],
                          axis=1).astype(np.float32)


def _velocity(features: np.ndarray) -> np.ndarray:
    """Signed velocity along the line from the features' last two columns (speed, -1
    where unknown, and direction; cavebank.classify.dataset.read_inputs), 0 where unknown."""
    speed = np.where(features[:, -2] > 0, features[:, -2], 0.0)
    return speed * np.sign(features[:, -1])


class _Encoder(nn.Module):
    """Token embedding, Transformer encoder, masked mean pool; the pooled sequence and the
    event's standardised engineered features (one layer, GELU) feed the class head."""

    def __init__(self, n_in: int, n_features: int, n_classes: int, d_model: int,
                 n_layers: int, heads: int, dropout: float):
        super().__init__()
        self.embed = nn.Linear(n_in, d_model)
        layer = nn.TransformerEncoderLayer(d_model, heads, 2 * d_model, dropout,
                                           batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)
        self.features = nn.Sequential(nn.Linear(n_features, d_model), nn.GELU())
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(2 * d_model, n_classes))

    def forward(self, x: torch.Tensor, pad: torch.Tensor, feats: torch.Tensor) -> torch.Tensor:
        h = self.encoder(self.embed(x), src_key_padding_mask=pad)
        keep = (~pad).unsqueeze(-1).float()
        pooled = (h * keep).sum(1) / keep.sum(1).clamp(min=1.0)
        return self.head(torch.cat([pooled, self.features(feats)], dim=1))


def _batch(seqs: list[np.ndarray], max_len: int, velocity: np.ndarray | None = None
           ) -> tuple[torch.Tensor, torch.Tensor]:
    """Prepared tokens (evenly thinned to ``max_len``), zero-padded at the end, and the
    padding mask; ``velocity`` per sequence (:func:`_velocity`, None: unknown)."""
    n = min(max(len(s) for s in seqs), max_len)
    x = np.zeros((len(seqs), n, _n_token_inputs(seqs[0].shape[1])), np.float32)
    pad = np.ones((len(seqs), n), bool)
    for i, s in enumerate(seqs):
        if len(s) > n:
            s = s[np.round(np.linspace(0, len(s) - 1, n)).astype(int)]
        x[i, :len(s)] = _prepare(s, 0.0 if velocity is None else float(velocity[i]))
        pad[i, :len(s)] = False
    return torch.from_numpy(x), torch.from_numpy(pad)


class TransformerClassifier(_Base):
    """A Transformer encoder over an event's activated samples.

    Each token is one activated sample (:func:`_prepare`): its scaled stored columns,
    relative time, its along-track position in the aircraft's frame (from the event's
    estimated velocity, the features' last two columns) and Fourier features of the
    sensor's position. The masked mean of the encoded tokens and the standardised
    engineered features feed a linear head; class-weighted (1/sqrt(count)) cross entropy,
    AdamW with a one-cycle schedule, batches of similar length. The tokens are prepared
    once per fit; the cost is about linear in ``epochs`` and in ``max_len`` x
    ``d_model`` (more of both pays on a GPU, ``device="cuda"``).

    Parameters
    ----------
    d_model, n_layers, heads, dropout : the encoder's size
    epochs, batch_size, lr : training
    max_len : tokens per event (evenly thinned)
    seed : for reproducible initialisation and batch order
    device : "cpu" or "cuda"
    """

    def __init__(self, d_model: int = 32, n_layers: int = 2, heads: int = 4,
                 dropout: float = 0.1, epochs: int = 15, batch_size: int = 64,
                 lr: float = 3e-3, max_len: int = 48, seed: int = 0, device: str = "cpu"):
        self.params = {"d_model": d_model, "n_layers": n_layers, "heads": heads,
                       "dropout": dropout, "epochs": epochs, "batch_size": batch_size,
                       "lr": lr, "max_len": max_len}
        self.seed = seed
        self.device = device

    def _model(self, n_in: int, n_features: int) -> _Encoder:
        p = self.params
        return _Encoder(_n_token_inputs(n_in), n_features, len(self.classes_), p["d_model"],
                        p["n_layers"], p["heads"], p["dropout"])

    def _feats(self, inputs: EventInputs, idx: np.ndarray) -> torch.Tensor:
        f = (inputs.features[idx] - self.feature_mean_) / self.feature_std_
        return torch.from_numpy(f.astype(np.float32)).to(self.device)

    def fit(self, inputs: EventInputs, y: np.ndarray) -> TransformerClassifier:
        codes = self._encode(y)
        torch.manual_seed(self.seed)
        rng = np.random.default_rng(self.seed)
        self.n_in_ = inputs.tokens[0].shape[1]
        # float64, as models.save writes them (JSON): a loaded model scores exactly alike
        f = inputs.features.astype(np.float64)
        self.feature_mean_ = f.mean(axis=0)
        self.feature_std_ = np.where(f.std(axis=0) > 0, f.std(axis=0), 1.0)
        self.model_ = self._model(self.n_in_, inputs.features.shape[1]).to(self.device)
        counts = np.bincount(codes, minlength=len(self.classes_)).astype(np.float32)
        weight = torch.tensor(np.where(counts > 0, 1 / np.sqrt(np.maximum(counts, 1)), 0),
                              dtype=torch.float32, device=self.device)
        loss_fn = nn.CrossEntropyLoss(weight=weight / weight[counts > 0].mean())
        opt = torch.optim.AdamW(self.model_.parameters(), lr=self.params["lr"])
        p = self.params
        steps = p["epochs"] * math.ceil(len(codes) / p["batch_size"])
        sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=p["lr"], total_steps=steps)
        # every event's tokens prepared once (zero-padded at the end to the longest);
        # batches of similar length pad less and are cut to their own longest
        lengths = np.minimum([len(s) for s in inputs.tokens], p["max_len"])
        x_all, pad_all = _batch(inputs.tokens, p["max_len"], _velocity(inputs.features))
        feats_all = self._feats(inputs, np.arange(len(codes)))
        target_all = torch.from_numpy(codes).to(self.device)
        by_len = np.argsort(lengths, kind="stable")
        chunks = [by_len[i:i + p["batch_size"]] for i in range(0, len(by_len), p["batch_size"])]
        self.model_.train()
        for _ in range(p["epochs"]):
            for j in rng.permutation(len(chunks)):
                idx = torch.from_numpy(chunks[j])
                n = int(lengths[chunks[j]].max())
                opt.zero_grad()
                logits = self.model_(x_all[idx, :n].to(self.device),
                                     pad_all[idx, :n].to(self.device), feats_all[idx])
                loss = loss_fn(logits, target_all[idx])
                loss.backward()
                opt.step()
                sched.step()
        self.model_.eval()
        return self

    def _raw_log_proba(self, inputs: EventInputs) -> np.ndarray:
        out = np.zeros((len(inputs), len(self.classes_)), np.float32)
        order = np.argsort([len(s) for s in inputs.tokens], kind="stable")
        velocity = _velocity(inputs.features)
        with torch.no_grad():
            for i in range(0, len(order), 256):
                idx = order[i:i + 256]
                x, pad = _batch([inputs.tokens[k] for k in idx], self.params["max_len"],
                                velocity[idx])
                logits = self.model_(x.to(self.device), pad.to(self.device),
                                     self._feats(inputs, idx))
                out[idx] = torch.log_softmax(logits, dim=1).cpu().numpy()
        return out.astype(np.float64)


class MixtureClassifier(_Base):
    """A weighted mean of fitted models' calibrated probabilities (same ``classes_``).

    Parameters
    ----------
    members : name -> fitted model
    weights : name -> weight (non-negative, summing to 1)
    """

    def __init__(self, members: dict, weights: dict[str, float]):
        names = [n for n, w in weights.items() if w > 0]
        classes = [members[n].classes_ for n in names]
        if not names or any(not np.array_equal(c, classes[0]) for c in classes):
            raise ValueError("a mixture needs members with weight and equal classes")
        self.members = {n: members[n] for n in names}
        self.weights = {n: float(weights[n]) for n in names}
        self.params = {"weights": self.weights}
        self.classes_ = classes[0]

    def _raw_log_proba(self, inputs: EventInputs) -> np.ndarray:
        p = sum(w * self.members[n].predict_proba(inputs) for n, w in self.weights.items())
        return np.log(np.maximum(p, 1e-12))


def simplex_grid(names: list[str], step: float) -> list[dict[str, float]]:
    """Every weighting of ``names`` on a grid of ``step`` (weights summing to 1)."""
    n = round(1 / step)

    def parts(k: int, left: int) -> list[list[int]]:
        if k == 1:
            return [[left]]
        return [[i, *rest] for i in range(left + 1) for rest in parts(k - 1, left - i)]

    return [{m: c / n for m, c in zip(names, combo, strict=True)}
            for combo in parts(len(names), n)]


def choose_mixture(probabilities: dict[str, np.ndarray], classes: np.ndarray,
                   y: np.ndarray, step: float = 0.1) -> tuple[dict[str, float], list[dict]]:
    """The weights of best weighted F1 on labelled (validation) events, ties to the
    smaller negative log-likelihood.

    Parameters
    ----------
    probabilities : name -> (n, n_classes) calibrated probabilities on the events
    classes : their common class order
    y : the events' true classes
    """
    from cavebank.classify.metrics import weighted_prf

    y = np.asarray(y).astype(str)
    codes = np.searchsorted(classes, y)
    known = (codes < len(classes)) & (classes[np.minimum(codes, len(classes) - 1)] == y)
    trials = []
    for w in simplex_grid(sorted(probabilities), step):
        p = sum(w[n] * probabilities[n] for n in w)
        f1 = weighted_prf(y, classes[np.argmax(p, axis=1)])[2]
        nll = float(-np.log(np.maximum(p[known, codes[known]], 1e-12)).mean()) \
            if known.any() else 0.0
        trials.append({"weights": w, "f1": f1, "nll": nll})
    best = max(trials, key=lambda t: (t["f1"], -t["nll"]))
    return best["weights"], trials


MODELS = {"random": MajorityClassifier, "rf": ForestClassifier, "xgboost": BoostClassifier,
          "transformer": TransformerClassifier}
