"""The independent random streams of a run, shared by the loop and the offspring sources.

Every draw of one generation comes from its own stream: ``generation_rng(seed, generation,
STREAM)`` in the offspring sources; cppn_neat seeds NEAT's (Python) random per generation from
``STREAM_CPPN``.  Evaluation seeds come from ``SeedSequence([seed, STREAM_EVAL_SEED, index])``,
so a resumed run (bag.py) gives its pending candidates the seeds the interrupted run gave them.
"""

import numpy as np

# STREAM_CPPN seeds NEAT's random per generation; STREAM_CPPN_FALLBACK draws random bodies for
# cppn slots NEAT leaves empty.
(STREAM_INIT, STREAM_MUTATION, STREAM_GENERATOR, STREAM_FALLBACK, STREAM_RANDOM, STREAM_CPPN,
 STREAM_CPPN_FALLBACK) = range(7)
STREAM_EVAL_SEED = 100


def generation_rng(run_seed: int, generation: int, stream: int) -> np.random.Generator:
    """The random stream ``stream`` of one generation of a run."""
    return np.random.default_rng([run_seed, generation, stream])


def evaluation_seed(run_seed: int, index: int) -> int:
    """Seed of the index-th evaluation of a run (deterministic, independent of everything else).

    Kept below 2^31 so that every consumer (numpy legacy seeding, gymnasium, torch, int32 fields)
    accepts it.
    """
    state = np.random.SeedSequence([run_seed, STREAM_EVAL_SEED, index]).generate_state(1)[0]
    return int(state) & 0x7FFFFFFF
