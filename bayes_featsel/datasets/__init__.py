"""Synthetic observations and optimal-action masks shared by docs, tests and benchmarks.

The optimal action of a state depends on a few "relevant" features only, so the ranking a
method should recover is known by construction (as ``xarray_einstats.tutorial`` makes data
that docs and tests share).

Besides the general :func:`synthetic_policy`, structural cases in which selection rules are
known to differ, each with its relevant set in ``observations.attrs["relevant"]``:

- :func:`many_valued_distractors` — irrelevant features with many values (the plug-in bias);
- :func:`fresh_noise_distractors` — states visited many times, an irrelevant feature drawn
  afresh at every visit (a state contributes under random values);
- :func:`xor_features` — two features that matter only jointly;
- :func:`identifying_features` — features that together identify the state, the action an
  arbitrary function of it;
- :func:`small_effect` — one relevant feature whose effect is small;
- :func:`plugin_bias` — the pinned case where the plug-in bias decides (seeds
  :data:`PLUGIN_BIAS_SEEDS`);
- :func:`redundant_sensors` — two sensors that read the same cell (an exact, relabelled or
  95 %-agreeing copy; :data:`REDUNDANT` names the three cases).

:data:`STRUCTURAL` maps a name to each, and :func:`structural_counts` counts one.
"""

from bayes_featsel.datasets.structural import (
    PLUGIN_BIAS,
    PLUGIN_BIAS_SEEDS,
    REDUNDANT,
    STRUCTURAL,
    fresh_noise_distractors,
    identifying_features,
    many_valued_distractors,
    plugin_bias,
    redundant_sensors,
    small_effect,
    structural_counts,
    xor_features,
)
from bayes_featsel.datasets.synthetic import layered_tasks, synthetic_counts, synthetic_policy

__all__ = [
    "PLUGIN_BIAS",
    "PLUGIN_BIAS_SEEDS",
    "REDUNDANT",
    "STRUCTURAL",
    "fresh_noise_distractors",
    "identifying_features",
    "layered_tasks",
    "many_valued_distractors",
    "plugin_bias",
    "redundant_sensors",
    "small_effect",
    "structural_counts",
    "synthetic_counts",
    "synthetic_policy",
    "xor_features",
]
