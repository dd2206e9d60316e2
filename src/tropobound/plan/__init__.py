"""Planning the workflow's jobs before any job runs.

Each file's inventory, and the DAG's runs, batches, resources, targets and the keys each rule reads (:class:`Plan`, what
``workflow/rules/common.smk`` asks).
"""

from tropobound.plan.dag import (
    AUTO_BATCH,
    RULES_WITH_SETTINGS,
    SYNTHETIC_INPUT,
    SYNTHETIC_TRUTH,
    VERIFY_JOBS,
    VERIFY_MIN_STATIONS,
    Plan,
    batch_label,
)
from tropobound.plan.inventory import (
    FileInventory,
    deployed_model_path,
    groups_of_stations,
    inventory_years,
    ztd_file_groups,
    ztd_inventory,
)

__all__ = [
    "Plan",
    "batch_label",
    "SYNTHETIC_INPUT",
    "SYNTHETIC_TRUTH",
    "AUTO_BATCH",
    "RULES_WITH_SETTINGS",
    "VERIFY_MIN_STATIONS",
    "VERIFY_JOBS",
    "FileInventory",
    "ztd_inventory",
    "ztd_file_groups",
    "groups_of_stations",
    "inventory_years",
    "deployed_model_path",
]
