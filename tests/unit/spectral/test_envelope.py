import numpy as np
import xarray as xr
from hypothesis import given, settings
from hypothesis import strategies as st

from tropobound.spectral.envelope import envelope, merge_envelopes


def members(values, stations, segments):
    return xr.DataArray(
        values,
        dims=("member", "frequency"),
        coords={
            "frequency": np.arange(values.shape[1]) * 0.1,
            "station": ("member", stations),
            "segment": ("member", segments),
        },
    )


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 12), st.integers(1, 30), st.integers(1, 4), st.integers(0, 2**31))
def test_envelope_is_max_and_merge_is_exact(n_members, n_freq, n_parts, seed):
    rng = np.random.default_rng(seed)
    v = rng.standard_normal((n_members, n_freq))
    st_ids = [f"S{i % 5}" for i in range(n_members)]
    seg = list(range(n_members))
    env = envelope(members(v, st_ids, seg))
    np.testing.assert_array_equal(env["envelope"].values, v.max(axis=0))
    who = v.argmax(axis=0)
    np.testing.assert_array_equal(env["envelope_segment"].values, np.array(seg)[who])
    np.testing.assert_array_equal(env["envelope_station"].values, np.array(st_ids)[who])
    # partial envelopes over any split of the members merge to the same envelope
    cuts = np.array_split(np.arange(n_members), min(n_parts, n_members))
    parts = [envelope(members(v[c], [st_ids[i] for i in c], [seg[i] for i in c])) for c in cuts]
    merged = merge_envelopes(parts)
    np.testing.assert_array_equal(merged["envelope"].values, env["envelope"].values)
    np.testing.assert_array_equal(merged["envelope_segment"].values, env["envelope_segment"].values)
