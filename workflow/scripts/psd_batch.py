"""Segments, classes and PSDs of a batch of stations; its partial envelope and segment table (rule psd_batch)."""

import xarray as xr

from tropobound.config_types import section
from tropobound.io.files import write_netcdf
from tropobound.io.products import write_psd_bundle
from tropobound.io.residuals import open_validated
from tropobound.stages.coverage import held_out_envelopes
from tropobound.stages.groups import batch_season_envelopes
from tropobound.stages.runlog import logged
from tropobound.stages.spectra import SpectralParams, batch_envelope, batch_spectra, segment_fleet, segments_table
from tropobound.stages.summaries import batch_summary

with logged(snakemake.log[0]) as log:
    keys = ("window", "psd", "segmentation", "classification")
    params = SpectralParams.from_settings(section("", {k: snakemake.params[k] for k in keys}))
    stations = list(snakemake.params.stations)
    with open_validated(snakemake.input.store, snakemake.params.variable) as ds:
        batch = ds.sel(station=stations).load()
    run = {"threads": snakemake.threads, "scheduler": snakemake.resources.dask_scheduler}
    segments = segment_fleet(batch, params, cache_dir=snakemake.params.cache, **run)  # by content, from the cache
    spectra = batch_spectra(batch, params, segments=segments, cache_dir=snakemake.params.cache, **run)
    write_psd_bundle(spectra, snakemake.output.psd, batch=snakemake.wildcards.batch)
    write_netcdf(batch_envelope(spectra), snakemake.output.envelope)
    segments_table(spectra).to_csv(snakemake.output.segments, index=False)
    parts = [batch_summary(spectra), held_out_envelopes(spectra, batch["time"].values[0])]
    if snakemake.params.seasons:  # bound.groups by season: the segments cut at the seasons, estimated again
        parts.append(batch_season_envelopes(batch, spectra, params, snakemake.params.seasons, **run))
    write_netcdf(xr.merge(parts, combine_attrs="drop_conflicts"), snakemake.output.summary)
    log.info(
        "%d stations, %d segments, Dask scheduler %s (%d threads)",
        len(stations),
        sum(s.sizes["segment"] for s in spectra),
        snakemake.resources.dask_scheduler,
        snakemake.threads,
    )
