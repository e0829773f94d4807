"""The baselines study's rates (sweeps.baseline_rates): every method timed for real."""

import jax
import numpy as np

from sweeps import baseline_methods, baseline_objects, baseline_rates, baseline_study

from .conftest import BASELINE_STUDY


def test_rates_are_measured_for_every_method():
    """measure_rates times each method for real (tiny batch): a positive rate per fit, the
    paper rows sharing the one vmap(estimate) rate and the stream's objects/s."""
    args = baseline_study.build_parser().parse_args(
        BASELINE_STUDY + ["--time-batch", "32", "--time-reps", "1"]
    )
    baseline_study.check_args(args)
    base = jax.random.PRNGKey(args.seed)
    _, data = baseline_objects.run_analytic(args, base, args.ref_samples)[:2]
    rates = baseline_rates.measure_rates(args, data)
    assert set(rates) == set(baseline_methods.method_names(args.umbral_values))
    for name, (per_s, stream) in rates.items():
        assert np.isfinite(per_s) and per_s > 0, name
        assert (stream is not None) == name.startswith("map"), name
    paper = [v for k, v in rates.items() if k.startswith("map")]
    assert len({v for v in paper}) == 1 and paper[0][1] > 0
