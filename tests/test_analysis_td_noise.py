"""analysis/td_noise.py: its δ is Eq. 6's, split into the arm's part and the target nets' lag."""

from __future__ import annotations

from collections.abc import Callable
from types import ModuleType

import numpy as np
import torch

from icac.agent.cacla import CaclaLearner
from icac.agent.config import AgentConfig
from icac.agent.replay import Batch

OBS, A = (8, 8, 3), 2


def test_failure_terms_match_the_update_and_vanish_where_nothing_moved(
    load_analysis: Callable[[str], ModuleType],
) -> None:
    failure_terms = load_analysis("td_noise").failure_terms
    torch.manual_seed(0)
    cfg = AgentConfig(algo="cacla")
    cfg.cae.encoder_filters, cfg.cae.decoder_filters = (4, 4, 2), (4, 4, 4)
    algo = CaclaLearner(cfg, OBS, A)
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, (6, *OBS), dtype=np.uint8)
    batch = Batch(
        indices=np.arange(6),
        weights=np.ones(6, dtype=np.float32),
        obs=obs,
        actions=np.zeros((6, A), dtype=np.float32),
        rewards=np.array([0, 10, 0, 0.4, 10.3, 0], dtype=np.float32),
        next_obs=obs.copy(),  # the same frame: V(s') − V(s) is 0
        dones=np.array([0, 1, 0, 0, 1, 0], dtype=np.float32),
    )
    terms = failure_terms(algo, batch)
    np.testing.assert_array_equal(terms["failed"], [True, False, True, True, False, True])
    np.testing.assert_allclose(terms["arm"], 0.0, atol=1e-6)
    np.testing.assert_allclose(terms["lag"], 0.0, atol=1e-6)  # targets are copies at the start
    with torch.no_grad():  # δ as the update computes it
        x = algo.images(obs)
        y = algo.td_target(torch.from_numpy(batch.rewards), x, torch.from_numpy(batch.dones))
        td = (y - algo.value(algo.encoder(x))).numpy()
    np.testing.assert_allclose(terms["td"], td, atol=1e-5)
    algo.update(batch)  # now the online nets moved away from the targets
    moved = failure_terms(algo, batch)
    assert np.abs(moved["lag"]).max() > 1e-4
    np.testing.assert_allclose(moved["td_online"] - moved["td"], -cfg.optim.gamma
                               * (1 - batch.dones) * moved["lag"], atol=1e-5)  # fmt: skip
