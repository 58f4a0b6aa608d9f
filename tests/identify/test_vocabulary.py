"""The open vocabulary: a bank type answers where the classifier says Unknown, against a
literal twin, hand cases, and the paper's Table 1 unchanged by construction."""

import numpy as np
import pandas as pd
from hypothesis import given, settings
from hypothesis import strategies as st

from cavebank.classify.dataset import UNKNOWN_CLASS
from cavebank.identify import evidence, vocabulary
from cavebank.report.table import as_type_classes

CLASSES = ["A320", "B738", UNKNOWN_CLASS]
TYPES = ["A320", "B738", "P180", "SF50"]          # the bank's: two the classifier lacks


def _open(tau=0.0, bias=None, beta=None):
    """An open vocabulary of the raw nearest bank type (rank weight 1, no excess)."""
    model = evidence.MatchingEvidence(np.zeros(4) if bias is None else np.asarray(bias),
                                      np.array([0.0, 0.0, 1.0]), 0)
    return vocabulary.OpenVocabulary(TYPES, ["A320", "B738"], model, tau, beta)


def literal(v, q_type, classes, distances, tau, beta=None):
    """The answer, the source and q_open of one event after another, as the module
    docstring writes them."""
    out = []
    log_ev = v.evidence.log_proba(distances)
    for q, le in zip(q_type, log_ev, strict=True):
        held = {t: float(np.exp(x)) for t, x in zip(v.types, le, strict=True) if np.isfinite(x)}
        bank_type = max(held, key=held.get) if held else ""
        rare = {t: p for t, p in held.items() if t not in v.named}
        mass = sum(rare.values())
        q_open = {c: float(p) for c, p in zip(classes, q, strict=True)}
        if mass > 0:
            for t, p in rare.items():
                q_open[t] = q_open[UNKNOWN_CLASS] * p / mass
        closed = classes[int(np.argmax(q))]
        answer = closed
        if mass > 0:
            t = max(rare, key=lambda r: (rare[r], -v.types.index(r)))
            outweighs = beta is not None and q_open[t] >= beta * float(q[classes.index(closed)])
            if (closed == UNKNOWN_CLASS or outweighs) and rare[t] / mass >= tau:
                answer = t
        source = ("bank" if answer != closed else "neither" if closed == UNKNOWN_CLASS
                  else "both" if closed == bank_type else "classifier")
        p = (q_open[answer] if answer != UNKNOWN_CLASS else float(q[classes.index(answer)]))
        out.append((answer, source, p, bank_type))
    return out


def test_hand_cases():
    v = _open(tau=0.7)
    inf = np.inf
    q = np.array([[0.1, 0.1, 0.8],      # Unknown; SF50 nearest of the rare types by far
                  [0.1, 0.1, 0.8],      # Unknown; P180 and SF50 tie (P180 ranked first: 2/3 < tau)
                  [0.7, 0.2, 0.1],      # A320; the bank's nearest is A320
                  [0.7, 0.2, 0.1],      # A320; the bank's nearest is B738
                  [0.1, 0.1, 0.8]])     # Unknown; H_red holds no rare type
    d = np.array([[9, 9, 9, 1], [9, 9, 2, 2], [1, 5, 9, 9], [5, 1, 9, 9], [1, 2, inf, inf]],
                 dtype=float)
    a = v.answer(q, CLASSES, d, k=3)
    assert a.names[:, 0].tolist() == ["SF50", UNKNOWN_CLASS, "A320", "A320", UNKNOWN_CLASS]
    assert a.source.tolist() == ["bank", "neither", "both", "classifier", "neither"]
    assert a.bank_type.tolist() == ["SF50", "P180", "A320", "B738", "A320"]
    # SF50 holds Unknown's 0.8 times its share among the rare types held
    share = np.exp(-np.log1p(0)) / (np.exp(-np.log1p(0)) + np.exp(-np.log1p(3)))
    np.testing.assert_allclose(a.proba[0, 0], 0.8 * share)
    assert a.names[0, 1] == "P180" and a.proba[2, 0] == 0.7


def test_the_bank_replaces_a_named_class_where_its_share_of_unknown_outweighs_it():
    """q = (A320 0.5, B738 0.1, Unknown 0.4); H_red holds P180 only among the rare types
    (pi 1), so its q_open is 0.4. beta 0.5: 0.4 >= 0.25, P180 answers; beta 1: 0.4 < 0.5,
    A320 stays; beta None: a named class stays."""
    q = np.array([[0.5, 0.1, 0.4]])
    d = np.array([[1.0, 3.0, 2.0, np.inf]])
    got = {b: _open(beta=b).answer(q, CLASSES, d, k=2) for b in (0.5, 1.0, None)}
    assert got[0.5].names[0].tolist() == ["P180", "A320"]
    assert got[0.5].source[0] == "bank" and got[0.5].proba[0, 0] == 0.4
    assert got[1.0].names[0, 0] == got[None].names[0, 0] == "A320"
    assert got[None].source[0] == "both"          # the bank's nearest type is A320 too


