# Helpers shared by the rules: the input file, the station list and its batches.

from tropobound.io import InputError, station_ids
from tropobound.synthetic import station_names

SYNTHETIC_INPUT = "resources/default_fleet.nc"
SYNTHETIC_TRUTH = "resources/default_fleet.truth.json"
VALIDATED = "results/data/residuals.nc"
# Software of every rule (see the file); relative to workflow/rules/.
CONDA_ENV = "../envs/tropobound.yaml"


def residuals_path():
    """The residual file the run starts from."""
    return config["residuals"] or SYNTHETIC_INPUT


def stations():
    """Station ids, known when the DAG is built.

    For a user file only its station coordinate is read here; full validation
    is the `validate_residuals` rule, which runs before any per-station work.
    """
    if not config["residuals"]:
        return station_names(int(config["synthetic"]["n_stations"]))
    try:
        return station_ids(config["residuals"])
    except InputError as exc:
        raise WorkflowError(str(exc))


def batches():
    """Stations cut into PSD jobs of `psd.batch_size`: one process per batch, not per station."""
    ids = stations()
    size = int(config["psd"]["batch_size"])
    return [ids[i : i + size] for i in range(0, len(ids), size)]


def batch_label(b):
    return f"{b:05d}"
