"""The command line's reports (stiffjax.cli.report): a non-finite estimate is printed as null with
its flag, never as NaN, in the JSON and the CSV output."""

import json

import numpy as np

import stiffjax as sj
from stiffjax.cli import report


def test_cli_never_prints_nan(capsys):
    """A non-finite estimate (e.g. a map holding NaN under jit) prints null with the flag."""
    e = sj.Estimate(
        dtheta=np.float32(np.nan),
        dp=np.float32(np.inf),
        column=np.int32(0),
        novel=np.bool_(False),
        err=np.zeros(3, np.float32),
        err_target=np.float32(0),
        z_target=np.float32(0),
        umbral_abs=np.float32(0.1),
        status=np.int32(0),
    )
    res = report.record(e, 10.0, 5.0)
    text = report.one_object(res, True)
    back = json.loads(text)  # valid JSON (NaN is not)
    assert back["dtheta"] is None and back["dp"] is None and "NaN" not in text
    assert back["status"] == sj.describe_status(sj.Status.NONFINITE)
    csv_text = report.objects(["a"], [res], False)
    assert "nan" not in csv_text.lower() and f",{int(sj.Status.NONFINITE)}," in csv_text