def test_an_empty_hred_leaves_the_closed_answer():
    v = _open()
    q = np.array([[0.2, 0.1, 0.7]])
    a = v.answer(q, CLASSES, np.full((1, 4), np.inf))
    assert a.names[0, 0] == UNKNOWN_CLASS and a.bank_type[0] == "" and a.source[0] == "neither"


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([0.0, 0.3, 0.6, 1.01]),
       st.sampled_from([None, 0.25, 1.0]))
def test_equals_its_literal_twin_and_keeps_table1(seed, tau, beta):
    rng = np.random.default_rng(seed)
    n = 25
    q = rng.dirichlet(np.ones(3), n)
    d = rng.integers(0, 12, (n, 4)).astype(float)
    d[rng.random((n, 4)) < 0.3] = np.inf
    v = _open(tau, bias=rng.normal(0, 1, 4), beta=beta)
    a = v.answer(q, CLASSES, d, k=2)
    want = literal(v, q, CLASSES, d, tau, beta)
    assert a.names[:, 0].tolist() == [w[0] for w in want]
    assert a.source.tolist() == [w[1] for w in want]
    np.testing.assert_allclose(a.proba[:, 0], [w[2] for w in want])
    assert a.bank_type.tolist() == [w[3] for w in want]
    # the paper's protocol (a type outside the vocabulary is Unknown) sees the closed
    # answer, unless a beta lets the bank replace a named class
    closed = np.array(CLASSES, dtype=object)[np.argmax(q, axis=1)]
    seen = as_type_classes(a.names[:, 0], CLASSES)
    replaced = (seen != closed)
    assert not replaced.any() if beta is None else (closed[replaced] != UNKNOWN_CLASS).all()


def test_fit_reads_the_training_and_later_validation_true_types_only():
    rng = np.random.default_rng(3)
    n = 900
    true = rng.choice(TYPES, n, p=[0.4, 0.4, 0.1, 0.1])
    d = 20 + rng.random((n, 4)) * 5
    d[np.arange(n), [TYPES.index(t) for t in true]] -= 10
    q = np.where(np.isin(true, ["A320", "B738"])[:, None],
                 np.eye(3)[[CLASSES.index(t) if t in CLASSES else 2 for t in true]] * 0.8 + 0.066,
                 np.array([0.1, 0.1, 0.8]))
    split = np.array(["train", "validation", "test"])[np.minimum(np.arange(n) * 3 // n, 2)]
    tr, va = split == "train", split == "validation"
    v = vocabulary.fit_open(q, CLASSES, d, TYPES, true, tr, va)
    assert v.tau < 1 and v.evidence.n_fit == tr.sum()
    a = v.answer(q[split == "test"], CLASSES, d[split == "test"])
    rare = np.isin(true[split == "test"], ["P180", "SF50"])
    assert (a.names[rare, 0] == true[split == "test"][rare]).mean() > 0.9
    assert set(a.source[rare]) == {"bank"}
    # the test split's true types are never read
    other = true.copy()
    other[split == "test"] = other[split == "test"][::-1]
    w = vocabulary.fit_open(q, CLASSES, d, TYPES, other, tr, va)
    assert vocabulary.to_dict(w) == vocabulary.to_dict(v)
    back = vocabulary.from_dict(vocabulary.to_dict(v))
    assert (back.tau, back.beta) == (v.tau, v.beta)
    assert np.array_equal(back.evidence.bias, v.evidence.bias)


def test_fit_chooses_beta_where_the_classifier_hides_rare_types_in_a_named_class():
    """A classifier that puts every P180 in A320 with its Unknown mass as the trace (0.55
    A320, 0.45 Unknown), the bank that finds P180: a beta must let the bank answer; where
    the classifier is right and sure (A320 0.9), no beta moves it."""
    rng = np.random.default_rng(5)
    n = 1200
    true = rng.choice(["A320", "B738", "P180"], n, p=[0.45, 0.4, 0.15])
    d = 20 + rng.random((n, 4)) * 5
    d[np.arange(n), [TYPES.index(t) for t in true]] -= 10
    q = np.array([{"A320": [0.9, 0.05, 0.05], "B738": [0.05, 0.9, 0.05],
                   "P180": [0.55, 0.0, 0.45]}[t] for t in true])
    split = np.array(["train", "validation", "test"])[np.minimum(np.arange(n) * 3 // n, 2)]
    v = vocabulary.fit_open(q, CLASSES, d, TYPES, true, split == "train",
                            split == "validation")
    assert v.beta is not None and v.beta <= 0.45 / 0.55
    test = split == "test"
    a = v.answer(q[test], CLASSES, d[test])
    assert (a.names[:, 0] == true[test]).mean() > 0.95


def test_training_counts_group_by_the_true_type():
    labels = pd.DataFrame({"true_type": ["A", "A", "B", "C"],
                           "split": ["train", "train", "train", "test"]})
    assert vocabulary.training_counts(labels).to_dict() == {"A": 2, "B": 1}
