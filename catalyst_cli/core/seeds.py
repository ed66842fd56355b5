"""Every seed stream the code draws from, in one place, so that no two draws share one.

A draw uses ``SeedSequence([root, TAG, *index])``: root is the run's ``seed`` unless named,
index counts from 1 (``[s, t]`` and ``[s, t, 0]`` are the same stream). The config files hold
the other tags (trajectory ``tag`` and ``seed_offset``, collect ``tag``, the cases' ``tag`` and
``validation_tag``); tests/test_seeds.py checks the whole set for collisions.
"""

EVALUATE_NOISE = 401  # plant noise during evaluation: [seed, 401, case tag, reference]
FIT = 501  # EM random state of fit i >= 1 of train.n_fits: [seed, 501, i] (fit 0: the seed)
ILL_CENTRED = 501  # the ill-centred trajectory's targets: [seed, 501] (not [seed, 501, i >= 1])
RESTART = 502  # select=validation, restart r: [the fit's random state, 502, r]
BASE_STATES = 503  # the LS base set's random states: [seed, 503]
BOOT = 601  # the paired bootstrap of the reports: [table.boot_seed, 601]
DENSITY = 701  # density_alignment's draws: [seed, 701]
JITTER = 7301  # an OPCET start's jitter: [seed, seed_offset, 7301, jitter_draw]
