"""No two unrelated draws share a seed stream: every stream a run draws from, named by the code's
registry (core/seeds.py) and the configs' tags, is distinct from every other."""

from __future__ import annotations

import numpy as np
import pytest

from catalyst_cli.config import compose
from catalyst_cli.core import seeds

SEEDS = (0, 1, 2, 9)
INDICES = (1, 2, 3)
# Known and kept: the paper's CATALYST OPCET draws its starts from the children of
# SeedSequence([seed, 0]), which is SeedSequence(seed); Stage 1's sweep over C draws from the
# children of SeedSequence(stage1.seed). They coincide at seed == stage1.seed (0). Moving either
# would change the paper's trajectories; docs/choices.md ("Seed streams") says so.
KNOWN = {frozenset({"catalyst OPCET starts", "stage1 sweep"})}


def _norm(entropy) -> tuple[int, ...]:
    """SeedSequence's entropy as it is used: [s, t] and [s, t, 0] are the same stream."""
    e = [int(v) for v in np.atleast_1d(entropy)]
    while len(e) > 1 and e[-1] == 0:
        e.pop()
    return tuple(e)


def streams(seed: int) -> list[tuple[str, str, tuple[int, ...]]]:
    """(draw, how, entropy) of the draws of a run with ``seed``; how is "draw" for a generator
    on the sequence itself, "spawn" for the children of the sequence."""
    out = []
    for name in ("catalyst", "spread", "ill_centered"):
        t = compose((f"trajectory={name}",)).trajectory
        out.append((f"{name} OPCET starts", "spawn", _norm([seed, t.seed_offset])))
        for draw in INDICES:  # start_jitter > 0 only
            out.append((f"{name} start jitter {draw}", "draw",
                        _norm([seed, t.seed_offset, seeds.JITTER, draw])))
    for name in ("chirp", "cubic", "fourier_optimal"):
        t = compose((f"trajectory={name}",)).trajectory
        how = "spawn" if name == "fourier_optimal" else "draw"
        out.append((f"{name} trajectory", how, _norm([seed, t.tag])))
    cfg = compose(())
    out.append(("plant noise in collect", "draw", _norm([seed, cfg.collect.tag])))
    for case in ("case1", "case2"):
        c = compose((f"evaluate={case}",)).evaluate
        for r in INDICES:
            out.append((f"{case} test reference {r}", "draw", _norm([seed, c.tag, r])))
            out.append((f"{case} validation reference {r}", "draw",
                        _norm([seed, c.validation_tag, r])))
            out.append((f"{case} evaluation noise {r}", "draw",
                        _norm([seed, seeds.EVALUATE_NOISE, c.tag, r])))
    for i in INDICES:
        out.append((f"EM fit {i}", "draw", _norm([seed, seeds.FIT, i])))
    out.append(("ill-centred targets", "draw", _norm([seed, seeds.ILL_CENTRED])))
    out.append(("LS base states", "draw", _norm([seed, seeds.BASE_STATES])))
    out.append(("density alignment", "draw", _norm([seed, seeds.DENSITY])))
    out.append(("stage1 sweep", "spawn", _norm([cfg.stage1.seed])))
    out.append(("stage1 sampler", "draw", _norm([cfg.stage1.seed])))
    out.append(("bootstrap", "draw", _norm([cfg.table.boot_seed, seeds.BOOT])))
    return out


def _shared(items):
    seen, shared = {}, []
    for name, how, entropy in items:
        other = seen.setdefault((how, entropy), name)
        if other != name and frozenset({name, other}) not in KNOWN:
            shared.append((other, name, entropy))
    return shared


@pytest.mark.parametrize("seed", SEEDS)
def test_no_two_draws_of_a_run_share_a_stream(seed):
    assert not _shared(streams(seed))


def test_the_check_finds_the_shared_stream_the_ls_base_states_had():
    # Before core/seeds.py the LS base states drew from [seed, 501], the ill-centred targets' stream.
    old = [(n, h, _norm([0, 501]) if n == "LS base states" else e) for n, h, e in streams(0)]
    assert [s[:2] for s in _shared(old)] == [("ill-centred targets", "LS base states")]


def test_the_paper_streams_stay_where_they_were():
    # The ill-centred targets keep the paper's stream; the EM fits theirs.
    assert (seeds.ILL_CENTRED, seeds.FIT, seeds.RESTART, seeds.BOOT) == (501, 501, 502, 601)
