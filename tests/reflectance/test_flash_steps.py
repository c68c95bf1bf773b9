"""The grey film in whole film steps keeps the flash rule (issue 21 item 3): rounding each
value to the nearest of 255 steps can lift both samples of a rule by half a step and the
product over its bound (a real coin's film showed 1.1 steps over its target in one frame of
20); ``quantize_within`` rounds to the nearest step except there."""

import numpy as np

from substrate.optics import Film
from substrate.reflectance.flash import (
    MARGIN_PX,
    clamp_flashes,
    flash_bounds,
    group_bounds,
    quantize_within,
    reach_and_rules,
    upper_bound,
)
from substrate.reflectance.halftone import echo_model
from substrate.reflectance.sampling import sample_grid


def _broken(q, gbound, table):
    """Samples x dimples where a rule fails for film ``q`` (the rule: :func:`upper_bound`)."""
    return sum(int(np.count_nonzero(q[d] > upper_bound(q, d, gbound, table) + 1e-12))
               for d in np.flatnonzero(table.count))


def test_film_steps_keep_every_rule_and_are_the_nearest_elsewhere(gen):
    design = gen.small()
    reach, table = reach_and_rules(design, 32, Film(), MARGIN_PX * 25.4 / 1200)
    model = echo_model(sample_grid(design, 32, Film()))
    rng = np.random.default_rng(21)
    m = 40
    # smooth random reflectance functions, dark in places (shadows), and a film held to the
    # rule as compose_film holds it
    coef = np.c_[rng.normal(0, 0.3, (m, 5)), rng.uniform(0.0, 0.6, m)]
    gbound = group_bounds(flash_bounds(coef, reach, model.cap).reshape(-1, m), table)
    t = np.vstack([rng.uniform(0, 1, (len(model.inside.ravel()), m)), np.zeros((1, m))])
    clamp_flashes(t, gbound, table)
    assert _broken(t, gbound, table) == 0
    nearest = np.rint(t * 255) / 255
    assert _broken(nearest, gbound, table) > 0  # the nearest step alone breaks rules
    q = quantize_within(t, gbound, table)
    assert _broken(q, gbound, table) == 0
    steps = q * 255
    assert np.allclose(steps, np.rint(steps), atol=1e-9)  # whole steps
    assert (q <= t + 0.5 / 255 + 1e-12).all() and (q >= t - 1 / 255 - 1e-12).all()
    moved = ~np.isclose(q, nearest)
    assert 0 < moved.mean() < 0.2  # most values stay the nearest step
    assert (q[moved] < nearest[moved]).all()  # only ever lowered
