# tropobound: PSD-bounding error models for GNSS tropospheric residuals.
# Method: Gallon, Joerger & Pervan, NAVIGATION 73 (2026), Sections 4-5.

from snakemake.utils import min_version, validate

min_version("9.0")


configfile: os.path.join(workflow.basedir, "config", "config.yaml")


from tropobound.config import check_retired

check_retired(config)
validate(config, "workflow/schemas/config.schema.json")


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"


check_settings()


onstart:
    start_run()


onsuccess:
    record_run()


include: "workflow/rules/data.smk"
include: "workflow/rules/psd.smk"
include: "workflow/rules/bound.smk"
include: "workflow/rules/verify.smk"
include: "workflow/rules/export.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/imu.smk"
include: "workflow/rules/monitor.smk"


rule all:
    default_target: True
    input:
        [t for _name, _prefix, _input in PLAN.runs() for t in PLAN.run_targets(_prefix)],
        ["results/ztd/rejections.csv"] if PLAN.from_ztd() else [],
        "results/report/report.pdf",
        "results/report/summary.html",
        "results/guarantee.json",
