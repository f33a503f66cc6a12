"""trajectories.nc written by h5netcdf directly equals the file xarray writes (issue 12).

``write_netcdf`` skips xarray (whose import and Dataset, which imports dask, cost more
than the writing); ``to_dataset(...).to_netcdf(engine="h5netcdf")`` is the oracle: both
files must read back identical, values, names, attributes and encodings.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from quadmanip.io.results import to_dataset, write_netcdf

from .test_figures import make_result
from .test_large_teams import synthetic


def _both(result, tmp_path, unlimited: bool = False) -> tuple[xr.Dataset, xr.Dataset]:
    oracle, direct = tmp_path / "xarray.nc", tmp_path / "direct.nc"
    to_dataset(result).to_netcdf(
        oracle, engine="h5netcdf", unlimited_dims=["time"] if unlimited else None
    )
    write_netcdf(result, direct, unlimited_time=unlimited)
    with (
        xr.open_dataset(oracle, engine="h5netcdf") as a,
        xr.open_dataset(direct, engine="h5netcdf") as b,
    ):
        return a.load(), b.load()


@pytest.mark.parametrize("unlimited", [False, True])
@pytest.mark.parametrize("make", [make_result, synthetic], ids=["4 agents", "70 agents"])
def test_direct_file_reads_back_as_xarrays(tmp_path, make, unlimited: bool) -> None:
    result = make("w") if make is make_result else make()
    result.q[3, 1, 2] = np.nan  # a NaN survives both ways (floats carry _FillValue NaN)
    a, b = _both(result, tmp_path, unlimited)
    xr.testing.assert_identical(a, b)
    assert np.isnan(b["q"].values[3, 1, 2])
    for name in a.variables:
        for key in ("dtype", "_FillValue", "unlimited_dims"):
            assert str(a[name].encoding.get(key)) == str(b[name].encoding.get(key)), (name, key)
    assert a.encoding.get("unlimited_dims") == b.encoding.get("unlimited_dims")
